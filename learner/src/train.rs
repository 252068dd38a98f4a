//! The learner process, as a [`Runner`] whose loop reads `collect → learn → publish → log →
//! checkpoint` (like rsl_rl's `OnPolicyRunner.learn`).
//!
//! Collect takes one chunk per worker slot from shared memory and copies each field once, straight
//! from the sample into the batch tensor (`Tensor::from_blob` over the sample; no intermediate
//! `Vec`, no deserialisation). Chunks older than `current − max_policy_lag` are dropped and
//! counted; chunks within the lag are used as they are, corrected by the PPO ratio against the
//! behaviour log-prob they carry. The main loop beats its heartbeat while it waits, between
//! minibatches and while handing work to the disk writer (`writer.rs`), which does all file
//! I/O; so no amount of work, nor a slow disk, reads as a hang.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use dribble_core::env_counts::{EnvCount, EnvCounts};
use dribble_core::every::Every;
use dribble_core::heartbeat::Heartbeat;
use dribble_core::rollout::{Field, RolloutLayout};
use dribble_core::stages::{Stage, StageTimes};
use dribble_core::{RunId, Transport};
use dribble_policy::{actor_variables, flatten_into, weights_spec};
use dribble_task::config::run::LearnerDevice;
use dribble_task::config::TrainConfig;
use dribble_task::curriculum::{StageMetrics, SwitchRule};
use dribble_task::TaskKind;
use tch::{Device, Kind, Tensor};

use crate::checkpoint::{self, Checkpoint, CheckpointMeta};
use crate::metrics::{eta_s, hours_minutes, reward_column, Row};
use crate::model::ModelSpec;
use crate::ppo::{Batch, Ppo, UpdateStats};
use crate::writer::DiskWriter;

/// Exit code for refused input (bad config, mismatched checkpoint).
pub const EXIT_BAD_INPUT: i32 = 2;

/// A refusal of user input, reported with exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// What the learner process needs.
#[derive(Debug, Clone)]
pub struct LearnerArgs {
    /// The run directory (config, checkpoints, metrics).
    pub run_dir: PathBuf,
    /// The run id (iceoryx2 domain).
    pub run_id: String,
}

fn field_view(chunk: &Tensor, l: &RolloutLayout, f: Field) -> Tensor {
    let n = (l.n_steps * l.n_envs * l.width(f)) as i64;
    chunk.narrow(0, l.offset(f) as i64, n).view([l.n_steps as i64, l.n_envs as i64, l.width(f) as i64])
}

/// The batch tensors, `[T, W·E, width]` per field, reused every iteration.
pub struct BatchBuffers {
    fields: Vec<(Field, Tensor)>,
}

impl BatchBuffers {
    /// Zeroed buffers for `workers` chunks of layout `l`.
    #[must_use]
    pub fn new(l: &RolloutLayout, workers: usize) -> Self {
        let shape = |f| [l.n_steps as i64, (l.n_envs * workers) as i64, l.width(f) as i64];
        Self { fields: Field::ALL.iter().map(|&f| (f, Tensor::zeros(shape(f), (Kind::Float, Device::Cpu)))).collect() }
    }

    /// The buffer of field `f`.
    pub fn get(&self, f: Field) -> &Tensor {
        self.fields.iter().find(|(g, _)| *g == f).map(|(_, t)| t).expect("every field has a buffer")
    }

    /// Copies every field of `payload` into slot `slot` (one copy, straight from shared memory).
    pub fn fill_slot(&self, l: &RolloutLayout, slot: usize, payload: &[f32]) {
        // SAFETY: `payload` outlives `chunk`, which is only read here and dropped at the end of
        // this function; the length matches the layout (checked by the transport).
        let chunk = unsafe { Tensor::from_blob(payload.as_ptr().cast::<u8>(), &[payload.len() as i64], &[], Kind::Float, Device::Cpu) };
        for (f, dst) in &self.fields {
            dst.narrow(1, (slot * l.n_envs) as i64, l.n_envs as i64).copy_(&field_view(&chunk, l, *f));
        }
    }

