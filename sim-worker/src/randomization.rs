//! Domain randomization in the simulation: one env's draw from the config's ranges
//! (`dribble_task::randomization::Randomization`, `[env.randomization]`), sampled per env at
//! reset from a seeded generator and applied by `t1::RobotScenes`.

pub use dribble_task::randomization::Randomization;

use dribble_core::rng::SplitMix;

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
    /// Ball parameters (radius and mass stay the size-5 ball's).
    pub ball: crate::ball::BallParams,
}

/// Drawing from the ranges.
pub trait Sample {
    /// Draws one env's parameters for `n_joints` joints.
    fn draw(&self, rng: &mut SplitMix, n_joints: usize) -> Draw;
}

impl Sample for Randomization {
    fn draw(&self, rng: &mut SplitMix, n_joints: usize) -> Draw {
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
        let ball = crate::ball::BallParams {
            friction: u(self.ball_friction),
            restitution: u(self.ball_restitution),
            rolling_resistance: u(self.ball_rolling_resistance),
            drag_coefficient: u(self.ball_drag),
            // A range of one value draws nothing, so the draws after it (and every config
            // without ground drag) keep their streams.
            ground_drag: if self.ball_ground_drag[1] > self.ball_ground_drag[0] {
                u(self.ball_ground_drag)
            } else {
                self.ball_ground_drag[0]
            },
            ..crate::ball::BallParams::default()
        };
        Draw { action_scale, friction, base_mass_delta, base_com_offset, kp_scale, kd_scale, torque_scale, joint_offset, delay_s, ball }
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
            assert!((0.6..=1.0).contains(&d.ball.friction) && (0.3..=0.7).contains(&d.ball.restitution));
            assert!((0.10..=0.25).contains(&d.ball.rolling_resistance) && (0.2..=0.3).contains(&d.ball.drag_coefficient));
            assert!((0.0..=0.2).contains(&d.ball.ground_drag));
        }
        assert_eq!(r.draw(&mut SplitMix::new(5), 14), r.draw(&mut SplitMix::new(5), 14));
        assert_ne!(r.draw(&mut SplitMix::new(5), 14), r.draw(&mut SplitMix::new(6), 14));
    }

    #[test]
    fn a_ground_drag_of_one_value_draws_nothing() {
        let after = |r: &Randomization| {
            let mut rng = SplitMix::new(9);
            let d = r.draw(&mut rng, 14);
            (d.ball.ground_drag, rng.next_u64())
        };
        let fixed = Randomization { ball_ground_drag: [0.1, 0.1], ..Randomization::default() };
        let (fixed_drag, fixed_next) = after(&fixed);
        let (none_drag, none_next) = after(&Randomization { ball_ground_drag: [0.0, 0.0], ..fixed.clone() });
        let (_, ranged_next) = after(&Randomization::default());
        assert_eq!((fixed_drag, none_drag), (0.1, 0.0));
        assert_eq!(fixed_next, none_next, "the stream after the draw is the same");
        assert_ne!(fixed_next, ranged_next, "a range draws one value");
    }
}
