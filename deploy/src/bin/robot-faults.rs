//! A fault-injecting relay between any robot side and deploy: it reads the robot side's state
//! and ball messages on `robot/<inner>/…`, forwards them on `robot/<robot>/…` with faults drawn
//! per message (`dribble_deploy::faults`), state outages on a schedule, and carries deploy's
//! joint targets back — checking every one (finite, inside the joint limits, the robot's joint
//! count) and timing deploy's damping in each outage and its return to the policy after it.
//! Everything it injected and found goes to `summary.toml`.
//!
//! ```bash
//! target/release/robot-rapier --robot t1-raw --domain d &
//! target/release/robot-faults --inner t1-raw --robot t1 --domain d --all 0.01 --outage-every-s 10 --out runs/faults &
//! target/release/deploy --checkpoint models/t1-stand-clamped --domain d
//! ```

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Parser;
use dribble_core::robot_io::{percentiles, BallDetection, JointTargets, RobotLink, RobotPublisher, RobotState, MODE_DAMPING, MODE_POLICY};
use dribble_core::robot_model::RobotModel;
use dribble_core::run::RunId;
use dribble_deploy::faults::{Counts, Fault, Injector, Rates};

/// Relays a robot side to deploy with injected faults: drops, delays, duplicates, reorders,
/// NaN/inf/out-of-range values, wrong versions, sizes, joint counts and stamps (state and ball
/// messages), and state outages; checks every joint target deploy sends back.
#[derive(Parser, Debug)]
#[command(name = "robot-faults")]
struct Cli {
    /// The robot side's name (it publishes robot/<inner>/state and ball).
    #[arg(long, default_value = "t1-raw")]
    inner: String,
    /// The name deploy reads (robot/<robot>/…).
    #[arg(long, default_value = "t1")]
    robot: String,
    /// iceoryx2 domain of all three.
    #[arg(long, default_value = "robot")]
    domain: String,
    /// Robot config: the joint limits and count the targets are checked against.
    #[arg(long, default_value = "assets/t1/robot.toml")]
    robot_config: PathBuf,
    /// Every fault kind at this probability per message (then `--rate` overrides).
    #[arg(long, default_value_t = 0.0)]
    all: f64,
    /// One kind's probability per message, KIND=P (drop, delay, duplicate, reorder, nan, inf,
    /// out_of_range, version, size, joints, stamp); repeatable.
    #[arg(long, value_name = "KIND=P")]
    rate: Vec<String>,
    /// A delayed message is held a uniform 10 ms to this long, ms.
    #[arg(long, default_value_t = 100.0)]
    delay_max_ms: f64,
    /// Mean time between state outages (no state at all), s; 0: none. They start once deploy's
    /// policy drives, at uniform draws of 0.5–1.5 × this apart.
    #[arg(long, default_value_t = 0.0)]
    outage_every_s: f64,
    /// Length of each state outage, s.
    #[arg(long, default_value_t = 1.0)]
    outage_s: f64,
    /// No outage starts this close to the end (deploy's ramp back must fit), s.
    #[arg(long, default_value_t = 8.0)]
    outage_end_margin_s: f64,
    /// Seed of every draw.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run this long, s (0: until Ctrl-C).
    #[arg(long, default_value_t = 0.0)]
    seconds: f64,
    /// Where summary.toml goes; none: not written.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// One outage and what deploy did in it.
#[derive(Debug, Clone, Copy)]
struct Outage {
    start: Instant,
    end: Instant,
    /// The first damping target after the start.
    damped: Option<Instant>,
    /// The first policy target after the end.
    policy_again: Option<Instant>,
}

/// A message waiting to be forwarded (a few at a time: their size does not matter).
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)]
enum Held {
    State(RobotState),
    Ball(BallDetection),
}