    /// The fields PPO learns from.
    #[must_use]
    pub fn batch(&self) -> Batch {
        let sq = |f| self.get(f).squeeze_dim(-1);
        Batch {
            obs: self.get(Field::Obs).shallow_clone(),
            critic_obs: self.get(Field::CriticObs).shallow_clone(),
            next_critic_obs: self.get(Field::NextCriticObs).shallow_clone(),
            actions: self.get(Field::Action).shallow_clone(),
            log_probs: sq(Field::LogProb),
            rewards: sq(Field::Reward),
            terminated: sq(Field::Terminated),
            truncated: sq(Field::Truncated),
        }
    }
}

/// Reads and validates the run's config.
pub fn load_config(run_dir: &Path) -> Result<TrainConfig> {
    let path = run_dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| BadInput(format!("cannot read {}: {e}", path.display())))?;
    let cfg = TrainConfig::from_toml(&text).map_err(|e| BadInput(e.to_string()))?;
    if let Some(e) = cfg.validate().first() {
        return Err(BadInput(e.to_string()).into());
    }
    Ok(cfg)
}

/// Where training stands: what a checkpoint records and a resume restores.
#[derive(Debug, Clone, Copy)]
struct Progress {
    iteration: u64,
    policy_version: u64,
    env_steps: u64,
    /// Training seconds before this process started (from the checkpoint).
    wall_before_s: f64,
    best_return: f64,
    /// The curriculum stage (`dribble_task::curriculum`; 1 without stages).
    stage: u32,
}

/// The last 20 finished episodes, for the mean return and length, and per episode metric its
/// last 20 values that apply (a metric that does not apply to an episode is NaN: the
/// `turn_*` metrics of episodes without a held turn).
#[derive(Debug, Default)]
struct EpisodeWindow {
    recent: VecDeque<(f64, f64)>,
    metrics: Vec<VecDeque<f64>>,
    total: u64,
}

impl EpisodeWindow {
    const LEN: usize = 20;

    /// Takes the episodes that ended in the batch (length > 0 marks an end).
    fn add_ended(&mut self, buffers: &BatchBuffers) -> Result<()> {
        let lens = buffers.get(Field::EpisodeLength).view([-1]);
        let rets = buffers.get(Field::EpisodeReturn).view([-1]);
        let ended = lens.gt(0.0).nonzero().view([-1]);
        let ended_lens = Vec::<f32>::try_from(lens.index_select(0, &ended))?;
        let ended_rets = Vec::<f32>::try_from(rets.index_select(0, &ended))?;
        let metrics = buffers.get(Field::EpisodeMetrics);
        let width = metrics.size().last().copied().unwrap_or(0);
        let ended_metrics =
            if width > 0 { Vec::<f32>::try_from(metrics.reshape([-1, width]).index_select(0, &ended).reshape([-1]))? } else { Vec::new() };
        let width = width as usize;
        self.metrics.resize_with(width, VecDeque::new);
        for (k, (r, l)) in ended_rets.iter().zip(&ended_lens).enumerate() {
            self.recent.push_back((f64::from(*r), f64::from(*l)));
            if self.recent.len() > Self::LEN {
                self.recent.pop_front();
            }
            let row = ended_metrics.get(k * width..(k + 1) * width).unwrap_or_default();
            for (window, x) in self.metrics.iter_mut().zip(row) {
                if x.is_finite() {
                    window.push_back(f64::from(*x));
                    if window.len() > Self::LEN {
                        window.pop_front();
                    }
                }
            }
        }
        self.total += ended_lens.len() as u64;
        Ok(())
    }

    /// Mean return and length (NaN before the first episode).
    fn means(&self) -> (f64, f64) {
        if self.recent.is_empty() {
            return (f64::NAN, f64::NAN);
        }
        let n = self.recent.len() as f64;
        (self.recent.iter().map(|e| e.0).sum::<f64>() / n, self.recent.iter().map(|e| e.1).sum::<f64>() / n)
    }

    /// Mean of episode metric `k` over its last values (NaN before it first applied).
    fn metric_mean(&self, k: usize) -> f64 {
        match self.metrics.get(k) {
            Some(v) if !v.is_empty() => v.iter().sum::<f64>() / v.len() as f64,
            _ => f64::NAN,
        }
    }
}

