//! Domain-randomization ranges, part of the training config (`[env.randomization]`): the
//! paper's table (action scale, terrain friction, base mass and CoM, Kp, Kd, torque, joint
//! offsets) plus actuation delay, pushes and the ball's friction, restitution, rolling
//! resistance, air drag and ground drag. The simulation draws from them per env at reset
//! (`sim-worker/src/randomization.rs`).
//!
//! The ball's nominal rolling resistance is a regulation pitch's (`docs/TASK.md`, "The ball"):
//! the pitch standards' ball-roll test releases the ball down a 45° ramp from 1 m and requires it
//! to stop 4–10 m from the ramp's foot (FIFA Quality; EN 12234: 5–12 m). For a rolling shell
//! (I = ⅔·m·r²) the ramp gives v² = 1.2·g·h and rolling resistance decelerates it at 0.6·μ_r·g, so
//! it stops after h / μ_r: 4–10 m is μ_r 0.10–0.25, and the nominal 0.15 stops after 6.7 m.

use serde::{Deserialize, Serialize};

use dribble_core::check::ConfigError;

/// The size-5 ball's defaults (what `Randomization::none` pins and the ball starts from).
pub const BALL_FRICTION: f32 = 0.8;
/// See [`BALL_FRICTION`].
pub const BALL_RESTITUTION: f32 = 0.5;
/// Rolling-resistance coefficient μ_r of a regulation pitch (the module's note: a ball rolled
/// off the standards' ramp stops after 6.7 m, inside FIFA Quality's 4–10 m). See
/// [`BALL_FRICTION`].
pub const BALL_ROLLING_RESISTANCE: f32 = 0.15;
/// Air drag coefficient C_d. See [`BALL_FRICTION`].
pub const BALL_DRAG: f32 = 0.25;
/// Ground (grass) drag c of F = −c·|v|·v on the rolling ball's horizontal velocity, N·s²/m²
/// (DribbleBot's drag model); none on the nominal ball, randomized in training. See
/// [`BALL_FRICTION`].
pub const BALL_GROUND_DRAG: f32 = 0.0;
/// The ball-roll test's release height on the 45° ramp, m (FIFA Quality, EN 12234).
pub const BALL_ROLL_TEST_HEIGHT_M: f32 = 1.0;
/// FIFA Quality's band for the ball-roll test's distance from the ramp's foot, m.
pub const BALL_ROLL_TEST_BAND_M: [f32; 2] = [4.0, 10.0];

/// The ball's radius, m (size 5).
pub const BALL_RADIUS_M: f32 = 0.11;
/// The ball's mass, kg (size 5), on a thin shell: I = ⅔·m·r².
pub const BALL_MASS_KG: f32 = 0.43;
/// Air density for the ball's air drag, kg/m³.
pub const AIR_DENSITY: f32 = 1.2;

/// `assets/ball.toml`: the nominal ball for simulators outside rapier (`scripts/mujoco_ball.py`
/// reads it), generated from the constants above; a test keeps the committed file current
/// (`DRIBBLE_WRITE_BALL_TOML=1` rewrites it).
pub fn ball_toml() -> String {
    format!(
        "# The nominal ball, generated from task/src/randomization.rs (DRIBBLE_WRITE_BALL_TOML=1 rewrites it;\n\
         # docs/TASK.md, \"The ball\"). A thin shell: I = 2/3 m r^2. Rolling resistance is a torque mu_r * r * N\n\
         # against the spin; air drag F = -1/2 rho C_d pi r^2 |v| v; ground drag F = -c |v_h| v_h in contact.\n\
         radius_m = {BALL_RADIUS_M}\nmass_kg = {BALL_MASS_KG}\nfriction = {BALL_FRICTION}\nrestitution = {BALL_RESTITUTION}\n\
         rolling_resistance = {BALL_ROLLING_RESISTANCE}\ndrag_coefficient = {BALL_DRAG}\nground_drag = {BALL_GROUND_DRAG}\n\
         air_density = {AIR_DENSITY}\n\n\
         # The pitch standards' ball-roll test (FIFA Quality): released down a 45-degree ramp from this\n\
         # height, the ball must stop inside this band of distances from the ramp's foot.\n\
         roll_test_height_m = {BALL_ROLL_TEST_HEIGHT_M}\nroll_test_band_m = [{}, {}]\n",
        BALL_ROLL_TEST_BAND_M[0], BALL_ROLL_TEST_BAND_M[1]
    )
}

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
    /// Ball rolling-resistance coefficient μ_r (ours). Default [0.10, 0.25]: the pitch
    /// standards' ball-roll band (FIFA Quality, 4–10 m; the module's note).
    pub ball_rolling_resistance: [f32; 2],
    /// Ball air-drag coefficient C_d (ours). Default [0.2, 0.3].
    pub ball_drag: [f32; 2],
    /// Ball ground drag c, N·s²/m² (F = −c·|v|·v while it touches the ground; DribbleBot's
    /// model, where it is the ball's only loss). Default [0, 0.2]: up to 0.28 m/s² more at
    /// 1 m/s on our 0.43 kg shell, so with rolling resistance the ball loses 0.6–1.8 m/s² at
    /// 1 m/s (DribbleBot 0.4–5; `docs/TASK.md`, "The ball"). Absent from a config file: none
    /// (`[0, 0]`, what every config before it meant).
    #[serde(default = "no_ground_drag")]
    pub ball_ground_drag: [f32; 2],
}

fn no_ground_drag() -> [f32; 2] {
    [BALL_GROUND_DRAG; 2]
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
            ball_rolling_resistance: [0.10, 0.25],
            ball_drag: [0.2, 0.3],
            ball_ground_drag: [0.0, 0.2],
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
            ball_ground_drag: [BALL_GROUND_DRAG; 2],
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
        range("ball_ground_drag", self.ball_ground_drag, 0.0, 5.0);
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

    #[test]
    fn the_committed_ball_toml_is_the_code_s() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/ball.toml");
        if std::env::var_os("DRIBBLE_WRITE_BALL_TOML").is_some() {
            std::fs::write(&path, ball_toml()).expect("write");
        }
        let have = std::fs::read_to_string(&path).unwrap_or_default();
        assert_eq!(have, ball_toml(), "{} differs from the constants; rerun with DRIBBLE_WRITE_BALL_TOML=1", path.display());
        let parsed: toml::Value = toml::from_str(&have).expect("parses");
        assert_eq!(parsed["rolling_resistance"].as_float().map(|v| v as f32), Some(BALL_ROLLING_RESISTANCE));
        assert_eq!(parsed["roll_test_band_m"].as_array().map(Vec::len), Some(2));
    }
}
