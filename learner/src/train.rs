//! The learner process: `collect → learn → publish → log → checkpoint`, each timed.
//!
//! Collect takes one chunk per worker slot from shared memory and copies each field once, straight
//! from the sample into the batch tensor (`Tensor::from_blob` over the sample; no intermediate
//! `Vec`, no deserialisation). Chunks older than `current − max_policy_lag` are dropped and
//! counted; chunks within the lag are used as they are, corrected by the PPO ratio against the
//! behaviour log-prob they carry.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use dribble_core::config::TrainConfig;
use dribble_core::rollout::{Field, RolloutLayout};
use dribble_core::{RunId, Transport};
use tch::{Device, Kind, Tensor};

use crate::checkpoint::{self, CheckpointMeta};
use crate::metrics::MetricsWriter;
use crate::model::{actor_variables, flatten_into, weights_spec, ModelSpec};
use crate::ppo::{Batch, Ppo};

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
        let fields = Field::ALL
            .iter()
            .map(|&f| {
                (f, Tensor::zeros([l.n_steps as i64, (l.n_envs * workers) as i64, l.width(f) as i64], (Kind::Float, Device::Cpu)))
            })
            .collect();
        Self { fields }
    }

    /// The buffer of field `f`.
    pub fn get(&self, f: Field) -> &Tensor {
        self.fields.iter().find(|(g, _)| *g == f).map(|(_, t)| t).expect("every field has a buffer")
    }

    /// Copies every field of `payload` into slot `slot` (one copy, straight from shared memory).
    pub fn fill_slot(&self, l: &RolloutLayout, slot: usize, payload: &[f32]) {
        // SAFETY: `payload` outlives `chunk`, which is only read here and dropped at the end of
        // this function; the length matches the layout (checked by the transport).
        let chunk = unsafe {
            Tensor::from_blob(payload.as_ptr().cast::<u8>(), &[payload.len() as i64], &[], Kind::Float, Device::Cpu)
        };
        for (f, dst) in &self.fields {
            let src = field_view(&chunk, l, *f);
            dst.narrow(1, (slot * l.n_envs) as i64, l.n_envs as i64).copy_(&src);
        }
    }

    fn batch(&self) -> Batch {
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
    let errors = cfg.validate();
    if let Some(e) = errors.first() {
        return Err(BadInput(e.to_string()).into());
    }
    Ok(cfg)
}

