//! The deploy process's loop: robot state in, joint targets out, at the policy's rate.
//!
//! Timing: the robot's state stream is the clock. The controller acts on the first state of
//! each policy period of the robot's clock (slot k = round((stamp − stamp₀) / T)), at once on
//! arrival — so the sensor-to-action latency is the transport plus one inference, and a robot
//! that streams faster than the policy rate is decimated. Jitter is the cycle's start against
//! its absolute deadline stamp₀ + k·T. No new state for `stale_cycles` periods: damping, sent on
//! the controller's own clock until state returns; then the ramp, then the policy again.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use dribble_core::robot_io::{
    monotonic_ns, percentiles, BallDetection, JointTargets, OperatorCommand, RobotLink, RobotPublisher, RobotState, RobotSubscriber,
    BUTTON_DAMP, BUTTON_ESTOP,
};
use dribble_core::robot_model::RobotModel;
use dribble_core::run::RunId;
use serde::Serialize;

use crate::checks::{check_command, check_detection, check_state, Refused};
use crate::controller::{resolve_checkpoint, Controller, ControllerConfig, Mode, Policy};

/// Command-line settings of `deploy`.
#[derive(Debug, Clone, clap::Args)]
pub struct DeployArgs {
    /// The policy: a run directory, `models/<name>`, or a `.safetensors` file in one.
    #[arg(long, required_unless_present = "plot_dir")]
    pub checkpoint: Option<PathBuf>,
    /// Only draw the plots of an earlier run's output directory (and its robot side's
    /// `../robot/robot.csv` when there is one), then exit.
    #[arg(long)]
    pub plot_dir: Option<PathBuf>,
    /// Robot config; default: the one the checkpoint was trained with.
    #[arg(long)]
    pub robot_config: Option<PathBuf>,
    /// Robot name: the services are `robot/<name>/…`.
    #[arg(long, default_value = "t1")]
    pub robot: String,
    /// iceoryx2 domain shared with the robot side (isolates robots and tests on one machine).
    #[arg(long, default_value = "robot")]
    pub domain: String,
    /// Where the cycle log and summary go; default `runs/deploy-<time>`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seconds from the pose at start to the default pose before the policy takes over.
    #[arg(long, default_value_t = 2.0)]
    pub ramp_s: f64,
    /// Stop after this many seconds (0: until E-stop or Ctrl-C).
    #[arg(long, default_value_t = 0.0)]
    pub seconds: f64,
    /// Periods without fresh state before damping.
    #[arg(long, default_value_t = 3)]
    pub stale_cycles: u32,
    /// Seconds without a camera frame before the ball counts as out of view.
    #[arg(long, default_value_t = 0.25)]
    pub camera_timeout_s: f64,
    /// Seconds to wait for the first state.
    #[arg(long, default_value_t = 10.0)]
    pub wait_s: f64,
    /// Detections below this confidence count as not seen.
    #[arg(long, default_value_t = 0.3)]
    pub min_confidence: f32,
    /// Damping gains = this × the robot config's kd.
    #[arg(long, default_value_t = 1.0)]
    pub damping_kd_scale: f32,
    /// Seconds without an operator command before the command falls back to zero.
    #[arg(long, default_value_t = 0.5)]
    pub command_timeout_s: f64,
    /// Play the dribbling policy symmetrized: the mean of its action and its mirrored action in
    /// the mirrored state (`task/src/mirror.rs`), exactly left–right symmetric, as `dribble-eval
    /// --symmetric` (twice the inference per cycle).
    #[arg(long)]
    pub symmetric: bool,
}

impl DeployArgs {
    /// Refuses out-of-range settings, naming the flag, the value and what is allowed.
    pub fn validate(&self) -> Result<()> {
        dribble_core::check::check_flags(&[
            ("--ramp-s", self.ramp_s, 0.0, 60.0),
            ("--seconds", self.seconds, 0.0, 1e7),
            ("--stale-cycles", f64::from(self.stale_cycles), 1.0, 1000.0),
            ("--camera-timeout-s", self.camera_timeout_s, 0.01, 10.0),
            ("--wait-s", self.wait_s, 0.01, 3600.0),
            ("--min-confidence", f64::from(self.min_confidence), 0.0, 1.0),
            ("--command-timeout-s", self.command_timeout_s, 0.01, 60.0),
            ("--damping-kd-scale", f64::from(self.damping_kd_scale), 0.0, 10.0),
        ])?;
        Ok(())
    }
}

