//! The learner's networks: the actor from the policy crate and the critic on the privileged
//! critic observation, with their sizes as a checkpoint records them.

use dribble_policy::{mlp, ActorSpec, Normalizer};
use tch::nn::{self, Module};
use tch::Tensor;

/// Shapes of the networks (recorded in every checkpoint, checked on resume).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelSpec {
    /// Actor observation size.
    pub obs_dim: i64,
    /// Critic observation size.
    pub critic_obs_dim: i64,
    /// Action size.
    pub act_dim: i64,
    /// Actor hidden layer widths (paper: 512, 256, 128).
    pub actor_hidden: Vec<i64>,
    /// Critic hidden layer widths (paper: 768, 256, 128).
    pub critic_hidden: Vec<i64>,
    /// Initial log standard deviation of the action distribution.
    pub init_log_std: f64,
}

impl ModelSpec {
    /// The networks a training config asks for (sizes from the configured task).
    #[must_use]
    pub fn for_config(cfg: &dribble_task::config::TrainConfig) -> Self {
        let t = cfg.task_spec();
        Self {
            obs_dim: t.obs as i64,
            critic_obs_dim: t.critic_obs as i64,
            act_dim: t.act as i64,
            actor_hidden: cfg.model.actor_hidden.clone(),
            critic_hidden: cfg.model.critic_hidden.clone(),
            init_log_std: cfg.model.init_log_std,
        }
    }

    /// The actor's part (`ActorSpec::for_config` gives the same for a config).
    #[must_use]
    pub fn actor(&self) -> ActorSpec {
        ActorSpec { obs_dim: self.obs_dim, act_dim: self.act_dim, hidden: self.actor_hidden.clone(), init_log_std: self.init_log_std }
    }
}

/// The critic: normaliser → MLP → value, on the critic observation.
#[derive(Debug)]
pub struct Critic {
    /// Critic observation normaliser.
    pub obs_norm: Normalizer,
    net: nn::Sequential,
}

impl Critic {
    /// Builds the critic under `p`.
    pub fn new(p: nn::Path<'_>, spec: &ModelSpec) -> Self {
        let obs_norm = Normalizer::new(&p / "obs_norm", spec.critic_obs_dim);
        let net = mlp(&p / "net", spec.critic_obs_dim, &spec.critic_hidden, 1, 1.0);
        Self { obs_norm, net }
    }

    /// Values `[n]` for raw critic observations `[n, critic_obs_dim]`.
    pub fn value(&self, critic_obs: &Tensor) -> Tensor {
        self.net.forward(&self.obs_norm.apply(critic_obs)).squeeze_dim(-1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_workers_actor_is_the_learners_actor() {
        let mut cfg = dribble_task::config::TrainConfig::default();
        cfg.set("env.kind=\"t1-stand\"").expect("set");
        assert_eq!(ActorSpec::for_config(&cfg), ModelSpec::for_config(&cfg).actor());
        assert_eq!(ModelSpec::for_config(&cfg).obs_dim, dribble_task::spec::T1_STAND.obs as i64);
    }
}
