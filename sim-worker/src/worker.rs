//! The worker process: M envs stepped with batched actor inference on the newest weights, each
//! chunk written in place into a loaned shared-memory sample and tagged with its policy version.
//!
//! Per chunk: `wait_for_fresh_weights → for t in 0..T { observe → act → step } → send`. A worker
//! collects at most `ppo.max_policy_lag + 1` chunks per weights version, then waits for newer
//! weights; the learner drops chunks older than that (and counts them).

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use dribble_core::every::Every;
use dribble_core::rollout::{RolloutLayout, StepSlices};
use dribble_core::stages::{Stage, StageTimes};
use dribble_core::{Backpressure, RunId, Transport, TransportError};
use dribble_policy::{actor_variables, unflatten_from, weights_spec, Actor, ActorSpec};
use dribble_task::config::TrainConfig;
use dribble_task::TaskKind;
use tch::{nn, Device, Kind, Tensor};

use crate::env::VecEnv;
use crate::pendulum::Pendulum;

/// What a worker process needs to start.
#[derive(Debug, Clone)]
pub struct WorkerArgs {
    /// The run's resolved config file.
    pub config: PathBuf,
    /// The run id (iceoryx2 domain).
    pub run_id: String,
    /// This worker's index, 0-based.
    pub worker_id: u32,
}

/// Builds the configured vectorised env (one arm per task of `dribble_task::spec`), checked
/// against the sizes its task-table entry promises the learner.
pub fn make_env(cfg: &TrainConfig, seed: u64) -> Result<Box<dyn VecEnv>> {
    let randomization = cfg.env.randomize.then_some(&cfg.env.randomization);
    let env: Box<dyn VecEnv> = match cfg.env.kind {
        TaskKind::Pendulum => Box::new(Pendulum::new(cfg.env.envs_per_worker, seed)),
        TaskKind::T1Stand => {
            let step = crate::t1_stand::PolicyStep::of(&cfg.env);
            Box::new(crate::t1_stand::T1Stand::new(&cfg.env.robot, step, cfg.env.envs_per_worker, seed, randomization)?)
        }
        TaskKind::Dribble => {
            let step = crate::t1_stand::PolicyStep::of(&cfg.env);
            let n = cfg.env.envs_per_worker;
            let task = cfg.curriculum.task(cfg.curriculum.start_stage, &cfg.env.dribble);
            Box::new(crate::dribble::Dribble::new(&cfg.env.robot, step, n, seed, randomization, task)?)
        }
    };
    if env.spec() != cfg.task_spec() {
        bail!("env {}: built {:?} but the task table lays out {:?}", cfg.env.kind, env.spec(), cfg.task_spec());
    }
    Ok(env)
}

/// Timing and counters of a worker, printed on exit.
#[derive(Debug, Default, Clone, Copy)]
pub struct WorkerStats {
    /// Chunks sent.
    pub chunks: u64,
    /// Env steps taken.
    pub env_steps: u64,
    /// Time per stage over the whole run (`dribble_core::stages`).
    pub stages: StageTimes,
    /// What the envs counted over the whole run (`dribble_core::env_counts`).
    pub counts: dribble_core::env_counts::EnvCounts,
}

impl WorkerStats {
    /// `chunks=… env_steps=… µs per env step: actions=… physics=… …` (the exit line).
    #[must_use]
    pub fn line(&self) -> String {
        format!(
            "chunks={} env_steps={} us_per_env_step: {} counts: {}",
            self.chunks,
            self.env_steps,
            self.stages.per_step_line(self.env_steps),
            self.counts.line()
        )
    }
}

