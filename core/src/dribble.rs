//! The dribbling task's shared parts — what the simulator and the robot's deployment process
//! must compute the same way: its config (`[env.dribble]`), the gait clock and its reference
//! leg motion, the frames (Euler angles, the heading frame), the ball sensor (the virtual D455
//! of [`crate::camera`] plus the perception pipeline) and the actor's observation builder.
//! The env itself (physics, rewards, resets) is `sim-worker/src/dribble.rs`; the choices and
//! their sources are in `docs/TASK.md`.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::camera::{isometry, BallPerception, Camera, Intrinsics, PerceptionConfig};
use crate::config::{check_range, err, ConfigError};
use crate::task::{dribble_for_joints, ObsWriter, BALL_HISTORY, DRIBBLE};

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
    /// `script_velocity`'s scripted dribbler (`protocols::WalkerScript`) commands at most this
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

/// One weight per reward term (`DRIBBLE.reward_terms`, the same order); a term's logged value
/// (`rewards/<term>`) is weight × its raw value, and the reward is their sum. Defaults from the
/// peers (`docs/TASK.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    /// Leg joints tracking the clock's reference motion: exp(−2‖q − q_ref‖) − 0.2·min(‖q − q_ref‖, 0.5).
    pub ref_joint_pos: f32,
    /// Torso tilt: ½[exp(−10(|roll| + |pitch|)) + exp(−20‖g_xy‖)].
    pub orientation: f32,
    /// Stepping cycle: mean over feet of 1 (contact as the clock's stance mask) or −0.3.
    pub contact_pattern: f32,
    /// exp(−200(h − target)²), h the base over the lower foot origin (0.634 standing).
    pub base_height: f32,
    /// Σ (a_t − a_{t−1})² (weight negative).
    pub action_rate: f32,
    /// Σ τ² (weight negative).
    pub torques: f32,
    /// Joints beyond 95 % of their range, counted (weight negative).
    pub joint_limits: f32,
    /// Feet 0.17–0.45 m apart (0.21 standing): ½[exp(−100·max(0.17 − d, 0)) + exp(−100·max(d − 0.45, 0))].
    pub feet_distance: f32,
    /// Robot–ball distance d (xy): exp(−d / 2).
    pub ball_distance: f32,
    /// Base velocity toward the ball against the approach speed (slowing within 1.4 m):
    /// exp(−(v* − v·d̂)² / 0.25).
    pub approach_velocity: f32,
    /// Facing the ball: exp(−e² / 0.5), e the bearing of the ball from the heading.
    pub ball_heading: f32,
    /// 1 while the ball is in the camera's view (active sensing).
    pub ball_in_view: f32,
    /// exp(−4·r²) while in view, r the ball's pixel offset from the image centre over the
    /// half-diagonal (active sensing).
    pub ball_centered: f32,
    /// Ball velocity against the command (stage 2): exp(−‖v_cmd − v_ball‖² / 0.25).
    pub ball_velocity: f32,
    /// The paper's "projected ball velocity" (stage 2): the ball's velocity along the command
    /// direction ĉ against the command's speed, exp(−(v_ball·ĉ − ‖v_cmd‖)² / 0.25); for a zero
    /// command exp(−‖v_ball‖² / 0.25).
    pub ball_velocity_projected: f32,
    /// Ball speed against the command's (DribbleBot's vel_norm): exp(−2(‖v_cmd‖ − ‖v_ball‖)²).
    pub ball_speed: f32,
    /// The robot behind the ball, facing the command (DribbleBot's robot_ball_yaw):
    /// exp(−2[(1 − d̂·ĉ) + (1 − d̂·ĥ)]), d̂ the unit vector robot → ball, ĥ the heading; for a
    /// zero command ĉ is taken as ĥ (face the ball).
    pub behind_ball: f32,
    /// The robot walking with the command behind the ball (stage 2; DribbleBot's
    /// robot_ball_vel, as a tracking term): the base velocity along ĉ against the command's
    /// speed, exp(−(v_base·ĉ − ‖v_cmd‖)² / 0.25), times max(0, d̂·ĉ) with d̂ the unit vector
    /// robot → ball (gated since `models/dribble-stage2-turns`: ungated, the robot walked off a turned command's way and left
    /// the ball); for a zero command exp(−‖v_base‖² / 0.25)·max(0, d̂·ĥ).
    pub robot_velocity: f32,
    /// The ball's progress along the command (ours): clamp(v_ball·ĉ / ‖v_cmd‖, −1, 1), linear
    /// where `ball_velocity_projected`'s Gaussian is flat — after a 90° turn of the command a
    /// ball still rolling the old way scores 0 and one starting the new way more at once; for
    /// a zero command −min(‖v_ball‖, 1).
    pub ball_progress: f32,
    /// The ball at the robot's feet (ours, `models/dribble-stage2-close`): exp(−max(0, d − r) / s),
    /// d the robot–ball distance (xy), r `DribbleConfig::ball_close_radius_m` (0.35), s
    /// `ball_close_falloff_m` (0.2): 1 within 0.35 m (a ball at the toes is ~0.3 m from the
    /// base), 0.47 at 0.5 m, 0.04 at 1 m. `ball_distance`'s exp(−d / 2) pays 0.78 at 0.5 m and 0.61
    /// at 1 m, too flat to keep the robot from kicking the ball ahead and following it, and a
    /// ball rolling ahead cannot be turned until the robot catches it.
    pub ball_close: f32,
    /// The ball's direction of motion against the command's (ours, 2026-12-17; DribbleBot's
    /// vel_angle): s·½[exp(−θ²/w₀) + exp(−θ²/w₁)], θ the angle between v_ball and v_cmd
    /// (rad), [w₀, w₁] `DribbleConfig::ball_direction_widths_rad2` ([0.05, 0.5]),
    /// s = min(1, ‖v_ball‖ / 0.3) (a ball at rest has no direction); 0 for a zero
    /// command. 1 on the command's line, 0.74 at 10°, 0.44 at 20°, 0.15 at 45°: the terms
    /// above are projections and norms, which pay a ball 10–20° off the command 90–97 % of
    /// one on it.
    pub ball_direction: f32,
    /// A touch toward the command (ours, 2026-12-18): ‖v_prev − v_cmd‖ − ‖v_ball − v_cmd‖, how
    /// much nearer the command this policy step brought the ball's velocity (xy, m/s; v_prev
    /// the ball's velocity a policy step before, v_cmd the command now). With the command held
    /// it telescopes to the first velocity error minus the last (a potential difference, up to
    /// the discount's 1 − γ), so it barely moves the optimum: it pays the touch that turns the
    /// ball at once, where `ball_direction` pays the turned ball over the seconds after it. A
    /// touch turning a 0.7 m/s ball from 45° to 30° off a 1 m/s command pays +0.18; rolling
    /// friction on a ball along the command ±0.01 per step.
    pub ball_touch: f32,
    /// The ball held at one point in front of the feet (ours, 2026-12-18; DribbleBot's
    /// robot_ball_pos, there weight 4 of ~20): exp(−(‖b − p‖ / w)²), b the ball in the robot's
    /// heading frame, p `DribbleConfig::ball_front_m` ([0.3, 0]), w `ball_front_width_m`
    /// (0.15). `ball_close` is radial and `behind_ball` a pair of directions; this ties the
    /// ball to the body, so a body that turns takes the ball with it.
    pub ball_front: f32,
    /// A foot at the push point (ours, 2026-12-23): ½[exp(−(d / w)²) + exp(−(d / 3w)²)], d the
    /// distance (xy) from the nearer foot origin to p = ball − o·ĉ, ĉ the command's direction,
    /// o `DribbleConfig::foot_push_offset_m` (0.2), w `foot_push_width_m` (0.15); 0 for a zero
    /// command. The push point is where a foot must be to push the ball along the command:
    /// behind it when the command is straight on, at its right side when the command turns
    /// left by 90° — so it pays the way round the ball foot by foot, which `behind_ball` (the
    /// base's bearing) and `ball_touch` (the outcome) do not.
    pub foot_push: f32,
    /// The base walking at the command (ours, 2026-12-24; legged_gym's tracking_lin_vel, the
    /// walking stage `configs/t1-walk.toml`): exp(−‖v_cmd − v_base‖² / 0.25), xy, world frame,
    /// the command read as a base velocity; for a zero command, standing. Ungated, unlike
    /// `robot_velocity`: it asks the body to walk every way the command points while the active
    /// sensing terms keep it facing the ball — forward, sideways and backward walking.
    pub base_velocity: f32,
    /// The base walking where a scripted dribbler would (ours, 2026-12-24, turn A/B round 13):
    /// exp(−‖v_s − v_base‖² / 0.25), xy, v_s the base velocity `protocols::WalkerScript` (the
    /// `dribble-eval --walker-script` controller, at most `DribbleConfig::script_max_speed_m_s`)
    /// commands from the ball's true position and velocity and the command: to the push point
    /// behind the ball along the command, round the ball when on its wrong side, through it at
    /// the command's speed. A teacher's velocity for the body, where `foot_push` pays a foot's
    /// position and `robot_velocity` the speed along the command behind the ball.
    pub script_velocity: f32,
    /// The ball's motion across the command (ours, 2026-12-24, turn A/B round 16; the issue's
    /// "lateral-error term, no free overshoot"): −min(|v_ball · ĉ⊥| / ‖v_cmd‖, 1), ĉ⊥ the
    /// command's direction turned 90°; 0 for a zero command. Linear where `ball_velocity`
    /// and `ball_direction` are flat: after a 90° turn of the command the ball still rolling
    /// the old way costs in proportion to its speed, so slowing it (trapping its old motion)
    /// pays before it moves the new way, which `ball_progress` pays only once it does.
    pub ball_lateral: f32,
    /// `ball_direction` again, but only in a held turn's window (ours, 2026-12-24, turn A/B
    /// round 17): from the step after the command turns (`command.held_turn_share`, a drill's
    /// turn) to `TURN_WINDOW_S` after it, 0 elsewhere. The turn test judges the ball's
    /// direction 1–4 s after the command; a weight here pays a quick turn there without
    /// changing what straight dribbling is paid.
    pub turn_window: f32,
    /// The base's roll and pitch rates (legged_gym's ang_vel_xy, weight −0.05 there; the T1
    /// dribbling peer's "body angular velocity" −0.05; ours 2026-12-25, issue 45's MuJoCo
    /// falls): ω_x² + ω_y², the base's angular velocity in its own frame, rad²/s². A penalty
    /// (its weight negative, default 0): the falls through deploy in MuJoCo come after a fast
    /// spin past the ball, which rapier's policy does not pay for.
    pub ang_vel_xy: f32,
    /// A foot over the ball (ours, 2026-12-25, issue 45's MuJoCo falls): Σ_feet exp(−(d / 0.08)²),
    /// d the distance (xy) from a foot origin (the sole's middle: the T1's sole spans −0.10 to
    /// +0.12 m along the foot around it) to the ball's centre, m. 1 with a foot on top of the
    /// ball, 0.37 at 8 cm, 0.02 for a foot beside it pushing (0.16 m: half the sole's width
    /// and the radius), 0.0003 for a toe push from behind (0.23 m). A penalty (weight negative,
    /// default 0): two of the three MuJoCo falls of `models/dribble-stage2-pitch` come as the
    /// robot runs onto the ball it overtakes, which rapier's softer ball lets it get away with.
    pub ball_step: f32,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self {
            ref_joint_pos: 1.6,
            orientation: 1.0,
            contact_pattern: 1.2,
            base_height: 0.5,
            action_rate: -0.01,
            torques: -1e-5,
            joint_limits: -0.5,
            feet_distance: 0.3,
            ball_distance: 1.0,
            approach_velocity: 1.5,
            ball_heading: 0.5,
            ball_in_view: 0.5,
            ball_centered: 0.5,
            ball_velocity: 0.0,
            ball_velocity_projected: 0.0,
            ball_speed: 0.0,
            behind_ball: 0.0,
            robot_velocity: 0.0,
            ball_progress: 0.0,
            ball_close: 0.0,
            ball_direction: 0.0,
            ball_touch: 0.0,
            ball_front: 0.0,
            foot_push: 0.0,
            base_velocity: 0.0,
            script_velocity: 0.0,
            ball_lateral: 0.0,
            turn_window: 0.0,
            ang_vel_xy: 0.0,
            ball_step: 0.0,
        }
    }
}