/// What a deploy run did, written to `summary.toml`.
#[derive(Debug, Default, Clone, Serialize)]
pub struct Summary {
    /// The checkpoint's weights file played.
    pub checkpoint: Option<PathBuf>,
    /// The policy was played symmetrized (`--symmetric`).
    pub symmetric: bool,
    /// Policy cycles run (ramp and policy).
    pub cycles: u64,
    /// Cycles in policy mode.
    pub policy_cycles: u64,
    /// Times damping started because the state went stale.
    pub stale_damping: u64,
    /// Times the controller recovered from stale damping.
    pub recoveries: u64,
    /// Why the run ended.
    pub exit: String,
    /// State receive − state stamp, µs: p50, p99, max.
    pub state_transport_us: [f64; 3],
    /// The controller's step alone (observation, actor inference, action map), µs: p50, p99, max.
    pub compute_us: [f64; 3],
    /// Targets sent − state stamp, µs: p50, p99, max.
    pub state_to_targets_us: [f64; 3],
    /// |cycle start − absolute deadline|, µs: p50, p99, max.
    pub jitter_us: [f64; 3],
    /// State messages refused for their version or size (header).
    pub state_refused: u64,
    /// State messages never seen (sequence gaps).
    pub state_missed: u64,
    /// State messages refused by `checks`: a NaN or an infinity in a field.
    pub state_non_finite: u64,
    /// … a value outside its plausible range.
    pub state_out_of_range: u64,
    /// … for another joint count.
    pub state_joints: u64,
    /// … stamped in the future.
    pub state_stamp: u64,
    /// States taken but not acted on: their policy slot had been served (a robot faster than
    /// the policy rate, a duplicate, a late or reordered message).
    pub state_not_newer: u64,
    /// Detections received (the version refusals not among them).
    pub detections: u64,
    /// Detections refused for their version or size (header).
    pub detections_refused: u64,
    /// Detections never seen (sequence gaps).
    pub detections_missed: u64,
    /// Detections refused by `checks`: non-finite.
    pub detections_non_finite: u64,
    /// … out of range (or of an unknown kind).
    pub detections_out_of_range: u64,
    /// … stamped in the future.
    pub detections_stamp: u64,
    /// Operator commands refused by `checks` (non-finite or too fast).
    pub commands_refused: u64,
    /// Non-finite target positions replaced before sending (0 unless a bug).
    pub targets_non_finite: u64,
    /// Target entries clamped to joint limits.
    pub targets_clamped: u64,
    /// Action entries clipped to the training clip.
    pub actions_clipped: u64,
    /// Non-finite action entries replaced by 0.
    pub actions_non_finite: u64,
    /// Times the operator command timed out to zero.
    pub command_timeouts: u64,
    /// Times the operator switched to damping (`BUTTON_DAMP`).
    pub operator_damping: u64,
    /// The output directory.
    pub out: Option<PathBuf>,
}

/// The operator's newest command: zero again once none came for `timeout`; `damp` is the newest
/// command's damping switch (kept through a timeout: a silent operator does not end damping).
struct Operator {
    command: [f32; 2],
    damp: bool,
    last: Option<Instant>,
    timeout: Duration,
    buf: Vec<OperatorCommand>,
}

impl Operator {
    /// Takes the commands queued by `now`; true when one pressed the E-stop.
    fn poll(&mut self, sub: &mut RobotSubscriber<OperatorCommand>, now: Instant, sum: &mut Summary) -> Result<bool> {
        self.buf.clear();
        if let Err(e) = sub.drain_into(&mut self.buf) {
            tracing::error!("{e}");
        }
        let before = self.buf.len();
        self.buf.retain(|c| check_command(c).is_ok());
        sum.commands_refused += (before - self.buf.len()) as u64;
        if let Some(c) = self.buf.last() {
            self.command = [c.vx, c.vy];
            self.damp = c.buttons & BUTTON_DAMP != 0;
            self.last = Some(now);
        } else if self.last.is_some_and(|t| now.duration_since(t) > self.timeout) {
            self.command = [0.0, 0.0];
            self.last = None;
            sum.command_timeouts += 1;
        }
        Ok(self.buf.iter().any(|c| c.buttons & BUTTON_ESTOP != 0))
    }
}

struct Ports {
    state: RobotSubscriber<RobotState>,
    ball: RobotSubscriber<BallDetection>,
    command: RobotSubscriber<OperatorCommand>,
    targets: RobotPublisher<JointTargets>,
}

