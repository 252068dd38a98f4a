//! The checks on every message deploy reads from another process: a robot state, a camera
//! frame's detection or an operator command that is not finite, out of its plausible range,
//! for another joint count or stamped in the future is refused — never acted on — and counted by
//! kind (`summary.toml`). A refused state is a state that did not come: the stale rule damps.
//!
//! The bounds are far outside what a working robot reports (a joint 20° past its limit, 100
//! rad/s) and inside what garbage looks like (NaN, 1e30, a zero quaternion), so a healthy
//! robot's states are never refused. `robot-faults` injects every kind; its test runs deploy
//! against it.

use dribble_core::robot_io::{BallDetection, OperatorCommand, RobotState, DETECTION_NONE, DETECTION_PIXEL, DETECTION_POSITION};
use dribble_core::robot_model::RobotModel;

/// A joint may read this far outside its `[low, high]` range, rad (20°: encoder offset, a fall).
pub const JOINT_MARGIN_RAD: f32 = 0.35;
/// Largest plausible joint speed, rad/s.
pub const MAX_JOINT_VEL: f32 = 100.0;
/// Largest plausible joint torque, N·m.
pub const MAX_JOINT_TORQUE: f32 = 2000.0;
/// Largest plausible trunk rate, rad/s (the IMU's 2000 °/s range is 35).
pub const MAX_GYRO: f32 = 100.0;
/// The IMU quaternion's norm must lie within this of 1.
pub const QUAT_NORM_TOLERANCE: f32 = 0.1;
/// A stamp at most this far ahead of deploy's clock, ns (both sides read `CLOCK_MONOTONIC`).
pub const MAX_STAMP_AHEAD_NS: u64 = 1_000_000_000;
/// A detection's position at most this far from the camera, m, and in front of it.
pub const MAX_DETECTION_RANGE_M: f32 = 100.0;
/// A detection's pixel centre inside the image widened by its own size each way, radius
/// positive and under the image's width (the D455 colour image is 1280 × 720).
pub const IMAGE_PX: [f32; 2] = [1280.0, 720.0];
/// Largest operator command speed, m/s (the policies are trained below 1.5).
pub const MAX_COMMAND_M_S: f32 = 5.0;

/// Why a message was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// A NaN or an infinity in a field.
    NonFinite,
    /// A finite value outside its plausible range (or an unknown detection kind).
    OutOfRange,
    /// A state for another number of joints than the robot config's.
    Joints,
    /// Stamped more than [`MAX_STAMP_AHEAD_NS`] in the future.
    Stamp,
}

/// Refusals by kind, per message type (`summary.toml`).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Refused {
    /// A NaN or an infinity.
    pub non_finite: u64,
    /// Out of range.
    pub out_of_range: u64,
    /// Another joint count.
    pub joints: u64,
    /// Stamped in the future.
    pub stamp: u64,
}

impl Refused {
    /// Counts `r`.
    pub fn count(&mut self, r: Refusal) {
        match r {
            Refusal::NonFinite => self.non_finite += 1,
            Refusal::OutOfRange => self.out_of_range += 1,
            Refusal::Joints => self.joints += 1,
            Refusal::Stamp => self.stamp += 1,
        }
    }

    /// The count of kind `r`.
    #[must_use]
    pub fn of(&self, r: Refusal) -> u64 {
        match r {
            Refusal::NonFinite => self.non_finite,
            Refusal::OutOfRange => self.out_of_range,
            Refusal::Joints => self.joints,
            Refusal::Stamp => self.stamp,
        }
    }

    /// All kinds together.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.non_finite + self.out_of_range + self.joints + self.stamp
    }
}

fn finite(xs: &[f32]) -> Result<(), Refusal> {
    if xs.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Refusal::NonFinite)
    }
}

fn within(xs: &[f32], bound: f32) -> Result<(), Refusal> {
    if xs.iter().all(|x| x.abs() <= bound) {
        Ok(())
    } else {
        Err(Refusal::OutOfRange)
    }
}

fn stamp(stamp_ns: u64, now_ns: u64) -> Result<(), Refusal> {
    if stamp_ns > now_ns.saturating_add(MAX_STAMP_AHEAD_NS) {
        Err(Refusal::Stamp)
    } else {
        Ok(())
    }
}

