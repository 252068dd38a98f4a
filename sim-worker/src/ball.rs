//! The soccer ball: a size-5 shell (r 0.11 m, 0.43 kg, I = ⅔·m·r²) with the two losses rapier
//! does not model — rolling resistance and air drag — applied every physics step.
//!
//! Rolling resistance: a torque impulse −min(μ_r·r·N·dt, |I·ω_t|)·ω̂_t against the spin ω_t
//! tangent to the ground, N from the ball's contact impulses of the last step (clamped so it
//! never reverses the spin). Rolling without slipping this decelerates the ball at
//! a = μ_r·g / (1 + I/(m r²)) = 0.6·μ_r·g, so from v₀ it stops after v₀² / (1.2·μ_r·g):
//! 6.8 m from 2 m/s with the grass default μ_r = 0.05.
//! Drag: F = −½·ρ·C_d·π r²·|v|·v with ρ 1.2 kg/m³ and C_d 0.25.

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
    /// Rolling-resistance coefficient μ_r (grass-like 0.05).
    pub rolling_resistance: f32,
    /// Drag coefficient C_d.
    pub drag_coefficient: f32,
}

impl Default for BallParams {
    fn default() -> Self {
        use dribble_core::randomization as r;
        Self {
            radius: 0.11,
            mass: 0.43,
            friction: r::BALL_FRICTION,
            restitution: r::BALL_RESTITUTION,
            rolling_resistance: r::BALL_ROLLING_RESISTANCE,
            drag_coefficient: r::BALL_DRAG,
        }
    }
}

const AIR_DENSITY: f32 = 1.2;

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

    /// Replaces the friction, restitution, rolling resistance and drag (a randomization draw);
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
        // Rolling resistance against the spin about horizontal axes (ground normal +z).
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

    fn roll(params: BallParams, v0: f32) -> f32 {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -9.81);
        world.integration_parameters.dt = 0.002;
        world.insert_collider(ColliderBuilder::cuboid(100.0, 100.0, 0.5).translation(Vector::new(0.0, 0.0, -0.5)).friction(1.0), None);
        let ball = Ball::insert(&mut world, params, Vector::new(0.0, 0.0, params.radius));
        if let Some(b) = world.bodies.get_mut(ball.body) {
            // Rolling without slipping: ω = v / r about −y... for motion along +x, ω_y = v / r.
            b.set_linvel(Vector::new(v0, 0.0, 0.0), true);
            b.set_angvel(Vector::new(0.0, v0 / params.radius, 0.0), true);
        }
        for _ in 0..(60.0 / 0.002) as usize {
            ball.apply_losses(&mut world, 0.002);
            world.step();
            if world.bodies[ball.body].linvel().length() < 1e-3 {
                break;
            }
        }
        world.bodies[ball.body].translation().x
    }

    #[test]
    fn a_ball_rolled_at_2_m_s_on_grass_stops_near_the_predicted_distance() {
        let p = BallParams::default();
        let d = roll(p, 2.0);
        let predicted = 4.0 / (1.2 * p.rolling_resistance * 9.81);
        println!("stopped after {d:.3} m, predicted {predicted:.3} m");
        assert!((d - predicted).abs() < 0.15 * predicted, "stopped after {d:.2} m, predicted {predicted:.2} m");
    }

    #[test]
    fn more_rolling_resistance_stops_the_ball_sooner() {
        let near = roll(BallParams { rolling_resistance: 0.2, ..BallParams::default() }, 2.0);
        let far = roll(BallParams::default(), 2.0);
        assert!(near < far * 0.5, "μ_r 0.2 → {near:.2} m, μ_r 0.05 → {far:.2} m");
    }
}
