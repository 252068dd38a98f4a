//! `[run]`: the run's processes, budget, seeds, checkpoints and logging, and `[learner]`: the
//! learner's device; the machine's cores behind their `"auto"` values.

use serde::{Deserialize, Serialize};

/// Where the PPO learner's networks, batch and update live.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum LearnerDevice {
    /// The GPU when libtorch sees one, else the CPU (the default).
    #[default]
    Auto,
    /// Always the CPU.
    Cpu,
    /// The first CUDA device; refused (exit 2) on a machine where libtorch sees none.
    Cuda,
}

/// The learner's settings (`[learner]`). The workers always run on the CPU.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct LearnerConfig {
    /// `"auto"` (default), `"cpu"` or `"cuda"`. On a GPU the batch is copied there once per
    /// update and the actor's weights back once per update, for publishing.
    pub device: LearnerDevice,
}

/// The cores of this machine (what the scheduler lets this process use).
#[must_use]
pub fn available_cores() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
}

/// `run.learner_threads = "auto"`: a quarter of the cores, 1 to 8 (libtorch's CPU update gains
/// little past that, and the workers want the rest).
#[must_use]
pub fn auto_learner_threads(cores: usize) -> usize {
    (cores / 4).clamp(1, 8)
}

/// `run.workers = "auto"`: the cores `learner_threads = "auto"` leaves, at least 1, at most 64.
#[must_use]
pub fn auto_workers(cores: usize) -> usize {
    cores.saturating_sub(auto_learner_threads(cores)).clamp(1, 64)
}

/// A count that may be given as `"auto"`, resolved on this machine when the config is read
/// (the run directory's resolved config then holds the number).
fn count_or_auto<'de, D: serde::Deserializer<'de>>(d: D, auto: fn(usize) -> usize) -> Result<usize, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Count {
        N(usize),
        Word(String),
    }
    match Count::deserialize(d)? {
        Count::N(n) => Ok(n),
        Count::Word(w) if w == "auto" => Ok(auto(available_cores())),
        Count::Word(w) => Err(serde::de::Error::custom(format!("{w:?}: allowed a whole number or \"auto\""))),
    }
}

fn workers_or_auto<'de, D: serde::Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count_or_auto(d, auto_workers)
}

fn threads_or_auto<'de, D: serde::Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
    count_or_auto(d, auto_learner_threads)
}

/// Run-level settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Run name; the run directory is `runs/<name>-<timestamp>`.
    pub name: String,
    /// Seed of everything random (envs, sampling, init). Default 1.
    pub seed: u64,
    /// Number of sim-worker processes, or `"auto"`: the cores minus what `learner_threads =
    /// "auto"` takes (a 16-core machine: 12). Default 2. The batch is workers × envs × horizon,
    /// so `"auto"` changes it with the machine.
    #[serde(deserialize_with = "workers_or_auto")]
    pub workers: usize,
    /// PPO iterations to run; 0 = until stopped. Default 200.
    pub max_iterations: u64,
    /// Stop once this many env steps are reached; 0 = no limit. Default 0.
    pub max_env_steps: u64,
    /// Checkpoint every N iterations (and on stop). Default 10.
    pub checkpoint_every: u64,
    /// Checkpoints kept besides the best one. Default 3.
    pub keep_checkpoints: usize,
    /// libtorch threads of the learner, or `"auto"`: a quarter of the cores, 1 to 8. Default 2.
    #[serde(deserialize_with = "threads_or_auto")]
    pub learner_threads: usize,
    /// A child whose heartbeat is older than this is taken as hung, killed and restarted;
    /// 0 = never. Default 120 s. The learner beats between minibatches and does its disk I/O
    /// on a thread of its own, so only one minibatch (or one worker chunk) must fit inside it.
    pub hang_timeout_s: f64,
    /// Crash-loop rule: when one child exits this many times in a row with the same status and
    /// the same last error line, each within `crash_loop_window_s` of the first, the broker stops
    /// the run with that error instead of restarting it again. Default 5.
    pub crash_loop_exits: u32,
    /// The window of the crash-loop rule, s. Default 300.
    pub crash_loop_window_s: f64,
    /// Niceness the worker processes give themselves (0 to 19): with more busy processes than
    /// cores the learner — the one every worker waits for — gets the CPU it asks for and the
    /// workers fill the rest (docs/BENCHMARKS.md, "Pipeline"). Default 10; 0 = as the broker.
    pub worker_nice: i32,
    /// Start from this checkpoint's networks — a run directory or `models/<name>` (its `best`
    /// checkpoint, else the newest) or a weights file: actor, critic and both normalisers; a fresh optimizer, iteration 0 (the manual
    /// stage switch, `broker train --init`). "" (the default): from scratch. Ignored once the run
    /// has checkpoints of its own (a resume goes on from those).
    pub init_from: String,
    /// With `init_from`: the policy's standard deviation after loading, every action (the new
    /// stage's exploration); 0 (the default) keeps the checkpoint's.
    pub init_std: f64,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            name: "pendulum".into(),
            seed: 1,
            workers: 2,
            max_iterations: 200,
            max_env_steps: 0,
            checkpoint_every: 10,
            keep_checkpoints: 3,
            learner_threads: 2,
            hang_timeout_s: 120.0,
            crash_loop_exits: 5,
            crash_loop_window_s: 300.0,
            worker_nice: 10,
            init_from: String::new(),
            init_std: 0.0,
        }
    }
}