/// A state deploy may act on: `model`'s joint count, every field finite, joints within
/// [`JOINT_MARGIN_RAD`] of their limits, speeds, torques and rates plausible, a unit quaternion,
/// stamped no later than [`MAX_STAMP_AHEAD_NS`] after `now_ns`. (The accelerometer, which no
/// policy reads, is checked for finiteness only: a simulated impact spikes it.)
pub fn check_state(model: &RobotModel, s: &RobotState, now_ns: u64) -> Result<(), Refusal> {
    let n = model.joints.len();
    if s.n_joints as usize != n {
        return Err(Refusal::Joints);
    }
    for xs in [&s.q[..n], &s.dq[..n], &s.tau[..n], &s.imu_quat_xyzw[..], &s.imu_gyro[..], &s.imu_acc[..]] {
        finite(xs)?;
    }
    for (q, [lo, hi]) in s.q[..n].iter().zip(&model.limits) {
        if *q < lo - JOINT_MARGIN_RAD || *q > hi + JOINT_MARGIN_RAD {
            return Err(Refusal::OutOfRange);
        }
    }
    within(&s.dq[..n], MAX_JOINT_VEL)?;
    within(&s.tau[..n], MAX_JOINT_TORQUE)?;
    within(&s.imu_gyro, MAX_GYRO)?;
    let norm = s.imu_quat_xyzw.iter().map(|x| x * x).sum::<f32>().sqrt();
    if (norm - 1.0).abs() > QUAT_NORM_TOLERANCE {
        return Err(Refusal::OutOfRange);
    }
    stamp(s.header.stamp_ns, now_ns)
}

/// A detection deploy may take: a known kind; for a found ball, a finite confidence in [0, 1]
/// and a finite position in front of the camera within [`MAX_DETECTION_RANGE_M`] (or a pixel
/// centre near the image and a positive radius under its width); stamped (published and
/// captured) no later than [`MAX_STAMP_AHEAD_NS`] after `now_ns`.
pub fn check_detection(d: &BallDetection, now_ns: u64) -> Result<(), Refusal> {
    stamp(d.header.stamp_ns, now_ns)?;
    stamp(d.capture_ns, now_ns)?;
    match d.kind {
        DETECTION_NONE => return Ok(()),
        DETECTION_POSITION | DETECTION_PIXEL => {}
        _ => return Err(Refusal::OutOfRange),
    }
    finite(&[d.confidence])?;
    if !(0.0..=1.0).contains(&d.confidence) {
        return Err(Refusal::OutOfRange);
    }
    if d.kind == DETECTION_POSITION {
        finite(&d.position)?;
        let r = d.position.iter().map(|x| x * x).sum::<f32>().sqrt();
        if d.position[2] <= 0.0 || r > MAX_DETECTION_RANGE_M {
            return Err(Refusal::OutOfRange);
        }
    } else {
        finite(&d.pixel)?;
        let [u, v, radius] = d.pixel;
        let [w, h] = IMAGE_PX;
        if !(-w..=2.0 * w).contains(&u) || !(-h..=2.0 * h).contains(&v) || radius <= 0.0 || radius > w {
            return Err(Refusal::OutOfRange);
        }
    }
    Ok(())
}

