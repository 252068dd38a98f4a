//! The operator's command: a scripted file (time, vx, vy[, buttons]) for tests and evaluations,
//! or the keyboard in the terminal (arrows / WASD step vx, vy by 0.1 m/s; x zeroes; space is the
//! E-stop; q quits). Commands are the ball's target velocity in the world frame, as in the paper.
//! A gamepad (`gilrs`) is not supported yet: it needs libudev's development files at build time.

use std::path::Path;

use anyhow::{bail, Context, Result};

/// One line of a command script: from `t_s` on, command (vx, vy) and buttons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptLine {
    /// Seconds from the start.
    pub t_s: f64,
    /// m/s, world x.
    pub vx: f32,
    /// m/s, world y.
    pub vy: f32,
    /// `BUTTON_*` bits.
    pub buttons: u32,
}

/// Reads a command script: CSV lines `t_s,vx,vy[,buttons]` with increasing times; `#` starts
/// a comment; a header line of names is skipped.
pub fn read_script(path: &Path) -> Result<Vec<ScriptLine>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
    parse_script(&text).with_context(|| format!("in {}", path.display()))
}

/// [`read_script`] on text.
pub fn parse_script(text: &str) -> Result<Vec<ScriptLine>> {
    let mut out: Vec<ScriptLine> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() || line.starts_with(|c: char| c.is_ascii_alphabetic()) {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if !(3..=4).contains(&f.len()) {
            bail!("line {}: {line:?} has {} fields; expected t_s,vx,vy[,buttons]", n + 1, f.len());
        }
        let num = |i: usize, name: &str| -> Result<f64> {
            let v: f64 = f[i].parse().with_context(|| format!("line {}: {name} = {:?} is not a number", n + 1, f[i]))?;
            if !v.is_finite() {
                bail!("line {}: {name} = {v} is not finite", n + 1);
            }
            Ok(v)
        };
        let l = ScriptLine {
            t_s: num(0, "t_s")?,
            vx: num(1, "vx")? as f32,
            vy: num(2, "vy")? as f32,
            buttons: if f.len() == 4 {
                f[3].parse().with_context(|| format!("line {}: buttons = {:?} is not an integer", n + 1, f[3]))?
            } else {
                0
            },
        };
        if let Some(prev) = out.last() {
            if l.t_s < prev.t_s {
                bail!("line {}: t_s = {} is before the previous line's {}; times must not decrease", n + 1, l.t_s, prev.t_s);
            }
        }
        for (name, v) in [("vx", l.vx), ("vy", l.vy)] {
            if v.abs() > 3.0 {
                bail!("line {}: {name} = {v} m/s is not allowed: |{name}| ≤ 3 m/s", n + 1);
            }
        }
        out.push(l);
    }
    if out.is_empty() {
        bail!("no command lines (expected t_s,vx,vy[,buttons])");
    }
    Ok(out)
}

/// The script's command at time `t`: the last line at or before `t` (zero before the first).
#[must_use]
pub fn script_at(script: &[ScriptLine], t: f64) -> ([f32; 2], u32) {
    script.iter().rev().find(|l| l.t_s <= t).map_or(([0.0; 2], 0), |l| ([l.vx, l.vy], l.buttons))
}

/// The terminal in raw mode while this lives (keys arrive one by one, unechoed).
#[derive(Debug)]
pub struct RawTerminal {
    saved: libc::termios,
}

impl RawTerminal {
    /// Puts stdin into raw, non-blocking-read mode.
    pub fn enter() -> Result<Self> {
        // SAFETY: termios is plain data; tcgetattr fills it for fd 0 or fails.
        let mut t: libc::termios = unsafe { std::mem::zeroed() };
        // SAFETY: fd 0 and a valid termios pointer.
        if unsafe { libc::tcgetattr(0, &mut t) } != 0 {
            bail!("stdin is not a terminal: use --script for a scripted command");
        }
        let saved = t;
        t.c_lflag &= !(libc::ICANON | libc::ECHO);
        t.c_cc[libc::VMIN] = 0;
        t.c_cc[libc::VTIME] = 0;
        // SAFETY: as above.
        unsafe { libc::tcsetattr(0, libc::TCSANOW, &t) };
        Ok(Self { saved })
    }

