//! The rapier robot side of the robot interface: our T1 scene stepped in wall-clock time, as
//! the robot would be, for `deploy` to drive (the MuJoCo twin is `scripts/robot_mujoco.py`).
//!
//! Every physics step runs at its absolute deadline with the PD law of the newest joint targets
//! (their kp/kd; kp 0 is damping). Every `decimation` steps the state is published and the
//! targets answering it are waited for up to `--wait-targets-ms` (then physics goes on with the
//! old ones, counted). The head camera's frames are captured at `--camera-rate`, delivered after
//! `--camera-latency` with noise, and dropped at `--dropout` (or inside `--blind`). Before the
//! first targets arrive the robot holds its default pose with the config's gains (the robot's
//! own standing controller before hand-over).

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use dribble_core::camera::{isometry, Camera, Intrinsics};
use dribble_core::robot_io::{
    monotonic_ns, BallDetection, JointTargets, RobotLink, RobotMessage, RobotState, DETECTION_NONE, DETECTION_POSITION,
};
use dribble_core::run::RunId;
use dribble_task::dribble::frames::{rotate_inv, yaw_roll_pitch};
use nalgebra::Point3;
use serde::Serialize;

use crate::randomization::Randomization;
use crate::robot::{Fidelity, Terrain};
use crate::t1::{RobotScenes, SceneState, ScenesOptions};

/// A time window `start:end` in seconds from the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window(pub f64, pub f64);

impl std::str::FromStr for Window {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s.split_once(':').ok_or_else(|| format!("{s:?} is not a window start:end (seconds)"))?;
        let (a, b): (f64, f64) = (
            a.trim().parse().map_err(|_| format!("{a:?} is not a number"))?,
            b.trim().parse().map_err(|_| format!("{b:?} is not a number"))?,
        );
        if !(a.is_finite() && b.is_finite() && 0.0 <= a && a < b) {
            return Err(format!("{s:?}: needs 0 <= start < end"));
        }
        Ok(Self(a, b))
    }
}

impl Window {
    fn contains(w: Option<Self>, t: f64) -> bool {
        w.is_some_and(|w| w.0 <= t && t < w.1)
    }
}

/// Settings of the rapier robot side.
#[derive(Debug, Clone, clap::Args)]
pub struct RobotSideArgs {
    /// Robot config.
    #[arg(long, default_value = "assets/t1/robot.toml")]
    pub robot_config: PathBuf,
    /// Robot name: the services are `robot/<name>/…`.
    #[arg(long, default_value = "t1")]
    pub robot: String,
    /// iceoryx2 domain shared with deploy.
    #[arg(long, default_value = "robot")]
    pub domain: String,
    /// Physics step, s.
    #[arg(long, default_value_t = 0.005)]
    pub dt: f32,
    /// Physics steps per state message (the control period is dt × decimation).
    #[arg(long, default_value_t = 4)]
    pub decimation: u32,
    /// Run this long, s (0: until Ctrl-C).
    #[arg(long, default_value_t = 0.0)]
    pub seconds: f64,
    /// Ball start x,y (m, world); no ball in the scene's sight without it (it sits 100 m away).
    #[arg(long, value_parser = parse_xy)]
    pub ball: Option<[f32; 2]>,
    /// The robot's start yaw, rad.
    #[arg(long, default_value_t = 0.0)]
    pub start_yaw: f32,
    /// Camera field-of-view multiple of the D455's (1: the real camera; the stage-1 policy was
    /// trained with 2).
    #[arg(long, default_value_t = 1.0)]
    pub fov_scale: f64,
    /// Camera frames per second.
    #[arg(long, default_value_t = 30.0)]
    pub camera_rate: f64,
    /// Capture to delivery, s.
    #[arg(long, default_value_t = 0.04)]
    pub camera_latency: f64,
    /// Detection noise, m (σ per optical coordinate).
    #[arg(long, default_value_t = 0.02)]
    pub camera_noise: f64,
    /// Probability that a frame with the ball in view reports no ball.
    #[arg(long, default_value_t = 0.0)]
    pub dropout: f64,
    /// No camera frames at all inside this window (start:end, s).
    #[arg(long)]
    pub blind: Option<Window>,
    /// No state messages inside this window (start:end, s): deploy must go to damping.
    #[arg(long)]
    pub pause_state: Option<Window>,
    /// Wait this long for the targets answering a state before stepping on, ms.
    #[arg(long, default_value_t = 3.0)]
    pub wait_targets_ms: f64,
    /// Where robot.csv (truth per control step) and summary.toml go; none: not written.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Seed of the detection noise and drop-outs.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Start free on the ground instead of hanging on the gantry (pinned at the start pose)
    /// until the first policy-mode targets, as a real robot hangs while deploy ramps.
    #[arg(long)]
    pub no_gantry: bool,
}

