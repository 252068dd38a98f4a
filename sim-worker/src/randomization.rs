//! Domain randomization: the paper's table of ranges (action scale, terrain friction, base mass
//! and CoM, Kp, Kd, torque, joint offsets) plus actuation delay and pushes, sampled per env at
//! reset from a seeded generator. Every range lives in the config; `validate` names the field,
//! the value and what is allowed.

use serde::{Deserialize, Serialize};

use crate::pendulum::SplitMix;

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
        }
    }
}

/// One env's draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    /// Action-scale multiplier.
    pub action_scale: f32,
    /// Ground friction.
    pub friction: f32,
    /// Added base mass, kg.
    pub base_mass_delta: f32,
    /// Base CoM offset, m.
    pub base_com_offset: [f32; 3],
    /// Kp multiplier per joint.
    pub kp_scale: Vec<f32>,
    /// Kd multiplier per joint.
    pub kd_scale: Vec<f32>,
    /// Torque-limit multiplier per joint.
    pub torque_scale: Vec<f32>,
    /// Joint position offset per joint, rad.
    pub joint_offset: Vec<f32>,
    /// Actuation delay, s.
    pub delay_s: f32,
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
        }
    }

    /// Every value that is not allowed, as `field = value is not allowed: allowed`.
    #[must_use]
    pub fn validate(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut range = |field: &str, r: [f32; 2], lo: f32, hi: f32| {
            if !(r[0].is_finite() && r[1].is_finite() && lo <= r[0] && r[0] <= r[1] && r[1] <= hi) {
                out.push(format!("randomization.{field} = {r:?} is not allowed: [low, high] with {lo} <= low <= high <= {hi}"));
            }
        };
        range("action_scale", self.action_scale, 0.0, 10.0);
        range("friction", self.friction, 0.0, 10.0);
        range("base_mass_delta", self.base_mass_delta, -10.0, 10.0);
        range("kp_scale", self.kp_scale, 0.0, 10.0);
        range("kd_scale", self.kd_scale, 0.0, 10.0);
        range("torque_scale", self.torque_scale, 0.0, 10.0);
        range("delay_s", self.delay_s, 0.0, 0.1);
        for (field, v, hi) in [
            ("base_com_offset", self.base_com_offset, 0.5),
            ("joint_offset", self.joint_offset, 0.5),
            ("push_interval_s", self.push_interval_s, 1e6),
            ("push_impulse", self.push_impulse, 1e3),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                out.push(format!("randomization.{field} = {v} is not allowed: 0 to {hi}"));
            }
        }
        out
    }

    /// Draws one env's parameters for `n_joints` joints.
    pub fn draw(&self, rng: &mut SplitMix, n_joints: usize) -> Draw {
        let mut u = |r: [f32; 2]| rng.uniform(r[0], r[1].max(r[0] + f32::MIN_POSITIVE));
        let action_scale = u(self.action_scale);
        let friction = u(self.friction);
        let base_mass_delta = u(self.base_mass_delta);
        let c = self.base_com_offset;
        let base_com_offset = [u([-c, c]), u([-c, c]), u([-c, c])];
        let kp_scale = (0..n_joints).map(|_| u(self.kp_scale)).collect();
        let kd_scale = (0..n_joints).map(|_| u(self.kd_scale)).collect();
        let torque_scale = (0..n_joints).map(|_| u(self.torque_scale)).collect();
        let j = self.joint_offset;
        let joint_offset = (0..n_joints).map(|_| u([-j, j])).collect();
        let delay_s = u(self.delay_s);
        Draw { action_scale, friction, base_mass_delta, base_com_offset, kp_scale, kd_scale, torque_scale, joint_offset, delay_s }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_stay_inside_the_paper_ranges_and_repeat_with_the_seed() {
        let r = Randomization::default();
        let mut rng = SplitMix::new(11);
        for _ in 0..1000 {
            let d = r.draw(&mut rng, 14);
            assert!((0.95..=1.05).contains(&d.action_scale));
            assert!((0.5..=1.5).contains(&d.friction));
            assert!((-2.0..=2.0).contains(&d.base_mass_delta));
            assert!(d.base_com_offset.iter().all(|x| x.abs() <= 0.04));
            assert!(d.kp_scale.iter().all(|x| (0.7..=1.3).contains(x)));
            assert!(d.kd_scale.iter().all(|x| (0.8..=1.2).contains(x)));
            assert!(d.torque_scale.iter().all(|x| (0.95..=1.0).contains(x)));
            assert!(d.joint_offset.iter().all(|x| x.abs() <= 0.02));
            assert!((0.0..=0.02).contains(&d.delay_s));
        }
        assert_eq!(r.draw(&mut SplitMix::new(5), 14), r.draw(&mut SplitMix::new(5), 14));
        assert_ne!(r.draw(&mut SplitMix::new(5), 14), r.draw(&mut SplitMix::new(6), 14));
    }

    #[test]
    fn bad_ranges_are_refused_with_field_and_value() {
        let r = Randomization { kp_scale: [1.3, 0.7], joint_offset: -1.0, ..Randomization::default() };
        let errs = r.validate();
        assert!(errs.iter().any(|e| e.contains("randomization.kp_scale = [1.3, 0.7]")), "{errs:?}");
        assert!(errs.iter().any(|e| e.contains("randomization.joint_offset = -1")), "{errs:?}");
        assert!(Randomization::default().validate().is_empty());
        assert!(Randomization::none().validate().is_empty());
    }
}