impl RewardWeights {
    /// The weights in `DRIBBLE.reward_terms` order.
    #[must_use]
    pub fn as_array(&self) -> [f32; 30] {
        [
            self.ref_joint_pos,
            self.orientation,
            self.contact_pattern,
            self.base_height,
            self.action_rate,
            self.torques,
            self.joint_limits,
            self.feet_distance,
            self.ball_distance,
            self.approach_velocity,
            self.ball_heading,
            self.ball_in_view,
            self.ball_centered,
            self.ball_velocity,
            self.ball_velocity_projected,
            self.ball_speed,
            self.behind_ball,
            self.robot_velocity,
            self.ball_progress,
            self.ball_close,
            self.ball_direction,
            self.ball_touch,
            self.ball_front,
            self.foot_push,
            self.base_velocity,
            self.script_velocity,
            self.ball_lateral,
            self.turn_window,
            self.ang_vel_xy,
            self.ball_step,
        ]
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

/// The gait clock: one phase φ = t / period (mod 1), s = sin 2πφ. The left leg swings on the
/// negative half-wave, the right on the positive one (humanoid-gym's `compute_ref_state`); both
/// stand while |s| < 0.1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitClock {
    /// Period, s.
    pub period_s: f32,
    /// Hip-pitch swing at |s| = 1, rad.
    pub amplitude: f32,
}

/// |s| below this is double support (no reference swing, both feet in stance).
pub const DOUBLE_SUPPORT: f32 = 0.1;

impl GaitClock {
    /// sin 2πφ and cos 2πφ at time `t` s.
    #[must_use]
    pub fn sin_cos(&self, t: f32) -> (f32, f32) {
        let phase = (t / self.period_s).fract();
        (std::f32::consts::TAU * phase).sin_cos()
    }

