//! M robot scenes stepped together, each with its own ball: the state a task needs, resets of
//! single scenes without rebuilding the world, and the quarantine of broken scenes (a non-finite
//! or exploding state resets that scene and counts it, never reaching the learner).

use std::path::Path;

use anyhow::Result;
use rapier3d::prelude::*;

use crate::ball::{Ball, BallParams};
use crate::robot::{Fidelity, RobotScene, Terrain};

/// What one scene looks like after a policy step.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneState {
    /// Base position, m.
    pub base_position: [f32; 3],
    /// Base orientation, quaternion xyzw.
    pub base_orientation: [f32; 4],
    /// Base linear velocity, m/s.
    pub base_linvel: [f32; 3],
    /// Base angular velocity, rad/s.
    pub base_angvel: [f32; 3],
    /// Joint positions (policy order), rad.
    pub q: Vec<f32>,
    /// Joint velocities, rad/s.
    pub qd: Vec<f32>,
    /// Ball position, m.
    pub ball_position: [f32; 3],
    /// Ball linear velocity, m/s.
    pub ball_linvel: [f32; 3],
}

/// M scenes of one robot.
pub struct RobotScenes {
    scenes: Vec<RobotScene>,
    balls: Vec<Ball>,
    /// Scenes reset because their state broke (NaN, explosion), since creation.
    pub broken_resets: u64,
    ball_start: Vector,
}

impl std::fmt::Debug for RobotScenes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotScenes").field("scenes", &self.scenes.len()).field("broken_resets", &self.broken_resets).finish()
    }
}

fn arr(v: Vector) -> [f32; 3] {
    [v.x, v.y, v.z]
}

impl RobotScenes {
    /// `m` scenes of the robot in `config_path` on `terrain`, a ball 1 m ahead of each robot.
    pub fn new(config_path: &Path, m: usize, fidelity: Fidelity, terrain: &Terrain) -> Result<Self> {
        let mut scenes = Vec::with_capacity(m);
        let mut balls = Vec::with_capacity(m);
        let params = BallParams::default();
        let ball_start = Vector::new(1.0, 0.0, params.radius + 0.01);
        for _ in 0..m {
            let mut scene = RobotScene::with_terrain(config_path, fidelity, terrain, 1.0)?;
            balls.push(Ball::insert(&mut scene.world, params, ball_start));
            scenes.push(scene);
        }
        Ok(Self { scenes, balls, broken_resets: 0, ball_start })
    }

    /// Number of scenes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.scenes.len()
    }

    /// True when there are no scenes.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.scenes.is_empty()
    }

    /// Scene `i`.
    #[must_use]
    pub fn scene(&self, i: usize) -> &RobotScene {
        &self.scenes[i]
    }

    /// Scene `i`, mutably.
    pub fn scene_mut(&mut self, i: usize) -> &mut RobotScene {
        &mut self.scenes[i]
    }

    /// Resets scene `i` in place: robot at the start, ball back at its start, at rest.
    pub fn reset(&mut self, i: usize) {
        self.scenes[i].reset();
        let ball = self.balls[i];
        if let Some(b) = self.scenes[i].world.bodies.get_mut(ball.body) {
            b.set_position(Pose::from_translation(self.ball_start), true);
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(Vector::ZERO, true);
        }
    }

    /// One policy step of every scene: `targets` is `[m, n_joints]`, applied after
    /// `delays[i]` substeps of `decimation`. Broken scenes are reset and counted; their
    /// indices are returned so the task can mark those episodes as ended.
    pub fn policy_step(&mut self, targets: &[f32], decimation: u32, delays: &[u32]) -> Vec<usize> {
        let n = targets.len() / self.scenes.len().max(1);
        let mut broken = Vec::new();
        for i in 0..self.scenes.len() {
            let dt = self.scenes[i].world.integration_parameters.dt;
            let ball = self.balls[i];
            let scene = &mut self.scenes[i];
            let ok = scene.policy_step(
                &targets[i * n..(i + 1) * n],
                decimation,
                delays[i],
                |world| ball.apply_losses(world, dt),
                |_| {},
            );
            if !ok || scene.is_broken() {
                broken.push(i);
            }
        }
        for &i in &broken {
            self.broken_resets += 1;
            self.reset(i);
        }
        broken
    }

    /// The state of scene `i`.
    #[must_use]
    pub fn state(&self, i: usize) -> SceneState {
        let s = &self.scenes[i];
        let (p, q, v, w) = s.base_state();
        let ball = s.world.bodies.get(self.balls[i].body);
        SceneState {
            base_position: arr(p),
            base_orientation: q,
            base_linvel: arr(v),
            base_angvel: arr(w),
            q: s.joint_positions(),
            qd: s.joint_velocities(),
            ball_position: ball.map_or([f32::NAN; 3], |b| arr(b.translation())),
            ball_linvel: ball.map_or([f32::NAN; 3], |b| arr(b.linvel())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t1() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml")
    }

    #[test]
    fn a_scene_with_a_broken_state_is_reset_and_counted_while_the_others_go_on() {
        let mut scenes = RobotScenes::new(&t1(), 2, Fidelity::default(), &Terrain::Flat).expect("load");
        let targets: Vec<f32> = (0..2).flat_map(|_| scenes.scene(0).cfg.default_pose.clone()).collect();
        scenes.policy_step(&targets, 10, &[0, 0]);
        let before = scenes.state(1);
        // Break scene 0: a non-finite generalized velocity, as a blown-up solve would leave.
        scenes.scene_mut(0).inject_nan_for_tests();
        let broken = scenes.policy_step(&targets, 10, &[0, 0]);
        assert_eq!(broken, vec![0]);
        assert_eq!(scenes.broken_resets, 1);
        assert!(!scenes.scene(0).is_broken(), "scene 0 was reset");
        assert!((scenes.state(0).base_position[2] - 0.72).abs() < 1e-4, "{:?}", scenes.state(0).base_position);
        let after = scenes.state(1);
        assert_ne!(before.base_position, after.base_position, "scene 1 kept stepping");
        assert!(after.q.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn the_state_has_the_ball_in_front_of_the_robot() {
        let scenes = RobotScenes::new(&t1(), 1, Fidelity::default(), &Terrain::Flat).expect("load");
        let s = scenes.state(0);
        assert!((s.ball_position[0] - 1.0).abs() < 1e-6 && s.ball_position[2] > 0.1);
        assert_eq!(s.q.len(), 14);
        assert_eq!(s.qd.len(), 14);
    }
}