fn parse_xy(s: &str) -> Result<[f32; 2], String> {
    let (a, b) = s.split_once(',').ok_or_else(|| format!("{s:?} is not x,y"))?;
    let x: f32 = a.trim().parse().map_err(|_| format!("{a:?} is not a number"))?;
    let y: f32 = b.trim().parse().map_err(|_| format!("{b:?} is not a number"))?;
    Ok([x, y])
}

/// What the robot side saw, written to `summary.toml`.
#[derive(Debug, Default, Clone, Serialize)]
pub struct RobotSideSummary {
    /// State messages published.
    pub states: u64,
    /// Targets received.
    pub targets: u64,
    /// States whose answer did not come within the wait.
    pub late_targets: u64,
    /// State published → targets answering it received, µs: p50, p99, max.
    pub latency_us: [f64; 3],
    /// Camera frames published (with and without the ball).
    pub frames: u64,
    /// Frames with the ball.
    pub frames_with_ball: u64,
    /// Physics steps that ran later than 1 ms after their deadline.
    pub late_steps: u64,
    /// Final base height, m.
    pub final_base_height: f32,
    /// Lowest base height while the policy drove, m.
    pub min_base_height: f32,
    /// Mode of the last targets (0 damping, 1 ramp, 2 policy; -1 none).
    pub last_mode: i64,
    /// Why it ended.
    pub exit: String,
}