/// What one collect brought in.
#[derive(Debug, Clone, Copy)]
struct Collected {
    seconds: f64,
    /// Mean policy lag of the chunks used.
    lag: f64,
    /// The workers' time per stage on the chunks used (summed over workers).
    stages: StageTimes,
    /// The longest any of those chunks' workers waited for weights before it, s.
    wait_max_s: f64,
    /// What the envs counted in every chunk received (stale ones included).
    counts: EnvCounts,
}

/// What one learn did.
#[derive(Debug, Clone, Copy)]
struct Learned {
    stats: UpdateStats,
    seconds: f64,
}

/// The learner: model, transport, batch and bookkeeping of one run.
pub struct Runner {
    cfg: TrainConfig,
    spec: ModelSpec,
    ppo: Ppo,
    transport: Transport,
    rollouts: dribble_core::RolloutSubscriber,
    weights: dribble_core::WeightsPublisher,
    actor_vars: Vec<(String, Tensor)>,
    layout: RolloutLayout,
    buffers: BatchBuffers,
    writer: DiskWriter,
    heartbeat: Heartbeat,
    progress: Progress,
    episodes: EpisodeWindow,
    stale_chunks: u64,
    started: Instant,
    /// Env steps at this process's start (a resume's), for the rate behind the ETA.
    steps_at_start: u64,
    /// The automatic stage switch (it stays, its count frozen, once it fired).
    switch: Option<SwitchRule>,
    /// The highest curriculum stage among the chunks of the batch.
    batch_stage: u32,
    /// The stage switched: the next batch starts the episode window again.
    restart_window: bool,
}

/// Loads another run's networks (actor, critic, normalisers) for a new run: `run.init_from`
/// (the stage switch). The optimizer and the iteration count start afresh; `run.init_std`, when
/// set, replaces the policy's standard deviation.
fn init_from_checkpoint(ppo: &mut Ppo, spec: &ModelSpec, cfg: &TrainConfig) -> Result<()> {
    let src = Path::new(&cfg.run.init_from);
    let weights = if src.is_dir() {
        dribble_policy::find_checkpoint(src).map_err(|e| BadInput(format!("run.init_from = {}: {e:#}", src.display())))?
    } else {
        src.to_owned()
    };
    let meta = checkpoint::read_meta(&weights.with_extension("msgpack"))
        .map_err(|e| BadInput(format!("run.init_from = {}: {e:#}", src.display())))?;
    let widened =
        ModelSpec { critic_obs_dim: spec.critic_obs_dim, ..meta.model.clone() } == *spec && meta.model.critic_obs_dim < spec.critic_obs_dim;
    if meta.model != *spec && !widened {
        return Err(BadInput(format!(
            "run.init_from = {}: its networks are {:?}, this run's config asks for {:?} (the task, robot and widths must match; \
             only the critic may see more privileged inputs)",
            weights.display(),
            meta.model,
            spec
        ))
        .into());
    }
    if widened {
        load_widening_critic(&ppo.vs, &weights, meta.model.critic_obs_dim)?;
        dribble_core::say!(
            "initialised the critic's {} new privileged inputs at zero weight (from={} critic_obs={}, now {})",
            spec.critic_obs_dim - meta.model.critic_obs_dim,
            weights.display(),
            meta.model.critic_obs_dim,
            spec.critic_obs_dim
        );
    } else {
        ppo.vs.load(&weights).with_context(|| format!("load {}", weights.display()))?;
    }
    if cfg.run.init_std > 0.0 {
        tch::no_grad(|| {
            let _ = ppo.actor.log_std.fill_(cfg.run.init_std.ln());
        });
    }
    tracing::info!(from = %weights.display(), iteration = meta.iteration, "initialised the networks from another run");
    dribble_core::say!(
        "initialised from={} iteration={} std={}",
        weights.display(),
        meta.iteration,
        f64::try_from(ppo.actor.log_std.exp().mean(tch::Kind::Float))?
    );
    Ok(())
}

