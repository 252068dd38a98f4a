//! The task table: every training task, with what the rest of the system must know of it — its
//! observation, critic-observation and action sizes and its reward-term names. They decide the
//! rollout chunk's layout, which the learner and the workers must agree on without the learner
//! linking the simulator, so they live here; the env of each task (in `sim-worker/src/`) takes
//! its sizes from its entry, and `sim-worker/src/worker.rs::make_env` has one arm per variant.
//!
//! Adding a task: a variant of [`TaskKind`] and its [`TaskSpec`] below; the compiler then asks
//! for the env's arm in `make_env`.

use serde::{Deserialize, Serialize};

/// Which task a run trains (`env.kind` in the config).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// Gymnasium's Pendulum-v1 dynamics (`sim-worker/src/pendulum.rs`): the pipeline check.
    #[default]
    Pendulum,
    /// Keep the Booster T1 upright under randomization and pushes (`sim-worker/src/t1_stand.rs`).
    T1Stand,
}

/// What a task exposes to the learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskSpec {
    /// The config name (`env.kind`).
    pub name: &'static str,
    /// Actor observation width.
    pub obs: usize,
    /// Critic observation width.
    pub critic_obs: usize,
    /// Action width.
    pub act: usize,
    /// Names of the reward terms the task reports (logged as `rewards/<name>`).
    pub reward_terms: &'static [&'static str],
    /// True when the task simulates a robot from `env.robot`.
    pub uses_robot: bool,
}

/// Pendulum-v1: observation (cos θ, sin θ, θ̇), the same for the critic, one torque.
pub const PENDULUM: TaskSpec =
    TaskSpec { name: "pendulum", obs: 3, critic_obs: 3, act: 1, reward_terms: &["angle", "velocity", "torque"], uses_robot: false };

/// Joints of the T1 the stand task drives: 12 leg + 2 head.
const T1_JOINTS: usize = 14;

/// T1 stand: actor 6 + 3 × 14 (gravity, angular velocity, q, q̇, last action); the critic adds
/// 8 privileged values (base velocity, height, foot contacts and forces).
pub const T1_STAND: TaskSpec = TaskSpec {
    name: "t1-stand",
    obs: 6 + 3 * T1_JOINTS,
    critic_obs: 6 + 3 * T1_JOINTS + 8,
    act: T1_JOINTS,
    reward_terms: &["alive", "upright", "height", "joint_velocity", "action_rate", "torque"],
    uses_robot: true,
};

impl TaskSpec {
    /// The chunk layout of `n_steps` steps of `n_envs` envs of this task.
    #[must_use]
    pub const fn layout(&self, n_steps: usize, n_envs: usize) -> crate::rollout::RolloutLayout {
        crate::rollout::RolloutLayout {
            n_steps,
            n_envs,
            obs_dim: self.obs,
            critic_obs_dim: self.critic_obs,
            act_dim: self.act,
            n_reward_terms: self.reward_terms.len(),
        }
    }
}

impl TaskKind {
    /// The task's sizes and reward terms.
    #[must_use]
    pub const fn spec(self) -> TaskSpec {
        match self {
            TaskKind::Pendulum => PENDULUM,
            TaskKind::T1Stand => T1_STAND,
        }
    }
}

impl std::fmt::Display for TaskKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.spec().name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_names_are_the_serde_names() {
        for k in [TaskKind::Pendulum, TaskKind::T1Stand] {
            let text = toml::to_string(&std::collections::BTreeMap::from([("k", k)])).expect("toml");
            assert_eq!(text.trim(), format!("k = \"{}\"", k.spec().name));
        }
    }
}
