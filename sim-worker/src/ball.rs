//! The soccer ball: a size-5 shell (r 0.11 m, 0.43 kg, I = ⅔·m·r²) with the losses rapier
//! does not model — rolling resistance, air drag and ground drag — applied every physics step.
//!
//! Rolling resistance: a torque impulse −min(μ_r·r·N·dt, |I·ω_t|)·ω̂_t against the spin ω_t
//! tangent to the ground, N from the ball's contact impulses of the last step (clamped so it
//! never reverses the spin). Rolling without slipping this decelerates the ball at
//! a = μ_r·g / (1 + I/(m r²)) = 0.6·μ_r·g, so from v₀ it stops after v₀² / (1.2·μ_r·g):
//! 2.3 m from 2 m/s with a regulation pitch's μ_r = 0.15, and h / μ_r = 6.7 m after the pitch
//! standards' ramp from h = 1 m (`dribble_task::randomization`'s note).
//! Air drag: F = −½·ρ·C_d·π r²·|v|·v with ρ 1.2 kg/m³ and C_d 0.25.
//! Ground drag (randomized; none on the nominal ball): F = −c·|v_h|·v_h on the horizontal
//! velocity while the ball touches the ground, DribbleBot's grass model.

use dribble_task::randomization::AIR_DENSITY;
use rapier3d::prelude::*;

/// Ball parameters (all randomizable).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallParams {
    /// Radius, m (size 5: 0.11).
    pub radius: f32,
    /// Mass, kg (size 5: 0.43).
    pub mass: f32,
    /// Coulomb friction against the ground.
    pub friction: f32,
    /// Restitution.
    pub restitution: f32,
    /// Rolling-resistance coefficient μ_r (a regulation pitch: 0.15).
    pub rolling_resistance: f32,
    /// Air drag coefficient C_d.
    pub drag_coefficient: f32,
    /// Ground drag c, N·s²/m² (F = −c·|v_h|·v_h in contact).
    pub ground_drag: f32,
}

impl Default for BallParams {
    fn default() -> Self {
        use dribble_task::randomization as r;
        Self {
            radius: r::BALL_RADIUS_M,
            mass: r::BALL_MASS_KG,
            friction: r::BALL_FRICTION,
            restitution: r::BALL_RESTITUTION,
            rolling_resistance: r::BALL_ROLLING_RESISTANCE,
            drag_coefficient: r::BALL_DRAG,
            ground_drag: r::BALL_GROUND_DRAG,
        }
    }
}

/// A ball in a world.
#[derive(Debug, Clone, Copy)]
pub struct Ball {
    /// Its rigid body.
    pub body: RigidBodyHandle,
    /// Its collider.
    pub collider: ColliderHandle,
    /// Its parameters.
    pub params: BallParams,
}

impl Ball {
    /// Inserts a ball at `position`.
    pub fn insert(world: &mut PhysicsWorld, params: BallParams, position: Vector) -> Self {
        let inertia = 2.0 / 3.0 * params.mass * params.radius * params.radius;
        let body = world.insert_body(
            RigidBodyBuilder::dynamic().translation(position).can_sleep(false).additional_mass_properties(MassProperties::new(
                Vector::ZERO,
                params.mass,
                Vector::splat(inertia),
            )),
        );
        let collider = world.insert_collider(
            ColliderBuilder::ball(params.radius).density(0.0).friction(params.friction).restitution(params.restitution),
            Some(body),
        );
        Self { body, collider, params }
    }

    /// Replaces the friction, restitution, rolling resistance and drags (a randomization draw);
    /// radius and mass stay.
    pub fn set_params(&mut self, world: &mut PhysicsWorld, params: BallParams) {
        self.params = BallParams { radius: self.params.radius, mass: self.params.mass, ..params };
        if let Some(c) = world.colliders.get_mut(self.collider) {
            c.set_friction(params.friction);
            c.set_restitution(params.restitution);
        }
    }