/// Loads a checkpoint whose critic saw the first `old` of today's critic inputs (a task whose
/// privileged terms were appended to since, `dribble_task::spec`): every variable as saved,
/// but the critic's first layer gets zero weights on the new inputs (its values are the
/// checkpoint's) and its normaliser mean 0, variance 1 there (the running update takes over).
pub fn load_widening_critic(vs: &tch::nn::VarStore, weights: &Path, old: i64) -> Result<()> {
    const WIDE: [&str; 3] = ["critic.net.l0.weight", "critic.obs_norm.mean", "critic.obs_norm.var"];
    let mut saved: std::collections::HashMap<String, Tensor> =
        Tensor::read_safetensors(weights).with_context(|| format!("read {}", weights.display()))?.into_iter().collect();
    let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    tch::no_grad(|| -> Result<()> {
        for (name, mut var) in vars {
            let src = saved.remove(&name).with_context(|| format!("{}: no variable {name}", weights.display()))?;
            let src = src.to_device(var.device());
            if src.size() == var.size() {
                var.copy_(&src);
                continue;
            }
            let dim = var.dim() as i64 - 1;
            let fits = WIDE.contains(&name.as_str())
                && src.size()[..dim as usize] == var.size()[..dim as usize]
                && src.size()[dim as usize] == old;
            if !fits {
                bail!("{}: {name} is {:?}, this run's is {:?}", weights.display(), src.size(), var.size());
            }
            let _ = if name.ends_with(".var") { var.fill_(1.0) } else { var.zero_() };
            var.narrow(dim, 0, old).copy_(&src);
        }
        Ok(())
    })?;
    if let Some(extra) = saved.keys().next() {
        bail!("{}: variable {extra} is not in this run's networks", weights.display());
    }
    Ok(())
}

/// The device `[learner] device` asks for on this machine: `auto` is the first CUDA device
/// when libtorch sees one, else the CPU; `cuda` without one is refused (exit 2).
pub fn learner_device(choice: LearnerDevice) -> Result<Device, BadInput> {
    // `cpu` asks libtorch nothing about CUDA (no driver lookup on a machine that has none).
    match choice {
        LearnerDevice::Cpu => Ok(Device::Cpu),
        LearnerDevice::Auto => Ok(Device::cuda_if_available()),
        LearnerDevice::Cuda if tch::Cuda::is_available() => Ok(Device::Cuda(0)),
        LearnerDevice::Cuda => Err(BadInput(
            "learner.device = \"cuda\": libtorch sees no CUDA device on this machine (tch::Cuda::device_count() = 0); \
             allowed here: \"cpu\" or \"auto\" (the CPU)"
                .into(),
        )),
    }
}

