//! Bad input, fuzzed (issue 47): the robot interface's messages as another process could write
//! them — random bits, and healthy messages with fields set to random values near and past
//! their bounds — through deploy's checks (`deploy/src/checks.rs`) and, when accepted, through
//! the controller driving the default dribbling policy. No case may panic; no accepted message
//! may make deploy send a non-finite target or one outside the joint limits. Seeded;
//! `DRIBBLE_FUZZ_CASES` cases per target (default 200; `scripts/fuzz.sh` runs a long campaign).

use std::path::{Path, PathBuf};

use dribble_core::rng::SplitMix;
use dribble_core::robot_io::{BallDetection, OperatorCommand, RobotMessage, RobotState, DETECTION_PIXEL, DETECTION_POSITION};
use dribble_core::robot_model::RobotModel;
use dribble_deploy::checks::{check_command, check_detection, check_state};
use dribble_deploy::controller::{resolve_checkpoint, Controller, ControllerConfig, Mode, Policy};

const NOW: u64 = 50_000_000_000;

fn cases() -> usize {
    std::env::var("DRIBBLE_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn controller() -> Controller {
    let files = resolve_checkpoint(&repo().join("models/dribble-stage2-pitch-long")).expect("checkpoint");
    let robot = RobotModel::load(&repo().join("assets/t1/robot.toml")).expect("robot");
    let policy = Policy::load(&files, files.read_config().expect("config"), &robot).expect("policy");
    let kd = robot.kd.clone();
    Controller::new(policy, robot, ControllerConfig { ramp_s: 0.0, damping_kd: kd, min_confidence: 0.3 }).expect("controller")
}

fn healthy(m: &RobotModel) -> RobotState {
    let mut s = RobotState::zeroed();
    s.n_joints = m.joints.len() as u32;
    s.q[..m.joints.len()].copy_from_slice(&m.default_pose);
    s.imu_quat_xyzw = [0.0, 0.0, 0.0, 1.0];
    s.imu_acc = [0.0, 0.0, 9.81];
    s.header.stamp_ns = NOW;
    s
}

/// A float drawn near and past a bound `b`: anywhere in ±1.5 b, or a hostile value.
fn near(rng: &mut SplitMix, b: f32) -> f32 {
    match rng.below(8) {
        0 => [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX, f32::MIN_POSITIVE, -0.0][rng.below(6)],
        _ => rng.uniform(-1.5 * b, 1.5 * b),
    }
}

/// The message's bytes overwritten with random bits (all bit patterns are valid values).
fn random_bits<M: RobotMessage>(rng: &mut SplitMix) -> M {
    let mut m = M::zeroed();
    // SAFETY: the robot messages are #[repr(C)] structs of integers and floats without padding
    // (asserted in core): every bit pattern is a valid value.
    let bytes = unsafe { std::slice::from_raw_parts_mut((&mut m as *mut M).cast::<u8>(), std::mem::size_of::<M>()) };
    bytes.iter_mut().for_each(|b| *b = rng.next_u64() as u8);
    m
}

fn assert_safe(c: &Controller, t: &dribble_core::robot_io::JointTargets, what: &str) {
    let m = c.model();
    for k in 0..m.joints.len() {
        let [lo, hi] = m.limits[k];
        assert!(t.q[k].is_finite() && t.q[k] >= lo && t.q[k] <= hi, "{what}: target {k} = {} (limits {lo}..{hi})", t.q[k]);
        assert!(t.kp[k].is_finite() && t.kd[k].is_finite() && t.kp[k] >= 0.0 && t.kd[k] >= 0.0, "{what}: gains {k}");
    }
}

#[test]
fn robot_states_fuzzed_are_refused_or_driven_safely() {
    let mut c = controller();
    let model = c.model().clone();
    let n = model.joints.len();
    let base = healthy(&model);
    c.start_ramp(&base);
    let _ = c.step(&base, [0.5, 0.0]);
    assert_eq!(c.mode(), Mode::Policy);
    let mut rng = SplitMix::new(0x5eed_004b);
    let (mut accepted, mut refused) = (0usize, std::collections::BTreeMap::<String, usize>::new());
    for i in 0..cases() {
        let s = if rng.below(4) == 0 {
            random_bits::<RobotState>(&mut rng)
        } else {
            let mut s = base;
            for _ in 0..1 + rng.below(4) {
                match rng.below(6) {
                    0 => {
                        let k = rng.below(n);
                        let [lo, hi] = model.limits[k];
                        s.q[k] = if rng.below(2) == 0 { lo } else { hi } + near(&mut rng, 0.4);
                    }
                    1 => s.dq[rng.below(n)] = near(&mut rng, 100.0),
                    2 => s.imu_gyro[rng.below(3)] = near(&mut rng, 100.0),
                    3 => s.imu_quat_xyzw = std::array::from_fn(|_| near(&mut rng, 1.0)),
                    4 => s.tau[rng.below(n)] = near(&mut rng, 2000.0),
                    _ => s.header.stamp_ns = NOW.wrapping_add(rng.next_u64() % 3_000_000_000),
                }
            }
            s
        };
        match check_state(&model, &s, NOW) {
            Ok(()) => {
                accepted += 1;
                let cmd = [rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5)];
                let t = c.step(&s, cmd);
                assert_safe(&c, &t, &format!("case {i}, accepted state {s:?}"));
            }
            Err(r) => *refused.entry(format!("{r:?}")).or_default() += 1,
        }
    }
    assert_eq!(c.counters.targets_non_finite, 0, "an accepted state made the policy's targets non-finite");
    println!(
        "fuzz robot states: {} cases (seed 0x5eed004b), {accepted} accepted and driven safely, refused {refused:?}, 0 panics",
        cases()
    );
    assert!(accepted > 0 && refused.len() >= 3, "{accepted} accepted, {refused:?}");
}