    /// Applies rolling resistance and drag for the coming step of length `dt`.
    pub fn apply_losses(&self, world: &mut PhysicsWorld, dt: f32) {
        let normal_impulse: f32 = world
            .narrow_phase
            .contact_pairs_with(self.collider)
            .flat_map(|pair| pair.manifolds().iter())
            .flat_map(|m| m.points.iter())
            .map(|p| p.data.impulse.abs())
            .sum();
        let Some(b) = world.bodies.get_mut(self.body) else { return };
        let p = self.params;
        // Drag.
        let v = b.linvel();
        let area = std::f32::consts::PI * p.radius * p.radius;
        b.apply_impulse(-0.5 * AIR_DENSITY * p.drag_coefficient * area * v.length() * v * dt, true);
        // Ground drag and rolling resistance against the spin about horizontal axes (ground
        // normal +z), while the ball touches something.
        if normal_impulse > 0.0 && p.ground_drag > 0.0 {
            let v_h = Vector::new(v.x, v.y, 0.0);
            b.apply_impulse(-p.ground_drag * v_h.length() * v_h * dt, true);
        }
        if normal_impulse > 0.0 {
            let w = b.angvel();
            let w_t = Vector::new(w.x, w.y, 0.0);
            let speed = w_t.length();
            if speed > 1e-6 {
                let inertia = 2.0 / 3.0 * p.mass * p.radius * p.radius;
                let max = inertia * speed;
                let mag = (p.rolling_resistance * p.radius * normal_impulse).min(max);
                b.apply_torque_impulse(-mag * w_t / speed, true);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dribble_task::randomization::{BALL_ROLL_TEST_BAND_M, BALL_ROLL_TEST_HEIGHT_M};

    const DT: f32 = 0.002;

    /// A world with flat ground and a ball rolling without slipping along +x at `v0`.
    fn rolling(params: BallParams, v0: f32) -> (PhysicsWorld, Ball) {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = DT;
        world.insert_collider(ColliderBuilder::cuboid(100.0, 100.0, 0.5).translation(Vector::new(0.0, 0.0, -0.5)).friction(1.0), None);
        let ball = Ball::insert(&mut world, params, Vector::new(-50.0, 0.0, params.radius));
        if let Some(b) = world.bodies.get_mut(ball.body) {
            // Rolling without slipping along +x: ω_y = v / r.
            b.set_linvel(Vector::new(v0, 0.0, 0.0), true);
            b.set_angvel(Vector::new(0.0, v0 / params.radius, 0.0), true);
        }
        (world, ball)
    }

    fn step(world: &mut PhysicsWorld, ball: &Ball, seconds: f32) {
        for _ in 0..(seconds / DT) as usize {
            ball.apply_losses(world, DT);
            world.step();
        }
    }

    /// Distance rolled from `v0` until the ball stops.
    fn roll(params: BallParams, v0: f32) -> f32 {
        let (mut world, ball) = rolling(params, v0);
        for _ in 0..(60.0 / DT) as usize {
            ball.apply_losses(&mut world, DT);
            world.step();
            if world.bodies[ball.body].linvel().length() < 1e-3 {
                break;
            }
        }
        world.bodies[ball.body].translation().x + 50.0
    }

    /// The speed at the foot of the pitch standards' 45° ramp for a shell released from
    /// `BALL_ROLL_TEST_HEIGHT_M`: m·g·h = ½·m·v²·(1 + ⅔).
    fn ramp_speed() -> f32 {
        (1.2 * 9.81 * BALL_ROLL_TEST_HEIGHT_M).sqrt()
    }

    #[test]
    fn the_nominal_ball_rolled_off_the_standards_ramp_stops_inside_the_fifa_band() {
        let p = BallParams::default();
        let d = roll(p, ramp_speed());
        let predicted = BALL_ROLL_TEST_HEIGHT_M / p.rolling_resistance;
        println!("from {:.2} m/s: stopped after {d:.3} m, predicted {predicted:.3} m, band {BALL_ROLL_TEST_BAND_M:?}", ramp_speed());
        assert!((BALL_ROLL_TEST_BAND_M[0]..=BALL_ROLL_TEST_BAND_M[1]).contains(&d), "stopped after {d:.2} m");
        assert!((d - predicted).abs() < 0.1 * predicted, "stopped after {d:.2} m, predicted {predicted:.2} m");
        // The training range's ends are the band's ends.
        let r = dribble_task::randomization::Randomization::default().ball_rolling_resistance;
        for (mu, bound) in [(r[0], BALL_ROLL_TEST_BAND_M[1]), (r[1], BALL_ROLL_TEST_BAND_M[0])] {
            let d = roll(BallParams { rolling_resistance: mu, ..p }, ramp_speed());
            assert!((d - bound).abs() < 0.1 * bound, "μ_r {mu}: {d:.2} m, the band's end {bound} m");
        }
    }

    #[test]
    fn more_rolling_resistance_or_ground_drag_stops_the_ball_sooner() {
        let p = BallParams::default();
        let far = roll(p, 2.0);
        let near = roll(BallParams { rolling_resistance: 0.25, ..p }, 2.0);
        assert!(near < far * 0.7, "μ_r 0.25 → {near:.2} m, μ_r 0.15 → {far:.2} m");
        // Ground drag c: from v0 the rolling shell stops after ln(1 + k·v0²/a0) / (2k),
        // a0 = 0.6·μ_r·g, k = 0.6·c/m.
        let c = 0.2;
        let dragged = roll(BallParams { ground_drag: c, ..p }, 2.0);
        let (a0, k) = (0.6 * p.rolling_resistance * 9.81, 0.6 * c / p.mass);
        let predicted = (1.0 + k * 4.0 / a0).ln() / (2.0 * k);
        println!("ground drag {c}: {dragged:.3} m, predicted {predicted:.3} m, none {far:.3} m");
        assert!((dragged - predicted).abs() < 0.1 * predicted, "{dragged:.2} m, predicted {predicted:.2} m");
    }

    #[test]
    fn a_rolling_ball_keeps_the_analytic_share_of_a_sideways_push() {
        // A push J through the centre across the roll: the ball first slides sideways at J/m,
        // then friction spins it up until it rolls again, keeping v = J / (m·(1 + I/(m·r²))),
        // 60 % of J/m for a shell.
        let p = BallParams { rolling_resistance: 0.0, drag_coefficient: 0.0, ..BallParams::default() };
        let (mut world, ball) = rolling(p, 1.0);
        step(&mut world, &ball, 0.2);
        let j = 0.2;
        world.bodies.get_mut(ball.body).expect("ball").apply_impulse(Vector::new(0.0, j, 0.0), true);
        step(&mut world, &ball, 1.5);
        let b = &world.bodies[ball.body];
        let analytic = j / p.mass * 0.6;
        let (vx, vy) = (b.linvel().x, b.linvel().y);
        println!("sideways {vy:.4} m/s, analytic {analytic:.4} m/s (J/m {:.4}); along {vx:.4} m/s", j / p.mass);
        assert!((vy - analytic).abs() < 0.05 * analytic, "sideways {vy:.4} m/s, analytic {analytic:.4} m/s");
        assert!((vx - 1.0).abs() < 0.05, "the roll along +x keeps its speed: {vx:.4} m/s");
        assert!((b.angvel().x + vy / p.radius).abs() < 0.05 * vy / p.radius, "rolling again: ω_x {:.3}", b.angvel().x);
    }
}