impl Runner {
    /// Loads the run's config, resumes from the newest checkpoint if there is one, joins the
    /// run's transport and publishes the starting weights.
    pub fn new(args: &LearnerArgs) -> Result<Self> {
        let cfg = load_config(&args.run_dir)?;
        tch::set_num_threads(cfg.run.learner_threads as i32);
        tch::manual_seed(cfg.run.seed as i64);
        let device = learner_device(cfg.learner.device)?;
        let spec = ModelSpec::for_config(&cfg);
        let mut ppo = Ppo::new_on(&spec, &cfg.ppo, device)?;
        if cfg.ppo.mirror_coef > 0.0 {
            ppo.set_dribble_mirrors(&cfg.env.robot).map_err(|e| BadInput(format!("ppo.mirror_coef: {e}")))?;
        }
        let start_stage = cfg.start_stage();
        let mut progress = Progress {
            iteration: 0,
            policy_version: 0,
            env_steps: 0,
            wall_before_s: 0.0,
            best_return: f64::NEG_INFINITY,
            stage: start_stage,
        };
        if let Some((weights, meta)) = checkpoint::latest(&args.run_dir.join("checkpoints"))? {
            if meta.model != spec {
                return Err(BadInput(format!(
                    "checkpoint {} has networks {:?} but the config asks for {:?} (obs_dim, critic_obs_dim, act_dim and widths must match)",
                    weights.display(),
                    meta.model,
                    spec
                ))
                .into());
            }
            ppo.vs.load(&weights).with_context(|| format!("load {}", weights.display()))?;
            ppo.set_learning_rate(meta.learning_rate);
            progress = Progress {
                iteration: meta.iteration,
                policy_version: meta.policy_version,
                env_steps: meta.env_steps,
                wall_before_s: meta.wall_time_s,
                best_return: meta.best_return,
                stage: meta.task_stage.unwrap_or(start_stage),
            };
            tracing::info!(meta.iteration, meta.policy_version, meta.env_steps, "resumed from {}", weights.display());
            dribble_core::say!("resumed iteration={} policy_version={}", meta.iteration, meta.policy_version);
        } else if !cfg.run.init_from.is_empty() {
            init_from_checkpoint(&mut ppo, &spec, &cfg)?;
        }

        let run = RunId::new(&args.run_id)?;
        let transport = Transport::open(&run, "learner")?;
        let layout = cfg.rollout_layout();
        let rollouts = transport.rollout_subscriber(&cfg.rollout_spec())?;
        let actor_vars = actor_variables(&ppo.vs, "actor.");
        let mut weights = transport.weights_publisher(&weights_spec(&actor_vars, &cfg))?;
        weights.set_task_stage(progress.stage);
        weights.publish(progress.policy_version, |dst| flatten_into(&actor_vars, dst))?;
        let switch =
            (cfg.env.kind == TaskKind::Dribble && cfg.curriculum.auto_switch && progress.stage == 1).then(|| cfg.curriculum.rule());
        let buffers = BatchBuffers::new(&layout, cfg.run.workers);
        let writer = DiskWriter::start(&args.run_dir, progress.iteration)?;
        let heartbeat = Heartbeat::new(&run, "learner");
        dribble_core::say!(
            "learner ready: batch {} steps, {} floats per chunk, on {}",
            cfg.batch_steps(),
            layout.len(),
            if device == Device::Cpu { format!("the CPU ({} threads)", cfg.run.learner_threads) } else { format!("{device:?}") }
        );
        Ok(Self {
            cfg,
            spec,
            ppo,
            transport,
            rollouts,
            weights,
            actor_vars,
            layout,
            buffers,
            writer,
            heartbeat,
            progress,
            episodes: EpisodeWindow::default(),
            stale_chunks: 0,
            started: Instant::now(),
            steps_at_start: progress.env_steps,
            switch,
            batch_stage: progress.stage,
            restart_window: false,
        })
    }

    /// Trains until the configured end or SIGINT/SIGTERM.
    pub fn learn(mut self) -> Result<()> {
        while !self.done() {
            let Some(collected) = self.collect()? else { break };
            let learned = self.update();
            if std::mem::take(&mut self.restart_window) {
                // The first batch after a stage switch: stage 1's episodes leave the window.
                self.episodes = EpisodeWindow::default();
            }
            self.episodes.add_ended(&self.buffers)?;
            self.curriculum()?;
            self.publish()?;
            let mean_return = self.log(collected, learned)?;
            self.checkpoint(mean_return)?;
        }
        self.stop()
    }

    fn done(&self) -> bool {
        let (r, p) = (&self.cfg.run, &self.progress);
        (r.max_iterations > 0 && p.iteration >= r.max_iterations) || (r.max_env_steps > 0 && p.env_steps >= r.max_env_steps)
    }

    /// One chunk per worker slot into the batch; `None` when a stop was requested.
    fn collect(&mut self) -> Result<Option<Collected>> {
        let t0 = Instant::now();
        let (mut filled, mut lag_sum) = (0usize, 0u64);
        let (mut stages, mut wait_max_s) = (StageTimes::default(), 0.0f64);
        let mut counts = EnvCounts::default();
        self.batch_stage = 0;
        let mut report = Every::after(Duration::from_secs(10));
        while filled < self.cfg.run.workers {
            self.heartbeat.beat();
            if self.transport.termination_requested() {
                return Ok(None);
            }
            self.weights.update_connections()?;
            let sample = match self.rollouts.receive_timeout(Duration::from_millis(100)) {
                Ok(Some(s)) => s,
                Ok(None) => {
                    if report.due() {
                        tracing::warn!(
                            filled,
                            stale = self.stale_chunks,
                            refused = self.rollouts.refused(),
                            gaps = self.rollouts.gaps(),
                            "waiting for rollouts for {:?}",
                            t0.elapsed()
                        );
                    }
                    continue;
                }
                Err(e) => {
                    tracing::warn!("{e}");
                    continue;
                }
            };
            // Counted in the envs whether or not the chunk is used.
            counts.add(&EnvCounts { n: sample.header().env_counts });
            let v = sample.header().policy_version;
            if v.saturating_add(self.cfg.ppo.max_policy_lag) < self.progress.policy_version {
                self.stale_chunks += 1;
                continue;
            }
            lag_sum += self.progress.policy_version.saturating_sub(v);
            self.batch_stage = self.batch_stage.max(sample.header().task_stage);
            let chunk_stages = StageTimes { ns: sample.header().stage_ns };
            wait_max_s = wait_max_s.max(chunk_stages.seconds(Stage::Wait));
            stages.add(&chunk_stages);
            self.buffers.fill_slot(&self.layout, filled, sample.payload());
            filled += 1;
        }
        Ok(Some(Collected {
            seconds: t0.elapsed().as_secs_f64(),
            lag: lag_sum as f64 / self.cfg.run.workers as f64,
            stages,
            wait_max_s,
            counts,
        }))
    }

