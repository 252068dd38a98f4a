//! The robot interface's round trip against a copy-based peer, in one run: a "robot" process
//! sends a state (456 bytes) every 20 ms and times the joint targets (432 bytes) a second
//! "controller" process sends back at once — over iceoryx2 (the robot interface, event-woken)
//! and over UDP on the loopback (kernel copies, blocking receive). No inference: this isolates
//! the transport; `scripts/bench_deploy.sh` measures the whole deploy loop.

use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use clap::Parser;
use dribble_core::robot_io::{monotonic_ns, percentiles, JointTargets, RobotLink, RobotMessage, RobotState};
use dribble_core::run::RunId;

/// Round trip state → targets between two processes: iceoryx2 against UDP loopback.
#[derive(Parser, Debug)]
#[command(name = "robot-io-bench")]
struct Cli {
    /// Round trips per transport (one every 20 ms).
    #[arg(long, default_value_t = 3000)]
    cycles: u32,
    /// Internal: run as the controller of this transport.
    #[arg(long, hide = true)]
    controller: Option<String>,
    /// Internal: the iceoryx2 domain or UDP port base.
    #[arg(long, hide = true)]
    at: Option<String>,
}

fn as_bytes<M: RobotMessage>(m: &M) -> &[u8] {
    // SAFETY: M is a #[repr(C)] struct of integers and floats without padding (asserted in core).
    unsafe { std::slice::from_raw_parts((m as *const M).cast::<u8>(), std::mem::size_of::<M>()) }
}

fn from_bytes<M: RobotMessage>(b: &[u8]) -> M {
    let mut m = M::zeroed();
    let n = std::mem::size_of::<M>().min(b.len());
    // SAFETY: as above; any bit pattern of these fields is a valid value.
    unsafe { std::ptr::copy_nonoverlapping(b.as_ptr(), (&mut m as *mut M).cast::<u8>(), n) };
    m
}

/// The controller's answer to a state: zero targets carrying the state's sequence and stamp.
fn answer(s: &RobotState) -> JointTargets {
    let mut t = JointTargets::zeroed();
    t.state_seq = s.header.seq;
    t.state_stamp_ns = s.header.stamp_ns;
    t
}

fn controller(kind: &str, at: &str, cycles: u32) -> Result<()> {
    // Answers every state until the robot side has had its `cycles + 1` answers and then gone
    // quiet for 1 s (its first state may come more than once: it is resent until answered); no
    // state for 20 s at the start, or for 5 s before the count, is an error, not a wait for ever.
    let started = Instant::now();
    let (mut n, mut last) = (0u32, Instant::now());
    let idle = |n: u32, last: Instant| -> Result<bool> {
        let quiet = last.elapsed();
        if n > cycles && quiet > Duration::from_secs(1) {
            return Ok(true);
        }
        if n == 0 && started.elapsed() > Duration::from_secs(20) {
            bail!("{kind} controller: no state in 20 s");
        }
        if n > 0 && quiet > Duration::from_secs(5) {
            bail!("{kind} controller: no state for 5 s after {n} answers");
        }
        Ok(false)
    };
    match kind {
        "iceoryx2" => {
            let link = RobotLink::open(&RunId::new(at)?, "bench", "controller")?;
            let mut sub = link.subscriber::<RobotState>()?;
            let mut publ = link.publisher::<JointTargets>()?;
            loop {
                sub.wait(Duration::from_millis(200))?;
                while let Some(s) = sub.latest()? {
                    publ.send(answer(&s))?;
                    (n, last) = (n + 1, Instant::now());
                }
                if idle(n, last)? {
                    break;
                }
            }
        }
        _ => {
            let port: u16 = at.parse()?;
            let sock = UdpSocket::bind(("127.0.0.1", port + 1))?;
            sock.set_read_timeout(Some(Duration::from_millis(200)))?;
            let mut buf = [0u8; 1024];
            loop {
                match sock.recv_from(&mut buf) {
                    Ok((len, from)) => {
                        let s: RobotState = from_bytes(&buf[..len]);
                        sock.send_to(as_bytes(&answer(&s)), from)?;
                        (n, last) = (n + 1, Instant::now());
                    }
                    Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                    Err(e) => return Err(e.into()),
                }
                if idle(n, last)? {
                    break;
                }
            }
        }
    }
    Ok(())
}

