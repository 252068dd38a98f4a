//! The dribbling task's reward terms, one function per term, named as its weight in
//! `[env.dribble.rewards]` ([`super::rewards::RewardWeights`]) and listed in [`TERMS`] in
//! `DRIBBLE.reward_terms` order. Each reads what the env measured of one scene after a step
//! ([`RewardInputs`]) and the quantities several share ([`Shared`]), and returns its raw value;
//! the env weights them, logs each as `rewards/<term>` and sums them
//! (`sim-worker/src/dribble/`). What each pays and the A/B that introduced it: `docs/TASK.md`.
//! Exact values on constructed states: `tests.rs` beside this file.

use super::frames::{rotate_inv, to_heading, yaw_roll_pitch};
use super::DribbleConfig;
use crate::protocols::walk::WalkerScript;
use crate::protocols::xy;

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

/// A reward term's raw value (before its weight) for one scene after a step.
pub type Term = fn(&RewardInputs, &Shared, &DribbleConfig) -> f32;

/// Every term with its name, in `DRIBBLE.reward_terms` order (the names of the config's
/// `[env.dribble.rewards]` weights): what [`raw_terms`] evaluates.
pub const TERMS: [(&str, Term); N_TERMS] = [
    ("ref_joint_pos", ref_joint_pos),
    ("orientation", orientation),
    ("contact_pattern", contact_pattern),
    ("base_height", base_height),
    ("action_rate", action_rate),
    ("torques", torques),
    ("joint_limits", joint_limits),
    ("feet_distance", feet_distance),
    ("ball_distance", ball_distance),
    ("approach_velocity", approach_velocity),
    ("ball_heading", ball_heading),
    ("ball_in_view", ball_in_view),
    ("ball_centered", ball_centered),
    ("ball_velocity", ball_velocity),
    ("ball_velocity_projected", ball_velocity_projected),
    ("ball_speed", ball_speed),
    ("behind_ball", behind_ball),
    ("robot_velocity", robot_velocity),
    ("ball_progress", ball_progress),
    ("ball_close", ball_close),
    ("ball_direction", ball_direction),
    ("ball_touch", ball_touch),
    ("ball_front", ball_front),
    ("foot_push", foot_push),
    ("base_velocity", base_velocity),
    ("script_velocity", script_velocity),
    ("ball_lateral", ball_lateral),
    ("turn_window", turn_window),
    ("ang_vel_xy", ang_vel_xy),
    ("ball_step", ball_step),
];

/// The number of reward terms.
pub const N_TERMS: usize = 30;

/// The raw value of every reward term (`DRIBBLE.reward_terms` order; weights apply after).
#[must_use]
pub fn raw_terms(r: &RewardInputs, cfg: &DribbleConfig) -> [f32; N_TERMS] {
    let s = Shared::of(r, cfg);
    TERMS.map(|(_, term)| term(r, &s, cfg))
}

/// What several terms read, derived once per scene and step from [`RewardInputs`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shared {
    /// The base's yaw, roll and pitch, rad.
    pub yaw_roll_pitch: [f32; 3],
    /// The robot→ball vector (xy, world), m.
    pub to_ball: [f32; 2],
    /// Its length (at least 1e-6), m.
    pub dist: f32,
    /// The ball in the heading frame (xy), m.
    pub ball_in_heading: [f32; 2],
    /// The command's speed, m/s.
    pub c_speed: f32,
    /// The command's direction (the heading for a zero command).
    pub c_hat: [f32; 2],
    /// The base's heading (xy unit vector).
    pub heading: [f32; 2],
    /// The ball's speed (xy), m/s.
    pub ball_speed: f32,
    /// The velocity kernels' width `velocity_width_m2_s2`, m²/s².
    pub w: f32,
}

