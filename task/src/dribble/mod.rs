//! The dribbling task, simulator-free: its config (`[env.dribble]`, here), the reward weights
//! ([`rewards`]) and terms, one function each ([`terms`]), the gait clock and its reference leg
//! motion ([`gait`]), the frames — Euler angles, the heading frame ([`frames`]), the ball sensor
//! (the virtual D455 of [`dribble_core::camera`] plus the perception pipeline) and the actor's
//! observation builder ([`observation`], what the deployment process calls too), and the held
//! turn with its metric ([`held_turn`]). The env in rapier (physics, resets, commands, the
//! measured reward inputs) is `sim-worker/src/dribble/`; the choices and their sources are in
//! `docs/TASK.md`.

use serde::{Deserialize, Serialize};

use crate::spec::{BALL_HISTORY, DRIBBLE};
use dribble_core::camera::{Camera, Intrinsics, PerceptionConfig};
use dribble_core::check::{check_range, err, ConfigError};

pub mod commands;
pub mod frames;
pub mod gait;
pub mod held_turn;
pub mod observation;
pub mod rewards;
pub mod terminations;
pub mod terms;

use rewards::RewardWeights;

/// The dribbling task's settings (`[env.dribble]`). The defaults are the paper's and the peers'
/// values (stage 1's camera and spawn); `configs/dribble-stage1.toml` is the trained stage-1
/// recipe (feedforward on, amplitude 0.2, contact_pattern 2.5; `docs/TASK.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DribbleConfig {
    /// Curriculum stage, 1 (walk to the ball, twice the field of view) or 2 (dribble); it
    /// only labels the run: what differs between stages is set by the fields below.
    pub stage: u32,
    /// Episode length, s (a time-out, bootstrapped by PPO). Default 20.
    pub episode_s: f32,
    /// The ball-velocity command.
    pub command: CommandConfig,
    /// Turn drills: a share of the episodes that practise the turn test's maneuver.
    pub drill: DrillConfig,
    /// Gait clock period, s. Default 0.8 (soccerLab's T1 dribbling port).
    pub gait_period_s: f32,
    /// Reference hip-pitch swing at the peak of the clock, rad (knee twice, ankle once).
    /// Default 0.17 (humanoid-gym's target_joint_pos_scale).
    pub gait_amplitude: f32,
    /// Share of the clock's reference leg motion added to the joint targets, 0 to 1: 0 is the
    /// paper's formulation (the reference only in the `ref_joint_pos` reward); 1 makes the
    /// policy's leg actions residuals on the reference gait (ours, `docs/TASK.md`). Default 0.
    pub gait_feedforward: f32,
    /// Ball spawn distance from the robot, m. Stage 1: [9, 11] ("about 10 m").
    pub ball_distance: [f32; 2],
    /// Ball spawn bearing from the robot's heading, degrees. Default [-45, 45].
    pub ball_bearing_deg: [f32; 2],
    /// The robot's initial yaw is drawn from ±this, degrees (the world-frame command makes
    /// yaw matter). Default 180.
    pub start_yaw_deg: f32,
    /// The camera's fields of view are both this multiple of the D455's (angles multiplied,
    /// each capped at 170°). Stage 1: 2, stage 2: 1.
    pub fov_scale: f64,
    /// The camera sees the ball up to this distance, m. Default 15.
    pub camera_range_m: f64,
    /// Detections per second. Default 30 (the robot's YOLOv8 rate).
    pub perception_rate_hz: f64,
    /// Capture-to-delivery delay, s. Default 0.04.
    pub perception_latency_s: f64,
    /// Gaussian noise on each detected coordinate, m (σ). Default 0.02.
    pub perception_noise_m: f64,
    /// Active sensing: the head joints follow the policy and the camera rewards count. False is
    /// the paper's "no active sensing" baseline: the head held at its default pose and the
    /// ball_in_view / ball_centered weights taken as 0.
    pub active_sensing: bool,
    /// The head joints' target per unit action, rad: q* = default + head_action_scale · a on
    /// the head (the legs keep the task's 0.4). Default 0.4. With 0.4 the head pitches at
    /// most 23° down, and the D455's view (±29° vertically) then misses a ball within ~0.65 m
    /// of the camera — every ball the feet touch (~0.3 m ahead); stage 2 uses 1.0 (57°, the
    /// ball at the toes in view; the T1's pitch range is −20° to 70°).
    pub head_action_scale: f32,
    /// The frame the actor sees the ball's position and history in. `capture` (the default,
    /// every policy before 2026-12-18): each entry in the heading frame of the robot when its
    /// frame was captured. `current`: every entry turned into the heading frame of now by the
    /// yaw since its capture — the body's ±15° sway at the gait's period and its turns then do
    /// not move a ball that did not move.
    pub ball_frame: BallFrame,
    /// Rough terrain.
    pub terrain: TerrainMix,
    /// Approach speed the chasing reward asks for far from the ball, m/s. Default 0.7.
    pub approach_speed: f32,
    /// Base height above the feet the reward asks for, m. Default 0.62 (the T1 standing).
    pub base_height_target: f32,
    /// `ball_close` pays 1 with the ball within this of the base (xy), m. Default 0.35 (a ball
    /// at the toes is ~0.3 m from the base; every policy before 2026-12-18).
    pub ball_close_radius_m: f32,
    /// ... and falls off beyond it as exp(−excess / this), m. Default 0.2 (0.47 at 0.5 m,
    /// 0.04 at 1 m; every policy before 2026-12-18).
    pub ball_close_falloff_m: f32,
    /// `ball_direction`'s two Gaussian widths, rad²: ½[exp(−θ²/w₀) + exp(−θ²/w₁)]. Default
    /// [0.05, 0.5] (every policy before 2026-12-18): 0.15 at 45°, 0.004 at 90°, so a ball
    /// still rolling the old way after a 90° turn earns nothing for a first deflection.
    pub ball_direction_widths_rad2: [f32; 2],
    /// `ball_front` pays 1 with the ball here in the robot's heading frame (x ahead, y left,
    /// from the base), m. Default [0.3, 0.0]: the ball at the toes, straight ahead. A point off
    /// the centre line (y ≠ 0) is not its own mirror image, so the left–right symmetry loss
    /// (`ppo.mirror_coef`) then argues against the reward.
    pub ball_front_m: [f32; 2],
    /// ... and exp(−(e / this)²) with the ball e away from that point, m. Default 0.15 (1/e at
    /// 15 cm, 0.02 at 30 cm).
    pub ball_front_width_m: f32,
    /// `foot_push`'s push point lies this far behind the ball along the command (from the
    /// ball's centre back along the command), m. Default 0.2: the ball's radius (0.11) plus
    /// between the foot's half-width (0.05: its side on the ball) and half-length (0.12 from
    /// the origin to the toe: its toe on the ball).
    pub foot_push_offset_m: f32,
    /// ... and `foot_push` is ½[exp(−(d / w)²) + exp(−(d / 3w)²)] with the nearer foot d from
    /// it, w this, m. Default 0.15 (0.68 at 10 cm, 0.44 at 20 cm, 0.15 at 50 cm).
    pub foot_push_width_m: f32,
    /// `script_velocity`'s scripted dribbler (`protocols::walk::WalkerScript`) commands at most this
    /// base speed, m/s. Default 1.2: the top of stage 2's command speeds, so that at the push
    /// point it asks for the command's own speed through the ball.
    pub script_max_speed_m_s: f32,
    /// The velocity-tracking terms' kernel: exp(−e² / this), e the velocity error, in
    /// `ball_velocity`, `ball_velocity_projected`, `robot_velocity`, `base_velocity` and
    /// `script_velocity`, m²/s². Default 0.25 (DribbleBot's and legged_gym's): 0.70 at 0.3 m/s
    /// short, so a ball 30 % slow still earns most of each term; smaller is stricter.
    pub velocity_width_m2_s2: f32,
    /// A teacher probe on the actor's input (`docs/RESULTS.md`, round 11): the actor sees the
    /// ball's position and history shifted sideways in the heading frame by −this × ĉ_y, ĉ the
    /// command's unit direction in the heading frame — for a command turned left, the ball seen
    /// to the right of where it is, so the policy centres itself to the right of the ball and
    /// its forward push strikes the ball's right side. A function of the actor's own inputs, so
    /// a policy with it is still a policy of the same observation (deploy applies it too), m.
    /// Default 0 (every policy before 2026-12-24).
    pub ball_shift_m: f32,
    /// A training aid (`docs/RESULTS.md`, round 11), off by default: while the ball lies within
    /// `ball_assist_radius_m` of a foot (xy) and rolls faster than 0.1 m/s, each policy step
    /// turns its velocity toward the command by up to this rate × the step, its speed kept —
    /// the turns the robot has to learn to make, made for it near its feet at first. It fades
    /// linearly to 0 over `ball_assist_fade_env_steps` of training and is never applied outside
    /// training (evaluation, deploy); each assisted step counts in `counts/ball_assists`, rad/s.
    pub ball_assist_rad_s: f32,
    /// See `ball_assist_rad_s`, m. Default 0.4.
    pub ball_assist_radius_m: f32,
    /// See `ball_assist_rad_s`: training env steps (the learner's iteration × the config's
    /// batch) over which the aid fades to 0; 0 keeps it at full strength. Default 0.
    pub ball_assist_fade_env_steps: u64,
    /// Random ball kicks in training (DribbleBot's, `docs/TASK.md` "The ball"): each policy step,
    /// each env's ball gets with this probability a velocity change uniform in ±`ball_kick_m_s`
    /// per horizontal axis, through its centre — its direction disturbed, so the policy must keep
    /// correcting it. Drawn from a stream of their own (every other draw is the same with kicks
    /// on or off); never outside training (evaluation, deploy); each kick counts in
    /// `counts/ball_kicks`. Default 0 (off); DribbleBot 8·10⁻⁴ (one per 25 s).
    pub ball_kick_probability: f32,
    /// See `ball_kick_probability`, m/s. Default 0.3 (DribbleBot's).
    pub ball_kick_m_s: f32,
    /// An episode ends as a fall below this base height above the terrain, m. Default 0.45.
    pub fall_height: f32,
    /// ... or beyond this trunk tilt, degrees. Default 60.
    pub fall_tilt_deg: f32,
    /// An episode ends within this robot–ball distance counts as `reached`, m. Default 0.5.
    pub reach_distance: f32,
    /// The episode ends (terminated, not bootstrapped) when the ball is farther than this from
    /// the robot, m: the ball is lost. 0 turns the rule off (stage 1). Stage 2: 4.
    pub ball_lost_distance: f32,
    /// Reward weights, one per term.
    pub rewards: RewardWeights,
}

