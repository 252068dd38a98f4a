//! `dribble`: the paper's task on the T1 (§III-A to III-D). Each scene is a T1 with its 12 leg
//! and 2 head joints under PD control (the upper body fixed by the model), a size-5 ball and
//! its own ground (flat, rough or sloped, drawn per scene from `[env.dribble.terrain]`), under
//! the paper's randomization, 0–20 ms actuation delay and pushes (`crate::t1::RobotScenes`).
//!
//! An episode: the robot starts at the origin with a random yaw, the ball `ball_distance` away
//! at a bearing from `ball_bearing_deg`; a ball-velocity command (world frame) is drawn every
//! `command.resample_s`; the head camera (`dribble_task::dribble::observation::BallSensor`, the stage's
//! field of view) delivers the ball at 30 Hz after a latency, with noise, held out of view.
//! It ends as a fall (base height or trunk tilt), with the ball lost (farther than
//! `ball_lost_distance`, when set; stage 2) or a time-out (`episode_s`, bootstrapped).
//!
//! Observations: `DRIBBLE` in `task/src/spec.rs`, built by `dribble_task::dribble::observation::write_actor_obs`
//! (the deploy process calls the same function). Rewards: one named term per
//! `RewardWeights` field, each logged weighted as `rewards/<term>`; this env measures each
//! scene's [`RewardInputs`] after a step, and the formulas, one function per term, are
//! `dribble_task::dribble::terms` ([`raw_terms`]), tested there on constructed states.
//! Choices and sources: `docs/TASK.md`.

use std::path::Path;

use anyhow::{bail, Result};
use dribble_core::camera::Camera;
use dribble_core::stages::{Stage, StageTimes};
use dribble_task::config::POLICY_PERIOD_S;
use dribble_task::dribble::frames::{dir_to_heading, rotate_inv, to_heading, yaw_roll_pitch};
use dribble_task::dribble::gait::{gait_legs, gait_reference, GaitClock};
use dribble_task::dribble::held_turn::{policy_steps, HeldTurn};
use dribble_task::dribble::observation::{ball_pixel, centre_offset, write_actor_obs, ActorInputs, BallSensor};
use dribble_task::dribble::terms::{raw_terms, RewardInputs, N_TERMS};
use dribble_task::dribble::DribbleConfig;
use dribble_task::dribble::{commands, terminations};
use dribble_task::spec::{ObsWriter, DRIBBLE};
use dribble_task::TaskSpec;

use crate::env::{Episodes, StepSlices, VecEnv};
use crate::randomization::Randomization;
use crate::robot::{Fidelity, Terrain};
use crate::t1::{RobotScenes, SceneState, ScenesOptions};
use crate::t1_stand::PolicyStep;
use dribble_core::rng::SplitMix;

/// Joints of the T1 (the action size on the T1; another robot's follows its joints, see
/// `dribble_task::spec::dribble_for_joints`).
pub const ACT_DIM: usize = DRIBBLE.act;
/// Actor observation width on the T1.
pub const OBS_DIM: usize = DRIBBLE.obs;
/// Critic observation width on the T1.
pub const CRITIC_OBS_DIM: usize = DRIBBLE.critic_obs;
/// The most joints a dribbling robot may have (the per-step scratch arrays).
const MAX_JOINTS: usize = 32;
const _: () = assert!(DRIBBLE.act <= MAX_JOINTS && dribble_task::spec::DRIBBLE_12.act <= MAX_JOINTS);
/// Episode metrics (`DRIBBLE.episode_metrics`).
pub const N_METRICS: usize = 12;
const _: () = assert!(DRIBBLE.reward_terms.len() == N_TERMS && DRIBBLE.episode_metrics.len() == N_METRICS);

/// Where the reward formulas find the joints, by name in the robot config.
#[derive(Debug, Clone)]
struct Joints {
    /// (hip pitch, knee, ankle pitch) of the left and right leg.
    legs: [[usize; 3]; 2],
    /// Every leg joint (not the head).
    leg_all: Vec<usize>,
    /// Head yaw and pitch.
    head: Vec<usize>,
}

impl Joints {
    fn find(names: &[String]) -> Result<Self> {
        let legs = gait_legs(names).map_err(anyhow::Error::msg)?;
        let head: Vec<usize> = names.iter().enumerate().filter(|(_, n)| n.to_lowercase().contains("head")).map(|(k, _)| k).collect();
        let leg_all = (0..names.len()).filter(|k| !head.contains(k)).collect();
        Ok(Self { legs, leg_all, head })
    }

