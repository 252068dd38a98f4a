//! `dribble`: the paper's task on the T1 (§III-A to III-D). Each scene is a T1 with its 12 leg
//! and 2 head joints under PD control (the upper body fixed by the model), a size-5 ball and
//! its own ground (flat, rough or sloped, drawn per scene from `[env.dribble.terrain]`), under
//! the paper's randomization, 0–20 ms actuation delay and pushes (`crate::t1::RobotScenes`).
//!
//! An episode: the robot starts at the origin with a random yaw, the ball `ball_distance` away
//! at a bearing from `ball_bearing_deg`; a ball-velocity command (world frame) is drawn every
//! `command.resample_s`; the head camera (`dribble_core::dribble::BallSensor`, the stage's
//! field of view) delivers the ball at 30 Hz after a latency, with noise, held out of view.
//! It ends as a fall (base height or trunk tilt), with the ball lost (farther than
//! `ball_lost_distance`, when set; stage 2) or a time-out (`episode_s`, bootstrapped).
//!
//! Observations: `DRIBBLE` in `core/src/task.rs`, built by `dribble_core::dribble::write_actor_obs`
//! (the deploy process calls the same function). Rewards: one named term per
//! `RewardWeights` field, each logged weighted as `rewards/<term>`; the raw formulas are
//! [`raw_terms`], tested on constructed states. Choices and sources: `docs/TASK.md`.

use std::path::Path;

use anyhow::{bail, Result};
use dribble_core::camera::Camera;
use dribble_core::config::POLICY_PERIOD_S;
use dribble_core::dribble::{
    ball_pixel, centre_offset, dir_to_heading, gait_legs, gait_reference, to_heading, write_actor_obs, yaw_roll_pitch, ActorInputs,
    BallSensor, DribbleConfig, GaitClock,
};
use dribble_core::stages::{Stage, StageTimes};
use dribble_core::task::{ObsWriter, DRIBBLE};
use dribble_core::TaskSpec;

use crate::env::{Episodes, StepSlices, VecEnv};
use crate::protocols::{xy, WalkerScript};
use crate::randomization::Randomization;
use crate::robot::{Fidelity, Terrain};
use crate::t1::{RobotScenes, SceneState, ScenesOptions};
use crate::t1_stand::{rotate_inv, PolicyStep};
use dribble_core::rng::SplitMix;

/// Joints of the T1 (the action size on the T1; another robot's follows its joints, see
/// `dribble_core::task::dribble_for_joints`).
pub const ACT_DIM: usize = DRIBBLE.act;
/// Actor observation width on the T1.
pub const OBS_DIM: usize = DRIBBLE.obs;
/// Critic observation width on the T1.
pub const CRITIC_OBS_DIM: usize = DRIBBLE.critic_obs;
/// The most joints a dribbling robot may have (the per-step scratch arrays).
const MAX_JOINTS: usize = 32;
const _: () = assert!(DRIBBLE.act <= MAX_JOINTS && dribble_core::task::DRIBBLE_12.act <= MAX_JOINTS);
/// Reward terms (`DRIBBLE.reward_terms`).
pub const N_TERMS: usize = 30;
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

/// What the reward formulas read of one scene after a step (everything raw, world frame unless
/// named otherwise), so that tests can construct it.
#[derive(Debug, Clone, Default)]
pub struct RewardInputs {
    /// Base position, m.
    pub base_position: [f32; 3],
    /// Base orientation, quaternion xyzw.
    pub base_orientation: [f32; 4],
    /// Base linear velocity, m/s.
    pub base_linvel: [f32; 3],
    /// Leg joint positions minus their clock reference, rad.
    pub ref_error: Vec<f32>,
    /// Foot contacts (left, right).
    pub contacts: [bool; 2],
    /// Stance mask of the clock (left, right).
    pub stance: [bool; 2],
    /// Lowest foot-origin height, m.
    pub foot_z: f32,
    /// The foot origins (left, right; xy), m.
    pub feet_xy: [[f32; 2]; 2],
    /// Σ (a_t − a_{t−1})².
    pub action_rate: f32,
    /// Σ τ², N²·m².
    pub torque_sq: f32,
    /// Joints beyond 95 % of their range.
    pub joints_at_limit: f32,
    /// Ball position and velocity, m, m/s.
    pub ball_position: [f32; 3],
    /// See `ball_position`.
    pub ball_linvel: [f32; 3],
    /// The ball's velocity a policy step before (at the episode's first step: at its start), m/s.
    pub ball_linvel_prev: [f32; 3],
    /// The camera's pixel offset from the centre while the ball is in view (`None` out of view).
    pub in_view_offset: Option<f32>,
    /// The command, m/s.
    pub command: [f32; 2],
    /// Within a held turn's window: after the command turned, at most `TURN_WINDOW_S` after it.
    pub in_turn_window: bool,
    /// The base's angular velocity in its own frame, rad/s.
    pub base_angvel_body: [f32; 3],
}

/// The raw value of every reward term (`DRIBBLE.reward_terms` order; weights apply after).
#[must_use]
pub fn raw_terms(r: &RewardInputs, cfg: &DribbleConfig) -> [f32; N_TERMS] {
    let [yaw, roll, pitch] = yaw_roll_pitch(r.base_orientation);
    let g = rotate_inv(r.base_orientation, [0.0, 0.0, -1.0]);
    let e = r.ref_error.iter().map(|x| x * x).sum::<f32>().sqrt();
    let ref_joint_pos = (-2.0 * e).exp() - 0.2 * e.min(0.5);
    let orientation = 0.5 * ((-10.0 * (roll.abs() + pitch.abs())).exp() + (-20.0 * (g[0] * g[0] + g[1] * g[1]).sqrt()).exp());
    let contact_pattern = (0..2).map(|k| if r.contacts[k] == r.stance[k] { 1.0 } else { -0.3 }).sum::<f32>() / 2.0;
    let h = r.base_position[2] - r.foot_z;
    let base_height = (-200.0 * (h - cfg.base_height_target).powi(2)).exp();
    let [fl, fr] = r.feet_xy;
    let d = ((fl[0] - fr[0]).powi(2) + (fl[1] - fr[1]).powi(2)).sqrt();
    let feet_distance = 0.5 * ((-100.0 * (0.17 - d).max(0.0)).exp() + (-100.0 * (d - 0.45).max(0.0)).exp());
    let to_ball = [r.ball_position[0] - r.base_position[0], r.ball_position[1] - r.base_position[1]];
    let dist = (to_ball[0] * to_ball[0] + to_ball[1] * to_ball[1]).sqrt().max(1e-6);
    let ball_distance = (-dist / 2.0).exp();
    let v_to_ball = (r.base_linvel[0] * to_ball[0] + r.base_linvel[1] * to_ball[1]) / dist;
    let v_target = cfg.approach_speed * ((dist - 0.4) / 1.0).clamp(0.0, 1.0);
    let approach_velocity = (-(v_target - v_to_ball).powi(2) / 0.25).exp();
    let hb = to_heading(r.base_position, yaw, r.ball_position);
    let bearing = hb[1].atan2(hb[0]);
    let ball_heading = (-bearing * bearing / 0.5).exp();
    let ball_in_view = if r.in_view_offset.is_some() { 1.0 } else { 0.0 };
    let ball_centered = r.in_view_offset.map_or(0.0, |o| (-4.0 * o * o).exp());
    // A velocity (xy) against a target velocity: exp(−‖target − v‖² / w), w the config's
    // `velocity_width_m2_s2` (0.25).
    let w = cfg.velocity_width_m2_s2;
    let tracking = |target: [f32; 2], v: [f32; 3]| {
        let d = [target[0] - v[0], target[1] - v[1]];
        (-(d[0] * d[0] + d[1] * d[1]) / w).exp()
    };
    let dv = [r.command[0] - r.ball_linvel[0], r.command[1] - r.ball_linvel[1]];
    let ball_velocity = tracking(r.command, r.ball_linvel);
    let c_speed = r.command[0].hypot(r.command[1]);
    let ball_speed_now = r.ball_linvel[0].hypot(r.ball_linvel[1]);
    let heading = [yaw.cos(), yaw.sin()];
    let c_hat = if c_speed > 1e-3 { [r.command[0] / c_speed, r.command[1] / c_speed] } else { heading };
    // A velocity along the command against its speed; for a zero command, at rest.
    let along_command = |v: [f32; 3]| {
        if c_speed > 1e-3 {
            (-(v[0] * c_hat[0] + v[1] * c_hat[1] - c_speed).powi(2) / w).exp()
        } else {
            (-(v[0] * v[0] + v[1] * v[1]) / w).exp()
        }
    };
    let ball_velocity_projected = along_command(r.ball_linvel);
    let ball_speed = (-2.0 * (c_speed - ball_speed_now).powi(2)).exp();
    let d_hat = [to_ball[0] / dist, to_ball[1] / dist];
    // How far the ball lies ahead along the command: 1 straight ahead, 0 beside the robot.
    let ball_ahead = d_hat[0] * c_hat[0] + d_hat[1] * c_hat[1];
    let behind = (1.0 - ball_ahead) + (1.0 - (d_hat[0] * heading[0] + d_hat[1] * heading[1]));
    let behind_ball = (-2.0 * behind).exp();
    // Walking with the command pays only behind the ball (the ball ahead along the command):
    // ungated, the robot walked off the way a turned command pointed and left the ball.
    let robot_velocity = along_command(r.base_linvel) * ball_ahead.max(0.0);
    let ball_progress = if c_speed > 1e-3 {
        ((r.ball_linvel[0] * c_hat[0] + r.ball_linvel[1] * c_hat[1]) / c_speed).clamp(-1.0, 1.0)
    } else {
        -ball_speed_now.min(1.0)
    };
    let ball_close = (-(dist - cfg.ball_close_radius_m).max(0.0) / cfg.ball_close_falloff_m).exp();
    let ball_direction = if c_speed > 1e-3 && ball_speed_now > 1e-6 {
        let cos = ((r.ball_linvel[0] * c_hat[0] + r.ball_linvel[1] * c_hat[1]) / ball_speed_now).clamp(-1.0, 1.0);
        let theta = cos.acos();
        let [w0, w1] = cfg.ball_direction_widths_rad2;
        (ball_speed_now / 0.3).min(1.0) * 0.5 * ((-theta * theta / w0).exp() + (-theta * theta / w1).exp())
    } else {
        0.0
    };
    let front = [hb[0] - cfg.ball_front_m[0], hb[1] - cfg.ball_front_m[1]];
    let ball_front = (-(front[0] * front[0] + front[1] * front[1]) / (cfg.ball_front_width_m * cfg.ball_front_width_m)).exp();
    let ball_touch = (r.ball_linvel_prev[0] - r.command[0]).hypot(r.ball_linvel_prev[1] - r.command[1]) - dv[0].hypot(dv[1]);
    let foot_push = if c_speed > 1e-3 {
        let p = [r.ball_position[0] - cfg.foot_push_offset_m * c_hat[0], r.ball_position[1] - cfg.foot_push_offset_m * c_hat[1]];
        let d = r.feet_xy.iter().map(|f| (f[0] - p[0]).hypot(f[1] - p[1])).fold(f32::INFINITY, f32::min);
        let w = cfg.foot_push_width_m;
        0.5 * ((-(d / w).powi(2)).exp() + (-(d / (3.0 * w)).powi(2)).exp())
    } else {
        0.0
    };
    let base_velocity = tracking(r.command, r.base_linvel);
    let script = WalkerScript { max_speed: cfg.script_max_speed_m_s, ..WalkerScript::default() };
    let v_s = script.base_command(xy(r.base_position), xy(r.ball_position), xy(r.ball_linvel), r.command);
    let script_velocity = tracking(v_s, r.base_linvel);
    // The ball's velocity across the command, as a share of the command's speed (at most 1).
    let ball_lateral =
        if c_speed > 1e-3 { -((r.ball_linvel[1] * c_hat[0] - r.ball_linvel[0] * c_hat[1]).abs() / c_speed).min(1.0) } else { 0.0 };
    let turn_window = if r.in_turn_window { ball_direction } else { 0.0 };
    let ang_vel_xy = r.base_angvel_body[0].powi(2) + r.base_angvel_body[1].powi(2);
    let ball_step = r
        .feet_xy
        .iter()
        .map(|f| (-((f[0] - r.ball_position[0]).powi(2) + (f[1] - r.ball_position[1]).powi(2)) / 0.0064).exp())
        .sum::<f32>();
    [
        ref_joint_pos,
        orientation,
        contact_pattern,
        base_height,
        r.action_rate,
        r.torque_sq,
        r.joints_at_limit,
        feet_distance,
        ball_distance,
        approach_velocity,
        ball_heading,
        ball_in_view,
        ball_centered,
        ball_velocity,
        ball_velocity_projected,
        ball_speed,
        behind_ball,
        robot_velocity,
        ball_progress,
        ball_close,
        ball_direction,
        ball_touch,
        ball_front,
        foot_push,
        base_velocity,
        script_velocity,
        ball_lateral,
        turn_window,
        ang_vel_xy,
        ball_step,
    ]
}