/// Fills one chunk in place: `for t in 0..T { observe → act → step }`, writing every field of
/// step `t` straight into `payload` (a loaned shared-memory sample or any buffer). Returns the
/// chunk's time per stage: the env's own breakdown of `observe` and `step`, whatever of them it
/// does not break down counted as physics, and inference.
pub fn collect_chunk(
    env: &mut dyn VecEnv,
    actor: &Actor,
    layout: &RolloutLayout,
    payload: &mut [f32],
    stats: &mut WorkerStats,
) -> StageTimes {
    let (e, od, ad) = (layout.n_envs, layout.obs_dim, layout.act_dim);
    let mut times = StageTimes::default();
    let mut env_ns = 0u64;
    for t in 0..layout.n_steps {
        let mut s = StepSlices::of_step(payload, layout, t);
        let t0 = Instant::now();
        env.observe(&mut s);
        let mut t1 = Instant::now();
        let observe = t1 - t0;
        let (action, log_prob) = actor.act(&Tensor::from_slice(s.obs).view([e as i64, od as i64]));
        action.to_kind(Kind::Float).copy_data(s.action, e * ad);
        log_prob.to_kind(Kind::Float).copy_data(s.log_prob, e);
        times.lap(Stage::Infer, &mut t1);
        env.step(&mut s);
        env_ns += u64::try_from((observe + t1.elapsed()).as_nanos()).unwrap_or(u64::MAX);
    }
    let measured = env.take_stage_times();
    let unmeasured = env_ns.saturating_sub(measured.ns.iter().sum());
    times.add(&measured);
    times.ns[Stage::Physics as usize] += unmeasured;
    stats.chunks += 1;
    stats.env_steps += (e * layout.n_steps) as u64;
    stats.stages.add(&times);
    times
}

/// The same stepping and inference as a worker, without transport or learner: the baseline of
/// the pipeline-efficiency benchmark. Returns env steps per second over `seconds` and the stats.
pub fn run_standalone(cfg: &TrainConfig, worker_id: u32, seconds: f64) -> Result<(f64, WorkerStats)> {
    tch::set_num_threads(1);
    tch::manual_seed(i64::from(worker_id));
    let layout = cfg.rollout_layout();
    let vs = nn::VarStore::new(Device::Cpu);
    let actor = Actor::new(vs.root() / "actor", &ActorSpec::for_config(cfg));
    let mut env = make_env(cfg, u64::from(worker_id))?;
    let mut payload = vec![0f32; layout.len()];
    let mut stats = WorkerStats::default();
    let start = Instant::now();
    while start.elapsed().as_secs_f64() < seconds {
        collect_chunk(env.as_mut(), &actor, &layout, &mut payload, &mut stats);
    }
    stats.counts = env.counts();
    Ok((stats.env_steps as f64 / start.elapsed().as_secs_f64(), stats))
}

/// Reads a worker's config file. The broker writes an absolute robot path; a hand-written
/// config may give a relative one, resolved as the broker would.
pub fn load_config(path: &std::path::Path) -> Result<TrainConfig> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read config {}", path.display()))?;
    let mut cfg = TrainConfig::from_toml(&text)?;
    cfg.resolve_robot_path(path.parent(), dribble_core::check::repo_root().as_deref())?;
    Ok(cfg)
}

/// For the stop tests only: a worker started with this variable set to S seconds lingers S
/// seconds after its stop before it exits — a child slow to stop, which the broker must kill
/// at its deadline (or at once on a second Ctrl-C) and say so in its stop line.
pub const STOP_LINGER_ENV: &str = "DRIBBLE_TEST_STOP_LINGER_S";

/// Sleeps `STOP_LINGER_ENV`'s seconds if it is set (see there).
pub fn linger_if_asked() {
    if let Some(s) = std::env::var(STOP_LINGER_ENV).ok().and_then(|v| v.parse::<f64>().ok()).filter(|s| *s > 0.0) {
        std::thread::sleep(Duration::from_secs_f64(s));
    }
}