/// Runs deploy until E-stop, Ctrl-C or `--seconds`; returns the summary (also written to the
/// output directory with the per-cycle log).
pub fn run(args: &DeployArgs) -> Result<Summary> {
    // One thread: a 50 Hz single-sample inference gains nothing from more, and the robot side
    // (or the robot's own processes) need the other cores.
    tch::set_num_threads(1);
    args.validate()?;
    let checkpoint = args.checkpoint.as_deref().context("--checkpoint is required")?;
    let files = resolve_checkpoint(checkpoint)?;
    let train_cfg = files.read_config()?;
    let robot_config = args.robot_config.clone().unwrap_or_else(|| train_cfg.env.robot.clone());
    let model = RobotModel::load(&robot_config).map_err(anyhow::Error::msg)?;
    let mut policy = Policy::load(&files, train_cfg, &model)?;
    if args.symmetric {
        policy.actor.actor.symmetrize_dribble(&model.path).context("--symmetric")?;
    }
    let period = Duration::from_secs_f64(policy.period_s);
    let damping_kd = model.kd.iter().map(|k| k * args.damping_kd_scale).collect();
    let mut ctl =
        Controller::new(policy, model, ControllerConfig { ramp_s: args.ramp_s, damping_kd, min_confidence: args.min_confidence })?;
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from(format!("runs/deploy-{}", jiff::Zoned::now().strftime("%Y%m%d-%H%M%S"))));
    std::fs::create_dir_all(&out).with_context(|| format!("create {}", out.display()))?;
    let mut log = CycleLog::create(&out.join("cycles.csv"), ctl.model().joints.len())?;

    let domain = RunId::new(&args.domain)?;
    let link = RobotLink::open(&domain, &args.robot, "deploy")?;
    let mut p = Ports { state: link.subscriber()?, ball: link.subscriber()?, command: link.subscriber()?, targets: link.publisher()? };
    tracing::info!(
        checkpoint = %files.weights.display(), task = %ctl.policy().task, robot = %args.robot, domain = %args.domain,
        symmetric = args.symmetric, period_ms = period.as_secs_f64() * 1e3, "deploy: waiting for robot state"
    );

    // The first state.
    let t_wait = Instant::now();
    let mut state_refusals = Refused::default();
    let mut states = Vec::new();
    let first = loop {
        if link.termination_requested() {
            bail!("interrupted before the robot side published any state");
        }
        states.clear();
        if let Err(e) = p.state.drain_into(&mut states) {
            tracing::error!("{e}");
        }
        let now_ns = monotonic_ns();
        let valid = states.iter().filter(|s| admit(ctl.model(), s, now_ns, &mut state_refusals)).last();
        if let Some(s) = valid {
            break *s;
        }
        if t_wait.elapsed().as_secs_f64() > args.wait_s {
            bail!(
                "no state on robot/{}/state in domain {:?} after {} s: is the robot side running with the same --robot and --domain?",
                args.robot,
                args.domain,
                args.wait_s
            );
        }
        p.state.wait(Duration::from_millis(100))?;
    };
    ctl.start_ramp(&first);

    let t_ns = period.as_nanos() as u64;
    let stamp0 = first.header.stamp_ns;
    let mut last_slot: i64 = -1;
    let mut state = first;
    let mut pending = Some(first);
    let mut state_recv = Instant::now();
    let mut last_detection = Instant::now();
    let mut op =
        Operator { command: [0.0; 2], damp: false, last: None, timeout: Duration::from_secs_f64(args.command_timeout_s), buf: Vec::new() };
    let mut sum = Summary::default();
    let (mut transport, mut compute, mut to_targets, mut jitter) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let started = Instant::now();
    let mut stale = false;
    // The operator's policy/damping switch, as last acted on.
    let mut operator_damped = false;
    let mut next_damping_send = Instant::now();
    let mut detections = Vec::new();
    let mut detection_refusals = Refused::default();

    let exit = loop {
        if link.termination_requested() {
            break "SIGINT/SIGTERM".to_owned();
        }
        if args.seconds > 0.0 && started.elapsed().as_secs_f64() >= args.seconds {
            break format!("--seconds {} reached", args.seconds);
        }
        // Wait for a state of a new slot, or the staleness deadline.
        let accepted = match pending.take() {
            Some(s) => Some(s),
            None => {
                let stale_at = state_recv + period * args.stale_cycles;
                let until = if stale { next_damping_send } else { stale_at };
                p.state.wait_until(until.max(Instant::now()))?;
                states.clear();
                if let Err(e) = p.state.drain_into(&mut states) {
                    tracing::error!("{e}");
                }
                let mut take = None;
                let now_ns = monotonic_ns();
                for s in &states {
                    if !admit(ctl.model(), s, now_ns, &mut state_refusals) {
                        continue;
                    }
                    let slot = ((s.header.stamp_ns as f64 - stamp0 as f64) / t_ns as f64).round() as i64;
                    // The newest state of a slot not yet served (as before: the last one drained
                    // of the newest slot); any other is not acted on.
                    if slot > last_slot && take.is_none_or(|t: (i64, RobotState)| slot >= t.0) {
                        if take.is_some() {
                            sum.state_not_newer += 1;
                        }
                        take = Some((slot, *s));
                    } else {
                        sum.state_not_newer += 1;
                    }
                }
                take.map(|(_, s)| s)
            }
        };
        let Some(s) = accepted else {
            // The E-stop works without robot state too.
            if op.poll(&mut p.command, Instant::now(), &mut sum)? {
                break "E-stop".to_owned();
            }
            let now = Instant::now();
            if !stale && now >= state_recv + period * args.stale_cycles {
                stale = true;
                sum.stale_damping += 1;
                ctl.damp();
                next_damping_send = now;
                tracing::warn!(age_ms = (now - state_recv).as_secs_f64() * 1e3, "deploy: no fresh robot state: damping");
            }
            if stale && now >= next_damping_send {
                let t = ctl.step(&state, op.command);
                p.targets.send(t)?;
                log.row(started, -1, ctl.mode(), &state, &t, [f64::NAN; 3], op.command, ctl.perception())?;
                next_damping_send += period;
            }
            continue;
        };
        let recv = Instant::now();
        let recv_ns = monotonic_ns();
        let slot = ((s.header.stamp_ns as f64 - stamp0 as f64) / t_ns as f64).round() as i64;
        last_slot = slot;
        state = s;
        state_recv = recv;
        if stale {
            stale = false;
            sum.recoveries += 1;
            if operator_damped {
                tracing::info!("deploy: robot state is back; damping on, as the operator asked");
            } else {
                ctl.start_ramp(&state);
                tracing::info!("deploy: robot state is back: ramping to the default pose");
            }
        }
        // Camera frames and the operator.
        detections.clear();
        if let Err(e) = p.ball.drain_into(&mut detections) {
            tracing::error!("{e}");
        }
        for d in &detections {
            if let Err(r) = check_detection(d, recv_ns) {
                detection_refusals.count(r);
                continue;
            }
            ctl.detection(d, &state);
            last_detection = recv;
        }
        if recv.duration_since(last_detection).as_secs_f64() > args.camera_timeout_s {
            ctl.camera_silent();
        }
        if op.poll(&mut p.command, recv, &mut sum)? {
            break "E-stop".to_owned();
        }
        if op.damp != operator_damped {
            operator_damped = op.damp;
            if operator_damped {
                sum.operator_damping += 1;
                ctl.damp();
                tracing::warn!("deploy: the operator switched to damping");
            } else {
                ctl.start_ramp(&state);
                tracing::info!("deploy: the operator switched back: ramping to the default pose");
            }
        }
        let infer_start = Instant::now();
        let targets = ctl.step(&state, op.command);
        let infer = infer_start.elapsed();
        let sent = p.targets.send(targets)?;
        let stamp = state.header.stamp_ns as f64;
        let deadline = stamp0 as f64 + slot as f64 * t_ns as f64;
        let times = [(recv_ns as f64 - stamp) / 1e3, infer.as_secs_f64() * 1e6, (sent.stamp_ns as f64 - stamp) / 1e3];
        sum.cycles += 1;
        if ctl.mode() == Mode::Policy {
            sum.policy_cycles += 1;
        }
        // Warm-up (first second) excluded from the statistics: page faults, first inference.
        if started.elapsed().as_secs_f64() > 1.0 {
            transport.push(times[0]);
            compute.push(times[1]);
            to_targets.push(times[2]);
            jitter.push(((recv_ns as f64 - deadline) / 1e3).abs());
        }
        log.row(started, slot, ctl.mode(), &state, &targets, times, op.command, ctl.perception())?;
    };

    // Damping, then exit.
    tracing::info!(reason = %exit, "deploy: damping, then exit");
    ctl.damp();
    for _ in 0..3 {
        let t = ctl.step(&state, [0.0; 2]);
        p.targets.send(t)?;
        log.row(started, -1, Mode::Damping, &state, &t, [f64::NAN; 3], [0.0; 2], ctl.perception())?;
        std::thread::sleep(period);
    }
    log.flush()?;
    sum.exit = exit;
    sum.out = Some(out.clone());
    sum.checkpoint = Some(files.weights.clone());
    sum.symmetric = args.symmetric;
    sum.state_transport_us = percentiles(&transport);
    sum.compute_us = percentiles(&compute);
    sum.state_to_targets_us = percentiles(&to_targets);
    sum.jitter_us = percentiles(&jitter);
    sum.state_refused = p.state.refused();
    sum.state_missed = p.state.missed();
    sum.detections = p.ball.received();
    sum.detections_refused = p.ball.refused();
    sum.detections_missed = p.ball.missed();
    (sum.state_non_finite, sum.state_out_of_range, sum.state_joints, sum.state_stamp) =
        (state_refusals.non_finite, state_refusals.out_of_range, state_refusals.joints, state_refusals.stamp);
    (sum.detections_non_finite, sum.detections_out_of_range, sum.detections_stamp) =
        (detection_refusals.non_finite, detection_refusals.out_of_range, detection_refusals.stamp);
    sum.targets_non_finite = ctl.counters.targets_non_finite;
    sum.targets_clamped = ctl.counters.targets_clamped;
    sum.actions_clipped = ctl.counters.actions_clipped;
    sum.actions_non_finite = ctl.counters.actions_non_finite;
    std::fs::write(out.join("summary.toml"), toml::to_string(&sum)?).context("write summary.toml")?;
    tracing::info!(dir = %out.display(), cycles = sum.cycles, "deploy: wrote cycles.csv and summary.toml");
    Ok(sum)
}