    /// The PPO update on the collected batch, beating between minibatches.
    fn update(&mut self) -> Learned {
        let t0 = Instant::now();
        self.ppo.schedule_learning_rate(self.progress.iteration, self.cfg.run.max_iterations);
        let heartbeat = &mut self.heartbeat;
        let stats = self.ppo.update(&self.buffers.batch(), || heartbeat.beat());
        Learned { stats, seconds: t0.elapsed().as_secs_f64() }
    }

    /// The automatic stage switch: the stage-1 thresholds on the recent episodes; when it
    /// fires, the weights about to be published carry stage 2 (so the next batch is collected
    /// in it), the episode window (from the next batch) and the best return start again, and
    /// `switch_std` applies.
    fn curriculum(&mut self) -> Result<()> {
        if self.progress.stage != 1 {
            return Ok(());
        }
        let Some(rule) = &mut self.switch else { return Ok(()) };
        let (_, mean_length) = self.episodes.means();
        let spec = self.cfg.env.kind.spec();
        let metric = |name: &str| spec.episode_metrics.iter().position(|m| *m == name).map_or(f64::NAN, |k| self.episodes.metric_mean(k));
        let max_steps = f64::from(self.cfg.env.dribble.episode_s) / dribble_task::config::POLICY_PERIOD_S;
        let m = StageMetrics {
            episode_fraction: mean_length / max_steps,
            end_distance: metric("ball_distance_end"),
            in_view_fraction: metric("in_view_fraction"),
        };
        if !rule.update(&m) {
            return Ok(());
        }
        let held = rule.held();
        self.progress.stage = 2;
        self.weights.set_task_stage(2);
        self.restart_window = true;
        self.progress.best_return = f64::NEG_INFINITY;
        let std = self.cfg.curriculum.switch_std;
        if std > 0.0 {
            tch::no_grad(|| {
                let _ = self.ppo.actor.log_std.fill_(std.ln());
            });
        }
        tracing::info!(iteration = self.progress.iteration + 1, ?m, held, "curriculum: stage 1 -> 2");
        let line = format!(
            "event=stage_switch from=1 to=2 iteration={} episode_fraction={:.3} end_distance={:.3} in_view_fraction={:.3} held={held}",
            self.progress.iteration + 1,
            m.episode_fraction,
            m.end_distance,
            m.in_view_fraction
        );
        // To the run's terminal and learner.log (stderr) and to learner.out.
        dribble_core::note!("{line}");
        dribble_core::say!("{line}");
        Ok(())
    }

    /// The new weights to every worker.
    fn publish(&mut self) -> Result<()> {
        self.progress.policy_version += 1;
        self.progress.iteration += 1;
        self.progress.env_steps += self.cfg.batch_steps() as u64;
        let vars = &self.actor_vars;
        self.weights.publish(self.progress.policy_version, |dst| flatten_into(vars, dst))?;
        Ok(())
    }

    /// Seconds to the configured end (`max_env_steps`, or `max_iterations`, whichever comes
    /// first) at this process's rate so far; NaN for a run without an end.
    fn eta_s(&self) -> f64 {
        let (r, p) = (&self.cfg.run, &self.progress);
        let batch = self.cfg.batch_steps() as u64;
        let ends = [(r.max_env_steps > 0).then_some(r.max_env_steps), (r.max_iterations > 0).then(|| r.max_iterations * batch)];
        let Some(end) = ends.into_iter().flatten().min() else { return f64::NAN };
        eta_s(end.saturating_sub(p.env_steps), p.env_steps.saturating_sub(self.steps_at_start), self.started.elapsed().as_secs_f64())
    }