impl Default for DribbleConfig {
    fn default() -> Self {
        Self {
            stage: 1,
            episode_s: 20.0,
            command: CommandConfig::default(),
            drill: DrillConfig::default(),
            gait_period_s: 0.8,
            gait_amplitude: 0.17,
            gait_feedforward: 0.0,
            ball_distance: [9.0, 11.0],
            ball_bearing_deg: [-45.0, 45.0],
            start_yaw_deg: 180.0,
            fov_scale: 2.0,
            camera_range_m: 15.0,
            perception_rate_hz: 30.0,
            perception_latency_s: 0.04,
            perception_noise_m: 0.02,
            active_sensing: true,
            head_action_scale: 0.4,
            ball_frame: BallFrame::Capture,
            terrain: TerrainMix::default(),
            approach_speed: 0.7,
            base_height_target: 0.62,
            ball_close_radius_m: 0.35,
            ball_close_falloff_m: 0.2,
            ball_direction_widths_rad2: [0.05, 0.5],
            ball_front_m: [0.3, 0.0],
            ball_front_width_m: 0.15,
            foot_push_offset_m: 0.2,
            foot_push_width_m: 0.15,
            script_max_speed_m_s: 1.2,
            velocity_width_m2_s2: 0.25,
            ball_shift_m: 0.0,
            ball_assist_rad_s: 0.0,
            ball_assist_radius_m: 0.4,
            ball_assist_fade_env_steps: 0,
            ball_kick_probability: 0.0,
            ball_kick_m_s: 0.3,
            fall_height: 0.45,
            fall_tilt_deg: 60.0,
            reach_distance: 0.5,
            ball_lost_distance: 0.0,
            rewards: RewardWeights::default(),
        }
    }
}