    /// Bytes typed since the last call.
    pub fn read(&mut self) -> Vec<u8> {
        let mut buf = [0u8; 64];
        // SAFETY: reading into a stack buffer of its length.
        let n = unsafe { libc::read(0, buf.as_mut_ptr().cast(), buf.len()) };
        if n > 0 {
            buf[..n as usize].to_vec()
        } else {
            Vec::new()
        }
    }
}

impl Drop for RawTerminal {
    fn drop(&mut self) {
        // SAFETY: restores the settings read in `enter`.
        unsafe { libc::tcsetattr(0, libc::TCSANOW, &self.saved) };
    }
}

/// What a key does to the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Key {
    /// Add to (vx, vy).
    Step(f32, f32),
    /// Zero the command.
    Zero,
    /// E-stop.
    Estop,
    /// Quit the operator.
    Quit,
}

/// Decodes typed bytes (arrows as escape sequences, WASD, x, space, q).
#[must_use]
pub fn keys(bytes: &[u8]) -> Vec<Key> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let k = match bytes[i] {
            0x1b if bytes.get(i + 1) == Some(&b'[') && i + 2 < bytes.len() => {
                i += 2;
                match bytes[i] {
                    b'A' => Some(Key::Step(0.1, 0.0)),
                    b'B' => Some(Key::Step(-0.1, 0.0)),
                    b'C' => Some(Key::Step(0.0, -0.1)),
                    b'D' => Some(Key::Step(0.0, 0.1)),
                    _ => None,
                }
            }
            b'w' | b'W' => Some(Key::Step(0.1, 0.0)),
            b's' | b'S' => Some(Key::Step(-0.1, 0.0)),
            b'a' | b'A' => Some(Key::Step(0.0, 0.1)),
            b'd' | b'D' => Some(Key::Step(0.0, -0.1)),
            b'x' | b'X' => Some(Key::Zero),
            b' ' => Some(Key::Estop),
            b'q' | b'Q' => Some(Key::Quit),
            _ => None,
        };
        out.extend(k);
        i += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_script_is_read_and_played_piecewise_constant() {
        let s = parse_script("t_s,vx,vy,buttons\n0, 0.5, 0\n2.0,0,0.5 # turn\n4,0,0,1\n").expect("parse");
        assert_eq!(s.len(), 3);
        assert_eq!(script_at(&s, 1.0), ([0.5, 0.0], 0));
        assert_eq!(script_at(&s, 3.9), ([0.0, 0.5], 0));
        assert_eq!(script_at(&s, 4.0).1, 1);
    }

    #[test]
    fn bad_scripts_name_the_line_field_and_value() {
        let e = format!("{:#}", parse_script("0,0.5\n").expect_err("fields"));
        assert!(e.contains("line 1") && e.contains("2 fields"), "{e}");
        let e = format!("{:#}", parse_script("0,9,0\n").expect_err("range"));
        assert!(e.contains("vx = 9") && e.contains("3 m/s"), "{e}");
        let e = format!("{:#}", parse_script("1,0,0\n0,0,0\n").expect_err("order"));
        assert!(e.contains("line 2") && e.contains("decrease"), "{e}");
    }

    #[test]
    fn arrows_and_letters_step_the_command() {
        assert_eq!(
            keys(b"\x1b[Aw d x q"),
            vec![Key::Step(0.1, 0.0), Key::Step(0.1, 0.0), Key::Estop, Key::Step(0.0, -0.1), Key::Estop, Key::Zero, Key::Estop, Key::Quit]
        );
    }
}
