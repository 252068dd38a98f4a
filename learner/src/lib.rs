//! The PPO learner: networks (one policy definition shared with the workers and deploy), the
//! PPO update, checkpoints, metrics and the learner process loop.

pub mod checkpoint;
pub mod metrics;
pub mod model;
pub mod ppo;
pub mod tensorboard;
pub mod train;