#[test]
fn detections_and_commands_fuzzed_are_refused_or_taken_safely() {
    let mut c = controller();
    let model = c.model().clone();
    let s = healthy(&model);
    c.start_ramp(&s);
    let _ = c.step(&s, [0.5, 0.0]);
    let mut rng = SplitMix::new(0x5eed_004c);
    let (mut taken, mut refused) = (0usize, 0usize);
    for i in 0..cases() {
        let d = if rng.below(4) == 0 {
            random_bits::<BallDetection>(&mut rng)
        } else {
            let mut d = BallDetection::zeroed();
            d.kind = [0, DETECTION_PIXEL, DETECTION_POSITION, 7][rng.below(4)];
            d.confidence = near(&mut rng, 1.0);
            d.position = [near(&mut rng, 5.0), near(&mut rng, 5.0), near(&mut rng, 100.0)];
            d.pixel = [near(&mut rng, 1280.0), near(&mut rng, 720.0), near(&mut rng, 1280.0)];
            d.capture_ns = NOW;
            d
        };
        if check_detection(&d, NOW).is_ok() {
            taken += 1;
            c.detection(&d, &s);
            let t = c.step(&s, [1.0, 0.0]);
            assert_safe(&c, &t, &format!("case {i}, accepted detection {d:?}"));
            let p = c.perception().position();
            assert!(p.x.is_finite() && p.y.is_finite(), "case {i}: the perceived ball went non-finite: {d:?}");
        } else {
            refused += 1;
        }
        let cmd = random_bits::<OperatorCommand>(&mut rng);
        if check_command(&cmd).is_ok() {
            let t = c.step(&s, [cmd.vx, cmd.vy]);
            assert_safe(&c, &t, &format!("case {i}, accepted command {cmd:?}"));
        }
    }
    println!("fuzz detections: {} cases (seed 0x5eed004c), {taken} taken and driven safely, {refused} refused, 0 panics", cases());
    assert!(taken > 0 && refused > 0);
}