/// The frame of the ball's observed position and history (`env.dribble.ball_frame`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BallFrame {
    /// The heading frame at each entry's capture.
    #[default]
    Capture,
    /// The heading frame now.
    Current,
}

/// The target ball velocity (world frame), resampled every `resample_s`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommandConfig {
    /// Range of vx, m/s. Default [-1, 1].
    pub vx: [f32; 2],
    /// Range of vy, m/s. Default [-1, 1].
    pub vy: [f32; 2],
    /// Share of commands that are zero. Default 0.1.
    pub zero_share: f32,
    /// Resampling period, s. Default 4 (the paper's).
    pub resample_s: f32,
    /// 0 (the default): commands uniform in `vx` × `vy`. Otherwise the command's direction is
    /// the robot → ball direction at the time of drawing turned by up to ±this, degrees, and
    /// its speed uniform in `speed` (still a world-frame ball velocity): a command curriculum
    /// in which walking through the ball already moves it roughly the commanded way (ours,
    /// `docs/TASK.md`).
    pub toward_ball_deg: f32,
    /// With `toward_ball_deg`: the speed range, m/s. Default [0.3, 1.0].
    pub speed: [f32; 2],
    /// Share of the resamples within an episode that turn the command instead (a turn
    /// curriculum like the turn test, ours): its direction turned left or right by an angle
    /// uniform in `turn_deg`, its speed uniform in `speed`. Default 0 (off).
    pub turn_share: f32,
    /// With `turn_share`: the turn's angle range, degrees. Default [45, 90] (the turn test's).
    pub turn_deg: [f32; 2],
    /// Share of episodes that are a turn test (ours, 2026-12-17): a non-zero first command,
    /// held; at a time uniform in `held_turn_at_s` it turns left or right by an angle uniform
    /// in `held_turn_deg` (the speed kept) and is held to the episode's end; no resampling in
    /// those episodes. They report `episode/turn_*`. Default 0 (off).
    pub held_turn_share: f32,
    /// With `held_turn_share`: when the turn comes, s after the episode's start. Default [3, 8].
    pub held_turn_at_s: [f32; 2],
    /// With `held_turn_share`: the turn's angle range, degrees. Default [45, 90].
    pub held_turn_deg: [f32; 2],
}

