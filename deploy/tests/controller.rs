//! The controller's modes and safety rules on constructed states (no transport).

use std::path::{Path, PathBuf};

use dribble_core::robot_io::{BallDetection, RobotMessage, RobotState, DETECTION_POSITION, MODE_DAMPING, MODE_POLICY, MODE_RAMP};
use dribble_core::robot_model::RobotModel;
use dribble_deploy::controller::{resolve_checkpoint, Controller, ControllerConfig, Mode, Policy};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn controller(model: &str, ramp_s: f64) -> Controller {
    let files = resolve_checkpoint(&repo().join(model)).expect("checkpoint");
    let robot = RobotModel::load(&repo().join("assets/t1/robot.toml")).expect("robot");
    let policy = Policy::load(&files, files.read_config().expect("config"), &robot).expect("policy");
    let kd = robot.kd.iter().map(|k| 2.0 * k).collect();
    Controller::new(policy, robot, ControllerConfig { ramp_s, damping_kd: kd, min_confidence: 0.3 }).expect("controller")
}

fn standing() -> RobotState {
    let m = RobotModel::load(&repo().join("assets/t1/robot.toml")).expect("robot");
    let mut s = RobotState::zeroed();
    s.n_joints = 14;
    s.q[..14].copy_from_slice(&m.default_pose);
    s.imu_quat_xyzw = [0.0, 0.0, 0.0, 1.0];
    s
}

#[test]
fn the_ramp_goes_smoothly_from_the_measured_pose_to_the_default_then_the_policy_drives() {
    let mut c = controller("models/t1-stand-clamped", 0.2);
    let default = c.model().default_pose.clone();
    let mut s = standing();
    s.q[5] = 1.2; // left knee bent far from its default 0.4
    c.start_ramp(&s);
    let mut knee = Vec::new();
    for _ in 0..10 {
        let t = c.step(&s, [0.0; 2]);
        assert_eq!(t.mode, MODE_RAMP);
        assert_eq!(&t.kp[..14], &c.model().kp[..]);
        knee.push(t.q[5]);
    }
    // 0.2 s = 10 periods: monotone from 1.2 to the default, ending exactly there.
    assert!(knee.windows(2).all(|w| w[1] <= w[0]), "{knee:?}");
    assert!((knee[9] - default[5]).abs() < 1e-6 && knee[0] < 1.2 && knee[0] > 1.1, "{knee:?}");
    assert_eq!(c.mode(), Mode::Policy);
    assert_eq!(c.step(&s, [0.0; 2]).mode, MODE_POLICY);
}

#[test]
fn damping_holds_the_measured_pose_with_no_stiffness() {
    let mut c = controller("models/t1-stand-clamped", 0.0);
    let mut s = standing();
    s.q[3] = 0.123;
    c.start_ramp(&s);
    c.damp();
    let t = c.step(&s, [0.0; 2]);
    assert_eq!(t.mode, MODE_DAMPING);
    assert!(t.kp[..14].iter().all(|k| *k == 0.0));
    assert_eq!(t.q[3], 0.123);
    assert_eq!(t.kd[2], 2.0 * c.model().kd[2]);
}

#[test]
fn targets_beyond_the_joint_limits_are_clamped_and_counted() {
    let mut c = controller("models/t1-stand-clamped", 1.0);
    let mut s = standing();
    // A head pitched far past its 1.22 rad limit: the ramp's first target starts out there.
    s.q[1] = 3.0;
    c.start_ramp(&s);
    let t = c.step(&s, [0.0; 2]);
    let [lo, hi] = c.model().limits[1];
    assert_eq!(hi, 1.22);
    assert!(t.q[1] >= lo && t.q[1] <= hi, "{}", t.q[1]);
    assert_eq!(c.counters.targets_clamped, 1);
}

#[test]
fn detections_flip_the_in_view_flag_and_weak_ones_do_not_count() {
    let mut c = controller("models/dribble-stage1", 0.0);
    let s = standing();
    let mut d = BallDetection::zeroed();
    d.kind = DETECTION_POSITION;
    d.confidence = 0.9;
    d.position = [0.0, 0.5, 2.0]; // 2 m ahead of the camera, a little below its axis
    c.detection(&d, &s);
    assert!(c.perception().in_view());
    let p = c.perception().position();
    assert!(p.x > 1.9 && p.x < 2.2 && p.y.abs() < 0.1, "the ball is ahead in the heading frame: {p:?}");
    d.confidence = 0.1;
    c.detection(&d, &s);
    assert!(!c.perception().in_view(), "a weak detection is no detection");
    assert_eq!(c.counters.low_confidence, 1);
    assert_eq!(c.perception().position(), p, "the position is held");
    d.confidence = 0.9;
    c.detection(&d, &s);
    c.camera_silent();
    assert!(!c.perception().in_view());
}