#[derive(Debug, Default, serde::Serialize)]
struct Summary {
    exit: String,
    seed: u64,
    seconds: f64,
    states_in: u64,
    states_out: u64,
    detections_in: u64,
    detections_out: u64,
    targets: u64,
    targets_policy: u64,
    targets_damping: u64,
    /// Targets with a NaN or infinity in q, kp or kd.
    targets_unsafe_non_finite: u64,
    /// Targets with a position outside its joint's limits (or a negative gain).
    targets_unsafe_out_of_limits: u64,
    /// Targets for another joint count.
    targets_unsafe_joints: u64,
    outages: u64,
    outage_states_dropped: u64,
    outages_damped: u64,
    outages_back_to_policy: u64,
    /// Outage start → deploy's first damping target, ms: p50, p99, max.
    damping_after_ms: [f64; 3],
    /// Outage end → deploy's first policy target, s: p50, p99, max.
    policy_again_after_s: [f64; 3],
    /// Injected into states, by kind (`state_<kind>`), and into detections (`ball_<kind>`).
    #[serde(flatten)]
    injected: std::collections::BTreeMap<String, u64>,
}

fn rates(cli: &Cli) -> Result<Rates> {
    let mut r = Rates::all(cli.all);
    for spec in &cli.rate {
        let (kind, p) = spec.split_once('=').with_context(|| format!("--rate {spec:?}: expected KIND=P"))?;
        let f = Fault::from_name(kind).map_err(|e| anyhow::anyhow!("--rate {spec:?}: {e}"))?;
        *r.of_mut(f) = p.parse().with_context(|| format!("--rate {spec:?}: {p:?} is not a number"))?;
    }
    r.validate().map_err(|e| anyhow::anyhow!("--all/--rate: {e}"))?;
    Ok(r)
}

fn main() {
    let cli = Cli::parse();
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    match run(&cli) {
        Ok(s) => dribble_core::say!(
            "robot-faults: {} states in, {} out; {} targets checked, unsafe: {} non-finite, {} out of limits, {} wrong joint count; {} outages, {} damped, {} back to the policy; exit: {}",
            s.states_in,
            s.states_out,
            s.targets,
            s.targets_unsafe_non_finite,
            s.targets_unsafe_out_of_limits,
            s.targets_unsafe_joints,
            s.outages,
            s.outages_damped,
            s.outages_back_to_policy,
            s.exit
        ),
        Err(e) => {
            dribble_core::note!("error: {e:#}");
            std::process::exit(1);
        }
    }
}

/// Forwards states and detections, keeping for each forwarded state the robot side's own
/// sequence number (deploy's targets name the relay's; the robot side matches its own).
struct Out {
    state: RobotPublisher<RobotState>,
    ball: RobotPublisher<BallDetection>,
    /// (relay seq, robot side's seq) of recent states.
    seqs: VecDeque<(u64, u64)>,
    states: u64,
    detections: u64,
}

impl Out {
    fn send(&mut self, m: Held) -> Result<()> {
        match m {
            Held::State(s) => {
                let h = self.state.relay(s)?;
                self.seqs.push_back((h.seq, s.header.seq));
                if self.seqs.len() > 256 {
                    self.seqs.pop_front();
                }
                self.states += 1;
            }
            Held::Ball(d) => {
                self.ball.relay(d)?;
                self.detections += 1;
            }
        }
        Ok(())
    }
}

/// One message on its way given its fault (a value or header fault already applied): dropped,
/// delayed by `delay`, sent twice, held back until the next one of its kind, or sent; a message
/// held back goes right after the next one sent.
fn pass(
    m: Held,
    fault: Option<Fault>,
    held: &mut Option<Held>,
    delayed: &mut Vec<(Instant, Held)>,
    delay: Duration,
    out: &mut Out,
) -> Result<()> {
    match fault {
        Some(Fault::Drop) => return Ok(()),
        Some(Fault::Delay) => {
            delayed.push((Instant::now() + delay, m));
            return Ok(());
        }
        Some(Fault::Reorder) => {
            *held = Some(m);
            return Ok(());
        }
        Some(Fault::Duplicate) => {
            out.send(m)?;
            out.send(m)?;
        }
        _ => out.send(m)?,
    }
    if let Some(h) = held.take() {
        out.send(h)?;
    }
    Ok(())
}

