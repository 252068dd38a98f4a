//! The controller's decisions, free of I/O: the policy with its observation builder (the same
//! code as training), the ramp to the default pose, damping, and the safety clamps. `run.rs`
//! feeds it messages and sends what it returns; the tests drive it with constructed states.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use dribble_core::camera::BallPerception;
use dribble_core::robot_io::{
    BallDetection, JointTargets, RobotMessage, RobotState, DETECTION_PIXEL, DETECTION_POSITION, MAX_JOINTS, MODE_DAMPING, MODE_POLICY,
    MODE_RAMP,
};
use dribble_core::robot_model::{pixel_to_optical, RobotModel};
use dribble_policy::{find_checkpoint, load_actor, LoadedActor};
use dribble_task::config::TrainConfig;
use dribble_task::dribble::frames::{rotate_inv, to_heading, yaw_roll_pitch};
use dribble_task::dribble::gait::{gait_legs, gait_reference, GaitClock};
use dribble_task::dribble::observation::{write_actor_obs, ActorInputs};
use dribble_task::dribble::DribbleConfig;
use dribble_task::spec::{write_stand_actor_obs, TaskKind};
use dribble_task::TaskSpec;
use nalgebra::Vector3;
use tch::Tensor;

/// Radius of the size-5 ball, m (depth from a pixel detection's radius).
pub const BALL_RADIUS_M: f64 = 0.11;

/// A checkpoint resolved to its files.
#[derive(Debug, Clone)]
pub struct CheckpointFiles {
    /// The weights (safetensors).
    pub weights: PathBuf,
    /// The run's resolved config.
    pub config: PathBuf,
}

impl CheckpointFiles {
    /// The run's config, its robot path resolved as the broker would.
    pub fn read_config(&self) -> Result<TrainConfig> {
        let text =
            std::fs::read_to_string(&self.config).with_context(|| format!("read the checkpoint's config {}", self.config.display()))?;
        let mut cfg = TrainConfig::from_toml(&text).with_context(|| format!("parse {}", self.config.display()))?;
        cfg.resolve_robot_path(self.config.parent(), dribble_core::check::repo_root().as_deref())?;
        Ok(cfg)
    }
}

/// Finds the weights and config of `path`: a run directory or `models/<name>` (its
/// `checkpoints/best`, else the newest), or a `.safetensors` file inside one.
pub fn resolve_checkpoint(path: &Path) -> Result<CheckpointFiles> {
    if path.is_dir() {
        let weights = find_checkpoint(path)?;
        return Ok(CheckpointFiles { weights, config: path.join("config.toml") });
    }
    let run = path.parent().and_then(Path::parent).with_context(|| format!("{}: not inside a run's checkpoints/", path.display()))?;
    Ok(CheckpointFiles { weights: path.to_owned(), config: run.join("config.toml") })
}

/// The policy and what it was trained with.
#[derive(Debug)]
pub struct Policy {
    /// The actor (normaliser included).
    pub actor: LoadedActor,
    /// The task it was trained on.
    pub task: TaskKind,
    /// The task's table for the robot driven (sizes follow its joints).
    pub spec: TaskSpec,
    /// The training config.
    pub cfg: TrainConfig,
    /// The policy period, s (dt × decimation).
    pub period_s: f64,
    /// The dribbling task's settings it was trained under (its checkpoint's curriculum stage).
    pub dribble: dribble_task::dribble::DribbleConfig,
}