    /// The action-scale multiplier of each of `spec`'s joints: the head's `head_action_scale`
    /// over the task's scale, 1 on the legs.
    fn action_multipliers(&self, spec: &TaskSpec, cfg: &DribbleConfig) -> Vec<f32> {
        (0..spec.act).map(|k| if self.head.contains(&k) { cfg.head_action_scale / spec.action.scale } else { 1.0 }).collect()
    }
}

/// `v` (xy) turned toward the direction of `c` by at most `max_rad`, its speed kept (the
/// training aid `ball_assist_rad_s`).
#[must_use]
pub fn turned_toward(v: [f32; 2], c: [f32; 2], max_rad: f32) -> [f32; 2] {
    let angle = (v[0] * c[1] - v[1] * c[0]).atan2(v[0] * c[0] + v[1] * c[1]);
    let (s, co) = angle.clamp(-max_rad, max_rad).sin_cos();
    [co * v[0] - s * v[1], s * v[0] + co * v[1]]
}

/// The training aid's strength at `env_steps` of training, 0 to 1 (`ball_assist_rad_s`).
#[must_use]
pub fn assist_strength(cfg: &DribbleConfig, env_steps: u64) -> f32 {
    if cfg.ball_assist_rad_s <= 0.0 {
        0.0
    } else if cfg.ball_assist_fade_env_steps == 0 {
        1.0
    } else {
        (1.0 - env_steps as f64 / cfg.ball_assist_fade_env_steps as f64).max(0.0) as f32
    }
}

/// One env's episode beside the physics.
#[derive(Debug, Clone)]
struct Episode {
    sensor: BallSensor,
    command: [f32; 2],
    /// Policy steps taken.
    steps: u32,
    /// Steps the ball was in the camera's view.
    visible_steps: u32,
    /// Σ of the base velocity toward the ball over the steps, m/s.
    speed_sum: f32,
    /// The ball's pixel offset from the image centre now, if in view.
    in_view_offset: Option<f32>,
    /// Robot–ball distance (xy) when the episode began, m.
    start_distance: f32,
    /// Σ of ‖v_cmd − v_ball‖ over the steps, m/s (DexDribbler's tracking error).
    velocity_error_sum: f32,
    /// The ball's velocity after the last step (at the start: the ball's), m/s (`ball_touch`).
    ball_linvel: [f32; 3],
    /// A turn-test episode's turn (`command.held_turn_share`): no resampling, one turn.
    held: Option<HeldTurn>,
}

/// What the task counted since it started (all envs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DribbleCounters {
    /// Episodes ended.
    pub episodes: u64,
    /// ... of which by a fall.
    pub falls: u64,
    /// ... of which within `reach_distance` of the ball.
    pub reached: u64,
    /// ... of which with the ball lost (farther than `ball_lost_distance`).
    pub lost: u64,
    /// Episodes cut short, unreported, by a change of task settings (a stage switch).
    pub restarted: u64,
    /// Commands turned within an episode (`command.turn_share`).
    pub turns: u64,
    /// Episodes begun as turn drills (`drill.share`).
    pub drills: u64,
    /// Policy steps on which the training aid turned a ball (`ball_assist_rad_s`).
    pub assists: u64,
    /// Random ball kicks applied in training (`ball_kick_probability`).
    pub kicks: u64,
}

/// The seed's mask for the ball kicks' stream (`Dribble::kick_balls`).
const KICK_STREAM: u64 = 0x6B1C_4B5A_11C0_FFEE;

/// M dribbling scenes as a [`VecEnv`].
pub struct Dribble {
    scenes: RobotScenes,
    /// The task table for this robot (its sizes follow the robot's joints).
    spec: TaskSpec,
    cfg: DribbleConfig,
    terrains: Vec<Terrain>,
    clock: GaitClock,
    camera: Camera,
    weights: [f32; N_TERMS],
    joints: Joints,
    limits: Vec<[f32; 2]>,
    episodes: Episodes,
    runs: Vec<Episode>,
    states: Vec<SceneState>,
    last_action: Vec<f32>,
    applied: Vec<f32>,
    feedforward: Vec<f32>,
    rng: SplitMix,
    /// The ball kicks' own stream (`ball_kick_probability`), so kicks change no other draw.
    kick_rng: SplitMix,
    times: StageTimes,
    /// Training env steps so far, as the worker last told (`None` outside training: no aids).
    training_steps: Option<u64>,
    /// What happened so far.
    pub counters: DribbleCounters,
}

impl std::fmt::Debug for Dribble {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dribble").field("scenes", &self.scenes).field("counters", &self.counters).finish_non_exhaustive()
    }
}