    fn wall_time_s(&self) -> f64 {
        self.progress.wall_before_s + self.started.elapsed().as_secs_f64()
    }

    /// One metrics row (CSV and TensorBoard, by the writer) and the progress line; returns the
    /// mean return of the recent episodes.
    fn log(&mut self, c: Collected, l: Learned) -> Result<f64> {
        let (mean_return, mean_length) = self.episodes.means();
        let s = l.stats;
        let p = self.progress;
        let sps = self.cfg.batch_steps() as f64 / (c.seconds + l.seconds);
        let eta = self.eta_s();
        let mut row: Row = [
            ("iteration", p.iteration as f64),
            ("env_steps", p.env_steps as f64),
            ("wall_time_s", self.wall_time_s()),
            ("charts/SPS", sps),
            ("charts/episodic_return", mean_return),
            ("charts/episodic_length", mean_length),
            ("charts/episodes", self.episodes.total as f64),
            ("charts/learning_rate", s.learning_rate),
            ("charts/action_std", s.action_std),
            ("charts/policy_version", p.policy_version as f64),
            ("charts/policy_lag", c.lag),
            ("charts/behaviour_kl", s.behaviour_kl),
            ("charts/stale_chunks_dropped", self.stale_chunks as f64),
            ("charts/refused_chunks", self.rollouts.refused() as f64),
            ("losses/policy_loss", s.policy_loss),
            ("losses/value_loss", s.value_loss),
            ("losses/entropy", s.entropy),
            ("losses/approx_kl", s.approx_kl),
            ("losses/clipfrac", s.clipfrac),
            ("losses/explained_variance", s.explained_variance),
            ("losses/mirror", s.mirror_loss),
            ("losses/update_fraction", s.update_fraction),
            ("time/collect_s", c.seconds),
            ("time/learn_s", l.seconds),
            ("time/eta_s", eta),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect();
        // The workers' µs per env step in each stage (CPU-seconds of all workers over the batch).
        let us = |st: Stage| c.stages.seconds(st) * 1e6 / self.cfg.batch_steps() as f64;
        row.extend(Stage::ALL.iter().map(|&st| (format!("stage/{}_us", st.name()), us(st))));
        row.push(("stage/wait_max_s".to_owned(), c.wait_max_s));
        row.extend(EnvCount::ALL.iter().map(|&k| (format!("counts/{}", k.name()), c.counts.get(k) as f64)));
        let beside =
            [Stage::Actions, Stage::State, Stage::Observe, Stage::Reward, Stage::Reset, Stage::Send].iter().map(|&st| us(st)).sum::<f64>();
        // The reward per env step over the batch: what the `rewards/<term>` columns add up to.
        row.push(("charts/step_reward".to_owned(), self.buffers.get(Field::Reward).mean(Kind::Double).double_value(&[])));
        let terms = self.cfg.env.kind.spec().reward_terms;
        if !terms.is_empty() {
            // [T, W·E, n_terms] → the mean of each term per env step.
            let means = Vec::<f64>::try_from(self.buffers.get(Field::RewardTerms).mean_dim(&[0i64, 1][..], false, Kind::Double))?;
            row.extend(terms.iter().zip(means).map(|(t, m)| (reward_column(t), m)));
        }
        let metrics = self.cfg.env.kind.spec().episode_metrics;
        row.extend(metrics.iter().enumerate().map(|(k, name)| (format!("episode/{name}"), self.episodes.metric_mean(k))));
        if self.cfg.env.kind == TaskKind::Dribble {
            row.push(("curriculum/stage".to_owned(), f64::from(self.batch_stage)));
            row.push(("curriculum/switch_held".to_owned(), self.switch.as_ref().map_or(f64::NAN, |r| f64::from(r.held()))));
        }
        dribble_core::note!(
            "it {:>5} | steps {:>9} | eta {} | sps {sps:>7.0} | return {mean_return:>8.1} | len {mean_length:>5.0} | kl {:.4} | clip {:.3} | ev {:.2} | std {:.3} | vloss {:.3} | lr {:.1e} | lag {:.2} | collect {:.2}s learn {:.2}s | worker µs/step physics {:.0} infer {:.0} rest {beside:.0} wait {:.0}",
            p.iteration,
            p.env_steps,
            hours_minutes(eta),
            s.approx_kl,
            s.clipfrac,
            s.explained_variance,
            s.action_std,
            s.value_loss,
            s.learning_rate,
            c.lag,
            c.seconds,
            l.seconds,
            us(Stage::Physics),
            us(Stage::Infer),
            us(Stage::Wait)
        );
        dribble_core::say!(
            "iteration={} env_steps={} policy_version={} mean_return={mean_return:.3}",
            p.iteration,
            p.env_steps,
            p.policy_version
        );
        self.writer.metrics(row, &mut self.heartbeat)?;
        Ok(mean_return)
    }

    fn meta(&self, mean_return: f64) -> CheckpointMeta {
        CheckpointMeta {
            iteration: self.progress.iteration,
            policy_version: self.progress.policy_version,
            env_steps: self.progress.env_steps,
            learning_rate: self.ppo.learning_rate,
            mean_return,
            best_return: self.progress.best_return,
            wall_time_s: self.wall_time_s(),
            model: self.spec.clone(),
            config_toml: self.cfg.to_toml(),
            optimizer_state_saved: false,
            task_stage: Some(self.progress.stage),
        }
    }

    /// True on the iterations that get a checkpoint: every `checkpoint_every` and the last.
    fn checkpoint_due(&self) -> bool {
        self.progress.iteration.is_multiple_of(self.cfg.run.checkpoint_every) || self.done()
    }

    /// Every `checkpoint_every` iterations and at the end: a checkpoint to the writer, also as
    /// `best` when its mean return is the best of the checkpoints so far.
    fn checkpoint(&mut self, mean_return: f64) -> Result<()> {
        if !self.checkpoint_due() {
            return Ok(());
        }
        let is_best = mean_return.is_finite() && mean_return > self.progress.best_return;
        if is_best {
            self.progress.best_return = mean_return;
        }
        let ckpt = Checkpoint::of(&self.ppo.vs, self.meta(mean_return))?;
        self.writer.checkpoint(ckpt, self.cfg.run.keep_checkpoints, is_best, &mut self.heartbeat)
    }

    /// On a stop request a last checkpoint (so Ctrl-C loses no finished iteration); then every
    /// queued write is finished.
    fn stop(mut self) -> Result<()> {
        let stopped = self.transport.termination_requested();
        let it = self.progress.iteration;
        // A due checkpoint of this iteration was queued by `checkpoint` already.
        if stopped && it > 0 && !self.checkpoint_due() {
            let ckpt = Checkpoint::of(&self.ppo.vs, self.meta(self.episodes.means().0))?;
            self.writer.checkpoint(ckpt, self.cfg.run.keep_checkpoints, false, &mut self.heartbeat)?;
        }
        self.writer.finish(&mut self.heartbeat)?;
        if it == 0 && !stopped {
            bail!("learner stopped before the first iteration");
        }
        let line = match dribble_core::signals::last().filter(|_| stopped) {
            Some(sig) if it > 0 => {
                format!("learner stopped by {sig} iteration={it} env_steps={} (final checkpoint written)", self.progress.env_steps)
            }
            Some(sig) => format!("learner stopped by {sig} before its first iteration (no checkpoint)"),
            None => format!("learner finished iteration={it} env_steps={}", self.progress.env_steps),
        };
        // The stop line after the teardown (the writer thread above, the ports, the node), so
        // a learner that hangs in it never prints the line the stop tests wait for.
        drop(self.rollouts);
        drop(self.weights);
        drop(self.transport);
        dribble_core::say!("{line}");
        Ok(())
    }
}

/// Runs the learner until the configured end or SIGINT/SIGTERM; resumes from the newest
/// checkpoint in the run directory if there is one.
pub fn run(args: &LearnerArgs) -> Result<()> {
    Runner::new(args)?.learn()
}