impl Policy {
    /// Loads the actor of `files` (trained with `cfg`, the run's config) and checks it against
    /// the task table and `model`: a
    /// checkpoint whose observation or action size does not match is refused, naming both.
    pub fn load(files: &CheckpointFiles, cfg: TrainConfig, model: &RobotModel) -> Result<Self> {
        let task = cfg.env.kind;
        let spec: TaskSpec = task.spec_for_joints(model.joints.len()).unwrap_or(task.spec());
        if !spec.uses_robot {
            bail!("{}: task {task} does not drive a robot; deploy runs robot tasks (t1-stand, dribble)", files.config.display());
        }
        let actor = load_actor(&files.weights)?;
        let (obs, act) = (actor.spec.obs_dim as usize, actor.spec.act_dim as usize);
        if obs != spec.obs {
            bail!(
                "{}: the actor takes {obs} observations, but task {task} builds {} (docs/OBSERVATIONS.md); wrong checkpoint for this build",
                files.weights.display(),
                spec.obs
            );
        }
        if act != model.joints.len() || act != spec.act {
            bail!(
                "{}: the actor has {act} actions, but the robot config {} controls {} joints (task {task}: {})",
                files.weights.display(),
                model.path.display(),
                model.joints.len(),
                spec.act
            );
        }
        if model.joints.len() > MAX_JOINTS {
            bail!("{}: {} joints, the robot interface carries at most {MAX_JOINTS}", model.path.display(), model.joints.len());
        }
        let dribble = dribble_policy::checkpoint_task(&cfg, &files.weights);
        Ok(Self { actor, task, spec, period_s: cfg.env.dt * f64::from(cfg.env.decimation), dribble, cfg })
    }
}

/// What the controller is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Limp (kp 0): no fresh state, E-stop, or shutting down.
    Damping,
    /// Interpolating to the default pose before the policy takes over.
    Ramp,
    /// The policy drives.
    Policy,
}

impl Mode {
    /// The wire value.
    #[must_use]
    pub fn wire(self) -> u32 {
        match self {
            Self::Damping => MODE_DAMPING,
            Self::Ramp => MODE_RAMP,
            Self::Policy => MODE_POLICY,
        }
    }
    /// Name in logs.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Damping => "damping",
            Self::Ramp => "ramp",
            Self::Policy => "policy",
        }
    }
}

/// Controller settings.
#[derive(Debug, Clone)]
pub struct ControllerConfig {
    /// Ramp duration, s.
    pub ramp_s: f64,
    /// Damping gain per joint in damping mode, N·m·s/rad.
    pub damping_kd: Vec<f32>,
    /// Detections below this confidence count as "not seen".
    pub min_confidence: f32,
}

/// Counters of what the controller corrected or refused.
#[derive(Debug, Default, Clone, Copy)]
pub struct Counters {
    /// Targets clamped to a joint limit (entries).
    pub targets_clamped: u64,
    /// Non-finite actions replaced by 0 (entries).
    pub actions_non_finite: u64,
    /// Actions clipped to the training clip (entries).
    pub actions_clipped: u64,
    /// Detections dropped for low confidence.
    pub low_confidence: u64,
    /// Non-finite target positions replaced by the default pose's (entries; 0 unless a bug).
    pub targets_non_finite: u64,
}

/// The controller: turns the newest state (and detections, command) into joint targets.
#[derive(Debug)]
pub struct Controller {
    policy: Policy,
    model: RobotModel,
    cfg: ControllerConfig,
    mode: Mode,
    ramp_from: Vec<f32>,
    ramp_steps: u64,
    /// Policy steps since the policy took over (drives the gait clock).
    policy_steps: u64,
    last_action: Vec<f32>,
    perception: BallPerception,
    clock: GaitClock,
    legs: Option<[[usize; 3]; 2]>,
    dribble: DribbleConfig,
    obs: Vec<f32>,
    /// What was corrected.
    pub counters: Counters,
}

impl Controller {
    /// A controller in damping mode until [`Self::start_ramp`].
    pub fn new(policy: Policy, model: RobotModel, cfg: ControllerConfig) -> Result<Self> {
        let n = model.joints.len();
        if cfg.damping_kd.len() != n {
            bail!("damping_kd has {} entries, the robot has {n} joints", cfg.damping_kd.len());
        }
        let dribble = policy.dribble.clone();
        let legs = match policy.task {
            TaskKind::Dribble => Some(gait_legs(&model.joints).map_err(anyhow::Error::msg)?),
            _ => None,
        };
        if policy.task == TaskKind::Dribble && model.head.is_none() {
            bail!("{}: the dribble task needs a head camera in the robot config", model.path.display());
        }
        let clock = GaitClock { period_s: dribble.gait_period_s, amplitude: dribble.gait_amplitude };
        let obs = vec![0.0; policy.spec.obs];
        Ok(Self {
            perception: BallPerception::new(dribble.perception(), Vector3::zeros()),
            policy,
            cfg,
            mode: Mode::Damping,
            ramp_from: vec![0.0; n],
            ramp_steps: 0,
            policy_steps: 0,
            last_action: vec![0.0; n],
            clock,
            legs,
            dribble,
            obs,
            model,
            counters: Counters::default(),
        })
    }

