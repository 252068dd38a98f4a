//! `[ppo]`: the PPO hyperparameters (names as in the PPO paper and CleanRL), and `[model]`:
//! the actor's and critic's networks.

use serde::{Deserialize, Serialize};

/// PPO hyperparameters (names as in the PPO paper and CleanRL).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Discount factor γ. Paper default 0.994.
    pub gamma: f64,
    /// GAE λ. Default 0.95.
    pub gae_lambda: f64,
    /// Surrogate clip coefficient ε. Default 0.2.
    pub clip_coef: f64,
    /// Clip the value loss around the old values with `clip_coef`. Default true.
    pub clip_vloss: bool,
    /// Value-loss coefficient. Default 1.0.
    pub vf_coef: f64,
    /// Entropy-bonus coefficient. Default 0.0.
    pub ent_coef: f64,
    /// Gradient-norm clip. Default 1.0.
    pub max_grad_norm: f64,
    /// Initial (or fixed) Adam learning rate. Default 1e-3.
    pub learning_rate: f64,
    /// `adaptive` (rsl_rl's KL rule), `fixed` or `linear` (anneal to 0). Default `adaptive`.
    pub schedule: Schedule,
    /// Target KL of the adaptive schedule. Default 0.01.
    pub desired_kl: f64,
    /// Early stop of an update (Stable-Baselines3's `target_kl`): the update ends at the first
    /// minibatch whose KL to the anchor policy exceeds 1.5 × this, so one update can never move
    /// the policy far (the Pendulum seeds that collapsed did so in one update whose KL reached
    /// 2.9). The minibatches left out are counted (`losses/update_fraction`). 0 = off. Default 0.
    pub target_kl: f64,
    /// Epochs over each batch. Default 5.
    pub epochs: usize,
    /// Minibatches per epoch. Default 4.
    pub minibatches: usize,
    /// Normalise advantages per minibatch. Default true.
    pub norm_adv: bool,
    /// Chunks produced by weights older than `current − max_policy_lag` are dropped (counted).
    /// A worker collects at most `max_policy_lag + 1` chunks per weights version. Default 1.
    pub max_policy_lag: u64,
    /// Weight of the left–right symmetry loss, mean ‖μ(o) − M_a·μ(M_o·o)‖² over each minibatch
    /// (`task/src/mirror.rs`: the policy acts mirrored in the mirrored state). Dribble only.
    /// Default 0 (off).
    pub mirror_coef: f64,
    /// Decoupled PPO (Hilton et al. 2021, "Batch size-invariance for policy optimization"):
    /// clip the ratio around the learner's policy at the update's start (the proximal policy)
    /// instead of the behaviour policy that collected the batch, weight each sample by
    /// π_prox/π_behaviour, and hold the adaptive schedule's KL against the proximal policy.
    /// With `max_policy_lag` 0 it is plain PPO; with lag 1 the plain objective clips samples
    /// that are stale by a version before the update has moved (docs/ARCHITECTURE.md, "PPO
    /// recipe"). Use it with the adaptive schedule: with a fixed rate nothing slows the step
    /// once the lag no longer clips it (two of three pendulum seeds diverged). Default false.
    pub decoupled: bool,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            gamma: 0.994,
            gae_lambda: 0.95,
            clip_coef: 0.2,
            clip_vloss: true,
            vf_coef: 1.0,
            ent_coef: 0.0,
            max_grad_norm: 1.0,
            learning_rate: 1e-3,
            schedule: Schedule::Adaptive,
            desired_kl: 0.01,
            target_kl: 0.0,
            epochs: 5,
            minibatches: 4,
            norm_adv: true,
            max_policy_lag: 1,
            mirror_coef: 0.0,
            decoupled: false,
        }
    }
}

/// How the learning rate moves during training.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Schedule {
    /// rsl_rl's rule, once per update on the KL the update reached: ÷1.5 when it exceeds 2 ×
    /// `desired_kl`, ×1.5 when it is below half of it (bounded to [1e-5, 1e-2]).
    Adaptive,
    /// `learning_rate` throughout.
    Fixed,
    /// From `learning_rate` down to 0 at `run.max_iterations`.
    Linear,
}

/// Network shapes (ELU MLPs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Actor hidden widths. Paper: [512, 256, 128].
    pub actor_hidden: Vec<i64>,
    /// Critic hidden widths. Paper: [768, 256, 128].
    pub critic_hidden: Vec<i64>,
    /// Initial log-std of the Gaussian policy. Default 0.0.
    pub init_log_std: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self { actor_hidden: vec![512, 256, 128], critic_hidden: vec![768, 256, 128], init_log_std: 0.0 }
    }
}