impl Default for CommandConfig {
    fn default() -> Self {
        Self {
            vx: [-1.0, 1.0],
            vy: [-1.0, 1.0],
            zero_share: 0.1,
            resample_s: 4.0,
            toward_ball_deg: 0.0,
            speed: [0.3, 1.0],
            turn_share: 0.0,
            turn_deg: [45.0, 90.0],
            held_turn_share: 0.0,
            held_turn_at_s: [3.0, 8.0],
            held_turn_deg: [45.0, 90.0],
        }
    }
}

/// Turn drills (`env.dribble.drill`, ours, 2026-12-18): a share of the episodes that practise
/// the turn test's maneuver. Such an episode puts the ball at the feet, dribbles it toward
/// where it lies at the test's speed and turns the command once, held (a held turn, reported
/// as `episode/turn_*`), and ends `episode_s` after its start; the other episodes are drawn as
/// without drills. Round 5 of the turn A/B (`docs/RESULTS.md`) ran every episode so.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DrillConfig {
    /// Share of the episodes that are drills. Default 0 (off).
    pub share: f32,
    /// The ball's distance from the base at the start, m. Default [0.4, 0.7].
    pub ball_distance: [f32; 2],
    /// ... and its bearing, degrees either side of the robot's heading. Default 15.
    pub ball_bearing_deg: f32,
    /// The first command's direction: robot → ball turned by up to ± this, degrees. Default 10.
    pub toward_ball_deg: f32,
    /// The command's speed, m/s. Default [0.8, 1.2] (the turn test's 1 m/s inside).
    pub speed: [f32; 2],
    /// When the command turns, s after the start. Default [1.5, 4].
    pub turn_at_s: [f32; 2],
    /// The turn, degrees left or right. Default [45, 100].
    pub turn_deg: [f32; 2],
    /// The drill episode's length, s. Default 10.
    pub episode_s: f32,
}