impl Shared {
    /// The shared quantities of `r`.
    #[must_use]
    pub fn of(r: &RewardInputs, cfg: &DribbleConfig) -> Self {
        let yrp = yaw_roll_pitch(r.base_orientation);
        let yaw = yrp[0];
        let to_ball = [r.ball_position[0] - r.base_position[0], r.ball_position[1] - r.base_position[1]];
        let dist = (to_ball[0] * to_ball[0] + to_ball[1] * to_ball[1]).sqrt().max(1e-6);
        let c_speed = r.command[0].hypot(r.command[1]);
        let heading = [yaw.cos(), yaw.sin()];
        let c_hat = if c_speed > 1e-3 { [r.command[0] / c_speed, r.command[1] / c_speed] } else { heading };
        Self {
            yaw_roll_pitch: yrp,
            to_ball,
            dist,
            ball_in_heading: to_heading(r.base_position, yaw, r.ball_position),
            c_speed,
            c_hat,
            heading,
            ball_speed: r.ball_linvel[0].hypot(r.ball_linvel[1]),
            w: cfg.velocity_width_m2_s2,
        }
    }

    /// The robot→ball direction (xy unit vector).
    fn d_hat(&self) -> [f32; 2] {
        [self.to_ball[0] / self.dist, self.to_ball[1] / self.dist]
    }

    /// How far the ball lies ahead along the command: 1 straight ahead, 0 beside the robot.
    fn ball_ahead(&self) -> f32 {
        let d_hat = self.d_hat();
        d_hat[0] * self.c_hat[0] + d_hat[1] * self.c_hat[1]
    }

    /// A velocity (xy) against a target velocity: exp(−‖target − v‖² / w).
    fn tracking(&self, target: [f32; 2], v: [f32; 3]) -> f32 {
        let d = [target[0] - v[0], target[1] - v[1]];
        (-(d[0] * d[0] + d[1] * d[1]) / self.w).exp()
    }

    /// A velocity along the command against its speed; for a zero command, at rest.
    fn along_command(&self, v: [f32; 3]) -> f32 {
        if self.c_speed > 1e-3 {
            (-(v[0] * self.c_hat[0] + v[1] * self.c_hat[1] - self.c_speed).powi(2) / self.w).exp()
        } else {
            (-(v[0] * v[0] + v[1] * v[1]) / self.w).exp()
        }
    }
}

/// The leg joints near the clock's reference: exp(−2‖e‖) − 0.2·min(‖e‖, 0.5).
pub fn ref_joint_pos(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    let e = r.ref_error.iter().map(|x| x * x).sum::<f32>().sqrt();
    (-2.0 * e).exp() - 0.2 * e.min(0.5)
}

/// The trunk upright: ½(exp(−10(|roll| + |pitch|)) + exp(−20‖g_xy‖)), g gravity in the base frame.
pub fn orientation(r: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    let [_, roll, pitch] = s.yaw_roll_pitch;
    let g = rotate_inv(r.base_orientation, [0.0, 0.0, -1.0]);
    0.5 * ((-10.0 * (roll.abs() + pitch.abs())).exp() + (-20.0 * (g[0] * g[0] + g[1] * g[1]).sqrt()).exp())
}

/// Each foot's contact as the clock's stance says: +1 when it agrees, −0.3 when not, averaged.
pub fn contact_pattern(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    (0..2).map(|k| if r.contacts[k] == r.stance[k] { 1.0 } else { -0.3 }).sum::<f32>() / 2.0
}

/// The base's height over the lowest foot near `base_height_target`: exp(−200 (h − h*)²).
pub fn base_height(r: &RewardInputs, _: &Shared, cfg: &DribbleConfig) -> f32 {
    let h = r.base_position[2] - r.foot_z;
    (-200.0 * (h - cfg.base_height_target).powi(2)).exp()
}

/// Σ (a_t − a_{t−1})² (a penalty: its weight is negative).
pub fn action_rate(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    r.action_rate
}

/// Σ τ² (a penalty).
pub fn torques(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    r.torque_sq
}

/// Joints beyond 95 % of their range (a penalty).
pub fn joint_limits(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    r.joints_at_limit
}

/// The feet 0.17–0.45 m apart: ½(exp(−100·max(0.17 − d, 0)) + exp(−100·max(d − 0.45, 0))).
pub fn feet_distance(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    let [fl, fr] = r.feet_xy;
    let d = ((fl[0] - fr[0]).powi(2) + (fl[1] - fr[1]).powi(2)).sqrt();
    0.5 * ((-100.0 * (0.17 - d).max(0.0)).exp() + (-100.0 * (d - 0.45).max(0.0)).exp())
}