/// The turn-test episodes' window (`command.held_turn_share`), s: the ball's direction before
/// the turn over this long before it, ...
pub const TURN_BEFORE_S: f32 = 1.5;
/// ... and after it from this long after the turn (the turn test's settle time) ...
pub const TURN_SETTLE_S: f32 = 1.0;
/// ... to this long after it (the turn test's paper-style window).
pub const TURN_WINDOW_S: f32 = crate::protocols::TURN_HOLD_S as f32;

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

fn policy_steps(s: f32) -> u32 {
    (s / POLICY_PERIOD_S as f32).round() as u32
}

/// A turn-test episode's turn and what the ball did around it: the training-time turn metric
/// (`episode/turn_completed`, `turn_error`, `turn_sign`), the direction of the ball's
/// displacement over [turn − 1.5 s, turn] against that over [turn + 1 s, turn + 4 s] — the
/// chords of `dribble_core::evaluation::turn_result`'s two line fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldTurn {
    /// The policy step after which the command turns (steps taken).
    pub at_step: u32,
    /// The turn, rad, left positive.
    pub angle: f32,
    before: [f32; 2],
    after: [f32; 2],
}

impl HeldTurn {
    /// A turn after `at_step` policy steps by `angle` rad.
    #[must_use]
    pub fn new(at_step: u32, angle: f32) -> Self {
        Self { at_step, angle, before: [0.0; 2], after: [0.0; 2] }
    }

    /// Takes the ball's velocity after `steps` policy steps.
    pub fn observe(&mut self, steps: u32, ball_velocity: [f32; 2]) {
        let (t, b, s, w) = (steps, self.at_step, policy_steps(TURN_SETTLE_S), policy_steps(TURN_WINDOW_S));
        let sum = if t + policy_steps(TURN_BEFORE_S) > b && t <= b {
            &mut self.before
        } else if t > b + s && t <= b + w {
            &mut self.after
        } else {
            return;
        };
        sum[0] += ball_velocity[0];
        sum[1] += ball_velocity[1];
    }

    /// Whether the step that makes `steps` lies in the turn's window: after the command turned,
    /// at most `TURN_WINDOW_S` after it (`turn_window`'s gate).
    #[must_use]
    pub fn in_window(&self, steps: u32) -> bool {
        steps > self.at_step && steps <= self.at_step + policy_steps(TURN_WINDOW_S)
    }

    /// The ball's direction change, rad (left positive), once `steps` cover the window.
    #[must_use]
    pub fn change(&self, steps: u32) -> Option<f32> {
        if steps < self.at_step + policy_steps(TURN_WINDOW_S) {
            return None;
        }
        let (after, before) = (self.after[1].atan2(self.after[0]), self.before[1].atan2(self.before[0]));
        Some(dribble_core::evaluation::angle_diff(f64::from(after), f64::from(before)) as f32)
    }