/// The per-cycle log (CSV, flushed every cycle after the targets went out: a crash loses at
/// most the cycle in flight).
struct CycleLog {
    w: std::io::BufWriter<std::fs::File>,
    n: usize,
}

impl CycleLog {
    fn create(path: &Path, n: usize) -> Result<Self> {
        let f = std::fs::File::create(path).with_context(|| format!("create {}", path.display()))?;
        let mut w = std::io::BufWriter::new(f);
        write!(w, "t_s,slot,mode,state_seq,state_transport_us,compute_us,state_to_targets_us,cmd_vx,cmd_vy,ball_in_view,ball_x,ball_y")?;
        for k in 0..n {
            write!(w, ",q{k}")?;
        }
        for k in 0..n {
            write!(w, ",target{k}")?;
        }
        writeln!(w)?;
        Ok(Self { w, n })
    }

    #[allow(clippy::too_many_arguments)]
    fn row(
        &mut self,
        started: Instant,
        slot: i64,
        mode: Mode,
        s: &RobotState,
        t: &JointTargets,
        times: [f64; 3],
        cmd: [f32; 2],
        ball: &dribble_core::camera::BallPerception,
    ) -> Result<()> {
        let b = ball.position();
        write!(
            self.w,
            "{:.4},{slot},{},{},{:.1},{:.1},{:.1},{},{},{},{:.4},{:.4}",
            started.elapsed().as_secs_f64(),
            mode.name(),
            s.header.seq,
            times[0],
            times[1],
            times[2],
            cmd[0],
            cmd[1],
            u8::from(ball.in_view()),
            b.x,
            b.y
        )?;
        for v in &s.q[..self.n] {
            write!(self.w, ",{v:.5}")?;
        }
        for v in &t.q[..self.n] {
            write!(self.w, ",{v:.5}")?;
        }
        writeln!(self.w)?;
        self.w.flush()?;
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        self.w.flush()?;
        Ok(())
    }
}

/// True when `s` passes `checks::check_state`; a refusal is counted by kind (and the first of
/// each kind logged).
fn admit(model: &RobotModel, s: &RobotState, now_ns: u64, refused: &mut Refused) -> bool {
    let Err(r) = check_state(model, s, now_ns) else { return true };
    refused.count(r);
    if refused.of(r) == 1 {
        tracing::warn!(reason = ?r, seq = s.header.seq, "deploy: refused a robot state (counted in summary.toml; later ones of this kind are not logged)");
    }
    false
}
