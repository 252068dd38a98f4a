//! Domain-randomization ranges, part of the training config (`[env.randomization]`): the
//! paper's table (action scale, terrain friction, base mass and CoM, Kp, Kd, torque, joint
//! offsets) plus actuation delay, pushes and the ball's friction, restitution, rolling
//! resistance and drag. The simulation draws from them per env at reset
//! (`sim-worker/src/randomization.rs`).

use serde::{Deserialize, Serialize};

use crate::config::ConfigError;

/// The size-5 ball's defaults (what `Randomization::none` pins and the ball starts from).
pub const BALL_FRICTION: f32 = 0.8;
/// See [`BALL_FRICTION`].
pub const BALL_RESTITUTION: f32 = 0.5;
/// Rolling-resistance coefficient μ_r, grass-like. See [`BALL_FRICTION`].
pub const BALL_ROLLING_RESISTANCE: f32 = 0.05;
/// Drag coefficient C_d. See [`BALL_FRICTION`].
pub const BALL_DRAG: f32 = 0.25;

/// Ranges (`[low, high]`, sampled uniformly) and symmetric bounds (`±x`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomization {
    /// Multiplier of the action scale. Paper [0.95, 1.05].
    pub action_scale: [f32; 2],
    /// Ground friction. Paper [0.5, 1.5].
    pub friction: [f32; 2],
    /// Added base mass, kg. Paper [−2, 2].
    pub base_mass_delta: [f32; 2],
    /// Base CoM offset per axis, ± m. Paper 0.04.
    pub base_com_offset: f32,
    /// Kp multiplier per joint. Paper [0.7, 1.3].
    pub kp_scale: [f32; 2],
    /// Kd multiplier per joint. Paper [0.8, 1.2].
    pub kd_scale: [f32; 2],
    /// Torque-limit multiplier per joint. Paper [0.95, 1.0].
    pub torque_scale: [f32; 2],
    /// Joint position offset per joint, ± rad. Paper 0.02.
    pub joint_offset: f32,
    /// Actuation delay, s. Paper 0–20 ms.
    pub delay_s: [f32; 2],
    /// Mean time between pushes, s (0 = none).
    pub push_interval_s: f32,
    /// Largest push impulse on the base, N·s.
    pub push_impulse: f32,
    /// Ball–ground Coulomb friction (ours; the paper gives no ball ranges). Default [0.6, 1.0].
    pub ball_friction: [f32; 2],
    /// Ball restitution (ours). Default [0.3, 0.7].
    pub ball_restitution: [f32; 2],
    /// Ball rolling-resistance coefficient μ_r (ours; grass-like). Default [0.03, 0.08].
    pub ball_rolling_resistance: [f32; 2],
    /// Ball drag coefficient C_d (ours). Default [0.2, 0.3].
    pub ball_drag: [f32; 2],
}

impl Default for Randomization {
    fn default() -> Self {
        Self {
            action_scale: [0.95, 1.05],
            friction: [0.5, 1.5],
            base_mass_delta: [-2.0, 2.0],
            base_com_offset: 0.04,
            kp_scale: [0.7, 1.3],
            kd_scale: [0.8, 1.2],
            torque_scale: [0.95, 1.0],
            joint_offset: 0.02,
            delay_s: [0.0, 0.02],
            push_interval_s: 5.0,
            push_impulse: 5.0,
            ball_friction: [0.6, 1.0],
            ball_restitution: [0.3, 0.7],
            ball_rolling_resistance: [0.03, 0.08],
            ball_drag: [0.2, 0.3],
        }
    }
}

impl Randomization {
    /// No randomization at all (every multiplier 1, every offset 0).
    #[must_use]
    pub fn none() -> Self {
        Self {
            action_scale: [1.0, 1.0],
            friction: [1.0, 1.0],
            base_mass_delta: [0.0, 0.0],
            base_com_offset: 0.0,
            kp_scale: [1.0, 1.0],
            kd_scale: [1.0, 1.0],
            torque_scale: [1.0, 1.0],
            joint_offset: 0.0,
            delay_s: [0.0, 0.0],
            push_interval_s: 0.0,
            push_impulse: 0.0,
            ball_friction: [BALL_FRICTION; 2],
            ball_restitution: [BALL_RESTITUTION; 2],
            ball_rolling_resistance: [BALL_ROLLING_RESISTANCE; 2],
            ball_drag: [BALL_DRAG; 2],
        }
    }

    /// Every value that is not allowed, each naming its field (`env.randomization.…`), the
    /// value and what is allowed.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut out = Vec::new();
        let field = |name: &str| format!("env.randomization.{name}");
        let mut range = |name: &str, r: [f32; 2], lo: f32, hi: f32| {
            if !(r[0].is_finite() && r[1].is_finite() && lo <= r[0] && r[0] <= r[1] && r[1] <= hi) {
                out.push(ConfigError {
                    field: field(name),
                    value: format!("{r:?}"),
                    allowed: format!("[low, high] with {lo} <= low <= high <= {hi}"),
                });
            }
        };
        range("action_scale", self.action_scale, 0.0, 10.0);
        range("friction", self.friction, 0.0, 10.0);
        range("base_mass_delta", self.base_mass_delta, -10.0, 10.0);
        range("kp_scale", self.kp_scale, 0.0, 10.0);
        range("kd_scale", self.kd_scale, 0.0, 10.0);
        range("torque_scale", self.torque_scale, 0.0, 10.0);
        range("delay_s", self.delay_s, 0.0, 0.1);
        range("ball_friction", self.ball_friction, 0.0, 10.0);
        range("ball_restitution", self.ball_restitution, 0.0, 1.0);
        range("ball_rolling_resistance", self.ball_rolling_resistance, 0.0, 1.0);
        range("ball_drag", self.ball_drag, 0.0, 2.0);
        for (field, v, hi) in [
            ("base_com_offset", self.base_com_offset, 0.5),
            ("joint_offset", self.joint_offset, 0.5),
            ("push_interval_s", self.push_interval_s, 1e6),
            ("push_impulse", self.push_impulse, 1e3),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                out.push(ConfigError { field: format!("env.randomization.{field}"), value: v.to_string(), allowed: format!("0 to {hi}") });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_ranges_are_refused_with_field_and_value() {
        let r = Randomization { kp_scale: [1.3, 0.7], joint_offset: -1.0, ..Randomization::default() };
        let errs: Vec<String> = r.validate().iter().map(ToString::to_string).collect();
        assert!(errs.iter().any(|e| e.contains("env.randomization.kp_scale = [1.3, 0.7]")), "{errs:?}");
        assert!(errs.iter().any(|e| e.contains("env.randomization.joint_offset = -1")), "{errs:?}");
        assert!(Randomization::default().validate().is_empty());
        assert!(Randomization::none().validate().is_empty());
    }
}