    /// Swing magnitudes (left, right) in [0, 1] at time `t`.
    #[must_use]
    pub fn swing(&self, t: f32) -> (f32, f32) {
        let (s, _) = self.sin_cos(t);
        if s.abs() < DOUBLE_SUPPORT {
            (0.0, 0.0)
        } else {
            ((-s).max(0.0), s.max(0.0))
        }
    }

    /// Which feet should be on the ground (left, right) at time `t`.
    #[must_use]
    pub fn stance(&self, t: f32) -> (bool, bool) {
        let (s, _) = self.sin_cos(t);
        if s.abs() < DOUBLE_SUPPORT {
            (true, true)
        } else {
            (s >= 0.0, s < 0.0)
        }
    }

    /// Reference offsets from the default pose of (hip pitch, knee, ankle pitch) of a leg
    /// swinging with magnitude `m`: the T1's flexion signs (hip −, knee +, ankle −).
    #[must_use]
    pub fn leg_offsets(&self, m: f32) -> [f32; 3] {
        let a = self.amplitude * m;
        [-a, 2.0 * a, -a]
    }
}

/// The leg joints the gait reference moves, by name in the robot config: (hip pitch, knee,
/// ankle pitch) of the left and the right leg. Names are matched without case and with `_`
/// between the words: the T1's `Left_Hip_Pitch`, `Left_Knee_Pitch`, `Left_Ankle_Pitch` and the
/// G1's `left_hip_pitch_joint`, `left_knee_joint`, `left_ankle_pitch_joint` both match.
pub fn gait_legs(names: &[String]) -> Result<[[usize; 3]; 2], String> {
    let lower: Vec<String> = names.iter().map(|n| n.to_lowercase()).collect();
    let at = |side: &str, part: &str| {
        let prefix = format!("{side}_{part}");
        let found: Vec<usize> = lower.iter().enumerate().filter(|(_, n)| n.starts_with(&prefix)).map(|(k, _)| k).collect();
        match found.as_slice() {
            [k] => Ok(*k),
            [] => Err(format!("the dribble task needs a joint named {prefix}… (any case), among {names:?}")),
            _ => Err(format!("the dribble task needs one joint named {prefix}…, found {}", found.len())),
        }
    };
    let leg = |side: &str| -> Result<[usize; 3], String> { Ok([at(side, "hip_pitch")?, at(side, "knee")?, at(side, "ankle_pitch")?]) };
    Ok([leg("left")?, leg("right")?])
}

/// The clock's reference offsets from the default pose at time `t` into `out` (rad, one per
/// joint; 0 off the legs `legs`).
pub fn gait_reference(clock: &GaitClock, legs: &[[usize; 3]; 2], t: f32, out: &mut [f32]) {
    out.fill(0.0);
    let (sl, sr) = clock.swing(t);
    for (leg, m) in legs.iter().zip([sl, sr]) {
        for (k, off) in leg.iter().zip(clock.leg_offsets(m)) {
            out[*k] = off;
        }
    }
}

/// `v` rotated by the unit quaternion `q` (xyzw): a body vector in the world frame.
#[must_use]
pub fn rotate(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    rotate_inv([-q[0], -q[1], -q[2], q[3]], v)
}

/// `v` rotated by the inverse of the unit quaternion `q` (xyzw): a world vector in the body frame.
pub fn rotate_inv(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let (x, y, z, w) = (-q[0], -q[1], -q[2], q[3]);
    // t = 2 · (q_vec × v); v' = v + w·t + q_vec × t
    let t = [2.0 * (y * v[2] - z * v[1]), 2.0 * (z * v[0] - x * v[2]), 2.0 * (x * v[1] - y * v[0])];
    [v[0] + w * t[0] + (y * t[2] - z * t[1]), v[1] + w * t[1] + (z * t[0] - x * t[2]), v[2] + w * t[2] + (x * t[1] - y * t[0])]
}

/// ZYX Euler angles (yaw, roll, pitch) of the unit quaternion `q` (xyzw), rad.
#[must_use]
pub fn yaw_roll_pitch(q: [f32; 4]) -> [f32; 3] {
    let [x, y, z, w] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [yaw, roll, pitch]
}

/// A world-frame (x, y) vector from `origin` into the heading frame of `yaw` (x forward along
/// the heading, y left).
#[must_use]
pub fn to_heading(origin: [f32; 3], yaw: f32, p: [f32; 3]) -> [f32; 2] {
    let (dx, dy) = (p[0] - origin[0], p[1] - origin[1]);
    let (s, c) = yaw.sin_cos();
    [c * dx + s * dy, -s * dx + c * dy]
}

/// A world-frame direction (no origin) into the heading frame of `yaw`.
#[must_use]
pub fn dir_to_heading(yaw: f32, v: [f32; 3]) -> [f32; 2] {
    to_heading([0.0; 3], yaw, v)
}

/// Where the camera sees the ball now: its pixel, or `None` when the ball is outside the view
/// (behind, beyond range or off the image).
#[must_use]
pub fn ball_pixel(camera: &Camera, camera_position: [f32; 3], camera_orientation: [f32; 4], ball: [f32; 3]) -> Option<(f64, f64)> {
    let pose = isometry(camera_position, camera_orientation);
    let [x, y, z] = ball.map(f64::from);
    camera.sees(&pose, &Point3::new(x, y, z)).map(|p| (p.x, p.y))
}

/// The ball's pixel offset from the image centre over the half-diagonal (0 at the centre, 1
/// at a corner).
#[must_use]
pub fn centre_offset(camera: &Camera, pixel: (f64, f64)) -> f32 {
    let k = &camera.intrinsics;
    let (du, dv) = (pixel.0 - k.width / 2.0, pixel.1 - k.height / 2.0);
    ((du * du + dv * dv).sqrt() / (0.5 * (k.width * k.width + k.height * k.height).sqrt())) as f32
}

/// The ball as the policy perceives it: detections from the camera at its rate, delivered
/// after the latency with noise, in the heading frame of the robot at capture; held out of
/// view; with the last 15 steps of history.
#[derive(Debug, Clone)]
pub struct BallSensor {
    /// The camera.
    pub camera: Camera,
    /// The perception pipeline.
    pub perception: BallPerception,
}

impl BallSensor {
    /// A sensor with nothing detected yet (held position 0, not in view).
    #[must_use]
    pub fn new(camera: Camera, cfg: PerceptionConfig) -> Self {
        Self { camera, perception: BallPerception::new(cfg, Vector3::zeros()) }
    }