impl Default for DrillConfig {
    fn default() -> Self {
        Self {
            share: 0.0,
            ball_distance: [0.4, 0.7],
            ball_bearing_deg: 15.0,
            toward_ball_deg: 10.0,
            speed: [0.8, 1.2],
            turn_at_s: [1.5, 4.0],
            turn_deg: [45.0, 100.0],
            episode_s: 10.0,
        }
    }
}

impl DrillConfig {
    /// Appends every value that is not allowed (field, value, what is allowed).
    pub fn validate(&self, out: &mut Vec<ConfigError>) {
        let f = |x: f32| f64::from(x);
        check_range(out, "env.dribble.drill.share", f(self.share), 0.0, 1.0, "0 (off) to 1");
        check_interval(
            out,
            "env.dribble.drill.ball_distance",
            self.ball_distance,
            [0.3, 15.0],
            "[low, high] with 0.3 <= low <= high <= 15 m",
        );
        check_range(out, "env.dribble.drill.ball_bearing_deg", f(self.ball_bearing_deg), 0.0, 180.0, "0 to 180 degrees");
        check_range(out, "env.dribble.drill.toward_ball_deg", f(self.toward_ball_deg), 0.0, 180.0, "0 to 180 degrees");
        check_interval(out, "env.dribble.drill.speed", self.speed, [0.05, 5.0], "[low, high] with 0.05 <= low <= high <= 5 m/s");
        let allowed = "[low, high] with 1.5 <= low <= high, the turn at least 1.5 s after the start (the metric's window before it)";
        check_interval(out, "env.dribble.drill.turn_at_s", self.turn_at_s, [1.5, 3600.0], allowed);
        check_interval(out, "env.dribble.drill.turn_deg", self.turn_deg, [1.0, 180.0], "[low, high] with 1 <= low <= high <= 180 degrees");
        check_range(out, "env.dribble.drill.episode_s", f(self.episode_s), 0.1, 3600.0, "0.1 to 3600 s");
        if self.share > 0.0 && self.episode_s < self.turn_at_s[1] + 4.0 {
            let allowed = "at least drill.turn_at_s's high + 4 s (the turn metric's window)";
            out.push(err("env.dribble.drill.episode_s", self.episode_s, allowed));
        }
    }
}

/// Which ground each scene gets (drawn once per scene when the worker starts).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainMix {
    /// Share of flat scenes. Default 0.5.
    pub flat: f32,
    /// Share of rough scenes (elevation noise). Default 0.3.
    pub rough: f32,
    /// Share of sloped scenes. Default 0.2.
    pub slope: f32,
    /// Rough: vertex heights uniform in ±this, m. Default 0.02.
    pub rough_amplitude_m: f32,
    /// Rough: vertex spacing, m. Default 0.5.
    pub rough_cell_m: f32,
    /// Side of the square terrain (rough), m. Default 40.
    pub size_m: f32,
    /// Slopes rise toward +x by up to this angle, degrees. Default 3.
    pub slope_max_deg: f32,
}

impl Default for TerrainMix {
    fn default() -> Self {
        Self { flat: 0.5, rough: 0.3, slope: 0.2, rough_amplitude_m: 0.02, rough_cell_m: 0.5, size_m: 40.0, slope_max_deg: 3.0 }
    }
}