/// Runs the robot side until `--seconds` or Ctrl-C.
pub fn run(a: &RobotSideArgs) -> Result<RobotSideSummary> {
    if !(a.dt > 0.0 && a.dt <= 0.02) || a.decimation == 0 {
        bail!("--dt = {} s, --decimation = {}: needs 0 < dt ≤ 0.02 and decimation ≥ 1", a.dt, a.decimation);
    }
    if !(a.fov_scale >= 1.0 && a.fov_scale <= 3.0) {
        bail!("--fov-scale = {} is not allowed: 1 to 3", a.fov_scale);
    }
    dribble_core::check::check_flags(&[
        ("--camera-rate", a.camera_rate, 0.1, 120.0),
        ("--camera-latency", a.camera_latency, 0.0, 1.0),
        ("--camera-noise", a.camera_noise, 0.0, 1.0),
        ("--dropout", a.dropout, 0.0, 1.0),
        ("--wait-targets-ms", a.wait_targets_ms, 0.0, 1000.0),
        ("--seconds", a.seconds, 0.0, 1e7),
    ])?;
    let opts = ScenesOptions {
        fidelity: Fidelity { dt: a.dt, solver_iterations: 1 },
        decimation: a.decimation,
        randomization: Randomization::none(),
        ..ScenesOptions::default()
    };
    let mut scenes = RobotScenes::new(&a.robot_config, 1, &Terrain::Flat, opts)?;
    scenes.scene_mut(0).start_yaw = a.start_yaw;
    scenes.reset(0);
    let ball = a.ball.map_or([100.0, 100.0], |b| b);
    scenes.place_ball(0, [ball[0], ball[1], scenes.ball(0).params.radius]);
    let nominal = scenes.scene(0).nominal().clone();
    let n = nominal.joints.len();
    let k = if (a.fov_scale - 1.0).abs() < 1e-12 { Intrinsics::T1_D455 } else { Intrinsics::T1_D455.widened(a.fov_scale) };
    let camera = Camera::forward_looking(k, [0.0; 3], 15.0);

    let link = RobotLink::open(&RunId::new(&a.domain)?, &a.robot, "robot-rapier")?;
    let mut state_pub = link.publisher::<RobotState>()?;
    let mut ball_pub = link.publisher::<BallDetection>()?;
    let mut targets_sub = link.subscriber::<JointTargets>()?;
    let mut log = match &a.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).with_context(|| format!("create {}", dir.display()))?;
            let mut w = std::io::BufWriter::new(std::fs::File::create(dir.join("robot.csv"))?);
            writeln!(w, "t_s,base_x,base_y,base_z,yaw,ball_x,ball_y,mode,latency_us")?;
            Some(w)
        }
        None => None,
    };

    // Before hand-over: hold the default pose with the config's gains.
    let (mut q_t, mut kp, mut kd) = (nominal.default_pose.clone(), nominal.kp.clone(), nominal.kd.clone());
    let mut sum = RobotSideSummary { last_mode: -1, min_base_height: f32::INFINITY, ..RobotSideSummary::default() };
    let mut latencies = Vec::new();
    let mut rng = dribble_core::rng::SplitMix::new(a.seed);
    let mut in_flight: std::collections::VecDeque<(Instant, BallDetection)> = Default::default();
    let mut s = SceneState::default();
    let mut prev_linvel = [0f32; 3];
    let dt = Duration::from_secs_f64(f64::from(a.dt));
    let t0 = Instant::now();
    let mut frames_due = 0u64;
    let mut step = 0u64;
    let mut last_latency = f64::NAN;
    let mut on_gantry = !a.no_gantry;
    let exit = loop {
        if link.termination_requested() {
            break "SIGINT/SIGTERM".to_owned();
        }
        let deadline = t0 + dt * step as u32;
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        } else if now - deadline > Duration::from_millis(1) {
            sum.late_steps += 1;
        }
        let t = t0.elapsed().as_secs_f64();
        if a.seconds > 0.0 && t >= a.seconds {
            break format!("--seconds {} reached", a.seconds);
        }
        scenes.state_into(0, &mut s);
        if step.is_multiple_of(u64::from(a.decimation)) {
            let z = s.base_position[2];
            if !on_gantry && sum.last_mode == i64::from(dribble_core::robot_io::MODE_POLICY) {
                sum.min_base_height = sum.min_base_height.min(z);
            }
            if !Window::contains(a.pause_state, t) {
                let mut m = RobotState::zeroed();
                m.n_joints = n as u32;
                m.q[..n].copy_from_slice(&s.q);
                m.dq[..n].copy_from_slice(&s.qd);
                m.tau[..n].copy_from_slice(&s.tau);
                m.imu_quat_xyzw = s.base_orientation;
                m.imu_gyro = rotate_inv(s.base_orientation, s.base_angvel);
                let acc: [f32; 3] = std::array::from_fn(|k| (s.base_linvel[k] - prev_linvel[k]) / a.dt + if k == 2 { 9.81 } else { 0.0 });
                m.imu_acc = rotate_inv(s.base_orientation, acc);
                let sent = state_pub.send(m)?;
                sum.states += 1;
                // The answer to this state.
                let wait_until = Instant::now() + Duration::from_secs_f64(a.wait_targets_ms / 1e3);
                let mut answered = false;
                loop {
                    let mut got = Vec::new();
                    let _ = targets_sub.drain_into(&mut got).map_err(|e| tracing::error!("{e}"));
                    for tg in &got {
                        apply(tg, n, &mut q_t, &mut kp, &mut kd, &mut sum);
                        if tg.state_seq == sent.seq {
                            answered = true;
                            last_latency = (monotonic_ns() as f64 - tg.state_stamp_ns as f64) / 1e3;
                            if t > 1.0 {
                                latencies.push(last_latency);
                            }
                        }
                    }
                    if answered || !targets_sub.wait_until(wait_until)? {
                        break;
                    }
                }
                if !answered && sum.targets > 0 {
                    sum.late_targets += 1;
                }
            }
            if let Some(w) = log.as_mut() {
                let yaw = yaw_roll_pitch(s.base_orientation)[0];
                writeln!(
                    w,
                    "{t:.4},{:.4},{:.4},{:.4},{yaw:.4},{:.4},{:.4},{},{last_latency:.1}",
                    s.base_position[0], s.base_position[1], z, s.ball_position[0], s.ball_position[1], sum.last_mode
                )?;
            }
        } else {
            let mut got = Vec::new();
            let _ = targets_sub.drain_into(&mut got).map_err(|e| tracing::error!("{e}"));
            for tg in &got {
                apply(tg, n, &mut q_t, &mut kp, &mut kd, &mut sum);
            }
        }
        // Camera frames due by now: captured of the present state, delivered after the latency.
        while frames_due as f64 / a.camera_rate <= t {
            frames_due += 1;
            if Window::contains(a.blind, t) {
                continue;
            }
            let pose = isometry(s.camera_position, s.camera_orientation);
            let b = Point3::new(f64::from(s.ball_position[0]), f64::from(s.ball_position[1]), f64::from(s.ball_position[2]));
            let mut d = BallDetection::zeroed();
            d.capture_ns = monotonic_ns();
            let seen = camera.sees(&pose, &b).is_some() && rng.uniform(0.0, 1.0) >= a.dropout as f32;
            if seen {
                let p = camera.to_optical(&pose, &b);
                d.kind = DETECTION_POSITION;
                d.confidence = 0.9;
                d.position = [p.x, p.y, p.z].map(|v| (v + a.camera_noise * crate::dribble::normal(&mut rng)) as f32);
            } else {
                d.kind = DETECTION_NONE;
            }
            in_flight.push_back((Instant::now() + Duration::from_secs_f64(a.camera_latency), d));
        }
        while in_flight.front().is_some_and(|(due, _)| *due <= Instant::now()) {
            let (_, d) = in_flight.pop_front().expect("front exists");
            ball_pub.send(d)?;
            sum.frames += 1;
            sum.frames_with_ball += u64::from(d.kind != DETECTION_NONE);
        }
        prev_linvel = s.base_linvel;
        if on_gantry && sum.last_mode == i64::from(dribble_core::robot_io::MODE_POLICY) {
            on_gantry = false;
            tracing::info!(t, "robot-rapier: the policy took over: off the gantry");
        }
        if on_gantry {
            // Pinned at the start pose (joints at the default pose, at rest).
            scenes.scene_mut(0).reset();
        } else if !scenes.substep_with_gains(0, &q_t, &kp, &kd) {
            break "the physics broke (non-finite state)".to_owned();
        }
        step += 1;
    };
    scenes.state_into(0, &mut s);
    sum.final_base_height = s.base_position[2];
    sum.latency_us = dribble_core::robot_io::percentiles(&latencies);
    sum.exit = exit;
    if let (Some(dir), Some(mut w)) = (&a.out, log) {
        w.flush()?;
        std::fs::write(dir.join("summary.toml"), toml::to_string(&sum)?)?;
    }
    Ok(sum)
}

fn apply(tg: &JointTargets, n: usize, q: &mut [f32], kp: &mut [f32], kd: &mut [f32], sum: &mut RobotSideSummary) {
    if tg.n_joints as usize != n {
        tracing::error!(got = tg.n_joints, expected = n, "joint targets for another joint count: ignored");
        return;
    }
    q.copy_from_slice(&tg.q[..n]);
    kp.copy_from_slice(&tg.kp[..n]);
    kd.copy_from_slice(&tg.kd[..n]);
    sum.targets += 1;
    sum.last_mode = i64::from(tg.mode);
}