    /// Advances to episode time `t` (s). `visible`: whether the camera sees the ball now
    /// (frames captured since the last call are taken of the present state); `ball_heading`:
    /// the true ball in the heading frame; `noise` draws standard normals.
    pub fn step(&mut self, t: f64, visible: bool, ball_heading: [f32; 2], noise: impl FnMut() -> f64) {
        let b = Vector3::new(f64::from(ball_heading[0]), f64::from(ball_heading[1]), 0.0);
        self.perception.step(t, |_| visible.then_some(b), noise);
    }
}

/// Everything the dribbling actor observes, raw (the builder applies the table's scales).
#[derive(Debug, Clone, Copy)]
pub struct ActorInputs<'a> {
    /// Target ball velocity, world frame, m/s.
    pub command: [f32; 2],
    /// Joint positions minus the default pose, rad.
    pub joint_pos_rel: &'a [f32],
    /// Joint velocities, rad/s.
    pub joint_vel: &'a [f32],
    /// Base orientation, quaternion xyzw.
    pub base_orientation: [f32; 4],
    /// Base angular velocity in the base frame, rad/s.
    pub base_angvel: [f32; 3],
    /// The ball as perceived.
    pub ball: &'a BallPerception,
    /// Episode time, s (drives the clock).
    pub t: f32,
    /// The clock.
    pub clock: GaitClock,
    /// The previous action.
    pub last_action: &'a [f32],
    /// The frame of the ball's position and history (`env.dribble.ball_frame`).
    pub ball_frame: BallFrame,
    /// `env.dribble.ball_shift_m`.
    pub ball_shift_m: f32,
}