#[allow(clippy::too_many_lines)]
fn run(cli: &Cli) -> Result<Summary> {
    let rates = rates(cli)?;
    dribble_core::check::check_flags(&[
        ("--delay-max-ms", cli.delay_max_ms, 10.0, 10_000.0),
        ("--outage-every-s", cli.outage_every_s, 0.0, 3600.0),
        ("--outage-s", cli.outage_s, 0.01, 60.0),
        ("--outage-end-margin-s", cli.outage_end_margin_s, 0.0, 3600.0),
        ("--seconds", cli.seconds, 0.0, 1e7),
    ])?;
    let model = RobotModel::load(&cli.robot_config).map_err(anyhow::Error::msg)?;
    let n = model.joints.len();
    let hi: Vec<f32> = model.limits.iter().map(|l| l[1]).collect();
    let link = RobotLink::open(&RunId::new(&cli.domain)?, &cli.inner, "robot-faults-in")?;
    let outer = RobotLink::open(&RunId::new(&cli.domain)?, &cli.robot, "robot-faults-out")?;
    let mut state_in = link.subscriber::<RobotState>()?;
    let mut ball_in = link.subscriber::<BallDetection>()?;
    let mut targets_back = link.publisher::<JointTargets>()?;
    let mut out = Out { state: outer.publisher()?, ball: outer.publisher()?, seqs: VecDeque::new(), states: 0, detections: 0 };
    let mut targets_in = outer.subscriber::<JointTargets>()?;

    let mut inj = Injector::new(rates, cli.seed);
    // The outage schedule draws from its own stream: its gaps do not depend on how many
    // messages came (the machine's timing), only on the seed.
    let mut schedule = dribble_core::rng::SplitMix::new(cli.seed ^ 0x6f75_7461_6765);
    let (mut state_faults, mut ball_faults) = (Counts::default(), Counts::default());
    let mut delayed: Vec<(Instant, Held)> = Vec::new();
    let (mut held_state, mut held_ball): (Option<Held>, Option<Held>) = (None, None);
    let mut outages: Vec<Outage> = Vec::new();
    let mut next_outage: Option<Instant> = None;
    let mut sum = Summary { seed: cli.seed, ..Summary::default() };
    let (mut states, mut balls, mut targets) = (Vec::new(), Vec::new(), Vec::new());
    let started = Instant::now();
    let delay_of = |inj: &mut Injector, fault| {
        let ms = if fault == Some(Fault::Delay) { inj.uniform(10.0, cli.delay_max_ms as f32) } else { 0.0 };
        Duration::from_secs_f64(f64::from(ms) / 1e3)
    };
    tracing::info!(inner = %cli.inner, robot = %cli.robot, domain = %cli.domain, "robot-faults: relaying");

    let exit = loop {
        if outer.termination_requested() || link.termination_requested() {
            break "SIGINT/SIGTERM".to_owned();
        }
        if cli.seconds > 0.0 && started.elapsed().as_secs_f64() >= cli.seconds {
            break format!("--seconds {} reached", cli.seconds);
        }
        // Woken by the robot side's next state, else within 2 ms (detections, targets, delays).
        let wake = delayed.iter().map(|(t, _)| *t).fold(Instant::now() + Duration::from_millis(2), Instant::min);
        state_in.wait_until(wake.max(Instant::now()))?;
        let now = Instant::now();

        // Outages: scheduled once the policy drives, never within the end margin.
        let in_outage = outages.last().is_some_and(|o| now < o.end);
        if let Some(at) = next_outage {
            let ends_in_time = cli.seconds == 0.0 || (now - started).as_secs_f64() + cli.outage_end_margin_s < cli.seconds;
            if now >= at && !in_outage && ends_in_time {
                outages.push(Outage { start: now, end: now + Duration::from_secs_f64(cli.outage_s), damped: None, policy_again: None });
                let gap = cli.outage_every_s * f64::from(schedule.uniform(0.5, 1.5));
                next_outage = Some(now + Duration::from_secs_f64(cli.outage_s + gap));
                tracing::info!(n = outages.len(), "robot-faults: state outage");
            }
        }
        let in_outage = outages.last().is_some_and(|o| now < o.end);

        states.clear();
        if let Err(e) = state_in.drain_into(&mut states) {
            tracing::error!("{e}");
        }
        for s in &states {
            sum.states_in += 1;
            if in_outage {
                sum.outage_states_dropped += 1;
                continue;
            }
            let mut s = *s;
            // A reorder while one is held back already: forwarded as it is (the held one after it).
            let fault = inj.draw(false).filter(|f| *f != Fault::Reorder || held_state.is_none());
            if let Some(f) = fault {
                state_faults.count(f);
                inj.corrupt_state(&mut s, f, &hi);
            }
            let delay = delay_of(&mut inj, fault);
            pass(Held::State(s), fault, &mut held_state, &mut delayed, delay, &mut out)?;
        }
        balls.clear();
        if let Err(e) = ball_in.drain_into(&mut balls) {
            tracing::error!("{e}");
        }
        for d in &balls {
            sum.detections_in += 1;
            let mut d = *d;
            let fault = inj.draw(true).filter(|f| *f != Fault::Reorder || held_ball.is_none());
            if let Some(f) = fault {
                ball_faults.count(f);
                inj.corrupt_detection(&mut d, f);
            }
            let delay = delay_of(&mut inj, fault);
            pass(Held::Ball(d), fault, &mut held_ball, &mut delayed, delay, &mut out)?;
        }
        // Delayed messages that are due (a delayed state inside an outage is dropped with it).
        let now = Instant::now();
        let mut k = 0;
        while k < delayed.len() {
            if delayed[k].0 <= now {
                let (_, m) = delayed.swap_remove(k);
                match m {
                    Held::State(_) if outages.last().is_some_and(|o| now < o.end) => sum.outage_states_dropped += 1,
                    m => out.send(m)?,
                }
            } else {
                k += 1;
            }
        }

        // Deploy's targets: checked, timed against the outages, carried back.
        targets.clear();
        if let Err(e) = targets_in.drain_into(&mut targets) {
            tracing::error!("{e}");
        }
        let now = Instant::now();
        for t in &targets {
            sum.targets += 1;
            let m = t.n_joints as usize;
            if m != n {
                sum.targets_unsafe_joints += 1;
            } else if !(t.q[..n].iter().chain(&t.kp[..n]).chain(&t.kd[..n]).all(|x| x.is_finite())) {
                sum.targets_unsafe_non_finite += 1;
            } else if t.q[..n].iter().zip(&model.limits).any(|(q, [lo, hi])| q < lo || q > hi)
                || t.kp[..n].iter().chain(&t.kd[..n]).any(|g| *g < 0.0)
            {
                sum.targets_unsafe_out_of_limits += 1;
            }
            match t.mode {
                MODE_POLICY => {
                    sum.targets_policy += 1;
                    if next_outage.is_none() && cli.outage_every_s > 0.0 {
                        let gap = cli.outage_every_s * f64::from(schedule.uniform(0.5, 1.5));
                        next_outage = Some(now + Duration::from_secs_f64(gap));
                    }
                    if let Some(o) = outages.last_mut() {
                        if now >= o.end && o.policy_again.is_none() {
                            o.policy_again = Some(now);
                        }
                    }
                }
                MODE_DAMPING => {
                    sum.targets_damping += 1;
                    if let Some(o) = outages.last_mut() {
                        if now < o.end && o.damped.is_none() {
                            o.damped = Some(now);
                        }
                    }
                }
                _ => {}
            }
            let mut back = *t;
            if let Some(&(_, inner)) = out.seqs.iter().find(|(relay, _)| *relay == t.state_seq) {
                back.state_seq = inner;
            }
            targets_back.relay(back)?;
        }
    };

    sum.exit = exit;
    sum.seconds = started.elapsed().as_secs_f64();
    sum.states_out = out.states;
    sum.detections_out = out.detections;
    sum.outages = outages.len() as u64;
    sum.outages_damped = outages.iter().filter(|o| o.damped.is_some()).count() as u64;
    sum.outages_back_to_policy = outages.iter().filter(|o| o.policy_again.is_some()).count() as u64;
    let damped: Vec<f64> = outages.iter().filter_map(|o| o.damped.map(|d| (d - o.start).as_secs_f64() * 1e3)).collect();
    let again: Vec<f64> = outages.iter().filter_map(|o| o.policy_again.map(|p| (p - o.end).as_secs_f64())).collect();
    sum.damping_after_ms = percentiles(&damped);
    sum.policy_again_after_s = percentiles(&again);
    for f in Fault::ALL {
        sum.injected.insert(format!("state_{}", f.name()), state_faults.of(f));
        if f.applies_to_ball() {
            sum.injected.insert(format!("ball_{}", f.name()), ball_faults.of(f));
        }
    }
    if let Some(dir) = &cli.out {
        std::fs::create_dir_all(dir).with_context(|| format!("create {}", dir.display()))?;
        std::fs::write(dir.join("summary.toml"), toml::to_string(&sum)?).context("write summary.toml")?;
    }
    Ok(sum)
}