    /// The mode.
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The policy.
    #[must_use]
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// The robot model.
    #[must_use]
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The ball as the policy perceives it.
    #[must_use]
    pub fn perception(&self) -> &BallPerception {
        &self.perception
    }

    /// The policy's last action (unclipped, as training keeps it).
    #[must_use]
    pub fn last_action(&self) -> &[f32] {
        &self.last_action
    }

    /// The last observation given to the actor.
    #[must_use]
    pub fn last_obs(&self) -> &[f32] {
        &self.obs
    }

    /// Starts the ramp from the measured pose to the default pose (on start-up and after
    /// damping). The policy's memory (last action, ball history, clock) starts afresh.
    pub fn start_ramp(&mut self, state: &RobotState) {
        let n = self.model.joints.len();
        self.ramp_from.copy_from_slice(&state.q[..n]);
        self.ramp_steps = 0;
        self.mode = Mode::Ramp;
    }

    /// Goes limp (stale state, E-stop, shutdown).
    pub fn damp(&mut self) {
        self.mode = Mode::Damping;
    }

    /// Takes a camera frame's detection, converting it to the heading frame with the state at
    /// hand (head joints and IMU): the training camera's frame, through the head chain.
    pub fn detection(&mut self, d: &BallDetection, state: &RobotState) {
        let k = self.dribble.camera().intrinsics;
        let optical = match d.kind {
            _ if d.confidence < self.cfg.min_confidence && d.kind != 0 => {
                self.counters.low_confidence += 1;
                None
            }
            DETECTION_POSITION => Some(d.position.map(f64::from)),
            DETECTION_PIXEL => pixel_to_optical(&k, f64::from(d.pixel[0]), f64::from(d.pixel[1]), f64::from(d.pixel[2]), BALL_RADIUS_M),
            _ => None,
        };
        let yaw = yaw_roll_pitch(state.imu_quat_xyzw)[0];
        let seen = optical.and_then(|p| {
            let trunk = self.model.optical_to_trunk(&state.q, p)?;
            let world = dribble_task::dribble::frames::rotate(state.imu_quat_xyzw, [trunk.x as f32, trunk.y as f32, trunk.z as f32]);
            let h = to_heading([0.0; 3], yaw, world);
            Some(Vector3::new(f64::from(h[0]), f64::from(h[1]), 0.0))
        });
        self.perception.set_frame_yaw(f64::from(yaw));
        self.perception.deliver(seen);
    }

    /// No camera frame for too long: the ball is out of view.
    pub fn camera_silent(&mut self) {
        self.perception.lose_sight();
    }

    /// One control cycle on `state` with the operator's `command` (world frame, m/s): the
    /// targets to send, clamped to the joint limits.
    pub fn step(&mut self, state: &RobotState, command: [f32; 2]) -> JointTargets {
        let n = self.model.joints.len();
        let mut t = JointTargets::zeroed();
        t.n_joints = n as u32;
        t.state_seq = state.header.seq;
        t.state_stamp_ns = state.header.stamp_ns;
        t.mode = self.mode.wire();
        match self.mode {
            Mode::Damping => {
                t.q[..n].copy_from_slice(&state.q[..n]);
                t.kd[..n].copy_from_slice(&self.cfg.damping_kd);
                self.guard(&mut t);
                return t;
            }
            Mode::Ramp => {
                let steps = (self.cfg.ramp_s / self.policy.period_s).round().max(1.0);
                self.ramp_steps += 1;
                let a = (self.ramp_steps as f64 / steps).min(1.0) as f32;
                // Smoothstep: no jump in velocity at either end.
                let s = a * a * (3.0 - 2.0 * a);
                for k in 0..n {
                    t.q[k] = self.ramp_from[k] + s * (self.model.default_pose[k] - self.ramp_from[k]);
                }
                if a >= 1.0 {
                    self.mode = Mode::Policy;
                    self.policy_steps = 0;
                    self.last_action.fill(0.0);
                    self.perception = BallPerception::new(self.dribble.perception(), Vector3::zeros());
                }
            }
            Mode::Policy => self.policy_targets(state, command, &mut t.q[..n]),
        }
        t.kp[..n].copy_from_slice(&self.model.kp);
        t.kd[..n].copy_from_slice(&self.model.kd);
        self.guard(&mut t);
        t
    }

