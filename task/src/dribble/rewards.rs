//! The dribbling task's reward weights (`[env.dribble.rewards]`): one per term of
//! `dribble_task::spec::DRIBBLE_REWARD_TERMS`, in that order. The terms' arithmetic is
//! [`super::terms`], one function per term; what each pays and which the default uses,
//! `docs/TASK.md`.

use serde::{Deserialize, Serialize};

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
    /// exp(−‖v_s − v_base‖² / 0.25), xy, v_s the base velocity `protocols::walk::WalkerScript` (the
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::DRIBBLE;
    #[test]
    fn the_reward_weights_are_the_reward_terms_in_order() {
        let text = toml::to_string(&RewardWeights::default()).expect("toml");
        let keys: Vec<&str> = text.lines().filter_map(|l| l.split(" = ").next()).collect();
        assert_eq!(keys, DRIBBLE.reward_terms);
    }
}
