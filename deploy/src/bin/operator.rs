use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Result;
use clap::Parser;
use dribble_core::robot_io::{OperatorCommand, RobotLink, RobotMessage, BUTTON_ESTOP};
use dribble_core::run::RunId;
use dribble_deploy::gamepad::{pad_input, PadMapping};
use dribble_deploy::operator::{keys, read_script, script_at, Key, RawTerminal};

/// Publishes the operator's ball-velocity command on robot/<name>/command at 20 Hz: from a
/// scripted file (t_s,vx,vy[,buttons]), a gamepad (--gamepad: left stick, A zero, B E-stop, Y
/// policy/damping) or the keyboard (arrows/WASD ±0.1 m/s, x zero, space E-stop, q quit).
#[derive(Parser, Debug)]
#[command(name = "operator")]
struct Cli {
    /// Robot name.
    #[arg(long, default_value = "t1")]
    robot: String,
    /// iceoryx2 domain shared with deploy.
    #[arg(long, default_value = "robot")]
    domain: String,
    /// Scripted commands; without it, the keyboard.
    #[arg(long)]
    script: Option<PathBuf>,
    /// Exit this many seconds after the script's last line (script mode).
    #[arg(long, default_value_t = 1.0)]
    linger_s: f64,
    /// Read the first connected gamepad (gilrs) instead of the keyboard; none connected: exit 2.
    #[arg(long, conflicts_with = "script")]
    gamepad: bool,
    /// Gamepad: the command at full stick, m/s (0 to 3; 1.0 is the top of the dribbling
    /// task's command range, `env.dribble` speed [0.3, 1.0]).
    #[arg(long, default_value_t = 1.0)]
    max_speed: f32,
    /// Gamepad: stick deflections up to this count as zero (0 to 0.9).
    #[arg(long, default_value_t = 0.1)]
    dead_zone: f32,
}

fn main() {
    let cli = Cli::parse();
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    if let Err(e) = run(&cli) {
        dribble_core::note!("error: {e:#}");
        std::process::exit(1);
    }
}

/// Refuses the invocation (exit 2) with `why`.
fn refuse(why: &str) -> ! {
    dribble_core::note!("error: {why}");
    std::process::exit(2);
}

fn run(cli: &Cli) -> Result<()> {
    // The pad first, before any shared memory is made: a refusal leaves nothing behind.
    let pad = cli.gamepad.then(|| {
        if !(0.0..=3.0).contains(&cli.max_speed) {
            refuse(&format!("--max-speed = {} is not allowed: 0 to 3 m/s", cli.max_speed));
        }
        if !(0.0..=0.9).contains(&cli.dead_zone) {
            refuse(&format!("--dead-zone = {} is not allowed: 0 to 0.9", cli.dead_zone));
        }
        let gilrs = gilrs::Gilrs::new().unwrap_or_else(|e| refuse(&format!("operator --gamepad: no gamepad support here ({e})")));
        let Some((_, pad)) = gilrs.gamepads().find(|(_, g)| g.is_connected()) else {
            refuse("operator --gamepad: no gamepad connected (gilrs sees none: is it plugged in, and are /dev/input/event* readable?)");
        };
        dribble_core::note!(
            "operator: gamepad {:?}: left stick = command (full stick {} m/s, dead zone {}), A zero, B E-stop, Y policy/damping",
            pad.name(),
            cli.max_speed,
            cli.dead_zone
        );
        gilrs
    });
    let link = RobotLink::open(&RunId::new(&cli.domain)?, &cli.robot, "operator")?;
    let mut publisher = link.publisher::<OperatorCommand>()?;
    let period = Duration::from_millis(50);
    let t0 = Instant::now();
    let send = |p: &mut dribble_core::robot_io::RobotPublisher<OperatorCommand>, v: [f32; 2], buttons: u32| -> Result<()> {
        let mut c = OperatorCommand::zeroed();
        c.vx = v[0];
        c.vy = v[1];
        c.buttons = buttons;
        p.send(c)?;
        Ok(())
    };
    let mut next = t0;
    if let Some(path) = &cli.script {
        let script = read_script(path)?;
        let end = script.last().map_or(0.0, |l| l.t_s) + cli.linger_s;
        while t0.elapsed().as_secs_f64() < end && !link.termination_requested() {
            let (v, b) = script_at(&script, t0.elapsed().as_secs_f64());
            send(&mut publisher, v, b)?;
            next += period;
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        }
        return Ok(());
    }
    if let Some(mut gilrs) = pad {
        let mut m = PadMapping::new(cli.dead_zone, cli.max_speed);
        loop {
            while let Some(ev) = gilrs.next_event() {
                if let Some(input) = pad_input(&ev.event) {
                    m.apply(input);
                }
            }
            if link.termination_requested() {
                return Ok(());
            }
            let (v, b) = m.command();
            send(&mut publisher, v, b)?;
            if m.estopped() {
                dribble_core::note!("operator: E-stop sent");
                return Ok(());
            }
            next += period;
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        }
    }
    let mut term = RawTerminal::enter()?;
    dribble_core::note!("operator: arrows/WASD ±0.1 m/s, x zero, space E-stop, q quit");
    let mut v = [0f32; 2];
    let mut buttons = 0;
    loop {
        for k in keys(&term.read()) {
            match k {
                Key::Step(dx, dy) => {
                    v[0] = (v[0] + dx).clamp(-1.5, 1.5);
                    v[1] = (v[1] + dy).clamp(-1.5, 1.5);
                }
                Key::Zero => v = [0.0; 2],
                Key::Estop => buttons |= BUTTON_ESTOP,
                Key::Quit => return Ok(()),
            }
            dribble_core::note_part!("\roperator: vx {:+.1} vy {:+.1} m/s{}   ", v[0], v[1], if buttons != 0 { "  E-STOP" } else { "" });
        }
        if link.termination_requested() {
            return Ok(());
        }
        send(&mut publisher, v, buttons)?;
        next += period;
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
}
