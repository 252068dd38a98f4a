//! The PPO learner: the critic beside the policy crate's actor, the PPO update, checkpoints,
//! metrics, the disk writer and the learner process's runner.

pub mod checkpoint;
pub mod metrics;
pub mod model;
pub mod ppo;
pub mod tensorboard;
pub mod train;
pub mod writer;