/// A standard normal from two uniforms (Box–Muller).
pub fn normal(rng: &mut SplitMix) -> f64 {
    let u1 = f64::from(rng.uniform(1e-7, 1.0));
    let u2 = f64::from(rng.uniform(0.0, 1.0));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Each scene's ground, drawn from the mix.
fn draw_terrains(cfg: &DribbleConfig, n: usize, rng: &mut SplitMix) -> Vec<Terrain> {
    let t = &cfg.terrain;
    let total = t.flat + t.rough + t.slope;
    (0..n)
        .map(|_| {
            let u = rng.uniform(0.0, total);
            if u < t.flat {
                Terrain::Flat
            } else if u < t.flat + t.rough {
                Terrain::Rough { amplitude: t.rough_amplitude_m, cell: t.rough_cell_m, size: t.size_m, seed: rng.next_u64() }
            } else {
                Terrain::Slope { angle: rng.uniform(-t.slope_max_deg, t.slope_max_deg).to_radians() }
            }
        })
        .collect()
}

/// `cfg` checked (every field that is not allowed, in one error).
fn validated(cfg: &DribbleConfig) -> Result<()> {
    let mut problems = Vec::new();
    cfg.validate(&mut problems);
    if !problems.is_empty() {
        bail!("dribble config: {}", problems.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "));
    }
    Ok(())
}

/// An episode's length in policy steps.
fn time_limit(cfg: &DribbleConfig) -> u32 {
    (cfg.episode_s / POLICY_PERIOD_S as f32).round() as u32
}

/// The feedforward targets' buffer for `n` envs (empty without feedforward).
fn feedforward_buffer(cfg: &DribbleConfig, n: usize, joints: usize) -> Vec<f32> {
    if cfg.gait_feedforward > 0.0 {
        vec![0.0; n * joints]
    } else {
        Vec::new()
    }
}

/// The reward weights `cfg` asks for (the camera terms off without active sensing).
fn weights_of(cfg: &DribbleConfig) -> [f32; N_TERMS] {
    let mut weights = cfg.rewards.as_array();
    if !cfg.active_sensing {
        for name in ["ball_in_view", "ball_centered"] {
            let k = DRIBBLE.reward_terms.iter().position(|t| *t == name).expect("a reward term");
            weights[k] = 0.0;
        }
    }
    weights
}

impl Dribble {
    /// `n` envs of the robot of `robot` stepped by `step`, seeded with `seed`, drawing from
    /// `randomization` (`None`: none at all), set up by `cfg`.
    pub fn new(
        robot: &Path,
        step: PolicyStep,
        n: usize,
        seed: u64,
        randomization: Option<&Randomization>,
        cfg: &DribbleConfig,
    ) -> Result<Self> {
        validated(cfg)?;
        let mut rng = SplitMix::new(seed ^ 0xD1B5_4A32_D192_ED03);
        let terrains = draw_terrains(cfg, n, &mut rng);
        let opts = ScenesOptions {
            fidelity: Fidelity { dt: step.dt, solver_iterations: 1 },
            decimation: step.decimation,
            action_scale: DRIBBLE.action.scale,
            action_clip: DRIBBLE.action.clip,
            joint_action_scale: Vec::new(),
            randomization: randomization.cloned().unwrap_or_else(Randomization::none),
            seed,
        };
        let mut scenes = RobotScenes::with_terrains(robot, &terrains, opts)?;
        let Some(spec) = dribble_task::spec::dribble_for_joints(scenes.n_joints()) else {
            bail!("{} has {} joints; dribble needs {}", robot.display(), scenes.n_joints(), dribble_task::spec::DRIBBLE_ROBOTS);
        };
        let nj = spec.act;
        let joints = Joints::find(&scenes.scene(0).cfg.joints)?;
        scenes.set_joint_action_scale(joints.action_multipliers(&spec, cfg));
        let limits = scenes.scene(0).joint_limits();
        let weights = weights_of(cfg);
        let camera = cfg.camera();
        let run = Episode {
            sensor: BallSensor::new(camera, cfg.perception()),
            command: [0.0; 2],
            steps: 0,
            visible_steps: 0,
            speed_sum: 0.0,
            in_view_offset: None,
            start_distance: 0.0,
            velocity_error_sum: 0.0,
            ball_linvel: [0.0; 3],
            held: None,
        };
        let mut env = Self {
            scenes,
            spec,
            cfg: cfg.clone(),
            terrains,
            clock: GaitClock { period_s: cfg.gait_period_s, amplitude: cfg.gait_amplitude },
            camera,
            weights,
            joints,
            limits,
            episodes: Episodes::new(n, time_limit(cfg)),
            runs: vec![run; n],
            states: vec![SceneState::default(); n],
            last_action: vec![0.0; n * nj],
            applied: vec![0.0; n * nj],
            feedforward: feedforward_buffer(cfg, n, nj),
            rng,
            kick_rng: SplitMix::new(seed ^ KICK_STREAM),
            times: StageTimes::default(),
            training_steps: None,
            counters: DribbleCounters::default(),
        };
        for i in 0..n {
            env.begin_episode(i);
        }
        Ok(env)
    }

    /// The scenes underneath.
    #[must_use]
    pub fn scenes(&self) -> &RobotScenes {
        &self.scenes
    }

    /// The scenes underneath, mutably.
    pub fn scenes_mut(&mut self) -> &mut RobotScenes {
        &mut self.scenes
    }

    /// Scene `i`'s ground.
    #[must_use]
    pub fn terrain(&self, i: usize) -> &Terrain {
        &self.terrains[i]
    }

    /// Scene `i`'s state now.
    #[must_use]
    pub fn state(&self, i: usize) -> &SceneState {
        &self.states[i]
    }

    /// Scene `i`'s command now, m/s (world frame).
    #[must_use]
    pub fn command(&self, i: usize) -> [f32; 2] {
        self.runs[i].command
    }

    /// Scene `i`'s ball sensor (what the policy sees of the ball).
    #[must_use]
    pub fn sensor(&self, i: usize) -> &BallSensor {
        &self.runs[i].sensor
    }

    /// The camera (the stage's field of view).
    #[must_use]
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// The task's config.
    #[must_use]
    pub fn config(&self) -> &DribbleConfig {
        &self.cfg
    }

    /// Takes new task settings (a curriculum stage): spawn, camera, gait, rewards, commands,
    /// terminations; every episode starts afresh (the episodes in progress are not reported;
    /// counted in `counters.restarted`). The terrain mix is drawn when the scenes are built
    /// and must stay as it is.
    pub fn apply_task(&mut self, cfg: &DribbleConfig) -> Result<()> {
        validated(cfg)?;
        if cfg.terrain != self.cfg.terrain {
            bail!(
                "env.dribble.terrain: a stage switch cannot change the terrain mix (drawn when the scenes are built): {:?} → {:?}",
                self.cfg.terrain,
                cfg.terrain
            );
        }
        self.cfg = cfg.clone();
        self.scenes.set_joint_action_scale(self.joints.action_multipliers(&self.spec, cfg));
        self.clock = GaitClock { period_s: cfg.gait_period_s, amplitude: cfg.gait_amplitude };
        self.camera = cfg.camera();
        self.weights = weights_of(cfg);
        let n = self.num_envs();
        self.episodes.set_time_limit(time_limit(cfg));
        self.feedforward = feedforward_buffer(cfg, n, self.spec.act);
        self.episodes.reset_all();
        for i in 0..n {
            self.begin_episode(i);
        }
        self.counters.restarted += n as u64;
        Ok(())
    }

    /// Sets scene `i`'s command (tests, evaluation protocols), m/s.
    pub fn set_command(&mut self, i: usize, command: [f32; 2]) {
        self.runs[i].command = command;
    }

    /// Puts scene `i`'s ball at `position` (evaluations, tests) and refreshes its state.
    pub fn place_ball(&mut self, i: usize, position: [f32; 3]) {
        self.scenes.place_ball(i, position);
        self.scenes.state_into(i, &mut self.states[i]);
    }

    /// A command for scene `i` (its state now: `toward_ball_deg` draws around the robot → ball
    /// direction). Within an episode (`resample`) a share `turn_share` turns the command now
    /// left or right instead.
    fn sample_command(&mut self, i: usize, resample: bool) -> [f32; 2] {
        let s = &self.states[i];
        let (command, turned) =
            commands::sample_command(&mut self.rng, &self.cfg.command, self.runs[i].command, resample, s.base_position, s.ball_position);
        if turned {
            self.counters.turns += 1;
        }
        command
    }

    /// A turn drill's first command and turn (`env.dribble.drill`; the ball already placed).
    fn draw_drill_turn(&mut self, i: usize) -> ([f32; 2], HeldTurn) {
        let s = &self.states[i];
        commands::draw_drill_turn(&mut self.rng, &self.cfg.drill, s.base_position, s.ball_position)
    }

    /// A turn-test episode's first command and turn (`command.held_turn_share`), or `None`.
    fn draw_held_turn(&mut self, i: usize) -> Option<([f32; 2], HeldTurn)> {
        let s = &self.states[i];
        commands::draw_held_turn(&mut self.rng, &self.cfg.command, s.base_position, s.ball_position)
    }

    /// Starts env `i`'s episode: a fresh randomization draw, the robot at the origin with a
    /// random yaw, the ball placed, a command, the sensor restarted and its first frame taken.
    /// A share `drill.share` of the episodes are turn drills.
    fn begin_episode(&mut self, i: usize) {
        let yaw = self.rng.uniform(-self.cfg.start_yaw_deg, self.cfg.start_yaw_deg).to_radians();
        self.scenes.scene_mut(i).start_yaw = yaw;
        self.scenes.reset(i);
        // The draw only with drills on: without them every draw is as before drills existed.
        let drill = self.cfg.drill.share > 0.0 && self.rng.uniform(0.0, 1.0) < self.cfg.drill.share;
        let (distance, bearing) = if drill {
            let b = self.cfg.drill.ball_bearing_deg;
            (self.cfg.drill.ball_distance, [-b, b])
        } else {
            (self.cfg.ball_distance, self.cfg.ball_bearing_deg)
        };
        let d = self.rng.uniform(distance[0], distance[1]);
        let bearing = self.rng.uniform(bearing[0], bearing[1]).to_radians() + yaw;
        let (x, y) = (d * bearing.cos(), d * bearing.sin());
        let t = &self.terrains[i];
        let z = t.nominal_height(x, y) + t.bump() + self.scenes.ball(i).params.radius + 0.005;
        self.scenes.place_ball(i, [x, y, z]);
        self.scenes.state_into(i, &mut self.states[i]);
        let held = if drill {
            self.episodes.set_episode_time_limit(i, policy_steps(self.cfg.drill.episode_s));
            self.counters.drills += 1;
            Some(self.draw_drill_turn(i))
        } else {
            self.draw_held_turn(i)
        };
        let command = held.map_or_else(|| self.sample_command(i, false), |h| h.0);
        let r = &mut self.runs[i];
        r.sensor = BallSensor::new(self.camera, self.cfg.perception());
        r.command = command;
        r.held = held.map(|h| h.1);
        r.steps = 0;
        r.visible_steps = 0;
        r.speed_sum = 0.0;
        r.velocity_error_sum = 0.0;
        let nj = self.spec.act;
        self.last_action[i * nj..(i + 1) * nj].fill(0.0);
        let s = &self.states[i];
        self.runs[i].start_distance = (s.ball_position[0] - s.base_position[0]).hypot(s.ball_position[1] - s.base_position[1]);
        self.runs[i].ball_linvel = s.ball_linvel;
        self.sense(i);
    }

    /// Takes the camera frames due at env `i`'s present time from its present state.
    fn sense(&mut self, i: usize) {
        let s = &self.states[i];
        let pixel = ball_pixel(&self.camera, s.camera_position, s.camera_orientation, s.ball_position);
        let yaw = yaw_roll_pitch(s.base_orientation)[0];
        let heading = to_heading(s.base_position, yaw, s.ball_position);
        let r = &mut self.runs[i];
        r.in_view_offset = pixel.map(|p| centre_offset(&self.camera, p));
        let t = f64::from(r.steps) * POLICY_PERIOD_S;
        let rng = &mut self.rng;
        r.sensor.perception.set_frame_yaw(f64::from(yaw));
        r.sensor.step(t, pixel.is_some(), heading, || normal(rng));
    }

    fn episode_time(&self, i: usize) -> f32 {
        self.runs[i].steps as f32 * POLICY_PERIOD_S as f32
    }

    /// Scene `i`'s actor and critic observations from its state now.
    fn write_obs(&self, i: usize, obs: &mut [f32], critic: &mut [f32]) {
        let s = &self.states[i];
        let r = &self.runs[i];
        let default = &self.scenes.scene(i).nominal().default_pose;
        let nj = self.spec.act;
        let mut rel = [0f32; MAX_JOINTS];
        for (x, (q, d)) in rel.iter_mut().zip(s.q.iter().zip(default)) {
            *x = q - d;
        }
        let rel = &rel[..nj];
        let q = s.base_orientation;
        let inputs = ActorInputs {
            command: r.command,
            joint_pos_rel: rel,
            joint_vel: &s.qd,
            base_orientation: q,
            base_angvel: rotate_inv(q, s.base_angvel),
            ball: &r.sensor.perception,
            t: self.episode_time(i),
            clock: self.clock,
            last_action: &self.last_action[i * nj..(i + 1) * nj],
            ball_frame: self.cfg.ball_frame,
            ball_shift_m: self.cfg.ball_shift_m,
        };
        write_actor_obs(&inputs, obs);
        critic[..self.spec.obs].copy_from_slice(obs);
        let yaw = yaw_roll_pitch(q)[0];
        let d = self.scenes.draw(i);
        let t = &self.terrains[i];
        let mut w = ObsWriter::new(&mut critic[self.spec.obs..], self.spec.privileged_terms);
        w.put("ball_position_true", to_heading(s.base_position, yaw, s.ball_position));
        w.put("ball_velocity_true", dir_to_heading(yaw, s.ball_linvel));
        w.put("ball_in_view_true", [if r.in_view_offset.is_some() { 1.0 } else { 0.0 }]);
        w.put("base_linvel", rotate_inv(q, s.base_linvel));
        w.put("base_height", [s.base_position[2] - t.nominal_height(s.base_position[0], s.base_position[1])]);
        w.put("foot_contact", s.feet.iter().take(2).map(|f| if f.in_contact { 1.0 } else { 0.0 }));
        w.put("friction", [d.friction]);
        w.put("base_mass_delta", [d.base_mass_delta]);
        w.put("base_com_offset", d.base_com_offset);
        w.put("kp_scale", d.kp_scale.iter().copied());
        w.put("kd_scale", d.kd_scale.iter().copied());
        w.put("delay", [d.delay_s]);
        w.put("ball_rolling_resistance", [d.ball.rolling_resistance]);
        w.put("ball_ground_drag", [d.ball.ground_drag]);
        w.finish();
    }

    /// The clock's reference offsets from the default pose at time `t` (rad, the first
    /// `spec.act` entries: every joint; 0 on the head).
    fn reference_offsets(&self, t: f32) -> [f32; MAX_JOINTS] {
        let mut out = [0.0; MAX_JOINTS];
        gait_reference(&self.clock, &self.joints.legs, t, &mut out[..self.spec.act]);
        out
    }

    /// The training aid (`ball_assist_rad_s`): in training only, turns each ball within its
    /// radius of a foot toward its command, by the aid's strength now.
    fn assist_balls(&mut self) {
        let strength = self.training_steps.map_or(0.0, |n| assist_strength(&self.cfg, n));
        if strength <= 0.0 {
            return;
        }
        let max_rad = self.cfg.ball_assist_rad_s * strength * POLICY_PERIOD_S as f32;
        for i in 0..self.num_envs() {
            let (b, v, c) = (self.states[i].ball_position, self.states[i].ball_linvel, self.runs[i].command);
            let near = self
                .scenes
                .scene(i)
                .foot_positions()
                .iter()
                .take(2)
                .any(|f| (f[0] - b[0]).hypot(f[1] - b[1]) <= self.cfg.ball_assist_radius_m);
            if near && v[0].hypot(v[1]) > 0.1 && c[0].hypot(c[1]) > 1e-3 {
                let [x, y] = turned_toward([v[0], v[1]], c, max_rad);
                self.scenes.set_ball_linvel(i, [x, y, v[2]]);
                self.counters.assists += 1;
            }
        }
    }

    /// Random ball kicks (`ball_kick_probability`), in training only, from their own stream.
    fn kick_balls(&mut self) {
        let (p, dv) = (self.cfg.ball_kick_probability, self.cfg.ball_kick_m_s);
        if p <= 0.0 || self.training_steps.is_none() {
            return;
        }
        for i in 0..self.num_envs() {
            if self.kick_rng.uniform(0.0, 1.0) < p {
                let v = self.states[i].ball_linvel;
                let (dx, dy) = (self.kick_rng.uniform(-dv, dv), self.kick_rng.uniform(-dv, dv));
                self.scenes.set_ball_linvel(i, [v[0] + dx, v[1] + dy, v[2]]);
                self.counters.kicks += 1;
            }
        }
    }

    /// What the reward formulas need of scene `i` after a step with `action`.
    fn reward_inputs(&self, i: usize, action: &[f32]) -> RewardInputs {
        let s = &self.states[i];
        let r = &self.runs[i];
        let scene = self.scenes.scene(i);
        let default = &scene.nominal().default_pose;
        let offsets = self.reference_offsets(self.episode_time(i));
        let ref_error = self.joints.leg_all.iter().map(|&k| s.q[k] - default[k] - offsets[k]).collect();
        let (stl, str_) = self.clock.stance(self.episode_time(i));
        let feet = scene.foot_positions();
        let (fl, fr) = (feet[0], feet[1]);
        let nj = self.spec.act;
        let last = &self.last_action[i * nj..(i + 1) * nj];
        let clip = DRIBBLE.action.clip;
        let action_rate = action.iter().zip(last).map(|(a, b)| (a.clamp(-clip, clip) - b.clamp(-clip, clip)).powi(2)).sum();
        let joints_at_limit =
            s.q.iter()
                .zip(&self.limits)
                .filter(|(q, l)| {
                    let margin = 0.025 * (l[1] - l[0]);
                    l[0].is_finite() && l[1].is_finite() && (**q < l[0] + margin || **q > l[1] - margin)
                })
                .count() as f32;
        RewardInputs {
            base_position: s.base_position,
            base_orientation: s.base_orientation,
            base_linvel: s.base_linvel,
            ref_error,
            contacts: [s.feet[0].in_contact, s.feet[1].in_contact],
            stance: [stl, str_],
            foot_z: fl[2].min(fr[2]),
            feet_xy: [[fl[0], fl[1]], [fr[0], fr[1]]],
            action_rate,
            torque_sq: s.tau.iter().map(|t| t * t).sum(),
            joints_at_limit,
            ball_position: s.ball_position,
            ball_linvel: s.ball_linvel,
            ball_linvel_prev: r.ball_linvel,
            in_view_offset: r.in_view_offset,
            command: r.command,
            in_turn_window: r.held.is_some_and(|h| h.in_window(r.steps)),
            base_angvel_body: rotate_inv(s.base_orientation, s.base_angvel),
        }
    }

    /// True when scene `i`'s robot has fallen (base too low above the terrain, or too tilted).
    fn fallen(&self, i: usize) -> bool {
        let s = &self.states[i];
        let h = s.base_position[2] - self.terrains[i].nominal_height(s.base_position[0], s.base_position[1]);
        terminations::fell(&self.cfg, h, s.base_orientation)
    }
}

impl VecEnv for Dribble {
    fn spec(&self) -> TaskSpec {
        self.spec
    }

    fn num_envs(&self) -> usize {
        self.runs.len()
    }

    fn reset_all(&mut self, seed: u64) {
        self.scenes.reseed(seed);
        self.rng = SplitMix::new(seed ^ 0xD1B5_4A32_D192_ED03);
        self.kick_rng = SplitMix::new(seed ^ KICK_STREAM);
        self.episodes.reset_all();
        for i in 0..self.num_envs() {
            self.begin_episode(i);
        }
    }

    fn observe(&mut self, out: &mut StepSlices<'_>) {
        let mut t0 = std::time::Instant::now();
        let (n_obs, n_critic) = (self.spec.obs, self.spec.critic_obs);
        for i in 0..self.num_envs() {
            let o = &mut out.obs[i * n_obs..(i + 1) * n_obs];
            let c = &mut out.critic_obs[i * n_critic..(i + 1) * n_critic];
            self.write_obs(i, o, c);
        }
        self.times.lap(Stage::Observe, &mut t0);
    }

    fn step(&mut self, out: &mut StepSlices<'_>) {
        let mut t0 = std::time::Instant::now();
        let nj = self.spec.act;
        self.applied.copy_from_slice(out.action);
        if !self.cfg.active_sensing {
            // The baseline without active sensing: the head stays at its default pose.
            for i in 0..self.num_envs() {
                for &k in &self.joints.head {
                    self.applied[i * nj + k] = 0.0;
                }
            }
        }
        if !self.feedforward.is_empty() {
            // The reference at the end of this step, where the rewards compare against it.
            for i in 0..self.num_envs() {
                let t = (self.runs[i].steps + 1) as f32 * POLICY_PERIOD_S as f32;
                let off = self.reference_offsets(t);
                for (dst, o) in self.feedforward[i * nj..(i + 1) * nj].iter_mut().zip(off) {
                    *dst = self.cfg.gait_feedforward * o;
                }
            }
        }
        self.assist_balls();
        self.kick_balls();
        self.times.lap(Stage::Actions, &mut t0);
        let broken = self.scenes.step_with_offsets(&self.applied, &self.feedforward);
        self.times.add(&self.scenes.times.take());
        let mut scratch = vec![0.0; self.spec.obs];
        let n_critic = self.spec.critic_obs;
        let resample = (self.cfg.command.resample_s / POLICY_PERIOD_S as f32).round().max(1.0) as u32;
        let mut t0 = std::time::Instant::now();
        for i in 0..self.num_envs() {
            self.scenes.state_into(i, &mut self.states[i]);
            self.runs[i].steps += 1;
            self.sense(i);
            self.times.lap(Stage::State, &mut t0);
            let action = &out.action[i * nj..(i + 1) * nj];
            let inputs = self.reward_inputs(i, action);
            let raw = raw_terms(&inputs, &self.cfg);
            let terms: [f32; N_TERMS] = std::array::from_fn(|k| self.weights[k] * raw[k]);
            out.reward_terms[i * N_TERMS..(i + 1) * N_TERMS].copy_from_slice(&terms);
            self.last_action[i * nj..(i + 1) * nj].copy_from_slice(action);
            let to_ball = [inputs.ball_position[0] - inputs.base_position[0], inputs.ball_position[1] - inputs.base_position[1]];
            let dist = (to_ball[0] * to_ball[0] + to_ball[1] * to_ball[1]).sqrt();
            let r = &mut self.runs[i];
            r.visible_steps += u32::from(r.in_view_offset.is_some());
            r.speed_sum += (inputs.base_linvel[0] * to_ball[0] + inputs.base_linvel[1] * to_ball[1]) / dist.max(1e-6);
            r.velocity_error_sum += (inputs.command[0] - inputs.ball_linvel[0]).hypot(inputs.command[1] - inputs.ball_linvel[1]);
            r.ball_linvel = inputs.ball_linvel;
            if let Some(h) = &mut r.held {
                h.observe(r.steps, [inputs.ball_linvel[0], inputs.ball_linvel[1]]);
            }
            self.times.lap(Stage::Reward, &mut t0);
            let c = &mut out.next_critic_obs[i * n_critic..(i + 1) * n_critic];
            self.write_obs(i, &mut scratch, c);
            self.times.lap(Stage::Observe, &mut t0);
            let fell = broken.contains(&i) || self.fallen(i);
            let lost = !fell && terminations::ball_lost(&self.cfg, dist);
            let ended = self.episodes.record(i, terms.iter().sum(), fell || lost, out);
            let m = &mut out.episode_metrics[i * N_METRICS..(i + 1) * N_METRICS];
            if ended {
                let r = &self.runs[i];
                let steps = r.steps.max(1) as f32;
                let turn = r.held.map_or([f32::NAN; 3], |h| h.metrics(r.steps));
                m.copy_from_slice(&[
                    dist,
                    if dist < self.cfg.reach_distance { 1.0 } else { 0.0 },
                    r.visible_steps as f32 / steps,
                    if fell { 1.0 } else { 0.0 },
                    r.speed_sum / steps,
                    r.steps as f32 * POLICY_PERIOD_S as f32,
                    r.start_distance,
                    if lost { 1.0 } else { 0.0 },
                    r.velocity_error_sum / steps,
                    turn[0],
                    turn[1],
                    turn[2],
                ]);
                self.counters.episodes += 1;
                self.counters.falls += u64::from(fell);
                self.counters.lost += u64::from(lost);
                self.counters.reached += u64::from(dist < self.cfg.reach_distance);
            } else {
                m.fill(0.0);
                let r = &mut self.runs[i];
                if let Some(h) = r.held {
                    if r.steps == h.at_step {
                        // Turned by the angle: into the heading frame of −angle.
                        r.command = dir_to_heading(-h.angle, [r.command[0], r.command[1], 0.0]);
                        self.counters.turns += 1;
                    }
                } else if r.steps.is_multiple_of(resample) {
                    self.runs[i].command = self.sample_command(i, true);
                }
            }
            self.times.lap(Stage::Reward, &mut t0);
            if ended {
                self.begin_episode(i);
                self.times.lap(Stage::Reset, &mut t0);
            }
        }
    }

    fn set_training_progress(&mut self, env_steps: u64) {
        self.training_steps = Some(env_steps);
    }

    fn take_stage_times(&mut self) -> StageTimes {
        self.times.take()
    }

    fn counts(&self) -> dribble_core::env_counts::EnvCounts {
        use dribble_core::env_counts::EnvCount;
        let mut c = self.scenes.counters.env_counts();
        c.set(EnvCount::BallLost, self.counters.lost);
        c.set(EnvCount::EpisodesRestarted, self.counters.restarted);
        c.set(EnvCount::CommandTurns, self.counters.turns);
        c.set(EnvCount::TurnDrills, self.counters.drills);
        c.set(EnvCount::BallAssists, self.counters.assists);
        c.set(EnvCount::BallKicks, self.counters.kicks);
        c
    }

    fn switch_stage(&mut self, stage: u32, cfg: &dribble_task::config::TrainConfig) -> Result<()> {
        self.apply_task(cfg.curriculum.task(stage, &cfg.env.dribble))
    }
}

#[cfg(test)]
mod tests;