    /// The last word on every target sent, in every mode: a non-finite position becomes the
    /// default pose's (counted; nothing upstream should produce one — `checks` refuses the
    /// states that would), then every position is clamped to its joint's limits (counted).
    fn guard(&mut self, t: &mut JointTargets) {
        for k in 0..self.model.joints.len() {
            if !t.q[k].is_finite() {
                self.counters.targets_non_finite += 1;
                t.q[k] = self.model.default_pose[k];
            }
            let [lo, hi] = self.model.limits[k];
            if t.q[k] < lo || t.q[k] > hi {
                self.counters.targets_clamped += 1;
                t.q[k] = t.q[k].clamp(lo, hi);
            }
        }
    }

    fn policy_targets(&mut self, state: &RobotState, command: [f32; 2], out: &mut [f32]) {
        let n = self.model.joints.len();
        let default = &self.model.default_pose;
        let rel: Vec<f32> = (0..n).map(|k| state.q[k] - default[k]).collect();
        let dq = &state.dq[..n];
        let t = self.policy_steps as f32 * self.policy.period_s as f32;
        match self.policy.task {
            TaskKind::Dribble => {
                self.perception.end_step();
                let inputs = ActorInputs {
                    command,
                    joint_pos_rel: &rel,
                    joint_vel: dq,
                    base_orientation: state.imu_quat_xyzw,
                    base_angvel: state.imu_gyro,
                    ball: &self.perception,
                    t,
                    clock: self.clock,
                    last_action: &self.last_action,
                    ball_frame: self.dribble.ball_frame,
                    ball_shift_m: self.dribble.ball_shift_m,
                };
                write_actor_obs(&inputs, &mut self.obs);
            }
            _ => {
                let gravity = rotate_inv(state.imu_quat_xyzw, [0.0, 0.0, -1.0]);
                write_stand_actor_obs(gravity, state.imu_gyro, &rel, dq, &self.last_action, &mut self.obs);
            }
        }
        let obs = Tensor::from_slice(&self.obs).view([1, self.obs.len() as i64]);
        let action = tch::no_grad(|| self.policy.actor.actor.mean_action(&obs));
        let mut a = vec![0f32; n];
        action.view([-1]).copy_data(&mut a, n);
        let spec = self.policy.spec;
        let mut ff = vec![0f32; n];
        if let (Some(legs), true) = (&self.legs, self.dribble.gait_feedforward != 0.0) {
            // The reference at the end of this step, as in training.
            gait_reference(&self.clock, legs, t + self.policy.period_s as f32, &mut ff);
            ff.iter_mut().for_each(|x| *x *= self.dribble.gait_feedforward);
        }
        let head_held = self.policy.task == TaskKind::Dribble && !self.dribble.active_sensing;
        for k in 0..n {
            let mut x = a[k];
            if !x.is_finite() {
                self.counters.actions_non_finite += 1;
                x = 0.0;
            } else if x.abs() > spec.action.clip {
                self.counters.actions_clipped += 1;
                x = x.clamp(-spec.action.clip, spec.action.clip);
            }
            let is_head = self.model.head.is_some_and(|h| k == h.yaw_joint || k == h.pitch_joint);
            if head_held && is_head {
                x = 0.0;
            }
            // The dribble task's head moves by its own scale (`head_action_scale`), as in training.
            let scale = if self.policy.task == TaskKind::Dribble && is_head { self.dribble.head_action_scale } else { spec.action.scale };
            out[k] = default[k] + scale * x + ff[k];
        }
        // Training keeps the unclipped action as the last action.
        self.last_action.copy_from_slice(&a);
        self.policy_steps += 1;
    }
}
