//! The paper's evaluations in simulation (§IV-A, §IV-B) and the walking stage's walk test,
//! simulator-free: each protocol's setup (the ball's start, the turn circle, the targets, the
//! obstacle, the walk directions), its scripted operator (the paper's human with a joystick),
//! the judging of a trial's recording and the report tables. `sim-worker/src/protocols.rs`
//! runs the trials in rapier (`dribble-eval --protocol …`); the line fits and outcome rules on
//! ball tracks are [`crate::evaluation`].

use crate::evaluation::TrackPoint;

pub mod target;
pub mod turn;
pub mod walk;

/// The ball's start, m ahead of the robot.
pub const BALL_START: [f32; 2] = [0.5, 0.0];

/// Policy period, s: a recording has a sample per policy step.
pub const DT: f64 = crate::config::POLICY_PERIOD_S;

/// One trial's recording, a sample per policy step while it ran.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The ball (xy, m; t in s from the start).
    pub ball: Vec<TrackPoint>,
    /// The robot's base (xy, m).
    pub robot: Vec<[f64; 2]>,
    /// The robot's base yaw, rad (world frame, wrapped).
    pub robot_yaw: Vec<f64>,
    /// The command, m/s.
    pub command: Vec<[f64; 2]>,
    /// The ball's velocity, m/s.
    pub ball_velocity: Vec<[f64; 2]>,
    /// The robot fell (the trial ended there).
    pub fell: bool,
}

/// A command of `speed` toward `to` from `from`.
#[must_use]
pub fn toward(from: [f32; 2], to: [f32; 2], speed: f32) -> [f32; 2] {
    let d = [to[0] - from[0], to[1] - from[1]];
    let n = d[0].hypot(d[1]).max(1e-6);
    [speed * d[0] / n, speed * d[1] / n]
}

/// The xy part of a position.
#[must_use]
pub fn xy(p: [f32; 3]) -> [f32; 2] {
    [p[0], p[1]]
}