/// An operator command deploy may follow: finite, at most [`MAX_COMMAND_M_S`].
pub fn check_command(c: &OperatorCommand) -> Result<(), Refusal> {
    finite(&[c.vx, c.vy])?;
    if c.vx.hypot(c.vy) > MAX_COMMAND_M_S {
        return Err(Refusal::OutOfRange);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dribble_core::robot_io::RobotMessage;

    fn model() -> RobotModel {
        RobotModel::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml")).expect("robot")
    }

    fn standing(m: &RobotModel) -> RobotState {
        let mut s = RobotState::zeroed();
        s.n_joints = m.joints.len() as u32;
        s.q[..m.joints.len()].copy_from_slice(&m.default_pose);
        s.imu_quat_xyzw = [0.0, 0.0, 0.0, 1.0];
        s.imu_acc = [0.0, 0.0, 9.81];
        s.header.stamp_ns = 5_000_000_000;
        s
    }

    const NOW: u64 = 5_000_000_000;

    #[test]
    fn a_healthy_state_passes_and_each_fault_is_refused_by_kind() {
        let m = model();
        let ok = standing(&m);
        assert_eq!(check_state(&m, &ok, NOW), Ok(()));
        let with = |f: &dyn Fn(&mut RobotState)| {
            let mut s = ok;
            f(&mut s);
            check_state(&m, &s, NOW)
        };
        assert_eq!(with(&|s| s.q[3] = f32::NAN), Err(Refusal::NonFinite));
        assert_eq!(with(&|s| s.dq[13] = f32::INFINITY), Err(Refusal::NonFinite));
        assert_eq!(with(&|s| s.imu_acc[2] = f32::NEG_INFINITY), Err(Refusal::NonFinite));
        assert_eq!(with(&|s| s.imu_quat_xyzw = [0.0; 4]), Err(Refusal::OutOfRange));
        assert_eq!(with(&|s| s.dq[0] = 1e4), Err(Refusal::OutOfRange));
        assert_eq!(with(&|s| s.imu_gyro[1] = -1e30), Err(Refusal::OutOfRange));
        assert_eq!(with(&|s| s.tau[2] = 1e6), Err(Refusal::OutOfRange));
        assert_eq!(with(&|s| s.n_joints = 12), Err(Refusal::Joints));
        assert_eq!(with(&|s| s.header.stamp_ns = NOW + 2 * MAX_STAMP_AHEAD_NS), Err(Refusal::Stamp));
        // A joint past its limit: inside the margin taken, beyond it refused; an IMU spike in
        // the accelerometer (a simulated impact) taken.
        let [_, hi] = m.limits[1];
        assert_eq!(with(&|s| s.q[1] = hi + 0.5 * JOINT_MARGIN_RAD), Ok(()));
        assert_eq!(with(&|s| s.q[1] = hi + 1.5 * JOINT_MARGIN_RAD), Err(Refusal::OutOfRange));
        assert_eq!(with(&|s| s.imu_acc[0] = 1e5), Ok(()));
        // An older stamp is not this check's business (the slot rule drops it).
        assert_eq!(with(&|s| s.header.stamp_ns = 0), Ok(()));
    }

    #[test]
    fn detections_and_commands_are_refused_by_kind() {
        let mut d = BallDetection::zeroed();
        d.kind = DETECTION_POSITION;
        d.confidence = 0.9;
        d.position = [0.1, 0.3, 2.0];
        assert_eq!(check_detection(&d, NOW), Ok(()));
        let with = |f: &dyn Fn(&mut BallDetection)| {
            let mut x = d;
            f(&mut x);
            check_detection(&x, NOW)
        };
        assert_eq!(with(&|x| x.position[0] = f32::NAN), Err(Refusal::NonFinite));
        assert_eq!(with(&|x| x.confidence = f32::INFINITY), Err(Refusal::NonFinite));
        assert_eq!(with(&|x| x.position[2] = -1.0), Err(Refusal::OutOfRange));
        assert_eq!(with(&|x| x.position[2] = 1e6), Err(Refusal::OutOfRange));
        assert_eq!(with(&|x| x.confidence = 7.0), Err(Refusal::OutOfRange));
        assert_eq!(with(&|x| x.kind = 9), Err(Refusal::OutOfRange));
        assert_eq!(with(&|x| x.capture_ns = u64::MAX), Err(Refusal::Stamp));
        // No ball: the fields are not read.
        assert_eq!(with(&|x| (x.kind, x.position[0]) = (DETECTION_NONE, f32::NAN)), Ok(()));
        let pixel = |p: [f32; 3]| with(&|x| (x.kind, x.pixel) = (DETECTION_PIXEL, p));
        assert_eq!(pixel([640.0, 360.0, 20.0]), Ok(()));
        assert_eq!(pixel([640.0, 360.0, -3.0]), Err(Refusal::OutOfRange));
        assert_eq!(pixel([1e9, 360.0, 20.0]), Err(Refusal::OutOfRange));
        assert_eq!(pixel([640.0, f32::NAN, 20.0]), Err(Refusal::NonFinite));

        let mut c = OperatorCommand::zeroed();
        c.vx = 1.0;
        assert_eq!(check_command(&c), Ok(()));
        c.vy = f32::NAN;
        assert_eq!(check_command(&c), Err(Refusal::NonFinite));
        c.vy = 20.0;
        assert_eq!(check_command(&c), Err(Refusal::OutOfRange));
    }

    #[test]
    fn refusals_are_counted_by_kind() {
        let mut r = Refused::default();
        for k in [Refusal::NonFinite, Refusal::NonFinite, Refusal::Joints, Refusal::Stamp, Refusal::OutOfRange] {
            r.count(k);
        }
        assert_eq!(r, Refused { non_finite: 2, out_of_range: 1, joints: 1, stamp: 1 });
        assert_eq!((r.of(Refusal::NonFinite), r.of(Refusal::Stamp)), (2, 1));
        assert_eq!(r.total(), 5);
    }
}