    /// (completed, relative direction error, sign agreement) after `steps`; the last two NaN
    /// when the episode ended before the window did.
    #[must_use]
    pub fn metrics(&self, steps: u32) -> [f32; 3] {
        match self.change(steps) {
            Some(c) => [1.0, (c - self.angle).abs() / self.angle.abs(), if c * self.angle > 0.0 { 1.0 } else { 0.0 }],
            None => [0.0, f32::NAN, f32::NAN],
        }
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
        let Some(spec) = dribble_core::task::dribble_for_joints(scenes.n_joints()) else {
            bail!("{} has {} joints; dribble needs {}", robot.display(), scenes.n_joints(), dribble_core::task::DRIBBLE_ROBOTS);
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
        let c = &self.cfg.command;
        let now = self.runs[i].command;
        if resample && c.turn_share > 0.0 && now[0].hypot(now[1]) > 1e-3 && self.rng.uniform(0.0, 1.0) < c.turn_share {
            let side = if self.rng.uniform(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
            let angle = now[1].atan2(now[0]) + side * self.rng.uniform(c.turn_deg[0], c.turn_deg[1]).to_radians();
            let speed = self.rng.uniform(c.speed[0], c.speed[1]);
            self.counters.turns += 1;
            [speed * angle.cos(), speed * angle.sin()]
        } else if self.rng.uniform(0.0, 1.0) < c.zero_share {
            [0.0; 2]
        } else {
            self.moving_command(i)
        }
    }

    /// A command drawn without the zero share: around the robot → ball direction
    /// (`toward_ball_deg`), else uniform in `vx` × `vy`.
    fn moving_command(&mut self, i: usize) -> [f32; 2] {
        let c = &self.cfg.command;
        if c.toward_ball_deg > 0.0 {
            let (spread, speed) = (c.toward_ball_deg, c.speed);
            self.toward_ball(i, spread, speed)
        } else {
            [self.rng.uniform(c.vx[0], c.vx[1]), self.rng.uniform(c.vy[0], c.vy[1])]
        }
    }

    /// A command along scene `i`'s robot → ball direction turned by up to ±`spread_deg`, its
    /// speed uniform in `speed`.
    fn toward_ball(&mut self, i: usize, spread_deg: f32, speed: [f32; 2]) -> [f32; 2] {
        let s = &self.states[i];
        let toward = (s.ball_position[1] - s.base_position[1]).atan2(s.ball_position[0] - s.base_position[0]);
        let angle = toward + self.rng.uniform(-spread_deg, spread_deg).to_radians();
        let speed = self.rng.uniform(speed[0], speed[1]);
        [speed * angle.cos(), speed * angle.sin()]
    }

    /// A turn drill's first command and turn (`env.dribble.drill`; the ball already placed).
    fn draw_drill_turn(&mut self, i: usize) -> ([f32; 2], HeldTurn) {
        let d = self.cfg.drill.clone();
        let command = self.toward_ball(i, d.toward_ball_deg, d.speed);
        (command, self.draw_turn(d.turn_at_s, d.turn_deg))
    }

    /// A held turn at a time uniform in `at_s` (s) by an angle uniform in `deg`, left or right.
    fn draw_turn(&mut self, at_s: [f32; 2], deg: [f32; 2]) -> HeldTurn {
        let at = policy_steps(self.rng.uniform(at_s[0], at_s[1]));
        let side = if self.rng.uniform(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
        let angle = side * self.rng.uniform(deg[0], deg[1]).to_radians();
        HeldTurn::new(at, angle)
    }

    /// A turn-test episode's first command and turn (`command.held_turn_share`), or `None`.
    fn draw_held_turn(&mut self, i: usize) -> Option<([f32; 2], HeldTurn)> {
        let c = self.cfg.command.clone();
        if c.held_turn_share <= 0.0 || self.rng.uniform(0.0, 1.0) >= c.held_turn_share {
            return None;
        }
        let command = self.moving_command(i);
        Some((command, self.draw_turn(c.held_turn_at_s, c.held_turn_deg)))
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
        let g = rotate_inv(s.base_orientation, [0.0, 0.0, -1.0]);
        h < self.cfg.fall_height || -g[2] < self.cfg.fall_tilt_deg.to_radians().cos()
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
            let lost = !fell && self.cfg.ball_lost_distance > 0.0 && dist > self.cfg.ball_lost_distance;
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

    fn switch_stage(&mut self, stage: u32, cfg: &dribble_core::config::TrainConfig) -> Result<()> {
        self.apply_task(cfg.curriculum.task(stage, &cfg.env.dribble))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::StepBuffers;

    fn t1() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml")
    }

    fn flat() -> DribbleConfig {
        let mut cfg = DribbleConfig::default();
        cfg.terrain.flat = 1.0;
        cfg.terrain.rough = 0.0;
        cfg.terrain.slope = 0.0;
        cfg
    }

    fn upright_at(x: f32, y: f32) -> RewardInputs {
        RewardInputs {
            base_position: [x, y, 0.68],
            base_orientation: [0.0, 0.0, 0.0, 1.0],
            ref_error: vec![0.0; 12],
            contacts: [true, true],
            stance: [true, true],
            foot_z: 0.06,
            feet_xy: [[0.0, 0.125], [0.0, -0.125]],
            ball_position: [5.0, 0.0, 0.11],
            ..RewardInputs::default()
        }
    }

    #[test]
    fn at_the_start_the_ball_is_about_10_m_away_and_the_doubled_view_sees_it() {
        let cfg = flat();
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 4, 3, None, &cfg).expect("env");
        for i in 0..4 {
            let s = env.state(i);
            let d = ((s.ball_position[0] - s.base_position[0]).powi(2) + (s.ball_position[1] - s.base_position[1]).powi(2)).sqrt();
            assert!((9.0..=11.0).contains(&d), "ball {d} m away");
            assert!(env.runs[i].in_view_offset.is_some(), "a ball 10 m away within ±45° is in the doubled view");
        }
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, 4));
        for _ in 0..25 {
            env.observe(&mut b.slices());
            env.step(&mut b.slices());
        }
        let s = env.state(0);
        let feet = env.scenes().scene(0).foot_positions();
        println!(
            "base z {:.3}, feet z {:.3} {:.3}, base over feet {:.3}, feet apart {:.3}",
            s.base_position[2],
            feet[0][2],
            feet[1][2],
            s.base_position[2] - feet[0][2].min(feet[1][2]),
            ((feet[0][0] - feet[1][0]).powi(2) + (feet[0][1] - feet[1][1]).powi(2)).sqrt()
        );
        assert!(b.reward.iter().all(|r| r.is_finite()));
        let sum: f32 = b.reward_terms[..N_TERMS].iter().sum();
        assert!((sum - b.reward[0]).abs() < 1e-4, "the terms add up to the reward");
        // After half a second the perceived ball is where the true one is (the noise aside).
        env.observe(&mut b.slices());
        let (o, c) = (&b.obs[..OBS_DIM], &b.critic_obs[..CRITIC_OBS_DIM]);
        assert_eq!(o[38], 1.0, "in view");
        assert!(
            (o[36] - c[OBS_DIM]).abs() < 0.05 && (o[37] - c[OBS_DIM + 1]).abs() < 0.05,
            "perceived {:?} true {:?}",
            &o[36..38],
            &c[OBS_DIM..OBS_DIM + 2]
        );
    }

    #[test]
    fn a_closer_ball_scores_higher_and_so_does_walking_toward_it() {
        let cfg = DribbleConfig::default();
        let far = raw_terms(&upright_at(0.0, 0.0), &cfg);
        let near = raw_terms(&upright_at(4.0, 0.0), &cfg);
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        assert!(near[k("ball_distance")] > far[k("ball_distance")]);
        let mut walking = upright_at(0.0, 0.0);
        walking.base_linvel = [0.7, 0.0, 0.0];
        let mut away = upright_at(0.0, 0.0);
        away.base_linvel = [-0.7, 0.0, 0.0];
        let (w, a, still) = (raw_terms(&walking, &cfg), raw_terms(&away, &cfg), far);
        assert!(w[k("approach_velocity")] > still[k("approach_velocity")] && still[k("approach_velocity")] > a[k("approach_velocity")]);
        // Facing away from the ball scores lower on heading.
        let mut turned = upright_at(0.0, 0.0);
        turned.base_orientation = [0.0, 0.0, 1.0, 0.0];
        assert!(raw_terms(&turned, &cfg)[k("ball_heading")] < far[k("ball_heading")]);
    }

    #[test]
    fn in_view_scores_higher_than_out_of_view_and_centred_higher_than_at_the_edge() {
        let cfg = DribbleConfig::default();
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        let mut r = upright_at(0.0, 0.0);
        let out = raw_terms(&r, &cfg);
        r.in_view_offset = Some(0.9);
        let edge = raw_terms(&r, &cfg);
        r.in_view_offset = Some(0.0);
        let centre = raw_terms(&r, &cfg);
        assert!(edge[k("ball_in_view")] > out[k("ball_in_view")]);
        assert!(centre[k("ball_centered")] > edge[k("ball_centered")] && edge[k("ball_centered")] > out[k("ball_centered")]);
    }

    #[test]
    fn a_gait_in_phase_with_the_clock_scores_higher_than_against_it() {
        let cfg = DribbleConfig::default();
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        let mut with = upright_at(0.0, 0.0);
        // Left swinging (stance right): the left foot is up, the right one down.
        with.stance = [false, true];
        with.contacts = [false, true];
        let mut against = with.clone();
        against.contacts = [true, false];
        assert!(raw_terms(&with, &cfg)[k("contact_pattern")] > raw_terms(&against, &cfg)[k("contact_pattern")]);
        // Tracking the reference beats missing it by 0.3 rad per joint.
        let mut off = with.clone();
        off.ref_error = vec![0.3; 12];
        assert!(raw_terms(&with, &cfg)[k("ref_joint_pos")] > raw_terms(&off, &cfg)[k("ref_joint_pos")]);
    }

    #[test]
    fn tilt_height_and_feet_terms_prefer_the_upright_stance() {
        let cfg = DribbleConfig::default();
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        let up = raw_terms(&upright_at(0.0, 0.0), &cfg);
        let mut tilted = upright_at(0.0, 0.0);
        let a = 20f32.to_radians() / 2.0;
        tilted.base_orientation = [a.sin(), 0.0, 0.0, a.cos()];
        assert!(raw_terms(&tilted, &cfg)[k("orientation")] < up[k("orientation")]);
        let mut low = upright_at(0.0, 0.0);
        low.base_position[2] = 0.5;
        assert!(raw_terms(&low, &cfg)[k("base_height")] < up[k("base_height")]);
        let mut crossed = upright_at(0.0, 0.0);
        crossed.feet_xy = [[0.0, 0.025], [0.0, -0.025]];
        assert!(raw_terms(&crossed, &cfg)[k("feet_distance")] < up[k("feet_distance")]);
        // Penalties are raw magnitudes the (negative) weights turn into costs.
        let w = cfg.rewards.as_array();
        assert!(w[k("action_rate")] < 0.0 && w[k("torques")] < 0.0 && w[k("joint_limits")] < 0.0);
        let mut command = upright_at(0.0, 0.0);
        command.command = [1.0, 0.0];
        command.ball_linvel = [1.0, 0.0, 0.0];
        assert!(raw_terms(&command, &cfg)[k("ball_velocity")] > up[k("ball_velocity")] - 1.0 + 0.5, "tracking the command scores");
    }

    #[test]
    fn the_projected_ball_velocity_scores_the_ball_moving_along_the_command_at_its_speed() {
        let cfg = DribbleConfig::default();
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        let p = k("ball_velocity_projected");
        let with = |cmd: [f32; 2], v: [f32; 2]| {
            let mut r = upright_at(0.0, 0.0);
            r.command = cmd;
            r.ball_linvel = [v[0], v[1], 0.0];
            raw_terms(&r, &cfg)
        };
        // Along the command at its speed: 1; the formula exp(−(v·ĉ − ‖c‖)²/0.25) elsewhere.
        assert!((with([1.0, 0.0], [1.0, 0.0])[p] - 1.0).abs() < 1e-6);
        assert!((with([0.0, 1.0], [0.3, 1.0])[p] - 1.0).abs() < 1e-6, "a sideways part does not count in the projection");
        let half = with([1.0, 0.0], [0.5, 0.0])[p];
        assert!((half - (-0.25f32 / 0.25).exp()).abs() < 1e-6, "{half}");
        // The kernel's width is the config's (`velocity_width_m2_s2`), in every tracking term.
        let strict = DribbleConfig { velocity_width_m2_s2: 0.1, ..DribbleConfig::default() };
        let mut r = upright_at(0.0, 0.0);
        (r.command, r.ball_linvel, r.base_linvel) = ([1.0, 0.0], [0.7, 0.0, 0.0], [0.6, 0.0, 0.0]);
        let t = raw_terms(&r, &strict);
        let e = |err: f32| (-err * err / 0.1).exp();
        for (term, want) in [("ball_velocity", e(0.3)), ("ball_velocity_projected", e(0.3)), ("base_velocity", e(0.4))] {
            assert!((t[k(term)] - want).abs() < 1e-6, "{term}: {} against {want}", t[k(term)]);
        }
        assert!(t[k("ball_velocity")] < raw_terms(&r, &cfg)[k("ball_velocity")], "stricter pays a slow ball less");
        assert!(with([1.0, 0.0], [-1.0, 0.0])[p] < 1e-6, "against the command");
        // The command's direction is what counts, not its frame: a diagonal command.
        let s = std::f32::consts::FRAC_1_SQRT_2;
        assert!((with([s, s], [s, s])[p] - 1.0).abs() < 1e-6);
        // A zero command asks the ball to rest.
        assert!((with([0.0, 0.0], [0.0, 0.0])[p] - 1.0).abs() < 1e-6 && with([0.0, 0.0], [0.5, 0.0])[p] < 0.4);
        // The robot's own velocity along the command, behind the ball (at (5, 0) from the
        // robot at the origin): full for a command +x, nothing for one +y, beside the ball.
        let mut walking = upright_at(0.0, 0.0);
        walking.command = [0.8, 0.0];
        walking.base_linvel = [0.8, 0.2, 0.0];
        let rv = k("robot_velocity");
        assert!((raw_terms(&walking, &cfg)[rv] - 1.0).abs() < 1e-6);
        walking.base_linvel = [0.0, 0.0, 0.0];
        assert!(raw_terms(&walking, &cfg)[rv] < 0.1, "standing still under a 0.8 m/s command");
        walking.command = [0.0, 0.8];
        walking.base_linvel = [0.2, 0.8, 0.0];
        assert!(raw_terms(&walking, &cfg)[rv].abs() < 1e-6, "walking off the ball the command's way");
        walking.command = [0.4, 0.4];
        walking.base_linvel = [0.4, 0.4, 0.0];
        let diagonal = raw_terms(&walking, &cfg)[rv];
        assert!((diagonal - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-5, "45° off behind the ball: cos 45°, {diagonal}");
        // Ball speed: the norm against the command's.
        assert!((with([0.0, 1.0], [1.0, 0.0])[k("ball_speed")] - 1.0).abs() < 1e-6);
        assert!(with([1.0, 0.0], [0.0, 0.0])[k("ball_speed")] < 0.2);
        // Progress: linear along the command, capped at its speed, negative against it.
        let g = k("ball_progress");
        assert!((with([0.0, 1.0], [1.0, 0.0])[g]).abs() < 1e-6, "the old way after a 90° turn: 0");
        assert!((with([0.0, 1.0], [1.0, 0.25])[g] - 0.25).abs() < 1e-6, "starting the new way: at once");
        assert!((with([0.0, 0.5], [0.0, 2.0])[g] - 1.0).abs() < 1e-6, "capped at 1");
        assert!((with([1.0, 0.0], [-0.5, 0.0])[g] + 0.5).abs() < 1e-6, "against the command");
        assert!((with([0.0, 0.0], [0.3, 0.4])[g] + 0.5).abs() < 1e-6, "a zero command: the ball's speed, negated");
    }

    #[test]
    fn ball_touch_pays_the_step_that_brings_the_ball_nearer_the_command() {
        let cfg = DribbleConfig::default();
        let k = DRIBBLE.reward_terms.iter().position(|t| *t == "ball_touch").expect("term");
        let touch = |cmd: [f32; 2], before: [f32; 2], after: [f32; 2]| {
            let mut r = upright_at(0.0, 0.0);
            r.command = cmd;
            r.ball_linvel_prev = [before[0], before[1], 0.0];
            r.ball_linvel = [after[0], after[1], 0.0];
            raw_terms(&r, &cfg)[k]
        };
        let at = |speed: f32, deg: f32| [speed * deg.to_radians().cos(), speed * deg.to_radians().sin()];
        let err = |v: [f32; 2]| (v[0] - 1.0).hypot(v[1]);
        // A touch turning a 0.7 m/s ball from 45° to 30° off a 1 m/s command: +0.18.
        let turned = touch([1.0, 0.0], at(0.7, 45.0), at(0.7, 30.0));
        assert!((turned - (err(at(0.7, 45.0)) - err(at(0.7, 30.0)))).abs() < 1e-6 && (turned - 0.18).abs() < 0.005, "{turned}");
        // The same touch the other way costs as much; a ball left alone earns nothing.
        assert!((touch([1.0, 0.0], at(0.7, 30.0), at(0.7, 45.0)) + turned).abs() < 1e-6);
        assert_eq!(touch([1.0, 0.0], at(0.7, 30.0), at(0.7, 30.0)), 0.0);
        // Exact: a ball stopped under a command along x from 1 m/s the wrong way: 2 − 1.
        assert!((touch([1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]) - 1.0).abs() < 1e-6);
        // A zero command: the ball slowed from 0.5 to 0.3 m/s pays 0.2.
        assert!((touch([0.0, 0.0], [0.3, 0.4], [0.18, 0.24]) - 0.2).abs() < 1e-6);
        // Over an episode it telescopes: kicks and rolls sum to the first error minus the last.
        let path = [at(0.2, 80.0), at(1.4, 60.0), at(1.3, 58.0), at(0.9, 20.0), at(0.85, 19.0), at(1.0, 2.0)];
        let sum: f32 = path.windows(2).map(|w| touch([1.0, 0.0], w[0], w[1])).sum();
        assert!((sum - (err(path[0]) - err(path[5]))).abs() < 1e-5, "{sum}");
        // Rolling friction on a ball along the command: small per step (−0.01 m/s per 20 ms).
        assert!(touch([1.0, 0.0], [0.8, 0.0], [0.79, 0.0]).abs() <= 0.0100001);
    }

    #[test]
    fn ball_front_pays_the_ball_at_one_point_before_the_feet_in_the_heading_frame() {
        let cfg = DribbleConfig::default();
        let k = DRIBBLE.reward_terms.iter().position(|t| *t == "ball_front").expect("term");
        // The robot at (1, 2) facing `yaw`; the ball `ahead` m in front of it and `left` m to its left.
        let front = |yaw: f32, ahead: f32, left: f32| {
            let mut r = upright_at(1.0, 2.0);
            r.base_orientation = [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()];
            let (c, s) = (yaw.cos(), yaw.sin());
            r.ball_position = [1.0 + ahead * c - left * s, 2.0 + ahead * s + left * c, 0.11];
            raw_terms(&r, &cfg)[k]
        };
        for yaw in [0.0f32, 1.2, -2.5] {
            assert!((front(yaw, 0.3, 0.0) - 1.0).abs() < 1e-5, "at the point, facing {yaw}");
            // 15 cm off, ahead, behind or beside: 1/e; 30 cm: e^−4.
            for (a, l) in [(0.45, 0.0), (0.15, 0.0), (0.3, 0.15), (0.3, -0.15)] {
                assert!((front(yaw, a, l) - (-1.0f32).exp()).abs() < 1e-4, "{a}, {l} facing {yaw}: {}", front(yaw, a, l));
            }
            assert!((front(yaw, 0.3, 0.3) - (-4.0f32).exp()).abs() < 1e-4);
        }
        // The ball 0.3 m away but beside the robot: `ball_close` pays it in full, this term not.
        assert!(front(0.0, 0.0, 0.3) < 0.02);
        // The point and width are the config's.
        let wide = DribbleConfig { ball_front_m: [0.4, 0.1], ball_front_width_m: 0.3, ..DribbleConfig::default() };
        let mut r = upright_at(0.0, 0.0);
        r.ball_position = [0.7, 0.1, 0.11];
        assert!((raw_terms(&r, &wide)[k] - (-1.0f32).exp()).abs() < 1e-4);
    }

    #[test]
    fn foot_push_pays_a_foot_at_the_push_point_behind_the_ball_along_the_command() {
        let cfg = DribbleConfig::default();
        let k = DRIBBLE.reward_terms.iter().position(|t| *t == "foot_push").expect("term");
        let w = cfg.foot_push_width_m;
        let expect = |d: f32| 0.5 * ((-(d / w).powi(2)).exp() + (-(d / (3.0 * w)).powi(2)).exp());
        // The ball at (0.5, 0); the left foot at `left`, the right one at `right`, the command `cmd`.
        let push = |cmd: [f32; 2], left: [f32; 2], right: [f32; 2]| {
            let mut r = upright_at(0.0, 0.0);
            r.ball_position = [0.5, 0.0, 0.11];
            r.command = cmd;
            r.feet_xy = [left, right];
            raw_terms(&r, &cfg)[k]
        };
        // A straight command: the point is 0.2 m behind the ball, (0.3, 0); speed does not matter.
        assert!((push([1.0, 0.0], [0.3, 0.0], [0.0, -0.2]) - 1.0).abs() < 1e-6);
        assert!((push([0.3, 0.0], [0.0, 0.1], [0.3, -0.1]) - expect(0.1)).abs() < 1e-6);
        // A left 90° command: the point is at the ball's right, (0.5, −0.2). The right foot there
        // pays in full; the same feet straight behind the ball earn only their 0.28 m.
        assert!((push([0.0, 1.0], [0.1, 0.1], [0.5, -0.2]) - 1.0).abs() < 1e-6);
        let behind = push([0.0, 1.0], [0.3, 0.1], [0.3, -0.1]);
        assert!((behind - expect(0.2f32.hypot(0.1))).abs() < 1e-6, "{behind}");
        // ... and a foot at the ball's left (the wrong side for a left push) is farther still.
        assert!(push([0.0, 1.0], [0.5, 0.2], [0.0, -0.5]) < push([0.0, 1.0], [0.3, 0.0], [0.0, -0.5]));
        // Mirror: a right 90° command and mirrored feet pay the same.
        let (l, rr) = ([0.35, 0.12], [0.2, -0.15]);
        let mirrored = push([0.0, -1.0], [rr[0], -rr[1]], [l[0], -l[1]]);
        assert!((push([0.0, 1.0], l, rr) - mirrored).abs() < 1e-6);
        // A zero command has no push point.
        assert_eq!(push([0.0, 0.0], [0.3, 0.0], [0.3, 0.0]), 0.0);
        // The offset and width are the config's.
        let near = DribbleConfig { foot_push_offset_m: 0.1, foot_push_width_m: 0.3, ..DribbleConfig::default() };
        let mut r = upright_at(0.0, 0.0);
        r.ball_position = [0.5, 0.0, 0.11];
        r.command = [1.0, 0.0];
        r.feet_xy = [[0.4, 0.3], [5.0, 5.0]];
        let v = raw_terms(&r, &near)[k];
        assert!((v - 0.5 * ((-1.0f32).exp() + (-1.0f32 / 9.0).exp())).abs() < 1e-6, "{v}");
    }

    #[test]
    fn base_velocity_pays_the_base_walking_at_the_command_every_way_it_points() {
        let cfg = DribbleConfig::default();
        let k = DRIBBLE.reward_terms.iter().position(|t| *t == "base_velocity").expect("term");
        // The robot faces +x at (0, 0), the ball 10 m ahead; `v` its base velocity.
        let walk = |cmd: [f32; 2], v: [f32; 2]| {
            let mut r = upright_at(0.0, 0.0);
            r.ball_position = [10.0, 0.0, 0.11];
            r.command = cmd;
            r.base_linvel = [v[0], v[1], 0.05];
            raw_terms(&r, &cfg)[k]
        };
        // On the command: 1, whichever way it points from the heading (sideways and backward too).
        for c in [[0.5, 0.0], [0.0, 0.5], [-0.4, 0.0], [0.3, -0.4], [0.0, 0.0]] {
            assert!((walk(c, c) - 1.0).abs() < 1e-6, "{c:?}");
        }
        // 0.5 m/s off (any way): e^−1; standing still under a sideways 0.5 m/s command: e^−1 too.
        assert!((walk([0.0, 0.5], [0.5, 0.5]) - (-1.0f32).exp()).abs() < 1e-6);
        assert!((walk([0.0, 0.5], [0.0, 0.0]) - (-1.0f32).exp()).abs() < 1e-6);
        // Walking forward at 0.5 under a sideways command earns e^−2, less than standing: unlike
        // `robot_velocity`'s projection, the wrong way is not the same as no way.
        assert!((walk([0.0, 0.5], [0.5, 0.0]) - (-2.0f32).exp()).abs() < 1e-6);
        // A zero command pays standing still.
        assert!((walk([0.0, 0.0], [0.0, 0.5]) - (-1.0f32).exp()).abs() < 1e-6);
    }

    #[test]
    fn script_velocity_pays_the_base_walking_where_the_scripted_dribbler_would() {
        let cfg = DribbleConfig::default();
        let k = DRIBBLE.reward_terms.iter().position(|t| *t == "script_velocity").expect("term");
        // The robot faces +x at (0, 0), the ball at rest 0.3 m ahead; `v` its base velocity.
        let at = |cfg: &DribbleConfig, cmd: [f32; 2], v: [f32; 2]| {
            let mut r = upright_at(0.0, 0.0);
            r.ball_position = [0.3, 0.0, 0.11];
            r.command = cmd;
            r.base_linvel = [v[0], v[1], 0.05];
            raw_terms(&r, cfg)[k]
        };
        // Straight on: the base stands at the push point (0.3 m behind the ball), so the script
        // walks through the ball at the command's speed: 1 there, e^−4 standing.
        assert!((at(&cfg, [1.0, 0.0], [1.0, 0.0]) - 1.0).abs() < 1e-6);
        assert!((at(&cfg, [1.0, 0.0], [0.0, 0.0]) - (-4.0f32).exp()).abs() < 1e-6);
        // ... at most `script_max_speed_m_s`: capped at 0.6, the same walk is 0.4 m/s too fast.
        let slow = DribbleConfig { script_max_speed_m_s: 0.6, ..DribbleConfig::default() };
        assert!((at(&slow, [1.0, 0.0], [1.0, 0.0]) - (-0.64f32).exp()).abs() < 1e-6);
        // A left 90° command: the push point is at the ball's right, and the base, beside the
        // ball's wrong side, is sent back and right round it (the script's own arithmetic).
        let s = crate::protocols::WalkerScript { max_speed: 1.2, ..crate::protocols::WalkerScript::default() };
        let v_s = s.base_command([0.0, 0.0], [0.3, 0.0], [0.0, 0.0], [0.0, 1.0]);
        assert!(v_s[0] < 0.0 && v_s[1] < 0.0, "{v_s:?}");
        assert!((at(&cfg, [0.0, 1.0], v_s) - 1.0).abs() < 1e-6);
        // Walking on through the ball, or straight the new way, pays less than going round.
        assert!(at(&cfg, [0.0, 1.0], [1.0, 0.0]) < 0.05);
        assert!(at(&cfg, [0.0, 1.0], [0.0, 1.0]) < 0.05);
    }

    #[test]
    fn ball_lateral_costs_the_ball_s_motion_across_the_command_in_proportion_to_its_speed() {
        let cfg = DribbleConfig::default();
        let k = DRIBBLE.reward_terms.iter().position(|t| *t == "ball_lateral").expect("term");
        let with = |cmd: [f32; 2], v: [f32; 2]| {
            let mut r = upright_at(0.0, 0.0);
            r.command = cmd;
            r.ball_linvel = [v[0], v[1], 0.0];
            raw_terms(&r, &cfg)[k]
        };
        let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
        // On the command's line, either way along it: nothing.
        assert!(close(with([1.0, 0.0], [0.8, 0.0]), 0.0) && close(with([1.0, 0.0], [-0.5, 0.0]), 0.0));
        // A left 90° command with the ball still rolling +x at 0.75 m/s: −0.75; slowed to 0.3: −0.3
        // (the trap pays before the ball moves the new way); the same to the right.
        assert!(close(with([0.0, 1.0], [0.75, 0.0]), -0.75));
        assert!(close(with([0.0, 1.0], [0.3, 0.0]), -0.3));
        assert!(close(with([0.0, -1.0], [0.75, 0.0]), -0.75));
        // As a share of the command's speed, at most 1; 45° off a 0.5 m/s command at 0.5 m/s.
        assert!(close(with([0.0, 0.5], [0.75, 0.0]), -1.0));
        let h = std::f32::consts::FRAC_1_SQRT_2;
        assert!(close(with([0.5 * h, 0.5 * h], [0.5, 0.0]), -h), "{}", with([0.5 * h, 0.5 * h], [0.5, 0.0]));
        // A zero command: nothing (`ball_progress` asks a zero command's ball to stop).
        assert!(close(with([0.0, 0.0], [0.75, 0.4]), 0.0));
    }

    #[test]
    fn turn_window_pays_ball_direction_only_inside_a_held_turn_s_window() {
        let cfg = DribbleConfig::default();
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        let with = |inside: bool, v: [f32; 2]| {
            let mut r = upright_at(0.0, 0.0);
            r.command = [0.0, 1.0];
            r.ball_linvel = [v[0], v[1], 0.0];
            r.in_turn_window = inside;
            raw_terms(&r, &cfg)
        };
        for v in [[0.0, 0.8], [0.5, 0.5], [0.75, 0.0], [0.0, 0.1]] {
            let (inside, outside) = (with(true, v), with(false, v));
            assert!((inside[k("turn_window")] - inside[k("ball_direction")]).abs() < 1e-7, "{v:?}");
            assert_eq!(outside[k("turn_window")], 0.0, "{v:?}");
            // The gate changes no other term.
            for j in (0..N_TERMS).filter(|j| *j != k("turn_window")) {
                assert_eq!(inside[j], outside[j], "term {j}");
            }
        }
        // Inside: 1 for the ball rolling the new way at ≥ 0.3 m/s, 0.5·(e^{−(π/4)²/0.05} + e^{−(π/4)²/0.5})
        // at 45° off it, and a third of that at 0.1 m/s along it.
        assert!((with(true, [0.0, 0.8])[k("turn_window")] - 1.0).abs() < 1e-6);
        let q = std::f32::consts::FRAC_PI_4.powi(2);
        let at45 = 0.5 * ((-q / 0.05).exp() + (-q / 0.5).exp());
        assert!((with(true, [0.5, 0.5])[k("turn_window")] - at45).abs() < 1e-5);
        assert!((with(true, [0.0, 0.1])[k("turn_window")] - 1.0 / 3.0).abs() < 1e-6);
    }

    #[test]
    fn ball_velocity_direction_and_the_penalties_have_their_exact_values() {
        let cfg = DribbleConfig::default();
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        let with = |cmd: [f32; 2], v: [f32; 2]| {
            let mut r = upright_at(0.0, 0.0);
            r.command = cmd;
            r.ball_linvel = [v[0], v[1], 0.0];
            raw_terms(&r, &cfg)
        };
        let close = |a: f32, b: f32| (a - b).abs() < 1e-5;
        // ball_velocity: exp(−‖v_cmd − v_ball‖² / 0.25).
        let bv = k("ball_velocity");
        assert!(close(with([1.0, 0.0], [1.0, 0.0])[bv], 1.0));
        assert!(close(with([1.0, 0.0], [0.5, 0.0])[bv], (-1.0f32).exp()), "0.5 m/s short: e^−1");
        assert!(close(with([0.0, 1.0], [1.0, 0.0])[bv], (-8.0f32).exp()), "a 90° turn ignored: e^−8");
        assert!(close(with([0.0, 0.0], [0.3, 0.4])[bv], (-1.0f32).exp()), "a zero command: the ball's speed");
        // ball_direction: s·½[exp(−θ²/0.05) + exp(−θ²/0.5)], s = min(1, ‖v‖/0.3).
        let dir = k("ball_direction");
        let expect = |deg: f32| {
            let t = deg.to_radians();
            0.5 * ((-t * t / 0.05).exp() + (-t * t / 0.5).exp())
        };
        for (deg, value) in [(0.0, 1.0), (10.0, 0.7423), (20.0, 0.4356), (45.0, 0.1456), (90.0, 0.0036)] {
            assert!((expect(deg) - value).abs() < 1e-4, "{deg}°: {}", expect(deg));
            for side in [1.0f32, -1.0] {
                let a = (side * deg).to_radians();
                let got = with([0.8, 0.0], [1.1 * a.cos(), 1.1 * a.sin()])[dir];
                assert!((got - value).abs() < 1e-4, "{}°: {got}", side * deg);
            }
        }
        assert!(close(with([0.0, 0.5], [0.0, 0.15])[dir], 0.5), "a slow ball on the line: its speed over 0.3 m/s");
        assert_eq!(with([0.0, 0.0], [1.0, 0.0])[dir], 0.0, "a zero command has no direction");
        assert_eq!(with([1.0, 0.0], [0.0, 0.0])[dir], 0.0, "a ball at rest has none");
        // Wider (ball_direction_widths_rad2 [0.05, 2]): a ball still rolling the old way after
        // a 90° turn scores ½e^−(π/2)²/2 = 0.146 where the default pays 0.004, so the first
        // deflection pays.
        let wide = DribbleConfig { ball_direction_widths_rad2: [0.05, 2.0], ..DribbleConfig::default() };
        let mut r = upright_at(0.0, 0.0);
        (r.command, r.ball_linvel) = ([0.0, 1.0], [1.0, 0.0, 0.0]);
        let t = std::f32::consts::FRAC_PI_2;
        assert!(close(raw_terms(&r, &wide)[dir], 0.5 * ((-t * t / 0.05).exp() + (-t * t / 2.0).exp())));
        assert!((raw_terms(&r, &wide)[dir] - 0.1456).abs() < 1e-3, "{}", raw_terms(&r, &wide)[dir]);
        // The penalties are the raw quantities (their weights are negative).
        let mut r = upright_at(0.0, 0.0);
        r.action_rate = 0.37;
        r.torque_sq = 1234.5;
        r.joints_at_limit = 3.0;
        r.base_angvel_body = [0.5, -2.0, 7.0];
        let t = raw_terms(&r, &cfg);
        assert_eq!([t[k("action_rate")], t[k("torques")], t[k("joint_limits")]], [0.37, 1234.5, 3.0]);
        // ang_vel_xy: the roll and pitch rates squared, the yaw rate (the turn itself) free.
        assert_eq!(t[k("ang_vel_xy")], 0.25 + 4.0);
        // ball_step: Σ_feet exp(−(d/0.08)²) — the feet at (0, ±0.125), the ball at (5, 0): 0;
        // a foot on the ball 1, one 8 cm from it e^−1, one beside it pushing (0.16 m) e^−4.
        assert_eq!(t[k("ball_step")], 0.0);
        for (left, right, expect) in
            [([5.0, 0.0], [4.5, 0.0], 1.0), ([5.08, 0.0], [9.0, 9.0], (-1.0f32).exp()), ([5.0, 0.16], [5.0, -0.16], 2.0 * (-4.0f32).exp())]
        {
            r.feet_xy = [left, right];
            let got = raw_terms(&r, &cfg)[k("ball_step")];
            assert!((got - expect).abs() < 1e-5, "feet {left:?} {right:?}: {got}, not {expect}");
        }
    }

    /// The command terms of the stage-2 reward (weighted, summed) with the robot 0.3 m behind
    /// the ball, both moving at `speed` m/s the way `moving_deg` points, under a 1 m/s command
    /// turned by `command_deg` from +x.
    fn command_reward(weights: &[f32; N_TERMS], command_deg: f32, moving_deg: f32, speed: f32) -> f32 {
        let (c, m) = (command_deg.to_radians(), moving_deg.to_radians());
        let mut r = upright_at(0.0, 0.0);
        let half = 0.5 * m;
        r.base_orientation = [0.0, 0.0, half.sin(), half.cos()];
        r.ball_position = [0.3 * m.cos(), 0.3 * m.sin(), 0.11];
        r.base_linvel = [speed * m.cos(), speed * m.sin(), 0.0];
        r.ball_linvel = r.base_linvel;
        r.command = [c.cos(), c.sin()];
        let cfg = DribbleConfig::default();
        let raw = raw_terms(&r, &cfg);
        let command_terms =
            ["ball_velocity", "ball_velocity_projected", "ball_speed", "behind_ball", "robot_velocity", "ball_progress", "ball_direction"];
        command_terms.iter().map(|n| DRIBBLE.reward_terms.iter().position(|t| t == n).expect("term")).map(|k| weights[k] * raw[k]).sum()
    }

    #[test]
    fn the_stage_2_reward_pays_a_correct_turn_clearly_more_than_ignoring_it() {
        // The weights of models/dribble-stage2-close (no direction term) against the stage-2
        // config's: the share of a correct turn's command reward that ignoring the turn keeps
        // (dribbling on straight at the same speed), and dribbling on straight 30 % faster.
        let shipped = {
            let mut w = DribbleConfig::default().rewards;
            (w.ball_velocity, w.ball_velocity_projected, w.ball_speed, w.behind_ball) = (2.0, 3.0, 0.5, 1.5);
            (w.robot_velocity, w.ball_progress, w.ball_close, w.ball_direction) = (3.0, 3.0, 4.0, 0.0);
            w.as_array()
        };
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/dribble-stage2.toml");
        let cfg = dribble_core::config::TrainConfig::from_toml(&std::fs::read_to_string(path).expect("stage-2 config")).expect("parse");
        let now = cfg.env.dribble.rewards.as_array();
        let kept = |w: &[f32; N_TERMS], deg: f32, speed: f32| command_reward(w, deg, 0.0, speed) / command_reward(w, deg, deg, 1.0);
        // The table (hypothesis 1 of the turn issue), both ways round.
        let table: Vec<[f32; 4]> = [10.0f32, 20.0, 40.0, 90.0]
            .iter()
            .map(|&deg| [kept(&shipped, deg, 1.0), kept(&now, deg, 1.0), kept(&shipped, deg, 1.3), kept(&now, deg, 1.3)])
            .collect();
        for (row, side) in table.iter().zip([10.0f32, 20.0, 40.0, 90.0]) {
            let mirrored = [kept(&shipped, -side, 1.0), kept(&now, -side, 1.0), kept(&shipped, -side, 1.3), kept(&now, -side, 1.3)];
            for (a, b) in row.iter().zip(mirrored) {
                assert!((a - b).abs() < 1e-5, "left and right alike: {row:?} {mirrored:?}");
            }
        }
        let [s10, s20, s40, s90] = [table[0][0], table[1][0], table[2][0], table[3][0]];
        let [n10, n20, n40, n90] = [table[0][1], table[1][1], table[2][1], table[3][1]];
        // The shipped reward barely sees a small turn: straight on keeps 97 % at 10°, 89 % at 20°.
        assert!(s10 > 0.95 && s20 > 0.85 && (0.55..0.7).contains(&s40) && s90 < 0.1, "{table:?}");
        // The stage-2 config's pays a correct turn clearly more at every angle.
        assert!(now[DRIBBLE.reward_terms.iter().position(|t| *t == "ball_direction").expect("term")] > 0.0);
        // (92 % at 10°, 79 % at 20°, 55 % at 40°: better, not yet sharp.)
        assert!(n10 < 0.93 && n20 < 0.8 && n40 < 0.56 && n90 < 0.1, "{table:?}");
        assert!(n10 < s10 - 0.04 && n20 < s20 - 0.08 && n40 < s40 - 0.08, "{table:?}");
        // Dribbling on straight and faster is no way out: still well under a correct turn.
        for row in &table[..3] {
            assert!(row[2] < 0.85 && row[3] < 0.8 && row[3] < row[2], "{table:?}");
        }
        assert!(table[3][2] < 0.1 && table[3][3] < 0.1, "{table:?}");
    }

    #[test]
    fn a_held_turn_measures_the_ball_s_turn_over_the_turn_test_s_window() {
        let at = 250; // 5 s
        let steps = |s: f32| policy_steps(s);
        // The ball rolls +x, and from 1 s after the turn on at 60° (the turn asked 90°).
        let run = |angle: f32, after_deg: f32, until: u32| {
            let mut h = HeldTurn::new(at, angle);
            let a = after_deg.to_radians();
            for t in 1..=until {
                let v = if t <= at + steps(0.5) {
                    [0.8, 0.0]
                } else if t <= at + steps(TURN_SETTLE_S) {
                    [0.0, -3.0]
                } else {
                    [0.8 * a.cos(), 0.8 * a.sin()]
                };
                h.observe(t, v);
            }
            h
        };
        let h = run(90f32.to_radians(), 60.0, at + steps(TURN_WINDOW_S));
        let c = h.change(at + steps(TURN_WINDOW_S)).expect("the window is over");
        assert!((c.to_degrees() - 60.0).abs() < 1e-3, "the settle time is not counted: {}", c.to_degrees());
        let [done, err, sign] = h.metrics(at + steps(TURN_WINDOW_S));
        assert_eq!(done, 1.0);
        assert!((err - 1.0 / 3.0).abs() < 1e-4 && sign == 1.0, "{err} {sign}");
        // The wrong way: error above 1, sign 0; right 45° asked, right 45° done: 0.
        let [_, err, sign] = run(90f32.to_radians(), -20.0, 2000).metrics(2000);
        assert!((err - 110.0 / 90.0).abs() < 1e-4 && sign == 0.0, "{err} {sign}");
        let [_, err, sign] = run(-45f32.to_radians(), -45.0, 2000).metrics(2000);
        assert!(err < 1e-4 && sign == 1.0, "{err} {sign}");
        // Before the window ends: not completed, no error.
        let m = run(1.0, 60.0, at + steps(TURN_WINDOW_S) - 1).metrics(at + steps(TURN_WINDOW_S) - 1);
        assert!(m[0] == 0.0 && m[1].is_nan() && m[2].is_nan(), "{m:?}");
        // Only 1.5 s before the turn count: a ball going −y long before does not.
        let mut h = HeldTurn::new(at, 0.5);
        for t in 1..=at + steps(TURN_WINDOW_S) {
            let v = if t + steps(TURN_BEFORE_S) <= at {
                [0.0, -1.0]
            } else if t <= at {
                [1.0, 0.0]
            } else {
                [0.5f32.cos(), 0.5f32.sin()]
            };
            h.observe(t, v);
        }
        assert!((h.change(at + steps(TURN_WINDOW_S)).expect("over") - 0.5).abs() < 1e-4);
    }

    #[test]
    fn turn_drills_start_at_the_feet_toward_the_ball_turn_once_and_end_early() {
        let mut cfg = flat();
        cfg.command.zero_share = 1.0; // the other episodes' commands are zero: told apart
        cfg.ball_distance = [3.0, 4.0];
        cfg.drill.share = 0.5;
        cfg.drill.turn_at_s = [1.5, 1.6];
        cfg.drill.turn_deg = [60.0, 70.0];
        cfg.drill.episode_s = 6.0;
        let n = 8;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), n, 7, None, &cfg).expect("env");
        for i in 0..n {
            env.scenes_mut().scene_mut(i).override_kp("Ankle", 400.0);
        }
        let drills: Vec<bool> = (0..n).map(|i| env.runs[i].held.is_some()).collect();
        assert!(drills.iter().any(|d| *d) && drills.iter().any(|d| !*d), "{drills:?}");
        assert_eq!(env.counters.drills, drills.iter().filter(|d| **d).count() as u64);
        for (i, drill) in drills.iter().enumerate() {
            let s = env.state(i);
            let to = [s.ball_position[0] - s.base_position[0], s.ball_position[1] - s.base_position[1]];
            let (d, c) = (to[0].hypot(to[1]), env.command(i));
            if *drill {
                assert!((0.39..=0.71).contains(&d), "the ball at the feet: {d} m");
                let yaw = yaw_roll_pitch(s.base_orientation)[0];
                let bearing = dribble_core::evaluation::angle_diff(f64::from(to[1].atan2(to[0])), f64::from(yaw)).to_degrees();
                assert!(bearing.abs() <= 15.5, "bearing {bearing}°");
                assert!((0.8..=1.2).contains(&c[0].hypot(c[1])), "the test's speed: {c:?}");
                let off = dribble_core::evaluation::angle_diff(f64::from(c[1].atan2(c[0])), f64::from(to[1].atan2(to[0])));
                assert!(off.to_degrees().abs() <= 10.5, "toward the ball: {}°", off.to_degrees());
                let h = env.runs[i].held.expect("a held turn");
                assert!((75..=80).contains(&h.at_step) && (60.0..=70.0).contains(&h.angle.to_degrees().abs()), "{h:?}");
            } else {
                assert!((2.99..=4.01).contains(&d) && c == [0.0, 0.0], "as without drills: {d} m, {c:?}");
            }
        }
        // A drill ends as a time-out at its 6 s (unless it falls first); the others run on to 20 s.
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, n));
        let mut ended = vec![None; n];
        for k in 1..=policy_steps(6.0) + 5 {
            env.step(&mut b.slices());
            for (i, e) in ended.iter_mut().enumerate() {
                if e.is_none() && b.terminated[i] + b.truncated[i] > 0.0 {
                    *e = Some((k, b.truncated[i] == 1.0));
                }
            }
        }
        for i in 0..n {
            match (drills[i], ended[i]) {
                (true, Some((k, true))) => assert_eq!(k, policy_steps(6.0), "env {i}"),
                (true, Some((_, false))) | (false, None) => {}
                (d, e) => panic!("env {i}: drill {d}, ended {e:?}"),
            }
        }
        assert!(drills.iter().zip(&ended).any(|(d, e)| *d && matches!(e, Some((_, true)))), "{ended:?}");
    }

    #[test]
    fn held_turn_episodes_turn_their_command_once_and_report_the_turn_metrics() {
        let mut cfg = flat();
        cfg.command.zero_share = 1.0; // the other episodes' commands are zero: told apart
        cfg.command.toward_ball_deg = 20.0;
        cfg.command.held_turn_share = 0.5;
        cfg.command.held_turn_at_s = [1.5, 1.6];
        cfg.command.held_turn_deg = [60.0, 70.0];
        cfg.episode_s = 6.0;
        let n = 8;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), n, 5, None, &cfg).expect("env");
        // Stiff ankles: the T1 stands under a zero action past its turn (it falls in ~1.5 s
        // with the nominal ankle gains).
        for i in 0..n {
            env.scenes_mut().scene_mut(i).override_kp("Ankle", 400.0);
        }
        let held: Vec<bool> = (0..n).map(|i| env.runs[i].held.is_some()).collect();
        assert!(held.iter().any(|h| *h) && held.iter().any(|h| !*h), "{held:?}");
        let first: Vec<[f32; 2]> = (0..n).map(|i| env.command(i)).collect();
        for i in 0..n {
            assert_eq!(held[i], first[i] != [0.0, 0.0], "held-turn episodes start with a moving command");
        }
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, n));
        let metric = |name: &str| DRIBBLE.episode_metrics.iter().position(|m| *m == name).expect("metric");
        let mut reported = vec![None; n];
        let mut turned_at: Vec<Option<u32>> = vec![None; n];
        let zero = vec![0.0; ACT_DIM];
        for _ in 0..policy_steps(6.0) {
            let before: Vec<[f32; 2]> = (0..n).map(|i| env.command(i)).collect();
            // `turn_window`'s gate on the step just taken: from the step after the turn, for the window.
            let window: Vec<bool> = (0..n)
                .map(|i| turned_at[i].is_some_and(|t| env.runs[i].steps >= t && env.runs[i].steps < t + policy_steps(TURN_WINDOW_S)))
                .collect();
            env.step(&mut b.slices());
            for i in 0..n {
                let ended = b.terminated[i] + b.truncated[i] > 0.0;
                if ended {
                    if reported[i].is_none() {
                        let m = &b.episode_metrics[i * N_METRICS..(i + 1) * N_METRICS];
                        reported[i] = Some([m[metric("turn_completed")], m[metric("turn_error")], m[metric("turn_sign")]]);
                    }
                    continue;
                }
                if reported[i].is_some() {
                    continue;
                }
                assert_eq!(env.reward_inputs(i, &zero).in_turn_window, window[i], "env {i} at step {}", env.runs[i].steps);
                let c = env.command(i);
                if c != before[i] {
                    assert!(held[i], "only held-turn episodes change their command");
                    let turn =
                        dribble_core::evaluation::angle_diff(f64::from(c[1].atan2(c[0])), f64::from(before[i][1].atan2(before[i][0])));
                    assert!((60.0 - 1e-3..=70.0 + 1e-3).contains(&turn.to_degrees().abs()), "turned {}°", turn.to_degrees());
                    assert!((c[0].hypot(c[1]) - before[i][0].hypot(before[i][1])).abs() < 1e-5, "the speed is kept");
                    let steps = env.runs[i].steps;
                    assert!((75..=80).contains(&steps), "at 1.5–1.6 s: step {steps}");
                    turned_at[i] = Some(steps);
                }
            }
        }
        assert_eq!(env.counters.turns, held.iter().filter(|h| **h).count() as u64, "one turn each");
        for i in 0..n {
            let m = reported[i].expect("every episode ended");
            if held[i] {
                // Falls with a zero action may come before the window ends; then not completed.
                assert!(m[0] == 0.0 || m[0] == 1.0, "{m:?}");
                assert_eq!(m[1].is_finite(), m[0] == 1.0, "{m:?}");
            } else {
                assert!(m.iter().all(|x| x.is_nan()), "episodes without a held turn: NaN, {m:?}");
            }
        }
    }

    #[test]
    fn the_ball_at_the_feet_scores_one_and_a_ball_kicked_ahead_little() {
        let cfg = DribbleConfig::default();
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        let (c, far) = (k("ball_close"), k("ball_distance"));
        // The robot at the origin, the ball d m ahead (upright_at puts the ball at (5, 0)).
        let at = |d: f32| {
            let mut r = upright_at(0.0, 0.0);
            r.ball_position = [d, 0.0, 0.11];
            raw_terms(&r, &cfg)
        };
        assert!((at(0.3)[c] - 1.0).abs() < 1e-6, "at the toes");
        assert!((at(0.55)[c] - (-1.0f32).exp()).abs() < 1e-5, "0.2 m beyond the feet: 1/e");
        assert!(at(1.0)[c] < 0.05, "a metre ahead");
        assert!(at(1.0)[far] > 0.6, "ball_distance barely tells 1 m from the feet");
        // A tighter shape (ball_close_radius_m, ball_close_falloff_m): 1 within 0.3 m, 1/e
        // 0.07 m beyond it.
        let tight = DribbleConfig { ball_close_radius_m: 0.3, ball_close_falloff_m: 0.07, ..DribbleConfig::default() };
        let at = |d: f32| {
            let mut r = upright_at(0.0, 0.0);
            r.ball_position = [d, 0.0, 0.11];
            raw_terms(&r, &tight)[c]
        };
        assert!((at(0.29) - 1.0).abs() < 1e-6 && (at(0.37) - (-1.0f32).exp()).abs() < 1e-5, "{}", at(0.37));
        assert!(at(0.5) < 0.06, "0.5 m, where the default pays 0.47: {}", at(0.5));
    }

    #[test]
    fn behind_the_ball_facing_the_command_scores_highest() {
        let cfg = DribbleConfig::default();
        let b = DRIBBLE.reward_terms.iter().position(|t| *t == "behind_ball").expect("term");
        // The ball at (5, 0); the robot at the origin facing +x.
        let at = |x: f32, y: f32, yaw: f32, cmd: [f32; 2]| {
            let mut r = upright_at(x, y);
            r.base_orientation = [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()];
            r.command = cmd;
            raw_terms(&r, &cfg)[b]
        };
        assert!((at(0.0, 0.0, 0.0, [1.0, 0.0]) - 1.0).abs() < 1e-5, "behind, facing +x, command +x");
        assert!(at(0.0, 0.0, 0.0, [-1.0, 0.0]) < 0.05, "on the wrong side for a −x command");
        assert!(at(0.0, 0.0, std::f32::consts::PI, [1.0, 0.0]) < 0.05, "behind but facing away");
        assert!(at(5.0, -5.0, std::f32::consts::FRAC_PI_2, [0.0, 1.0]) > 0.99, "behind for +y");
        assert!((at(0.0, 0.0, 0.0, [0.0, 0.0]) - 1.0).abs() < 1e-5, "zero command: facing the ball");
    }

    #[test]
    fn the_stage_2_config_moves_the_ball_close_narrows_the_view_and_changes_the_rewards() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/dribble-stage2.toml");
        let mut cfg = dribble_core::config::TrainConfig::from_toml(&std::fs::read_to_string(path).expect("stage-2 config")).expect("parse");
        let stage2 = cfg.env.dribble.clone();
        cfg.env.dribble = DribbleConfig { terrain: stage2.terrain.clone(), ..DribbleConfig::default() };
        cfg.curriculum.stage2 = Some(stage2.clone());
        let n = 6;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&cfg.env), n, 3, None, &cfg.env.dribble).expect("env");
        let far = (0..n).map(|i| env.runs[i].start_distance).fold(f32::INFINITY, f32::min);
        assert!(far >= 9.0, "stage 1 spawns ~10 m away: {far}");
        let wide = env.camera().intrinsics.hfov_deg();
        env.switch_stage(2, &cfg).expect("switch");
        for i in 0..n {
            let d = env.runs[i].start_distance;
            assert!((0.49..=2.01).contains(&d), "stage 2 spawns within 2 m: {d}");
            assert_eq!(env.episodes.steps(i), 0, "every episode starts afresh");
        }
        let fov = env.camera().intrinsics.hfov_deg();
        assert!((fov - dribble_core::camera::Intrinsics::T1_D455.hfov_deg()).abs() < 1e-9 && wide > fov + 40.0, "{wide} → {fov}");
        assert_eq!(env.weights, stage2.rewards.as_array());
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        assert_eq!(env.weights[k("ref_joint_pos")], 0.0, "the reference-motion reward is removed");
        assert!(env.weights[k("ball_velocity_projected")] > 0.0);
        assert_eq!(env.counters.restarted, n as u64);
        assert_eq!(env.config().ball_lost_distance, 2.5);
        assert_eq!(env.weights[k("ball_close")], 4.0, "the ball at the feet");
        // And back (stage 1 is `env.dribble`); a terrain change is refused by name.
        env.switch_stage(1, &cfg).expect("switch back");
        assert!(env.runs[0].start_distance >= 9.0);
        let mut other = stage2;
        other.terrain.flat = 0.9;
        let e = env.apply_task(&other).expect_err("terrain");
        assert!(e.to_string().contains("env.dribble.terrain"), "{e}");
        // Tasks without stages refuse one.
        let mut p = crate::pendulum::Pendulum::new(1, 1);
        assert!(VecEnv::switch_stage(&mut p, 2, &cfg).expect_err("pendulum").to_string().contains("no curriculum stages"));
    }

    #[test]
    fn toward_ball_commands_point_from_the_robot_through_the_ball_within_their_angle() {
        let mut cfg = flat();
        cfg.ball_distance = [1.0, 2.0];
        cfg.command.zero_share = 0.0;
        cfg.command.toward_ball_deg = 30.0;
        cfg.command.speed = [0.4, 0.8];
        let n = 16;
        let env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), n, 9, None, &cfg).expect("env");
        let mut widest = 0.0f32;
        for i in 0..n {
            let (s, c) = (env.state(i), env.command(i));
            let toward = (s.ball_position[1] - s.base_position[1]).atan2(s.ball_position[0] - s.base_position[0]);
            let off = dribble_core::evaluation::angle_diff(f64::from(c[1].atan2(c[0])), f64::from(toward)).abs().to_degrees() as f32;
            let speed = c[0].hypot(c[1]);
            assert!(off <= 30.01 && (0.4..=0.8).contains(&speed), "command {c:?}: {off}° off the ball's direction, {speed} m/s");
            widest = widest.max(off);
        }
        assert!(widest > 10.0, "the angle is drawn, not fixed: widest {widest}°");
    }

    #[test]
    fn the_turn_curriculum_turns_the_command_left_and_right_within_its_angles() {
        let mut cfg = flat();
        cfg.command.zero_share = 0.0;
        cfg.command.toward_ball_deg = 30.0;
        cfg.command.speed = [0.5, 0.9];
        cfg.command.turn_share = 1.0;
        cfg.command.turn_deg = [45.0, 90.0];
        // A resample every other policy step (4 envs × 16 steps: 32 turns).
        cfg.command.resample_s = 0.04;
        let n = 4;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), n, 3, None, &cfg).expect("env");
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, n));
        let (mut left, mut right) = (0, 0);
        for _ in 0..16 {
            let before: Vec<[f32; 2]> = (0..n).map(|i| env.command(i)).collect();
            env.step(&mut b.slices());
            for (i, c0) in before.iter().enumerate() {
                if b.terminated[i] + b.truncated[i] > 0.0 {
                    continue;
                }
                let c1 = env.command(i);
                if c1 == *c0 {
                    continue;
                }
                let turn = dribble_core::evaluation::angle_diff(f64::from(c1[1].atan2(c1[0])), f64::from(c0[1].atan2(c0[0]))).to_degrees();
                assert!((45.0 - 1e-3..=90.0 + 1e-3).contains(&turn.abs()), "command {c0:?} → {c1:?}: turned {turn}°");
                assert!((0.5..=0.9).contains(&c1[0].hypot(c1[1])), "speed of {c1:?}");
                if turn > 0.0 {
                    left += 1;
                } else {
                    right += 1;
                }
            }
        }
        assert!(left > 5 && right > 5, "both ways: {left} left, {right} right");
        assert_eq!(env.counters.turns, (left + right) as u64);
    }

    #[test]
    fn a_ball_farther_than_the_lost_distance_ends_the_episode_as_lost() {
        let mut cfg = flat();
        cfg.ball_distance = [3.0, 3.0];
        cfg.ball_lost_distance = 2.5;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 1, 5, None, &cfg).expect("env");
        assert!((env.runs[0].start_distance - 3.0).abs() < 0.01);
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
        env.step(&mut b.slices());
        assert_eq!(b.terminated[0], 1.0, "3 m > 2.5 m: lost at once");
        let m = &b.episode_metrics;
        assert_eq!((m[3], m[7]), (0.0, 1.0), "not a fall, lost");
        assert!((m[6] - 3.0).abs() < 0.01, "start distance {}", m[6]);
        assert_eq!((env.counters.lost, env.counters.falls), (1, 0));
        // Off (0) in stage 1: the same start runs on.
        cfg.ball_lost_distance = 0.0;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 1, 5, None, &cfg).expect("env");
        env.step(&mut b.slices());
        assert_eq!(b.terminated[0], 0.0);
    }

    #[test]
    fn the_ball_assist_turns_a_ball_at_the_feet_toward_the_command_in_training_only_and_fades() {
        assert_eq!(turned_toward([1.0, 0.0], [0.0, 2.0], 0.1), [0.1f32.cos(), 0.1f32.sin()]);
        let r = turned_toward([0.0, -0.5], [3.0, -3.0], 1.0);
        assert!(
            (r[0] - 0.5 * std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6 && (r[0] + r[1]).abs() < 1e-6,
            "45° right of it, reached: {r:?}"
        );
        let mut cfg = flat();
        cfg.ball_distance = [0.5, 0.5];
        cfg.ball_bearing_deg = [0.0, 0.0];
        assert_eq!(assist_strength(&cfg, 0), 0.0, "off by default");
        cfg.ball_assist_rad_s = 10.0;
        cfg.ball_assist_fade_env_steps = 1000;
        assert_eq!([assist_strength(&cfg, 0), assist_strength(&cfg, 250), assist_strength(&cfg, 2000)], [1.0, 0.75, 0.0]);
        // The ball 0.2 m before the right foot rolling +x at 1 m/s under a +y command: one policy
        // step turns it toward +y by up to 10 rad/s × 20 ms = 0.2 rad (more than the physics'
        // own turn of a step, which the twin shows).
        let heading_after = |progress: Option<u64>| {
            let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 1, 5, None, &cfg).expect("env");
            let f = env.scenes().scene(0).foot_positions()[1];
            let z = env.state(0).ball_position[2];
            env.place_ball(0, [f[0] + 0.2, f[1], z]);
            env.scenes_mut().set_ball_linvel(0, [1.0, 0.0, 0.0]);
            env.scenes.state_into(0, &mut env.states[0]);
            env.set_command(0, [0.0, 0.8]);
            if let Some(n) = progress {
                env.set_training_progress(n);
            }
            let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
            env.step(&mut b.slices());
            let v = env.state(0).ball_linvel;
            (v[1].atan2(v[0]), env.counters.assists)
        };
        let (outside, n0) = heading_after(None);
        let (faded, n1) = heading_after(Some(1000));
        let (full, n2) = heading_after(Some(0));
        let (half, n3) = heading_after(Some(500));
        assert_eq!((n0, n1, n2, n3), (0, 0, 1, 1), "assisted steps counted, none outside training or faded");
        assert!((outside - faded).abs() < 1e-6, "never told and faded out run alike: {outside} {faded}");
        assert!((full - outside - 0.2).abs() < 0.02, "turned 0.2 rad more: {full} against {outside}");
        assert!((half - outside - 0.1).abs() < 0.02, "half-way faded, half the turn: {half} against {outside}");
    }

    #[test]
    fn ball_kicks_change_the_ball_s_velocity_in_training_only_and_are_counted() {
        let mut cfg = flat();
        cfg.ball_distance = [1.0, 1.0];
        cfg.ball_bearing_deg = [0.0, 0.0];
        cfg.ball_kick_probability = 1.0;
        cfg.ball_kick_m_s = 0.3;
        // Ten policy steps with the robot's actions zero: the ball's velocity and the kicks.
        let run = |training: bool, kicks: f32| {
            let mut cfg = cfg.clone();
            cfg.ball_kick_probability = kicks;
            let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 2, 5, None, &cfg).expect("env");
            if training {
                env.set_training_progress(0);
            }
            let mut b = StepBuffers::new(&DRIBBLE.layout(1, 2));
            let mut speeds = Vec::new();
            for _ in 0..10 {
                env.step(&mut b.slices());
                let v = env.state(0).ball_linvel;
                speeds.push(v[0].hypot(v[1]));
            }
            (speeds, env.counters.kicks, env.counts().get(dribble_core::env_counts::EnvCount::BallKicks))
        };
        let (quiet, n_quiet, _) = run(true, 0.0);
        let (eval, n_eval, _) = run(false, 1.0);
        let (kicked, n, counted) = run(true, 1.0);
        assert_eq!((n_quiet, n_eval), (0, 0), "none when off or outside training");
        assert_eq!(quiet, eval, "outside training a kick probability changes nothing");
        assert_eq!((n, counted), (20, 20), "probability 1: every env every step, counted");
        assert!(quiet.iter().all(|s| *s < 0.05), "the ball 1 m ahead stays put: {quiet:?}");
        let moved = kicked.iter().copied().fold(0.0f32, f32::max);
        assert!(moved > 0.05 && moved < 10.0 * 0.3 * 2f32.sqrt(), "kicked ball speeds {kicked:?}");
    }

    #[test]
    fn without_active_sensing_the_head_stays_at_its_default_and_the_camera_terms_are_off() {
        let mut cfg = flat();
        cfg.active_sensing = false;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 1, 3, None, &cfg).expect("env");
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
        b.action.fill(0.0);
        b.action[0] = 1.0;
        b.action[1] = 1.0;
        for _ in 0..20 {
            env.step(&mut b.slices());
        }
        let s = env.state(0);
        assert!(s.q[0].abs() < 0.02 && s.q[1].abs() < 0.02, "head at {:?}", &s.q[..2]);
        let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
        assert_eq!((b.reward_terms[k("ball_in_view")], b.reward_terms[k("ball_centered")]), (0.0, 0.0));
        assert_eq!(b.action[0], 1.0, "the rollout keeps the policy's action");
    }

    #[test]
    fn the_head_moves_by_its_own_action_scale() {
        // A full pitch action holds the head at head_action_scale rad down (the legs keep 0.4).
        let pitch_for = |scale: f32| {
            let mut cfg = flat();
            cfg.head_action_scale = scale;
            let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 1, 3, None, &cfg).expect("env");
            let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
            b.action.fill(0.0);
            b.action[1] = 1.0;
            for _ in 0..25 {
                env.step(&mut b.slices());
            }
            env.state(0).q[1]
        };
        let (low, high) = (pitch_for(0.4), pitch_for(1.0));
        assert!((low - 0.4).abs() < 0.05, "head pitch {low} rad at scale 0.4");
        assert!((high - 1.0).abs() < 0.08, "head pitch {high} rad at scale 1.0");
    }

    #[test]
    fn a_fall_terminates_and_reports_the_episode() {
        let cfg = flat();
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 1, 5, None, &cfg).expect("env");
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
        let ended = (1..=400).find(|_| {
            env.step(&mut b.slices());
            b.terminated[0] == 1.0 || b.truncated[0] == 1.0
        });
        let k = ended.expect("zero action falls");
        assert_eq!(b.terminated[0], 1.0, "a fall, not a time-out, after {k} steps");
        let m = &b.episode_metrics;
        assert!(m[0] > 8.0, "still far from the ball: {}", m[0]);
        assert_eq!((m[1], m[3]), (0.0, 1.0), "not reached, fell");
        assert!((m[5] - k as f32 * 0.02).abs() < 1e-4, "seconds {}", m[5]);
        assert_eq!(env.counters.falls, 1);
    }

    #[test]
    fn with_feedforward_the_targets_follow_the_clock_s_reference_under_a_zero_action() {
        let mut cfg = flat();
        cfg.gait_feedforward = 1.0;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 1, 3, None, &cfg).expect("env");
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
        // 10 steps: t = 0.2 s, a quarter of the 0.8 s period, s = 1: the right leg swings fully.
        for _ in 0..10 {
            env.step(&mut b.slices());
        }
        let (s, d) = (env.state(0), &env.scenes().scene(0).nominal().default_pose);
        let [rh, rk, ra] = env.joints.legs[1];
        let [lh, ..] = env.joints.legs[0];
        assert!((s.targets[rh] - (d[rh] - 0.17)).abs() < 1e-5, "right hip target {} vs default {}", s.targets[rh], d[rh]);
        assert!((s.targets[rk] - (d[rk] + 0.34)).abs() < 1e-5 && (s.targets[ra] - (d[ra] - 0.17)).abs() < 1e-5);
        assert!((s.targets[lh] - d[lh]).abs() < 1e-5, "the left leg stands");
        // Without feedforward (the paper's), a zero action keeps the default pose.
        let mut plain = Dribble::new(&t1(), PolicyStep::of(&dribble_core::config::EnvConfig::default()), 1, 3, None, &flat()).expect("env");
        for _ in 0..10 {
            plain.step(&mut b.slices());
        }
        assert!((plain.state(0).targets[rh] - d[rh]).abs() < 1e-5);
    }
}
