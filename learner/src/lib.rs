//! The PPO learner: networks (one policy definition shared with the workers and deploy), the
//! PPO update, checkpoints and metrics.

pub mod model;