/// Writes the dribbling actor's observation (`DRIBBLE.actor_terms`) into `out`.
pub fn write_actor_obs(inp: &ActorInputs<'_>, out: &mut [f32]) {
    let (s, c) = inp.clock.sin_cos(inp.t);
    let p = inp.ball.position();
    let euler = yaw_roll_pitch(inp.base_orientation);
    let spec = dribble_for_joints(inp.joint_pos_rel.len()).unwrap_or(DRIBBLE);
    let mut w = ObsWriter::new(out, spec.actor_terms);
    // The command is a world-frame ball velocity (the paper's); the actor sees it turned into
    // the heading frame, the frame of everything else it sees about the ball. Yaw stays
    // observed, so no information is lost: an MLP would otherwise have to learn the rotation
    // from a wrapped angle (our first 10.9M stage-2 steps never read the command).
    let command = dir_to_heading(euler[0], [inp.command[0], inp.command[1], 0.0]);
    w.put("command", command);
    w.put("joint_pos", inp.joint_pos_rel.iter().copied());
    w.put("joint_vel", inp.joint_vel.iter().copied());
    w.put("base_euler", euler);
    w.put("base_angvel", inp.base_angvel);
    // In the frame of now: turned by the yaw since capture (about z; the entries are planar).
    let now = f64::from(euler[0]);
    let speed = command[0].hypot(command[1]);
    let shift = if speed > 1e-3 { -inp.ball_shift_m * command[1] / speed } else { 0.0 };
    let frame = |p: Vector3<f64>, yaw: f64| match inp.ball_frame {
        BallFrame::Capture => [p.x as f32, p.y as f32 + shift],
        BallFrame::Current => {
            let (s, c) = (yaw - now).sin_cos();
            [(c * p.x - s * p.y) as f32, (s * p.x + c * p.y) as f32 + shift]
        }
    };
    w.put("ball_position", frame(p, inp.ball.position_yaw()));
    w.put("ball_in_view", [if inp.ball.in_view() { 1.0 } else { 0.0 }]);
    w.put("ball_history", inp.ball.history_with_yaw().flat_map(|(h, yaw)| frame(*h, yaw)));
    w.put("clock", [s, -s]);
    w.put("clock_cos", [c]);
    w.put("last_action", inp.last_action.iter().copied());
    w.finish();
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

    #[test]
    fn the_reward_weights_are_the_reward_terms_in_order() {
        let text = toml::to_string(&RewardWeights::default()).expect("toml");
        let keys: Vec<&str> = text.lines().filter_map(|l| l.split(" = ").next()).collect();
        assert_eq!(keys, DRIBBLE.reward_terms);
    }

    #[test]
    fn the_clock_swings_the_legs_in_turn_and_stands_on_the_other_foot() {
        let clock = GaitClock { period_s: 0.8, amplitude: 0.17 };
        // A quarter period: s = 1, the right leg swings, the left stands.
        assert_eq!(clock.swing(0.2), (0.0, 1.0));
        assert_eq!(clock.stance(0.2), (true, false));
        // Three quarters: s = −1, the left swings.
        let (l, r) = clock.swing(0.6);
        assert!((l - 1.0).abs() < 1e-5 && r == 0.0);
        assert_eq!(clock.stance(0.6), (false, true));
        // Phase 0: double support.
        assert_eq!(clock.swing(0.0), (0.0, 0.0));
        assert_eq!(clock.stance(0.8), (true, true));
        assert_eq!(clock.leg_offsets(1.0), [-0.17, 0.34, -0.17]);
    }

    #[test]
    fn euler_angles_and_the_heading_frame() {
        let h = std::f32::consts::FRAC_1_SQRT_2;
        // 90° yaw: the heading frame's x is world +y.
        let ypr = yaw_roll_pitch([0.0, 0.0, h, h]);
        assert!((ypr[0] - std::f32::consts::FRAC_PI_2).abs() < 1e-5 && ypr[1].abs() < 1e-5 && ypr[2].abs() < 1e-5, "{ypr:?}");
        let p = to_heading([1.0, 1.0, 0.7], ypr[0], [1.0, 3.0, 0.1]);
        assert!((p[0] - 2.0).abs() < 1e-5 && p[1].abs() < 1e-5, "{p:?}");
        // Pitch 30° about y.
        let (s, c) = (15f32.to_radians().sin(), 15f32.to_radians().cos());
        let ypr = yaw_roll_pitch([0.0, s, 0.0, c]);
        assert!((ypr[2] - 30f32.to_radians()).abs() < 1e-5, "{ypr:?}");
    }

    #[test]
    fn the_gait_legs_are_found_by_the_t1_s_and_the_g1_s_names() {
        let names = |v: &[&str]| v.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
        let t1 = names(&[
            "AAHead_yaw",
            "Head_pitch",
            "Left_Hip_Pitch",
            "Left_Hip_Roll",
            "Left_Knee_Pitch",
            "Left_Ankle_Pitch",
            "Right_Hip_Pitch",
            "Right_Knee_Pitch",
            "Right_Ankle_Pitch",
        ]);
        assert_eq!(gait_legs(&t1), Ok([[2, 4, 5], [6, 7, 8]]));
        let g1 = names(&[
            "left_hip_pitch_joint",
            "left_hip_roll_joint",
            "left_knee_joint",
            "left_ankle_pitch_joint",
            "right_hip_pitch_joint",
            "right_knee_joint",
            "right_ankle_pitch_joint",
        ]);
        assert_eq!(gait_legs(&g1), Ok([[0, 2, 3], [4, 5, 6]]));
        let e = gait_legs(&g1[..4]).expect_err("no right leg");
        assert!(e.contains("right_hip_pitch"), "{e}");
    }

    /// An upright robot facing +x under a +x command, with `q` as joint positions, velocities
    /// and last action.
    fn upright_inputs<'a>(q: &'a [f32], ball: &'a BallPerception, t: f32) -> ActorInputs<'a> {
        ActorInputs {
            command: [1.0, 0.0],
            joint_pos_rel: q,
            joint_vel: q,
            base_orientation: [0.0, 0.0, 0.0, 1.0],
            base_angvel: [0.0; 3],
            ball,
            t,
            clock: GaitClock { period_s: 0.8, amplitude: 0.17 },
            last_action: q,
            ball_frame: BallFrame::Capture,
            ball_shift_m: 0.0,
        }
    }

    #[test]
    fn in_the_current_frame_a_still_ball_stays_still_while_the_robot_turns() {
        // The robot turns on the spot at 2.5 rad/s (the gait's sway at its fastest); the ball
        // lies still 2 m along world +x.
        let cfg = DribbleConfig::default();
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        let yaw_at = |k: u32| 0.05 * f64::from(k);
        let seen_at = |yaw: f64| [(2.0 * yaw.cos()) as f32, (-2.0 * yaw.sin()) as f32];
        let steps = BALL_HISTORY as u32 + 10;
        for k in 0..steps {
            sensor.perception.set_frame_yaw(yaw_at(k));
            sensor.step(f64::from(k) * 0.02, true, seen_at(yaw_at(k)), || 0.0);
        }
        let now = yaw_at(steps - 1);
        let (s, c) = ((now / 2.0).sin() as f32, (now / 2.0).cos() as f32);
        let q = [0.0; 14];
        let obs = |frame: BallFrame| {
            let inp = ActorInputs { base_orientation: [0.0, 0.0, s, c], ball_frame: frame, ..upright_inputs(&q, &sensor.perception, 0.0) };
            let mut out = vec![0.0; DRIBBLE.obs];
            write_actor_obs(&inp, &mut out);
            // A term's raw values (the writer scales them).
            let raw = |name: &str| {
                let mut at = 0;
                for t in DRIBBLE.actor_terms {
                    if t.name == name {
                        return out[at..at + t.width].iter().map(|x| x / t.scale).collect::<Vec<f32>>();
                    }
                    at += t.width;
                }
                panic!("no term {name}")
            };
            (raw("ball_position"), raw("ball_history"))
        };
        let expect = seen_at(now);
        let (p, h) = obs(BallFrame::Current);
        assert!((p[0] - expect[0]).abs() < 1e-4 && (p[1] - expect[1]).abs() < 1e-4, "{p:?} against {expect:?}");
        for e in h.chunks(2) {
            assert!((e[0] - expect[0]).abs() < 1e-4 && (e[1] - expect[1]).abs() < 1e-4, "every entry where the ball is now: {h:?}");
        }
        // In the capture frame the same ball sweeps across the history: 0.05 rad a step over
        // its 0.3 s (the 30 Hz frames held at 50 Hz: within a frame of that).
        let (_, h) = obs(BallFrame::Capture);
        let angle = |e: &[f32]| e[1].atan2(e[0]);
        let sweep = angle(&h[..2]) - angle(&h[h.len() - 2..]);
        let span = 0.05 * BALL_HISTORY as f64;
        assert!((f64::from(sweep) - span).abs() < 0.05 * 2.0, "{sweep} against {span}");
    }

    #[test]
    fn a_twelve_joint_robot_writes_the_twelve_joint_table() {
        let cfg = DribbleConfig::default();
        let sensor = BallSensor::new(cfg.camera(), cfg.perception());
        let q = [0.1; 12];
        let inp = upright_inputs(&q, &sensor.perception, 0.0);
        let mut out = vec![0.0; crate::task::DRIBBLE_12.obs];
        write_actor_obs(&inp, &mut out);
        assert_eq!(out.len(), 80);
        assert_eq!(&out[2..14], &[0.1; 12], "joint_pos right after the command");
        assert_eq!(&out[68..], &[0.1; 12], "last_action last");
    }

    #[test]
    fn the_actor_observation_follows_the_table() {
        let cfg = DribbleConfig::default();
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        for k in 0..5 {
            sensor.step(f64::from(k) * 0.02, true, [2.0, -1.0], || 0.0);
        }
        let q = [0.1; 14];
        let inp = upright_inputs(&q, &sensor.perception, 0.2);
        let mut out = vec![0.0; DRIBBLE.obs];
        write_actor_obs(&inp, &mut out);
        assert_eq!(DRIBBLE.obs, 86);
        assert_eq!(&out[..2], &[1.0, 0.0]);
        // Turned 90° left, a +x world command is to the robot's right: (0, −1) in the heading frame.
        let (s45, c45) = (45f32.to_radians().sin(), 45f32.to_radians().cos());
        write_actor_obs(&ActorInputs { base_orientation: [0.0, 0.0, s45, c45], ..inp }, &mut out);
        assert!(out[0].abs() < 1e-6 && (out[1] + 1.0).abs() < 1e-6, "{:?}", &out[..2]);
        // ball_position after command 2, joints 28, euler 3, angvel 3: offset 36, scale 0.2.
        assert!((out[36] - 0.4).abs() < 1e-6 && (out[37] + 0.2).abs() < 1e-6, "{:?}", &out[36..39]);
        assert_eq!(out[38], 1.0, "in view");
        // The clock at a quarter period: sin 1, −sin −1, cos 0.
        assert!((out[69] - 1.0).abs() < 1e-6 && (out[70] + 1.0).abs() < 1e-6 && out[71].abs() < 1e-6, "{:?}", &out[69..72]);
    }

    #[test]
    fn the_ball_shift_moves_the_seen_ball_against_the_command_s_side() {
        let cfg = DribbleConfig::default();
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        for k in 0..5 {
            sensor.step(f64::from(k) * 0.02, true, [0.3, 0.0], || 0.0);
        }
        let q = [0.1; 14];
        let base = upright_inputs(&q, &sensor.perception, 0.2);
        let obs = |command: [f32; 2], shift: f32| {
            let mut out = vec![0.0; DRIBBLE.obs];
            write_actor_obs(&ActorInputs { command, ball_shift_m: shift, ..base }, &mut out);
            out
        };
        // ball_position (offset 36) and the history (39..69, x and y in turn), scale 0.2: every
        // ball entry's y moved by the same shift, nothing else.
        let seen = |command: [f32; 2], shift: f32| {
            let (a, b) = (obs(command, 0.0), obs(command, shift));
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                let ball_y = k == 37 || (39..69).contains(&k) && (k - 39) % 2 == 1;
                if !ball_y {
                    assert!((x - y).abs() < 1e-6, "entry {k}: {x} → {y}");
                }
            }
            let dy: Vec<f32> = (39..69).step_by(2).map(|k| (b[k + 1] - a[k + 1]) / 0.2).collect();
            assert!(dy.iter().all(|d| (d - dy[0]).abs() < 1e-5), "{dy:?}");
            [b[36] / 0.2, b[37] / 0.2, dy[0]]
        };
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
        // No shift, or a straight command: the ball where it is.
        assert!(close(seen([0.0, 1.0], 0.0), [0.3, 0.0, 0.0]), "{:?}", seen([0.0, 1.0], 0.0));
        assert!(close(seen([1.0, 0.0], 0.1), [0.3, 0.0, 0.0]), "{:?}", seen([1.0, 0.0], 0.1));
        // A command to the left: seen 0.1 m to the right; 45° right: 0.1·sin 45° to the left.
        assert!(close(seen([0.0, 0.5], 0.1), [0.3, -0.1, -0.1]), "{:?}", seen([0.0, 0.5], 0.1));
        let h = 0.1 * std::f32::consts::FRAC_1_SQRT_2;
        assert!(close(seen([0.7, -0.7], 0.1), [0.3, h, h]), "{:?}", seen([0.7, -0.7], 0.1));
        // A zero command: no side, no shift.
        assert!(close(seen([0.0, 0.0], 0.1), [0.3, 0.0, 0.0]), "{:?}", seen([0.0, 0.0], 0.1));
    }

    /// A head camera 0.96 m up at the origin, turned by `yaw` and tipped down by `pitch`
    /// (degrees): position and quaternion xyzw as the robot state reports them.
    fn head(yaw: f64, pitch: f64) -> ([f32; 3], [f32; 4]) {
        let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, pitch.to_radians(), yaw.to_radians());
        ([0.0, 0.0, 0.96], [q.i as f32, q.j as f32, q.k as f32, q.w as f32])
    }

    #[test]
    fn balls_at_known_places_are_in_or_out_of_both_fields_of_view() {
        let real = DribbleConfig { fov_scale: 1.0, ..DribbleConfig::default() }.camera();
        let wide = DribbleConfig::default().camera();
        let sees = |cam: &Camera, (p, q): ([f32; 3], [f32; 4]), ball: [f32; 3]| ball_pixel(cam, p, q, ball).is_some();
        // Head level: 3 m ahead is in both; 1 m ahead (43° down) only in the doubled view
        // (vertical half-angles 29.2° and 58.5°).
        for (ball, in_real, in_wide) in [
            ([3.0, 0.0, 0.11], true, true),
            ([1.0, 0.0, 0.11], false, true),
            // 60° to the left at 4 m: outside the real 44.8° half-width, inside the 85°.
            ([2.0, 3.46, 0.11], false, true),
            // Behind: in neither.
            ([-3.0, 0.0, 0.11], false, false),
            // Beyond the 15 m range: in neither.
            ([16.0, 0.0, 0.11], false, false),
        ] {
            assert_eq!(sees(&real, head(0.0, 0.0), ball), in_real, "real D455, ball {ball:?}");
            assert_eq!(sees(&wide, head(0.0, 0.0), ball), in_wide, "doubled view, ball {ball:?}");
        }
        // Active sensing: the ball 1 m ahead enters the real view when the head pitches down
        // 40°; the ball 60° left when the head turns 50° left; turning away loses it.
        assert!(sees(&real, head(0.0, 40.0), [1.0, 0.0, 0.11]));
        assert!(sees(&real, head(50.0, 0.0), [2.0, 3.46, 0.11]));
        assert!(!sees(&wide, head(180.0, 0.0), [3.0, 0.0, 0.11]));
        // The image centre: a ball straight down the optical axis is at offset ~0.
        let px = ball_pixel(&real, [0.0, 0.0, 0.11], head(0.0, 0.0).1, [3.0, 0.0, 0.11]).expect("on the axis");
        assert!(centre_offset(&real, px) < 0.02, "{px:?}");
    }

    #[test]
    fn the_sensor_holds_the_last_detection_out_of_view_and_keeps_a_15_step_history() {
        let cfg = DribbleConfig { perception_noise_m: 0.0, ..DribbleConfig::default() };
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        assert_eq!(sensor.perception.history().count(), BALL_HISTORY);
        assert!(!sensor.perception.in_view(), "nothing detected before the first frame");
        // In view for 0.5 s with the ball moving away along x, then out of view.
        let x_at = |k: u32| 2.0 + 0.02 * k as f32;
        let mut last_seen = 0.0;
        for k in 0..50u32 {
            let t = f64::from(k) * 0.02;
            let visible = t < 0.5;
            sensor.step(t, visible, [x_at(k), 1.0], || 0.0);
            if sensor.perception.in_view() {
                // Frames captured in view keep arriving for one latency after the ball left.
                last_seen = sensor.perception.position().x;
            }
            if t > 0.6 {
                assert!(!sensor.perception.in_view(), "t {t}: the flag drops after the latency");
                assert_eq!(sensor.perception.position().x, last_seen, "t {t}: held at the last detection");
                // 0.3 s after the last delivery the whole history is the held value.
                let full = t > 0.52 + 0.3;
                assert!(!full || sensor.perception.history().all(|h| h.x == last_seen && h.y == 1.0), "t {t}: the history holds it too");
            }
        }
        assert!(last_seen > 2.0);
        // The history is oldest first: while the ball moves away, each entry is >= the one before.
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        for k in 0..30u32 {
            sensor.step(f64::from(k) * 0.02, true, [x_at(k), 0.0], || 0.0);
        }
        let h: Vec<f64> = sensor.perception.history().map(|p| p.x).collect();
        assert_eq!(h.len(), BALL_HISTORY);
        assert!(h.windows(2).all(|w| w[0] <= w[1]) && h[0] < h[BALL_HISTORY - 1], "{h:?}");
        assert_eq!(h[BALL_HISTORY - 1], sensor.perception.position().x, "the newest entry is the present observation");
    }

    #[test]
    fn detections_come_at_30_hz_with_the_latency() {
        let cfg = DribbleConfig { perception_noise_m: 0.0, perception_latency_s: 0.06, ..DribbleConfig::default() };
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        let mut changes = 0;
        let mut prev = f64::NAN;
        let mut first = None;
        for k in 0..150u32 {
            // 3 s of policy steps at 50 Hz, the ball's x the capture time.
            let t = f64::from(k) * 0.02;
            sensor.step(t, true, [t as f32, 0.0], || 0.0);
            let x = sensor.perception.position().x;
            if sensor.perception.in_view() {
                first.get_or_insert(t);
                // What is seen is at least the latency old, at most latency + one frame.
                let age = t - x;
                assert!((0.06 - 1e-6..=0.06 + 1.0 / 30.0 + 1e-6).contains(&age), "t {t}: age {age}");
                if x != prev {
                    changes += 1;
                }
                prev = x;
            }
        }
        assert!(first.is_some_and(|t| (0.06..0.08 + 1e-9).contains(&t)), "first detection at {first:?}");
        // ~2.9 s of deliveries at 30 Hz: 87 new values (one per frame).
        assert!((85..=89).contains(&changes), "{changes} updates");
        assert_eq!(sensor.perception.frames, 90, "frames captured in 3 s");
        // With noise: positions scatter around the truth with the configured σ.
        let cfg = DribbleConfig { perception_noise_m: 0.05, ..DribbleConfig::default() };
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut uniform = move || {
            // SplitMix64.
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut normal = move || (-2.0 * (1.0 - uniform()).ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();
        let mut dev = Vec::new();
        for k in 0..3000u32 {
            sensor.step(f64::from(k) * 0.02, true, [2.0, 0.0], &mut normal);
            if sensor.perception.in_view() {
                dev.push(sensor.perception.position().x - 2.0);
            }
        }
        let sd = (dev.iter().map(|d| d * d).sum::<f64>() / dev.len() as f64).sqrt();
        assert!((0.04..0.06).contains(&sd), "σ {sd}");
    }
}
