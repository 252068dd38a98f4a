//! Deploy's observation builder against the training env's, step by step on the same robot:
//! the env's state goes into a `RobotState` (what a robot would send), the controller builds its
//! observation and acts, and the env steps with the controller's action. Every observation
//! entry and every target must agree with training's.

use std::path::{Path, PathBuf};

use dribble_core::camera::isometry;
use dribble_core::robot_io::{BallDetection, RobotMessage, RobotState, DETECTION_NONE, DETECTION_POSITION};
use dribble_core::robot_model::RobotModel;
use dribble_deploy::controller::{resolve_checkpoint, Controller, ControllerConfig, Mode, Policy};
use dribble_sim_worker::env::{StepBuffers, VecEnv};
use dribble_sim_worker::t1::SceneState;
use dribble_sim_worker::t1_stand::PolicyStep;
use dribble_task::dribble::frames::rotate_inv;
use dribble_task::dribble::observation::ball_pixel;
use nalgebra::Point3;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn robot_state(s: &SceneState, seq: u64) -> RobotState {
    let mut m = RobotState::zeroed();
    let n = s.q.len();
    m.header.seq = seq;
    m.n_joints = n as u32;
    m.q[..n].copy_from_slice(&s.q);
    m.dq[..n].copy_from_slice(&s.qd);
    m.imu_quat_xyzw = s.base_orientation;
    m.imu_gyro = rotate_inv(s.base_orientation, s.base_angvel);
    m
}

fn controller(model_dir: &str) -> (Controller, dribble_task::config::TrainConfig) {
    controller_with(model_dir, |_| {})
}

/// The controller of `model_dir`'s policy with `change` applied to its task settings.
fn controller_with(
    model_dir: &str,
    change: impl FnOnce(&mut dribble_task::dribble::DribbleConfig),
) -> (Controller, dribble_task::config::TrainConfig) {
    let files = resolve_checkpoint(&repo().join(model_dir)).expect("checkpoint");
    let model = RobotModel::load(&repo().join("assets/t1/robot.toml")).expect("model");
    let mut policy = Policy::load(&files, files.read_config().expect("config"), &model).expect("policy");
    change(&mut policy.dribble);
    let cfg = policy.cfg.clone();
    let kd = model.kd.clone();
    (Controller::new(policy, model, ControllerConfig { ramp_s: 0.0, damping_kd: kd, min_confidence: 0.3 }).expect("controller"), cfg)
}

fn assert_close(what: &str, step: usize, a: &[f32], b: &[f32]) {
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 2e-4 * (1.0 + y.abs()),
            "step {step}: {what}[{k}] deploy {x} vs training {y}\n deploy {a:?}\n training {b:?}"
        );
    }
}

/// Runs `steps` steps of `env` driven by `ctl`, comparing observations and targets.
fn lockstep<E: VecEnv>(
    env: &mut E,
    ctl: &mut Controller,
    states: impl Fn(&E) -> SceneState,
    detect: impl Fn(&SceneState) -> Option<BallDetection>,
    command: impl Fn(&E) -> [f32; 2],
    steps: usize,
) -> usize {
    let spec = env.spec();
    let mut b = StepBuffers::new(&spec.layout(1, 1));
    env.reset_all(5);
    // Hand-over: one ramp step (ramp_s 0), then the policy.
    let s0 = states(env);
    ctl.start_ramp(&robot_state(&s0, 0));
    let _ = ctl.step(&robot_state(&s0, 0), [0.0; 2]);
    assert_eq!(ctl.mode(), Mode::Policy);
    let limits = ctl.model().limits.clone();
    for step in 0..steps {
        let s = states(env);
        let state = robot_state(&s, step as u64 + 1);
        if let Some(d) = detect(&s) {
            ctl.detection(&d, &state);
        }
        env.observe(&mut b.slices());
        let targets = ctl.step(&state, command(env));
        assert_close("observation", step, ctl.last_obs(), &b.obs);
        b.action.copy_from_slice(ctl.last_action());
        env.step(&mut b.slices());
        let after = states(env);
        if b.terminated[0] > 0.5 || b.truncated[0] > 0.5 {
            return step + 1;
        }
        // Targets the limits did not clamp are training's exactly.
        let n = limits.len();
        let unclamped: Vec<usize> = (0..n).filter(|&k| targets.q[k] > limits[k][0] && targets.q[k] < limits[k][1]).collect();
        let ours: Vec<f32> = unclamped.iter().map(|&k| targets.q[k]).collect();
        let theirs: Vec<f32> = unclamped.iter().map(|&k| after.targets[k]).collect();
        assert_close("target", step, &ours, &theirs);
    }
    steps
}

#[test]
fn deploy_observes_and_acts_as_the_stand_task_trained() {
    let (mut ctl, cfg) = controller("models/t1-stand");
    let step = PolicyStep::of(&cfg.env);
    let mut env = dribble_sim_worker::t1_stand::T1Stand::new(&repo().join("assets/t1/robot.toml"), step, 1, 5, None).expect("env");
    let compared = lockstep(&mut env, &mut ctl, |e| e.scenes().state(0), |_| None, |_| [0.0; 2], 60);
    assert!(compared >= 30, "only {compared} steps before the episode ended");
}

#[test]
fn deploy_observes_and_acts_as_the_dribble_task_trained() {
    dribble_lockstep(0.4);
}

#[test]
fn deploy_moves_the_head_by_the_task_s_head_action_scale_as_training_does() {
    // Stage 2's head scale (1.0 rad per unit action, the legs' 0.4): every head target agrees.
    dribble_lockstep(1.0);
}

fn dribble_lockstep(head_action_scale: f32) {
    let (mut ctl, cfg) = controller_with("models/dribble-stage1", |d| d.head_action_scale = head_action_scale);
    let step = PolicyStep::of(&cfg.env);
    // A perception the robot side reproduces exactly: a frame every policy step, no latency,
    // no noise (the robot side's own latency and noise are its settings, not the builder's).
    let mut d = cfg.env.dribble.clone();
    d.head_action_scale = head_action_scale;
    d.perception_rate_hz = 50.0;
    d.perception_latency_s = 0.0;
    d.perception_noise_m = 0.0;
    let camera = d.camera();
    let mut env = dribble_sim_worker::dribble::Dribble::new(&repo().join("assets/t1/robot.toml"), step, 1, 5, None, &d).expect("env");
    let detect = |s: &SceneState| {
        let mut m = BallDetection::zeroed();
        m.confidence = 1.0;
        let [x, y, z] = s.ball_position.map(f64::from);
        if ball_pixel(&camera, s.camera_position, s.camera_orientation, s.ball_position).is_some() {
            let p = camera.to_optical(&isometry(s.camera_position, s.camera_orientation), &Point3::new(x, y, z));
            m.kind = DETECTION_POSITION;
            m.position = [p.x as f32, p.y as f32, p.z as f32];
        } else {
            m.kind = DETECTION_NONE;
        }
        Some(m)
    };
    // The operator's command is the env's own (world frame; both turn it into the heading frame).
    let compared = lockstep(&mut env, &mut ctl, |e| e.scenes().state(0), detect, |e| e.command(0), 80);
    assert!(compared >= 30, "only {compared} steps before the episode ended");
}