/// The ball near: exp(−d / 2), d the robot–ball distance (xy).
pub fn ball_distance(_: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    (-s.dist / 2.0).exp()
}

/// Walking toward the ball at `approach_speed`, slowing within 1.4 m of it to stop at 0.4 m.
pub fn approach_velocity(r: &RewardInputs, s: &Shared, cfg: &DribbleConfig) -> f32 {
    let v_to_ball = (r.base_linvel[0] * s.to_ball[0] + r.base_linvel[1] * s.to_ball[1]) / s.dist;
    let v_target = cfg.approach_speed * ((s.dist - 0.4) / 1.0).clamp(0.0, 1.0);
    (-(v_target - v_to_ball).powi(2) / 0.25).exp()
}

/// Facing the ball: exp(−bearing² / 0.5), the bearing in the heading frame.
pub fn ball_heading(_: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    let hb = s.ball_in_heading;
    let bearing = hb[1].atan2(hb[0]);
    (-bearing * bearing / 0.5).exp()
}

/// 1 while the ball is in the camera's view.
pub fn ball_in_view(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    if r.in_view_offset.is_some() {
        1.0
    } else {
        0.0
    }
}

/// The ball near the image's centre while in view: exp(−4 o²), o the pixel offset's share.
pub fn ball_centered(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    r.in_view_offset.map_or(0.0, |o| (-4.0 * o * o).exp())
}

/// The ball's velocity at the command: exp(−‖c − v_ball‖² / w).
pub fn ball_velocity(r: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    s.tracking(r.command, r.ball_linvel)
}

/// The ball's velocity along the command at its speed (a zero command: the ball at rest).
pub fn ball_velocity_projected(r: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    s.along_command(r.ball_linvel)
}

/// The ball's speed at the command's: exp(−2 (|c| − |v_ball|)²).
pub fn ball_speed(_: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    (-2.0 * (s.c_speed - s.ball_speed).powi(2)).exp()
}

/// The robot behind the ball along the command and facing it: exp(−2 ((1 − d̂·ĉ) + (1 − d̂·ĥ))).
pub fn behind_ball(_: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    let d_hat = s.d_hat();
    let behind = (1.0 - s.ball_ahead()) + (1.0 - (d_hat[0] * s.heading[0] + d_hat[1] * s.heading[1]));
    (-2.0 * behind).exp()
}

/// The base walking along the command at its speed, paid only with the ball ahead along the
/// command (ungated, the robot walked off the way a turned command pointed and left the ball).
pub fn robot_velocity(r: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    s.along_command(r.base_linvel) * s.ball_ahead().max(0.0)
}

/// The ball's speed along the command as a share of the command's, in [−1, 1] (linear, so it
/// pays all the way up to the command); a zero command: minus the ball's speed, at most 1.
pub fn ball_progress(r: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    if s.c_speed > 1e-3 {
        ((r.ball_linvel[0] * s.c_hat[0] + r.ball_linvel[1] * s.c_hat[1]) / s.c_speed).clamp(-1.0, 1.0)
    } else {
        -s.ball_speed.min(1.0)
    }
}

/// The ball at the feet: 1 within `ball_close_radius_m`, falling off as exp(−excess / falloff).
pub fn ball_close(_: &RewardInputs, s: &Shared, cfg: &DribbleConfig) -> f32 {
    (-(s.dist - cfg.ball_close_radius_m).max(0.0) / cfg.ball_close_falloff_m).exp()
}

/// The ball rolling the command's way: two Gaussians of the angle θ between them
/// (`ball_direction_widths_rad2`), scaled by the ball's speed up to 0.3 m/s.
pub fn ball_direction(r: &RewardInputs, s: &Shared, cfg: &DribbleConfig) -> f32 {
    if s.c_speed > 1e-3 && s.ball_speed > 1e-6 {
        let cos = ((r.ball_linvel[0] * s.c_hat[0] + r.ball_linvel[1] * s.c_hat[1]) / s.ball_speed).clamp(-1.0, 1.0);
        let theta = cos.acos();
        let [w0, w1] = cfg.ball_direction_widths_rad2;
        (s.ball_speed / 0.3).min(1.0) * 0.5 * ((-theta * theta / w0).exp() + (-theta * theta / w1).exp())
    } else {
        0.0
    }
}