/// Runs the worker until SIGINT/SIGTERM or until the learner goes away.
pub fn run(args: &WorkerArgs) -> Result<WorkerStats> {
    let cfg = load_config(&args.config)?;
    tch::set_num_threads(1);
    if cfg.run.worker_nice > 0 {
        // SAFETY: setpriority on this process only; no memory is involved.
        if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, cfg.run.worker_nice) } != 0 {
            tracing::warn!("run.worker_nice = {}: setpriority failed: {}", cfg.run.worker_nice, std::io::Error::last_os_error());
        }
    }
    let seed = cfg.run.seed.wrapping_mul(1_000_003).wrapping_add(u64::from(args.worker_id));
    tch::manual_seed(seed as i64);

    let run = RunId::new(&args.run_id)?;
    let transport = Transport::open(&run, &format!("worker-{}", args.worker_id))?;
    let layout = cfg.rollout_layout();
    let mut publisher = transport.rollout_publisher(&cfg.rollout_spec(), args.worker_id, Backpressure::Block)?;

    let vs = nn::VarStore::new(Device::Cpu);
    let actor = Actor::new(vs.root() / "actor", &ActorSpec::for_config(&cfg));
    let vars = actor_variables(&vs, "actor.");
    let mut weights = transport.weights_subscriber(&weights_spec(&vars, &cfg))?;

    let mut env = make_env(&cfg, seed)?;
    // The stage the env collects in (the weights tell which one the learner is in).
    let mut stage = cfg.start_stage();
    let (e, od, cd, ad) = (layout.n_envs, layout.obs_dim, layout.critic_obs_dim, layout.act_dim);
    let env_begin = args.worker_id * e as u32;
    let mut version: Option<(u32, u64)> = None;
    let mut chunks_on_version = 0u64;
    let mut stats = WorkerStats::default();
    dribble_core::say!("worker {} ready: {e} envs × {} steps per chunk", args.worker_id, layout.n_steps);

    let mut heartbeat = dribble_core::heartbeat::Heartbeat::new(&run, &format!("worker-{}", args.worker_id));
    // Time of the next chunk: its wait for weights, and the previous chunk's send.
    let mut pending = StageTimes::default();
    'chunks: loop {
        // Fresh weights: take newer ones if there are any; wait if this version is used up.
        let wait_start = Instant::now();
        let mut report = Every::after(Duration::from_secs(10));
        loop {
            heartbeat.beat();
            if transport.termination_requested() {
                break 'chunks;
            }
            let must_wait = version.is_none() || chunks_on_version > cfg.ppo.max_policy_lag;
            let got = if must_wait { weights.wait_latest(Duration::from_millis(100))? } else { weights.latest()? };
            if let Some(w) = got {
                let id = (w.header().publisher_epoch, w.header().policy_version);
                // Any other weights are newer: a learner restarted from a checkpoint counts again
                // from that checkpoint's version, under a new epoch.
                if version != Some(id) {
                    unflatten_from(&vars, w.payload());
                    version = Some(id);
                    chunks_on_version = 0;
                }
                let s = w.header().task_stage;
                if s != stage {
                    // The learner moved the curriculum on: collect with the new stage's task.
                    env.switch_stage(s, &cfg)?;
                    dribble_core::say!("event=stage_switch worker={} from={stage} to={s} policy_version={}", args.worker_id, id.1);
                    stage = s;
                }
            }
            if version.is_some() && chunks_on_version <= cfg.ppo.max_policy_lag {
                break;
            }
            if report.due() {
                tracing::warn!(?version, chunks_on_version, "waiting for newer weights for {:?}", wait_start.elapsed());
            }
        }
        let mut mark = wait_start;
        pending.lap(Stage::Wait, &mut mark);
        let policy_version = version.map_or(0, |(_, v)| v);
        env.set_training_progress(policy_version * cfg.batch_steps() as u64);

        heartbeat.beat();
        let mut loan = publisher.loan()?;
        pending.lap(Stage::Send, &mut mark);
        let mut times = collect_chunk(env.as_mut(), &actor, &layout, loan.payload_mut(), &mut stats);
        let before_chunk = pending.take();
        times.add(&before_chunk);
        stats.stages.add(&before_chunk);
        let mut mark = Instant::now();
        let counts = env.counts();
        let h = loan.header_mut();
        h.stage_ns = times.ns;
        h.env_counts = counts.since(&stats.counts).n;
        stats.counts = counts;
        h.policy_version = policy_version;
        h.task_stage = stage;
        h.env_begin = env_begin;
        h.env_count = e as u32;
        h.n_steps = layout.n_steps as u32;
        h.obs_dim = od as u32;
        h.critic_obs_dim = cd as u32;
        h.act_dim = ad as u32;
        match loan.send() {
            Ok(_) => {}
            Err(TransportError::Terminated) => break,
            Err(err) => return Err(err.into()),
        }
        chunks_on_version += 1;
        pending.lap(Stage::Send, &mut mark);
    }
    let by = dribble_core::signals::last().map_or(String::new(), |s| format!(" by {s}"));
    let dropped = publisher.dropped();
    // The stop line comes after the teardown (the scenes, the ports, the node), so a worker
    // that hangs in it never prints the line the broker and the stop tests wait for.
    drop((env, weights, publisher, heartbeat));
    drop(transport);
    dribble_core::say!("worker {} stopped{by}: {} dropped={dropped}", args.worker_id, stats.line());
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pendulum that claims a fixed breakdown of its own time.
    struct Claims(Pendulum);

    const CLAIMED_OBSERVE_NS: u64 = 1_000_000_000_000;

    impl VecEnv for Claims {
        fn spec(&self) -> dribble_task::TaskSpec {
            self.0.spec()
        }
        fn num_envs(&self) -> usize {
            self.0.num_envs()
        }
        fn reset_all(&mut self, seed: u64) {
            self.0.reset_all(seed);
        }
        fn observe(&mut self, s: &mut StepSlices<'_>) {
            self.0.observe(s);
        }
        fn step(&mut self, s: &mut StepSlices<'_>) {
            self.0.step(s);
        }
        fn take_stage_times(&mut self) -> StageTimes {
            let mut t = StageTimes::default();
            t.ns[Stage::Observe as usize] = CLAIMED_OBSERVE_NS;
            t
        }
    }

    #[test]
    fn a_chunk_s_stages_keep_the_env_s_own_breakdown_and_time_inference_apart() {
        let mut cfg = TrainConfig::default();
        cfg.env.envs_per_worker = 4;
        cfg.env.horizon = 8;
        let layout = cfg.rollout_layout();
        let vs = nn::VarStore::new(Device::Cpu);
        let actor = Actor::new(vs.root() / "actor", &ActorSpec::for_config(&cfg));
        let mut payload = vec![0f32; layout.len()];
        let mut stats = WorkerStats::default();
        // An env that breaks down nothing: all of its time is physics.
        let mut plain = Pendulum::new(4, 1);
        let t = collect_chunk(&mut plain, &actor, &layout, &mut payload, &mut stats);
        assert!(t.ns[Stage::Physics as usize] > 0 && t.ns[Stage::Infer as usize] > 0, "{t:?}");
        assert_eq!(t.ns[Stage::Observe as usize], 0);
        // An env that claims more than it took: its claim is kept, nothing is left for physics.
        let mut claims = Claims(Pendulum::new(4, 1));
        let t = collect_chunk(&mut claims, &actor, &layout, &mut payload, &mut stats);
        assert_eq!((t.ns[Stage::Observe as usize], t.ns[Stage::Physics as usize]), (CLAIMED_OBSERVE_NS, 0));
        assert!(t.ns[Stage::Infer as usize] > 0, "inference is timed by the worker: {t:?}");
        assert_eq!((stats.chunks, stats.env_steps), (2, 64));
    }
}