/// Runs the learner until the configured end or SIGINT/SIGTERM; resumes from the newest
/// checkpoint in the run directory if there is one.
pub fn run(args: &LearnerArgs) -> Result<()> {
    let cfg = load_config(&args.run_dir)?;
    tch::set_num_threads(cfg.run.learner_threads as i32);
    tch::manual_seed(cfg.run.seed as i64);
    let spec = ModelSpec::for_config(&cfg);
    let mut ppo = Ppo::new(&spec, &cfg.ppo)?;
    let ckpt_dir = args.run_dir.join("checkpoints");

    let (mut iteration, mut policy_version, mut env_steps, mut wall0, mut best) = (0u64, 0u64, 0u64, 0f64, f64::NEG_INFINITY);
    if let Some((weights, meta)) = checkpoint::latest(&ckpt_dir)? {
        if meta.model != spec {
            return Err(BadInput(format!(
                "checkpoint {} has networks {:?} but the config asks for {:?} (obs_dim, critic_obs_dim, act_dim and widths must match)",
                weights.display(), meta.model, spec
            ))
            .into());
        }
        ppo.vs.load(&weights).with_context(|| format!("load {}", weights.display()))?;
        ppo.set_learning_rate(meta.learning_rate);
        iteration = meta.iteration;
        policy_version = meta.policy_version;
        env_steps = meta.env_steps;
        wall0 = meta.wall_time_s;
        best = meta.best_return;
        tracing::info!(iteration, policy_version, env_steps, "resumed from {}", weights.display());
        println!("resumed iteration={iteration} policy_version={policy_version}");
    }

    let run = RunId::new(&args.run_id)?;
    let transport = Transport::open(&run, "learner")?;
    let layout = cfg.rollout_layout();
    let mut rollouts = transport.rollout_subscriber(&cfg.rollout_spec())?;
    let vars = actor_variables(&ppo.vs, "actor.");
    let mut weights = transport.weights_publisher(&weights_spec(&vars, &cfg))?;
    weights.publish(policy_version, |dst| flatten_into(&vars, dst))?;

    let term_names = cfg.env.dims().map_or(&[][..], |d| d.reward_terms);
    let term_columns = crate::metrics::reward_columns(term_names);
    let mut metrics = MetricsWriter::open(&args.run_dir.join("metrics.csv"), &term_columns)?;
    let mut events = crate::tensorboard::EventWriter::create(&args.run_dir.join("tensorboard"))?;
    let buffers = BatchBuffers::new(&layout, cfg.run.workers);
    let mut episodes: VecDeque<(f64, f64)> = VecDeque::new();
    let (mut stale, mut episodes_total) = (0u64, 0u64);
    let started = Instant::now();
    let lr0 = cfg.ppo.learning_rate;
    println!("learner ready: batch {} steps, {} floats per chunk", cfg.batch_steps(), layout.len());

    // What a checkpoint records besides the weights, as of now.
    let config_toml = cfg.to_toml();
    let meta_now = |iteration, policy_version, env_steps, learning_rate, mean_return, best_return, wall_time_s| CheckpointMeta {
        iteration,
        policy_version,
        env_steps,
        learning_rate,
        mean_return,
        best_return,
        wall_time_s,
        model: spec.clone(),
        config_toml: config_toml.clone(),
        optimizer_state_saved: false,
    };

    let mut heartbeat = dribble_core::heartbeat::Heartbeat::new(&args.run_dir, "learner");
    let mut stop = false;
    while !stop {
        // collect
        heartbeat.beat();
        let t_collect = Instant::now();
        let mut filled = 0usize;
        let mut lag_sum = 0u64;
        while filled < cfg.run.workers {
            if transport.termination_requested() {
                stop = true;
                break;
            }
            heartbeat.beat();
            weights.update_connections()?;
            let sample = match rollouts.receive_timeout(Duration::from_millis(100)) {
                Ok(Some(s)) => s,
                Ok(None) => {
                    if t_collect.elapsed() > Duration::from_secs(10) && t_collect.elapsed().as_millis() % 10_000 < 100 {
                        tracing::warn!(filled, stale, refused = rollouts.refused(), gaps = rollouts.gaps(), "waiting for rollouts for {:?}", t_collect.elapsed());
                    }
                    continue;
                }
                Err(e) => {
                    tracing::warn!("{e}");
                    continue;
                }
            };
            let v = sample.header().policy_version;
            if v + cfg.ppo.max_policy_lag < policy_version {
                stale += 1;
                continue;
            }
            lag_sum += policy_version.saturating_sub(v);
            buffers.fill_slot(&layout, filled, sample.payload());
            filled += 1;
        }
        if stop {
            break;
        }
        let collect_s = t_collect.elapsed().as_secs_f64();

        // learn
        let t_learn = Instant::now();
        if cfg.ppo.schedule == "linear" && cfg.run.max_iterations > 0 {
            ppo.set_learning_rate(lr0 * (1.0 - iteration as f64 / cfg.run.max_iterations as f64).max(0.0));
        }
        let batch = buffers.batch();
        let stats = ppo.update(&batch);
        let learn_s = t_learn.elapsed().as_secs_f64();

        // publish
        policy_version += 1;
        weights.publish(policy_version, |dst| flatten_into(&vars, dst))?;
        iteration += 1;
        env_steps += cfg.batch_steps() as u64;

        // log
        let lens = buffers.get(Field::EpisodeLength).view([-1]);
        let rets = buffers.get(Field::EpisodeReturn).view([-1]);
        let ended = lens.gt(0.0).nonzero().view([-1]);
        let ended_lens = Vec::<f32>::try_from(lens.index_select(0, &ended))?;
        let ended_rets = Vec::<f32>::try_from(rets.index_select(0, &ended))?;
        for (r, l) in ended_rets.iter().zip(&ended_lens) {
            episodes.push_back((f64::from(*r), f64::from(*l)));
            if episodes.len() > 20 {
                episodes.pop_front();
            }
        }
        episodes_total += ended_lens.len() as u64;
        let (mean_ret, mean_len) = if episodes.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            let n = episodes.len() as f64;
            (episodes.iter().map(|e| e.0).sum::<f64>() / n, episodes.iter().map(|e| e.1).sum::<f64>() / n)
        };
        let wall = wall0 + started.elapsed().as_secs_f64();
        let sps = cfg.batch_steps() as f64 / (collect_s + learn_s);
        let lag = lag_sum as f64 / cfg.run.workers as f64;
        let mut row = vec![
            iteration as f64, env_steps as f64, wall, sps, mean_ret, mean_len, episodes_total as f64,
            stats.learning_rate, policy_version as f64, lag, stale as f64, rollouts.refused() as f64,
            stats.policy_loss, stats.value_loss, stats.entropy, stats.approx_kl, stats.clipfrac,
            stats.explained_variance, collect_s, learn_s,
        ];
        if !term_names.is_empty() {
            // [T, W·E, n_terms] → the mean of each term per env step.
            let means = buffers.get(Field::RewardTerms).mean_dim(&[0i64, 1][..], false, Kind::Double);
            row.extend(Vec::<f64>::try_from(means)?);
        }
        metrics.row(&row)?;
        let unix = dribble_core::transport::unix_ns() as f64 / 1e9;
        let names = crate::metrics::COLUMNS.iter().copied().chain(term_columns.iter().map(String::as_str));
        let tagged: Vec<(&str, f64)> = names.zip(row.iter().copied()).skip(3).collect();
        events.scalars(env_steps as i64, unix, &tagged)?;
        eprintln!(
            "it {iteration:>5} | steps {env_steps:>9} | sps {sps:>7.0} | return {mean_ret:>8.1} | len {mean_len:>5.0} | kl {:.4} | clip {:.3} | ev {:.2} | ent {:.2} | vloss {:.3} | lr {:.1e} | lag {lag:.2} | collect {collect_s:.2}s learn {learn_s:.2}s",
            stats.approx_kl, stats.clipfrac, stats.explained_variance, stats.entropy, stats.value_loss, stats.learning_rate
        );
        println!("iteration={iteration} env_steps={env_steps} policy_version={policy_version} mean_return={mean_ret:.3}");

        let done = (cfg.run.max_iterations > 0 && iteration >= cfg.run.max_iterations)
            || (cfg.run.max_env_steps > 0 && env_steps >= cfg.run.max_env_steps);
        let is_best = mean_ret.is_finite() && mean_ret > best;
        if is_best {
            best = mean_ret;
        }
        if iteration % cfg.run.checkpoint_every == 0 || done {
            let meta = meta_now(iteration, policy_version, env_steps, ppo.learning_rate, mean_ret, best, wall);
            let path = checkpoint::save(&ckpt_dir, &ppo.vs, &meta, cfg.run.keep_checkpoints, is_best)?;
            println!("checkpoint iteration={iteration} path={}", path.display());
        }
        stop = done;
    }
    if transport.termination_requested() && iteration > 0 {
        // A last checkpoint on stop, so Ctrl-C loses no finished iteration.
        if checkpoint::list(&ckpt_dir)?.into_iter().max() != Some(iteration) {
            let wall = wall0 + started.elapsed().as_secs_f64();
            let meta = meta_now(iteration, policy_version, env_steps, ppo.learning_rate, f64::NAN, best, wall);
            checkpoint::save(&ckpt_dir, &ppo.vs, &meta, cfg.run.keep_checkpoints, false)?;
        }
    }
    if iteration == 0 && !transport.termination_requested() {
        bail!("learner stopped before the first iteration");
    }
    println!("learner finished iteration={iteration} env_steps={env_steps}");
    Ok(())
}