/// Appends an error unless `r` is a finite range `[low, high]` with `bounds[0] <= low <= high <=
/// bounds[1]`.
fn check_interval(out: &mut Vec<ConfigError>, field: &str, r: [f32; 2], bounds: [f32; 2], allowed: &str) {
    if !(r[0].is_finite() && r[1].is_finite() && r[0] >= bounds[0] && r[0] <= r[1] && r[1] <= bounds[1]) {
        out.push(err(field, format!("{r:?}"), allowed));
    }
}

impl DribbleConfig {
    /// Appends every value that is not allowed (field, value, what is allowed).
    pub fn validate(&self, out: &mut Vec<ConfigError>) {
        let f = |x: f32| f64::from(x);
        if !(1..=2).contains(&self.stage) {
            out.push(err("env.dribble.stage", self.stage, "1 or 2"));
        }
        check_range(out, "env.dribble.episode_s", f(self.episode_s), 0.1, 3600.0, "0.1 to 3600 s");
        check_range(out, "env.dribble.head_action_scale", f(self.head_action_scale), 0.05, 2.0, "0.05 to 2 rad per unit action");
        let c = &self.command;
        for (field, r) in [("env.dribble.command.vx", c.vx), ("env.dribble.command.vy", c.vy)] {
            check_interval(out, field, r, [-5.0, 5.0], "[low, high] with -5 <= low <= high <= 5 m/s");
        }
        check_range(out, "env.dribble.command.zero_share", f(c.zero_share), 0.0, 1.0, "0 to 1");
        check_range(out, "env.dribble.command.resample_s", f(c.resample_s), 0.02, 3600.0, "0.02 to 3600 s");
        check_range(out, "env.dribble.command.toward_ball_deg", f(c.toward_ball_deg), 0.0, 180.0, "0 (off) to 180 degrees");
        check_interval(out, "env.dribble.command.speed", c.speed, [0.0, 5.0], "[low, high] with 0 <= low <= high <= 5 m/s");
        check_range(out, "env.dribble.command.turn_share", f(c.turn_share), 0.0, 1.0, "0 (off) to 1");
        check_interval(out, "env.dribble.command.turn_deg", c.turn_deg, [0.0, 180.0], "[low, high] with 0 <= low <= high <= 180 degrees");
        check_range(out, "env.dribble.command.held_turn_share", f(c.held_turn_share), 0.0, 1.0, "0 (off) to 1");
        let allowed = "[low, high] with 1.5 <= low <= high, the turn at least 1.5 s after the start (the metric's window before it)";
        check_interval(out, "env.dribble.command.held_turn_at_s", c.held_turn_at_s, [1.5, 3600.0], allowed);
        let allowed = "[low, high] with 1 <= low <= high <= 180 degrees";
        check_interval(out, "env.dribble.command.held_turn_deg", c.held_turn_deg, [1.0, 180.0], allowed);
        self.drill.validate(out);
        check_range(out, "env.dribble.gait_period_s", f(self.gait_period_s), 0.1, 10.0, "0.1 to 10 s");
        check_range(out, "env.dribble.gait_amplitude", f(self.gait_amplitude), 0.0, 1.0, "0 to 1 rad");
        check_range(out, "env.dribble.gait_feedforward", f(self.gait_feedforward), 0.0, 1.0, "0 (the paper's) to 1");
        check_interval(out, "env.dribble.ball_distance", self.ball_distance, [0.3, 15.0], "[low, high] with 0.3 <= low <= high <= 15 m");
        let allowed = "[low, high] with -180 <= low <= high <= 180";
        check_interval(out, "env.dribble.ball_bearing_deg", self.ball_bearing_deg, [-180.0, 180.0], allowed);
        check_range(out, "env.dribble.start_yaw_deg", f(self.start_yaw_deg), 0.0, 180.0, "0 to 180 degrees");
        let fov = Intrinsics::T1_D455.hfov_deg();
        check_range(out, "env.dribble.fov_scale", self.fov_scale, 0.1, 180.0 / fov, "0.1 to 2 (the widened angles are capped at 170°)");
        check_range(out, "env.dribble.camera_range_m", self.camera_range_m, 0.5, 100.0, "0.5 to 100 m");
        check_range(out, "env.dribble.perception_rate_hz", self.perception_rate_hz, 1.0, 1000.0, "1 to 1000 Hz");
        check_range(out, "env.dribble.perception_latency_s", self.perception_latency_s, 0.0, 1.0, "0 to 1 s");
        check_range(out, "env.dribble.perception_noise_m", self.perception_noise_m, 0.0, 1.0, "0 to 1 m");
        let t = &self.terrain;
        for (field, v) in [("flat", t.flat), ("rough", t.rough), ("slope", t.slope)] {
            check_range(out, &format!("env.dribble.terrain.{field}"), f(v), 0.0, 1.0, "a share from 0 to 1");
        }
        if t.flat + t.rough + t.slope <= 0.0 {
            out.push(err("env.dribble.terrain", "all shares 0", "flat + rough + slope > 0"));
        }
        check_range(out, "env.dribble.terrain.rough_amplitude_m", f(t.rough_amplitude_m), 0.0, 0.2, "0 to 0.2 m");
        check_range(out, "env.dribble.terrain.rough_cell_m", f(t.rough_cell_m), 0.05, 5.0, "0.05 to 5 m");
        check_range(out, "env.dribble.terrain.size_m", f(t.size_m), 5.0, 200.0, "5 to 200 m");
        check_range(out, "env.dribble.terrain.slope_max_deg", f(t.slope_max_deg), 0.0, 20.0, "0 to 20 degrees");
        check_range(out, "env.dribble.approach_speed", f(self.approach_speed), 0.0, 3.0, "0 to 3 m/s");
        check_range(out, "env.dribble.base_height_target", f(self.base_height_target), 0.2, 1.2, "0.2 to 1.2 m");
        check_range(out, "env.dribble.ball_close_radius_m", f(self.ball_close_radius_m), 0.0, 2.0, "0 to 2 m");
        check_range(out, "env.dribble.ball_close_falloff_m", f(self.ball_close_falloff_m), 0.01, 2.0, "0.01 to 2 m");
        for (k, w) in self.ball_direction_widths_rad2.iter().enumerate() {
            let field = format!("env.dribble.ball_direction_widths_rad2[{k}]");
            check_range(out, &field, f(*w), 0.001, 20.0, "0.001 to 20 rad²");
        }
        check_range(out, "env.dribble.ball_front_m[0]", f(self.ball_front_m[0]), 0.0, 1.0, "0 to 1 m ahead");
        check_range(out, "env.dribble.ball_front_m[1]", f(self.ball_front_m[1]), -0.5, 0.5, "-0.5 to 0.5 m");
        check_range(out, "env.dribble.ball_front_width_m", f(self.ball_front_width_m), 0.02, 2.0, "0.02 to 2 m");
        check_range(out, "env.dribble.foot_push_offset_m", f(self.foot_push_offset_m), 0.0, 1.0, "0 to 1 m");
        check_range(out, "env.dribble.ball_shift_m", f(self.ball_shift_m), -0.5, 0.5, "-0.5 to 0.5 m");
        check_range(out, "env.dribble.ball_assist_rad_s", f(self.ball_assist_rad_s), 0.0, 10.0, "0 (off) to 10 rad/s");
        check_range(out, "env.dribble.ball_assist_radius_m", f(self.ball_assist_radius_m), 0.05, 2.0, "0.05 to 2 m");
        check_range(out, "env.dribble.ball_kick_probability", f(self.ball_kick_probability), 0.0, 1.0, "0 (off) to 1 per policy step");
        check_range(out, "env.dribble.ball_kick_m_s", f(self.ball_kick_m_s), 0.0, 3.0, "0 to 3 m/s");
        check_range(out, "env.dribble.foot_push_width_m", f(self.foot_push_width_m), 0.02, 2.0, "0.02 to 2 m");
        check_range(out, "env.dribble.script_max_speed_m_s", f(self.script_max_speed_m_s), 0.1, 3.0, "0.1 to 3 m/s");
        check_range(out, "env.dribble.velocity_width_m2_s2", f(self.velocity_width_m2_s2), 0.01, 4.0, "0.01 to 4 m²/s²");
        check_range(out, "env.dribble.fall_height", f(self.fall_height), 0.0, 1.0, "0 to 1 m");
        check_range(out, "env.dribble.fall_tilt_deg", f(self.fall_tilt_deg), 5.0, 180.0, "5 to 180 degrees");
        check_range(out, "env.dribble.reach_distance", f(self.reach_distance), 0.0, 10.0, "0 to 10 m");
        check_range(out, "env.dribble.ball_lost_distance", f(self.ball_lost_distance), 0.0, 100.0, "0 (off) to 100 m");
        let names = DRIBBLE.reward_terms;
        for (name, w) in names.iter().zip(self.rewards.as_array()) {
            check_range(out, &format!("env.dribble.rewards.{name}"), f(w), -1e3, 1e3, "a finite weight, -1000 to 1000");
        }
    }

