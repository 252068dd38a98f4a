//! The robot-side controller (`deploy`): the trained policy at its 50 Hz rate over the robot
//! interface of `dribble_core::robot_io`, with the observation builder of training, a ramp to
//! the default pose, damping on stale state / E-stop / Ctrl-C, and a per-cycle log.
//!
//! - [`controller`]: the decisions (policy, observation, modes, clamps), no I/O;
//! - [`checks`]: what deploy refuses to read (non-finite, implausible, future-stamped messages);
//! - [`faults`]: the faults `robot-faults` injects between a robot side and deploy;
//! - [`run`]: the loop over the transport, timing and the log;
//! - [`operator`]: the operator's command source (keyboard or a scripted file);
//! - [`gamepad`]: the operator's gamepad mapping (`operator --gamepad`);
//! - [`plots`]: the PNGs of a deploy run.

pub mod checks;
pub mod controller;
pub mod faults;
pub mod gamepad;
pub mod operator;
pub mod plots;
pub mod run;