/// The step's change of the ball's velocity error: ‖v_prev − c‖ − ‖c − v‖ (a touch that brings
/// the ball nearer the command pays, one that takes it away costs).
pub fn ball_touch(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    let dv = [r.command[0] - r.ball_linvel[0], r.command[1] - r.ball_linvel[1]];
    (r.ball_linvel_prev[0] - r.command[0]).hypot(r.ball_linvel_prev[1] - r.command[1]) - dv[0].hypot(dv[1])
}

/// The ball at one point before the feet in the heading frame (`ball_front_m`, width
/// `ball_front_width_m`).
pub fn ball_front(_: &RewardInputs, s: &Shared, cfg: &DribbleConfig) -> f32 {
    let hb = s.ball_in_heading;
    let front = [hb[0] - cfg.ball_front_m[0], hb[1] - cfg.ball_front_m[1]];
    (-(front[0] * front[0] + front[1] * front[1]) / (cfg.ball_front_width_m * cfg.ball_front_width_m)).exp()
}

/// A foot at the push point `foot_push_offset_m` behind the ball along the command: two
/// Gaussians of the nearer foot's distance (widths w and 3w, `foot_push_width_m`).
pub fn foot_push(r: &RewardInputs, s: &Shared, cfg: &DribbleConfig) -> f32 {
    if s.c_speed > 1e-3 {
        let p = [r.ball_position[0] - cfg.foot_push_offset_m * s.c_hat[0], r.ball_position[1] - cfg.foot_push_offset_m * s.c_hat[1]];
        let d = r.feet_xy.iter().map(|f| (f[0] - p[0]).hypot(f[1] - p[1])).fold(f32::INFINITY, f32::min);
        let w = cfg.foot_push_width_m;
        0.5 * ((-(d / w).powi(2)).exp() + (-(d / (3.0 * w)).powi(2)).exp())
    } else {
        0.0
    }
}

/// The base's velocity at the command: exp(−‖c − v_base‖² / w).
pub fn base_velocity(r: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    s.tracking(r.command, r.base_linvel)
}

/// The base walking where the scripted dribbler ([`WalkerScript`], at most
/// `script_max_speed_m_s`) would command it: the script as a teacher.
pub fn script_velocity(r: &RewardInputs, s: &Shared, cfg: &DribbleConfig) -> f32 {
    let script = WalkerScript { max_speed: cfg.script_max_speed_m_s, ..WalkerScript::default() };
    let v_s = script.base_command(xy(r.base_position), xy(r.ball_position), xy(r.ball_linvel), r.command);
    s.tracking(v_s, r.base_linvel)
}

/// Minus the ball's velocity across the command as a share of the command's speed (at most 1).
pub fn ball_lateral(r: &RewardInputs, s: &Shared, _: &DribbleConfig) -> f32 {
    if s.c_speed > 1e-3 {
        -((r.ball_linvel[1] * s.c_hat[0] - r.ball_linvel[0] * s.c_hat[1]).abs() / s.c_speed).min(1.0)
    } else {
        0.0
    }
}

/// [`ball_direction`] inside a held turn's window only.
pub fn turn_window(r: &RewardInputs, s: &Shared, cfg: &DribbleConfig) -> f32 {
    if r.in_turn_window {
        ball_direction(r, s, cfg)
    } else {
        0.0
    }
}

/// ω_x² + ω_y² of the base (its own frame; a penalty).
pub fn ang_vel_xy(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    r.base_angvel_body[0].powi(2) + r.base_angvel_body[1].powi(2)
}

/// A foot on the ball: Σ over the feet of exp(−d² / 0.0064), d the foot–ball distance (xy).
pub fn ball_step(r: &RewardInputs, _: &Shared, _: &DribbleConfig) -> f32 {
    r.feet_xy.iter().map(|f| (-((f[0] - r.ball_position[0]).powi(2) + (f[1] - r.ball_position[1]).powi(2)) / 0.0064).exp()).sum::<f32>()
}

#[cfg(test)]
mod tests;