    /// The perception pipeline's settings (history: the task's 15 steps).
    #[must_use]
    pub fn perception(&self) -> PerceptionConfig {
        PerceptionConfig {
            rate_hz: self.perception_rate_hz,
            latency_s: self.perception_latency_s,
            noise_std: self.perception_noise_m,
            history: BALL_HISTORY,
        }
    }

    /// The virtual camera: the D455 with both angles scaled by `fov_scale`, seeing up to
    /// `camera_range_m`, at the pose the robot state reports (mount offset included).
    #[must_use]
    pub fn camera(&self) -> Camera {
        let k = if (self.fov_scale - 1.0).abs() < 1e-12 { Intrinsics::T1_D455 } else { Intrinsics::T1_D455.widened(self.fov_scale) };
        Camera::forward_looking(k, [0.0; 3], self.camera_range_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_config_is_valid_and_bad_values_are_named() {
        let mut out = Vec::new();
        DribbleConfig::default().validate(&mut out);
        assert!(out.is_empty(), "{out:?}");
        let bad = DribbleConfig {
            fov_scale: 3.0,
            ball_distance: [5.0, 2.0],
            ball_direction_widths_rad2: [0.05, 0.0],
            ball_front_width_m: 0.0,
            foot_push_offset_m: -0.1,
            ball_shift_m: 0.6,
            ball_assist_rad_s: -1.0,
            drill: DrillConfig { share: 0.5, episode_s: 6.0, ..DrillConfig::default() },
            ..DribbleConfig::default()
        };
        bad.validate(&mut out);
        let text: Vec<String> = out.iter().map(ToString::to_string).collect();
        assert!(text.iter().any(|e| e.contains("env.dribble.fov_scale") && e.contains('3')), "{text:?}");
        assert!(text.iter().any(|e| e.contains("env.dribble.ball_distance")), "{text:?}");
        assert!(text.iter().any(|e| e.contains("env.dribble.ball_direction_widths_rad2[1]") && e.contains("rad²")), "{text:?}");
        assert!(!text.iter().any(|e| e.contains("ball_direction_widths_rad2[0]")), "{text:?}");
        assert!(text.iter().any(|e| e.contains("env.dribble.ball_front_width_m") && e.contains("0.02 to 2 m")), "{text:?}");
        assert!(text.iter().any(|e| e.contains("env.dribble.foot_push_offset_m") && e.contains("0 to 1 m")), "{text:?}");
        assert!(text.iter().any(|e| e.contains("env.dribble.ball_shift_m") && e.contains("-0.5 to 0.5 m")), "{text:?}");
        assert!(text.iter().any(|e| e.contains("env.dribble.ball_assist_rad_s") && e.contains("0 (off) to 10 rad/s")), "{text:?}");
        assert!(
            text.iter().any(|e| e.contains("env.dribble.drill.episode_s") && e.contains("+ 4 s")),
            "too short for the window: {text:?}"
        );
    }
}
