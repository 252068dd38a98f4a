//! Simulation workers: vectorised environments behind one interface (`env`), and the worker
//! process that steps them with batched actor inference and streams rollout chunks (`worker`).

pub mod ball;
pub mod env;
pub mod pendulum;
pub mod randomization;
pub mod render;
pub mod robot;
pub mod t1;
pub mod t1_stand;
pub mod worker;
