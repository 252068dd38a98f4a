//! The paper's dribbling task (and the smaller tasks beside it) as the rest of the system sees
//! it, simulator-free: the training config ([`config`]), the task table and observation layouts
//! ([`spec`]), the dribbling task's settings, gait clock, frames and actor observation
//! ([`dribble`]), the two-stage curriculum ([`curriculum`]), domain randomization's ranges
//! ([`randomization`]), the left–right mirror maps ([`mirror`]) and the evaluations' arithmetic on
//! ball tracks ([`evaluation`]). `sim-worker` steps it in rapier, `deploy` builds the same
//! observation on the robot, the learner sizes its networks from it. What crosses a process
//! boundary (wire, transport, robot messages, run files) is `dribble-core`.

pub mod config;
pub mod curriculum;
pub mod dribble;
pub mod evaluation;
pub mod mirror;
pub mod protocols;
pub mod randomization;
pub mod spec;

pub use spec::{TaskKind, TaskSpec};