fn robot(kind: &str, cycles: u32) -> Result<Vec<f64>> {
    let at = if kind == "iceoryx2" {
        RunId::unique("robot-io-bench").as_str().to_owned()
    } else {
        (40000 + std::process::id() % 20000).to_string()
    };
    let me = std::env::current_exe()?;
    let mut child =
        Command::new(me).args(["--controller", kind, "--at", &at, "--cycles", &cycles.to_string()]).stdout(Stdio::null()).spawn()?;
    match round_trips(kind, &at, cycles) {
        Ok(lat) => {
            let status = child.wait()?;
            if !status.success() {
                bail!("{kind} controller failed: {status}");
            }
            Ok(lat)
        }
        Err(e) => {
            // No controller left behind (it would hold this process's stdout and stderr open).
            let _ = child.kill();
            let _ = child.wait();
            Err(e)
        }
    }
}

/// The timed round trips against a controller started at `at`.
fn round_trips(kind: &str, at: &str, cycles: u32) -> Result<Vec<f64>> {
    let period = Duration::from_millis(20);
    let mut lat = Vec::with_capacity(cycles as usize);
    if kind == "iceoryx2" {
        let link = RobotLink::open(&RunId::new(at)?, "bench", "robot")?;
        let mut publ = link.publisher::<RobotState>()?;
        let mut sub = link.subscriber::<JointTargets>()?;
        std::thread::sleep(Duration::from_millis(500));
        let t0 = Instant::now();
        for k in 0..=cycles {
            std::thread::sleep((t0 + period * k).saturating_duration_since(Instant::now()));
            let mut sent = publ.send(RobotState::zeroed())?;
            // The first state waits for the controller to be up (a loaded machine starts it late;
            // a state sent before it subscribed is never seen): sent again every 100 ms for 20 s.
            let give_up = Instant::now() + Duration::from_secs(if k == 0 { 20 } else { 2 });
            let mut resend = Instant::now() + Duration::from_millis(100);
            loop {
                if let Some(t) = sub.latest()? {
                    if t.state_seq == sent.seq {
                        if k > 0 {
                            lat.push((monotonic_ns() - t.state_stamp_ns) as f64 / 1e3);
                        }
                        break;
                    }
                }
                if k == 0 && Instant::now() >= resend {
                    sent = publ.send(RobotState::zeroed())?;
                    resend = Instant::now() + Duration::from_millis(100);
                }
                let until = if k == 0 { give_up.min(resend) } else { give_up };
                if !sub.wait_until(until)? && Instant::now() >= give_up {
                    bail!("iceoryx2: no answer to state {}", sent.seq);
                }
            }
        }
    } else {
        let port: u16 = at.parse()?;
        let sock = UdpSocket::bind(("127.0.0.1", port))?;
        sock.set_read_timeout(Some(Duration::from_secs(2)))?;
        std::thread::sleep(Duration::from_millis(500));
        let mut buf = [0u8; 1024];
        let t0 = Instant::now();
        for k in 0..=cycles {
            std::thread::sleep((t0 + period * k).saturating_duration_since(Instant::now()));
            let mut s = RobotState::zeroed();
            s.header.seq = u64::from(k);
            // The first state is resent until the controller is up (as over iceoryx2).
            let give_up = Instant::now() + Duration::from_secs(if k == 0 { 20 } else { 2 });
            sock.set_read_timeout(Some(Duration::from_millis(if k == 0 { 100 } else { 2000 })))?;
            let t: JointTargets = loop {
                s.header.stamp_ns = monotonic_ns();
                sock.send_to(as_bytes(&s), ("127.0.0.1", port + 1))?;
                match sock.recv_from(&mut buf) {
                    Ok((len, _)) => {
                        let t: JointTargets = from_bytes(&buf[..len]);
                        // A late answer to a resent first state: wait for this state's.
                        if t.state_seq == s.header.seq {
                            break t;
                        }
                    }
                    Err(_) if Instant::now() < give_up && k == 0 => {}
                    Err(e) => return Err(anyhow::Error::from(e).context("udp: no answer")),
                }
            };
            if k > 0 {
                lat.push((monotonic_ns() - t.state_stamp_ns) as f64 / 1e3);
            }
        }
    }
    Ok(lat)
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    if let (Some(kind), Some(at)) = (&cli.controller, &cli.at) {
        return controller(kind, at, cli.cycles);
    }
    let ice = percentiles(&robot("iceoryx2", cli.cycles)?);
    let udp = percentiles(&robot("udp", cli.cycles)?);
    dribble_core::say!("| transport | round trips | state → targets p50 | p99 | max |");
    dribble_core::say!("|---|---|---|---|---|");
    for (name, p) in [("iceoryx2 (robot interface)", ice), ("UDP loopback (copies)", udp)] {
        dribble_core::say!("| {name} | {} | {:.1} µs | {:.1} µs | {:.1} µs |", cli.cycles, p[0], p[1], p[2]);
    }
    dribble_core::say!("ratio UDP / iceoryx2: p50 {:.2}×, p99 {:.2}×", udp[0] / ice[0], udp[1] / ice[1]);
    Ok(())
}
