//! M robot scenes stepped together, each with its own ball: the env loop of the physics. A
//! policy action becomes joint targets (default pose + scale · action), applied after the
//! scene's actuation delay; each scene draws its domain randomization at reset and is pushed at
//! random times; the state a task needs comes back per scene; a broken scene (non-finite or
//! exploding state) is reset and counted, never reaching the learner.

use std::path::Path;

use anyhow::{bail, Result};
use dribble_core::stages::{Stage, StageTimes};
use rapier3d::prelude::*;

use crate::ball::{Ball, BallParams};
use crate::randomization::{Draw, Randomization, Sample};
use crate::robot::{Fidelity, FootContact, RobotScene, Terrain};
use dribble_core::rng::SplitMix;

/// How actions become targets, and what each scene draws at reset.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenesOptions {
    /// Physics step and solver iterations.
    pub fidelity: Fidelity,
    /// Physics steps per policy step (dt 2 ms × 10 = the policy at 50 Hz).
    pub decimation: u32,
    /// q* = default pose + action_scale · (drawn multiplier) · action, rad per unit action.
    pub action_scale: f32,
    /// Actions are clipped to ±this before scaling (booster_gym: 1); clipped values are counted.
    pub action_clip: f32,
    /// Per-joint multipliers of `action_scale` (policy order; empty: 1 for every joint) — the
    /// dribble task's head joints move farther per unit action than its legs.
    pub joint_action_scale: Vec<f32>,
    /// The randomization ranges (the paper's by default).
    pub randomization: Randomization,
    /// Seed of every scene's draws (scene i uses its own stream).
    pub seed: u64,
}

impl Default for ScenesOptions {
    fn default() -> Self {
        Self {
            fidelity: Fidelity::default(),
            decimation: 10,
            action_scale: 1.0,
            action_clip: 1.0,
            joint_action_scale: Vec::new(),
            randomization: Randomization::default(),
            seed: 0,
        }
    }
}

impl ScenesOptions {
    /// Every value that is not allowed, named with its field and what is allowed.
    #[must_use]
    pub fn validate(&self) -> Vec<String> {
        let mut out: Vec<String> = self.randomization.validate().iter().map(ToString::to_string).collect();
        let f = self.fidelity;
        if !(f.dt.is_finite() && f.dt > 0.0 && f.dt <= 0.05) {
            out.push(format!("dt = {} is not allowed: 0 < dt <= 0.05 s", f.dt));
        }
        if !(1..=64).contains(&f.solver_iterations) {
            out.push(format!("solver_iterations = {} is not allowed: 1 to 64", f.solver_iterations));
        }
        if !(1..=1000).contains(&self.decimation) {
            out.push(format!("decimation = {} is not allowed: 1 to 1000", self.decimation));
        }
        for (field, v) in [("action_scale", self.action_scale), ("action_clip", self.action_clip)] {
            if !(v.is_finite() && v > 0.0) {
                out.push(format!("{field} = {v} is not allowed: a finite number > 0"));
            }
        }
        if let Some(v) = self.joint_action_scale.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            out.push(format!("joint_action_scale holds {v}, not allowed: each a finite number > 0"));
        }
        let longest = self.decimation as f32 * f.dt;
        if self.randomization.delay_s[1] > longest + 1e-6 {
            out.push(format!(
                "env.randomization.delay_s = {:?} is not allowed: the delay must fit in one policy step (decimation × dt = {longest:.4} s)",
                self.randomization.delay_s
            ));
        }
        out
    }
}

/// What one scene looks like after a policy step. `RobotScenes::state_into` refills one in
/// place (no allocation once its vectors have their length).
#[derive(Debug, Clone, Default, PartialEq)]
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
    /// Joint torques of the PD law, N·m.
    pub tau: Vec<f32>,
    /// Joint targets in effect, rad.
    pub targets: Vec<f32>,
    /// Each foot's ground contact (robot config `feet` order).
    pub feet: Vec<FootContact>,
    /// Head camera position, m, and orientation, quaternion xyzw (NaN without a camera).
    pub camera_position: [f32; 3],
    /// See `camera_position`.
    pub camera_orientation: [f32; 4],
    /// Ball position, m.
    pub ball_position: [f32; 3],
    /// Ball linear velocity, m/s.
    pub ball_linvel: [f32; 3],
}

/// What the scenes did that the caller should know about (all since creation).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ScenesCounters {
    /// Scenes reset because their state broke (NaN, explosion).
    pub broken_resets: u64,
    /// Action entries clipped to ±`action_clip`.
    pub actions_clipped: u64,
    /// Non-finite action entries, replaced by 0.
    pub actions_non_finite: u64,
    /// Pushes applied to a base.
    pub pushes: u64,
    /// Drawn delays of a whole policy step (or more), shortened to its last substep.
    pub delays_shortened: u64,
    /// Target entries clamped to their joint's position limits (as deploy clamps them).
    pub targets_clamped: u64,
}

impl ScenesCounters {
    /// Its counts under their `metrics.csv` names.
    #[must_use]
    pub fn env_counts(&self) -> dribble_core::env_counts::EnvCounts {
        use dribble_core::env_counts::{EnvCount, EnvCounts};
        let mut c = EnvCounts::default();
        c.set(EnvCount::BrokenResets, self.broken_resets);
        c.set(EnvCount::ActionsClipped, self.actions_clipped);
        c.set(EnvCount::ActionsNonFinite, self.actions_non_finite);
        c.set(EnvCount::TargetsClamped, self.targets_clamped);
        c.set(EnvCount::DelaysShortened, self.delays_shortened);
        c.set(EnvCount::Pushes, self.pushes);
        c
    }
}

/// One scene's own draws.
#[derive(Debug, Clone)]
struct SceneDraw {
    rng: SplitMix,
    draw: Draw,
    delay_substeps: u32,
    steps_to_push: u32,
}

/// M scenes of one robot.
pub struct RobotScenes {
    scenes: Vec<RobotScene>,
    balls: Vec<Ball>,
    draws: Vec<SceneDraw>,
    opts: ScenesOptions,
    /// What happened so far.
    pub counters: ScenesCounters,
    /// Time per stage of `step` (actions, physics, the resets of broken scenes) since the last
    /// `take`.
    pub times: StageTimes,
    ball_start: Vector,
    /// Each joint's position limits (policy order): targets are clamped to them.
    limits: Vec<[f32; 2]>,
    targets: Vec<f32>,
}

impl std::fmt::Debug for RobotScenes {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotScenes").field("scenes", &self.scenes.len()).field("counters", &self.counters).finish()
    }
}

fn arr(v: Vector) -> [f32; 3] {
    [v.x, v.y, v.z]
}

impl RobotScenes {
    /// `m` scenes of the robot in `config_path` on `terrain`, a ball 1 m ahead of each robot,
    /// each scene with its first randomization draw applied.
    pub fn new(config_path: &Path, m: usize, terrain: &Terrain, opts: ScenesOptions) -> Result<Self> {
        Self::with_terrains(config_path, &vec![terrain.clone(); m], opts)
    }

    /// One scene per entry of `terrains`, each on its own ground (otherwise as [`Self::new`]).
    pub fn with_terrains(config_path: &Path, terrains: &[Terrain], opts: ScenesOptions) -> Result<Self> {
        let m = terrains.len();
        let problems = opts.validate();
        if !problems.is_empty() {
            bail!("scene options: {}", problems.join("; "));
        }
        let mut scenes = Vec::with_capacity(m);
        let mut balls = Vec::with_capacity(m);
        let params = BallParams::default();
        let ball_start = Vector::new(1.0, 0.0, params.radius + 0.01);
        for terrain in terrains {
            let mut scene = RobotScene::with_terrain(config_path, opts.fidelity, terrain, 1.0)?;
            scene.start_lift = terrain.bump();
            balls.push(Ball::insert(&mut scene.world, params, ball_start));
            scenes.push(scene);
        }
        let n_joints = scenes.first().map_or(0, |s| s.cfg.joints.len());
        let draws = (0..m as u64)
            .map(|i| {
                let mut rng = scene_rng(opts.seed, i);
                let draw = opts.randomization.draw(&mut rng, n_joints);
                SceneDraw { rng, draw, delay_substeps: 0, steps_to_push: 0 }
            })
            .collect();
        let targets = vec![0.0; m * n_joints];
        let limits = scenes.first().map(RobotScene::joint_limits).unwrap_or_default();
        let mut out = Self {
            scenes,
            balls,
            draws,
            opts,
            counters: ScenesCounters::default(),
            times: StageTimes::default(),
            ball_start,
            targets,
            limits,
        };
        for i in 0..m {
            out.start_episode(i, false);
        }
        Ok(out)
    }

    /// The options the scenes were built with.
    #[must_use]
    pub fn options(&self) -> &ScenesOptions {
        &self.opts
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

    /// Joints per robot (the action size).
    #[must_use]
    pub fn n_joints(&self) -> usize {
        self.scenes.first().map_or(0, |s| s.cfg.joints.len())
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

    /// Scene `i`'s present randomization draw.
    #[must_use]
    pub fn draw(&self, i: usize) -> &Draw {
        &self.draws[i].draw
    }

    /// Scene `i`'s actuation delay in physics substeps (from its draw).
    #[must_use]
    pub fn delay_substeps(&self, i: usize) -> u32 {
        self.draws[i].delay_substeps
    }

    /// Restarts every scene from `seed`: new draw streams (scene i its own), fresh draws.
    pub fn reseed(&mut self, seed: u64) {
        self.opts.seed = seed;
        for i in 0..self.scenes.len() {
            self.draws[i].rng = scene_rng(seed, i as u64);
            self.start_episode(i, true);
        }
    }

    /// Resets scene `i` in place with a fresh randomization draw: robot at the start, ball back
    /// at its start, at rest.
    pub fn reset(&mut self, i: usize) {
        self.start_episode(i, true);
    }

    fn start_episode(&mut self, i: usize, fresh_draw: bool) {
        let n = self.n_joints();
        let d = &mut self.draws[i];
        if fresh_draw {
            d.draw = self.opts.randomization.draw(&mut d.rng, n);
        }
        let dt = self.opts.fidelity.dt;
        // floor: a delay shorter than a substep is no delay; validate() keeps it inside the step.
        let substeps = (d.draw.delay_s / dt + 1e-4).floor() as u32;
        if substeps >= self.opts.decimation {
            self.counters.delays_shortened += 1;
        }
        d.delay_substeps = substeps.min(self.opts.decimation - 1);
        d.steps_to_push = next_push(&mut d.rng, &self.opts);
        self.scenes[i].apply_randomization(&d.draw);
        self.balls[i].set_params(&mut self.scenes[i].world, d.draw.ball);
        let start = self.ball_start;
        self.place_ball(i, [start.x, start.y, start.z]);
    }

    /// One physics step of scene `i` under targets `q` with gains `kp`, `kd` (the real-time
    /// robot side; the ball's rolling losses apply). False when the dynamics broke.
    pub fn substep_with_gains(&mut self, i: usize, q: &[f32], kp: &[f32], kd: &[f32]) -> bool {
        let dt = self.opts.fidelity.dt;
        let ball = self.balls[i];
        self.scenes[i].substep_with_gains(q, kp, kd, |world| ball.apply_losses(world, dt))
    }

    /// Puts scene `i`'s ball at `position`, at rest.
    pub fn place_ball(&mut self, i: usize, position: [f32; 3]) {
        let ball = self.balls[i];
        if let Some(b) = self.scenes[i].world.bodies.get_mut(ball.body) {
            b.set_position(Pose::from_translation(Vector::new(position[0], position[1], position[2])), true);
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(Vector::ZERO, true);
        }
    }

    /// Sets scene `i`'s ball's linear velocity, m/s (a training aid turns it).
    pub fn set_ball_linvel(&mut self, i: usize, v: [f32; 3]) {
        let ball = self.balls[i];
        if let Some(b) = self.scenes[i].world.bodies.get_mut(ball.body) {
            b.set_linvel(Vector::new(v[0], v[1], v[2]), true);
        }
    }

    /// Scene `i`'s ball.
    #[must_use]
    pub fn ball(&self, i: usize) -> &Ball {
        &self.balls[i]
    }

    /// Sets the per-joint multipliers of the action scale (`ScenesOptions::joint_action_scale`:
    /// policy order, one per joint, or empty for 1 everywhere).
    pub fn set_joint_action_scale(&mut self, multipliers: Vec<f32>) {
        assert!(multipliers.is_empty() || multipliers.len() == self.n_joints(), "joint_action_scale: one per joint or none");
        self.opts.joint_action_scale = multipliers;
    }

    /// One policy step of every scene. `actions` is `[m, n_joints]`; each entry is clipped to
    /// ±`action_clip` (counted) and becomes the target default + scale · draw · action, taking
    /// effect after the scene's delay. Pushes fall due here. Broken scenes are reset and
    /// counted; their indices are returned so the task can end those episodes.
    pub fn step(&mut self, actions: &[f32]) -> Vec<usize> {
        self.step_with_offsets(actions, &[])
    }

    /// [`Self::step`] with `offsets` (rad, `[m, n_joints]`, or empty for none) added to every
    /// target after the action: a feedforward motion the policy's action is a residual on.
    pub fn step_with_offsets(&mut self, actions: &[f32], offsets: &[f32]) -> Vec<usize> {
        let n = self.n_joints();
        assert_eq!(actions.len(), self.scenes.len() * n, "actions: one row of {n} per scene");
        assert!(offsets.is_empty() || offsets.len() == actions.len(), "offsets: none, or one per action entry");
        let (clip, decimation) = (self.opts.action_clip, self.opts.decimation);
        let mut broken = Vec::new();
        let mut t0 = std::time::Instant::now();
        for i in 0..self.scenes.len() {
            let scale = self.opts.action_scale * self.draws[i].draw.action_scale;
            for k in 0..n {
                let mut a = actions[i * n + k];
                if !a.is_finite() {
                    self.counters.actions_non_finite += 1;
                    a = 0.0;
                } else if a.abs() > clip {
                    self.counters.actions_clipped += 1;
                    a = a.clamp(-clip, clip);
                }
                let ff = offsets.get(i * n + k).copied().unwrap_or(0.0);
                let per_joint = self.opts.joint_action_scale.get(k).copied().unwrap_or(1.0);
                let q = self.scenes[i].cfg.default_pose[k] + scale * per_joint * a + ff;
                // The robot's safety clamp (deploy's), so that training sees what the robot does.
                let [lo, hi] = self.limits[k];
                self.targets[i * n + k] = if q < lo || q > hi {
                    self.counters.targets_clamped += 1;
                    q.clamp(lo, hi)
                } else {
                    q
                };
            }
            self.push_if_due(i);
            self.times.lap(Stage::Actions, &mut t0);
            let dt = self.opts.fidelity.dt;
            let ball = self.balls[i];
            let delay = self.draws[i].delay_substeps;
            let ok = self.scenes[i].policy_step(
                &self.targets[i * n..(i + 1) * n],
                decimation,
                delay,
                |world| ball.apply_losses(world, dt),
                |_| {},
            );
            if !ok || self.scenes[i].is_broken() {
                broken.push(i);
            }
            self.times.lap(Stage::Physics, &mut t0);
        }
        for &i in &broken {
            self.counters.broken_resets += 1;
            self.reset(i);
        }
        self.times.lap(Stage::Reset, &mut t0);
        broken
    }

    fn push_if_due(&mut self, i: usize) {
        let opts = &self.opts;
        let d = &mut self.draws[i];
        if opts.randomization.push_interval_s <= 0.0 || opts.randomization.push_impulse <= 0.0 {
            return;
        }
        if d.steps_to_push > 0 {
            d.steps_to_push -= 1;
            return;
        }
        let angle = d.rng.uniform(-std::f32::consts::PI, std::f32::consts::PI);
        let size = d.rng.uniform(0.0, opts.randomization.push_impulse);
        self.scenes[i].push_base(Vector::new(size * angle.cos(), size * angle.sin(), 0.0));
        self.counters.pushes += 1;
        d.steps_to_push = next_push(&mut d.rng, opts);
    }

    /// The state of scene `i`.
    #[must_use]
    pub fn state(&self, i: usize) -> SceneState {
        let mut out = SceneState::default();
        self.state_into(i, &mut out);
        out
    }

    /// The state of scene `i` into `out`, reusing its vectors.
    pub fn state_into(&self, i: usize, out: &mut SceneState) {
        let s = &self.scenes[i];
        let (p, q, v, w) = s.base_state();
        let ball = s.world.bodies.get(self.balls[i].body);
        let (camera_position, camera_orientation) = s.camera_pose().unwrap_or(([f32::NAN; 3], [f32::NAN; 4]));
        out.base_position = arr(p);
        out.base_orientation = q;
        out.base_linvel = arr(v);
        out.base_angvel = arr(w);
        s.read_joints(&mut out.q, &mut out.qd);
        s.torques_into(&out.q, &out.qd, &mut out.tau);
        out.targets.clear();
        out.targets.extend_from_slice(s.targets());
        s.foot_contacts_into(&mut out.feet);
        out.camera_position = camera_position;
        out.camera_orientation = camera_orientation;
        out.ball_position = ball.map_or([f32::NAN; 3], |b| arr(b.translation()));
        out.ball_linvel = ball.map_or([f32::NAN; 3], |b| arr(b.linvel()));
    }
}

/// Scene `i`'s own draw stream.
fn scene_rng(seed: u64, i: u64) -> SplitMix {
    SplitMix::new(seed ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Policy steps until the next push: uniform in [0.5, 1.5] × the mean interval.
fn next_push(rng: &mut SplitMix, opts: &ScenesOptions) -> u32 {
    let policy_dt = opts.fidelity.dt * opts.decimation as f32;
    let mean = opts.randomization.push_interval_s / policy_dt;
    (mean * rng.uniform(0.5, 1.5)).round() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t1() -> std::path::PathBuf {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml")
    }

    fn plain() -> ScenesOptions {
        ScenesOptions { randomization: Randomization::none(), ..ScenesOptions::default() }
    }

    fn stiff_ankles(scenes: &mut RobotScenes) {
        for i in 0..scenes.len() {
            scenes.scene_mut(i).override_kp("Ankle", 400.0);
        }
    }

    #[test]
    fn a_scene_with_a_broken_state_is_reset_and_counted_while_the_others_go_on() {
        let mut scenes = RobotScenes::new(&t1(), 2, &Terrain::Flat, plain()).expect("load");
        let zero = vec![0.0; 2 * scenes.n_joints()];
        scenes.step(&zero);
        let before = scenes.state(1);
        // Break scene 0: a non-finite generalized velocity, as a blown-up solve would leave.
        scenes.scene_mut(0).inject_nan_for_tests();
        let broken = scenes.step(&zero);
        assert_eq!(broken, vec![0]);
        assert_eq!(scenes.counters.broken_resets, 1);
        assert!(!scenes.scene(0).is_broken(), "scene 0 was reset");
        assert!((scenes.state(0).base_position[2] - 0.72).abs() < 1e-4, "{:?}", scenes.state(0).base_position);
        let after = scenes.state(1);
        assert_ne!(before.base_position, after.base_position, "scene 1 kept stepping");
        assert!(after.q.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn the_state_has_the_ball_ahead_and_the_camera_at_the_expected_height() {
        let scenes = RobotScenes::new(&t1(), 1, &Terrain::Flat, plain()).expect("load");
        let s = scenes.state(0);
        assert!((s.ball_position[0] - 1.0).abs() < 1e-6 && s.ball_position[2] > 0.1);
        assert_eq!((s.q.len(), s.qd.len(), s.tau.len(), s.feet.len()), (14, 14, 14, 2));
        // Booster's camera calibration: about 0.96 m at the default stance with the trunk origin at 0.671 m;
        // here the trunk starts at 0.72 m.
        let expected = 0.96 + (0.72 - 0.671);
        assert!((s.camera_position[2] - expected).abs() < 0.02, "camera at {:?}", s.camera_position);
        assert!(s.camera_position[0] > 0.05, "the camera is ahead of the trunk origin: {:?}", s.camera_position);
    }

    #[test]
    fn at_the_start_the_real_d455_misses_the_ball_1_m_ahead_and_stage_1_s_doubled_view_sees_it() {
        use dribble_core::camera::{isometry, Camera, Intrinsics};
        use nalgebra::Point3;
        let scenes = RobotScenes::new(&t1(), 1, &Terrain::Flat, plain()).expect("load");
        let s = scenes.state(0);
        // The state's camera pose already includes the mount offset: no second offset here.
        let pose = isometry(s.camera_position, s.camera_orientation);
        let real = Camera::forward_looking(Intrinsics::T1_D455, [0.0; 3], 10.0);
        let wide = Camera::forward_looking(Intrinsics::T1_D455.widened(2.0), [0.0; 3], 10.0);
        let [x, y, z] = s.ball_position.map(f64::from);
        let ball = Point3::new(x, y, z);
        // Head level, camera about 1 m up: the ball 1 m ahead is ~43° down, the D455 sees 29°.
        assert!(real.sees(&pose, &ball).is_none(), "{:?}", real.to_optical(&pose, &ball));
        let px = wide.sees(&pose, &ball).expect("the doubled field of view (58° down) sees it");
        assert!((px.x - wide.intrinsics.cx).abs() < 0.1 * wide.intrinsics.width, "straight ahead: {px:?}");
        assert!(real.sees(&pose, &Point3::new(3.0, 0.0, 0.11)).is_some(), "a ball 3 m ahead is in the real view");
    }

    #[test]
    fn a_foot_a_centimetre_above_the_ground_is_not_in_contact() {
        // rapier keeps speculative contacts up to 2 cm away; they must not read as touching.
        let opts = ScenesOptions { decimation: 1, ..plain() };
        let mut scenes = RobotScenes::new(&t1(), 1, &Terrain::Flat, opts).expect("load");
        let feet_z = |s: &RobotScenes| s.scene(0).foot_positions().iter().map(|p| p[2]).fold(f32::MAX, f32::min);
        // Standing, the foot origins are 0.028 m up; lower the start so they begin 1 cm above that.
        let lift = 0.038 - feet_z(&scenes);
        scenes.scene_mut(0).start_lift = lift;
        scenes.reset(0);
        let zero = vec![0.0; scenes.n_joints()];
        scenes.step(&zero);
        let s = scenes.state(0);
        assert!(feet_z(&scenes) > 0.033, "still in the air: {}", feet_z(&scenes));
        assert!(s.feet.iter().all(|f| !f.in_contact), "{:?}", s.feet);
        for _ in 0..100 {
            scenes.step(&zero);
        }
        assert!(scenes.state(0).feet.iter().any(|f| f.in_contact), "landed");
    }

    #[test]
    fn a_standing_robot_carries_its_weight_on_both_feet() {
        let mut scenes = RobotScenes::new(&t1(), 1, &Terrain::Flat, plain()).expect("load");
        stiff_ankles(&mut scenes);
        let zero = vec![0.0; scenes.n_joints()];
        for _ in 0..100 {
            scenes.step(&zero);
        }
        let s = scenes.state(0);
        let weight = scenes.scene(0).total_mass() * 9.81;
        let fz: f32 = s.feet.iter().map(|f| f.force[2]).sum();
        assert!(s.feet.iter().all(|f| f.in_contact), "{:?}", s.feet);
        assert!((fz - weight).abs() < 0.1 * weight, "feet carry {fz} N, weight {weight} N");
        for f in &s.feet {
            assert!(f.force[2] > 0.3 * weight, "each foot carries a share: {:?}", s.feet);
        }
        // The PD torques hold the pose: the knees carry the most.
        let knee = s.tau[5].abs();
        assert!(knee > 1.0 && s.tau.iter().all(|t| t.is_finite()), "{:?}", s.tau);
    }

    #[test]
    fn actions_become_scaled_targets_and_out_of_range_ones_are_counted() {
        let opts = ScenesOptions { action_scale: 0.5, ..plain() };
        let mut scenes = RobotScenes::new(&t1(), 1, &Terrain::Flat, opts).expect("load");
        let n = scenes.n_joints();
        let mut a = vec![0.0; n];
        a[5] = 0.4; // left knee
        a[6] = 3.0; // clipped to 1
        a[7] = f32::NAN; // replaced by 0
        scenes.step(&a);
        let s = scenes.state(0);
        let d = scenes.scene(0).cfg.default_pose.clone();
        assert!((s.targets[5] - (d[5] + 0.5 * 0.4)).abs() < 1e-6);
        assert!((s.targets[6] - (d[6] + 0.5)).abs() < 1e-6);
        assert_eq!(s.targets[7], d[7]);
        assert_eq!((scenes.counters.actions_clipped, scenes.counters.actions_non_finite), (1, 1));
    }

    #[test]
    fn each_scene_draws_its_own_delay_and_gains_and_redraws_at_reset_without_compounding() {
        let opts = ScenesOptions { seed: 5, ..ScenesOptions::default() };
        let mut scenes = RobotScenes::new(&t1(), 3, &Terrain::Flat, opts).expect("load");
        let nominal = RobotScene::new(&t1(), Fidelity::default()).expect("load").cfg;
        let delays: Vec<u32> = (0..3).map(|i| scenes.delay_substeps(i)).collect();
        for i in 0..3 {
            let d = scenes.draw(i).clone();
            assert_eq!(scenes.delay_substeps(i), ((d.delay_s / 0.002 + 1e-4).floor() as u32).min(9));
        }
        let first = scenes.draw(0).clone();
        for _ in 0..3 {
            scenes.reset(0);
        }
        let d = scenes.draw(0).clone();
        assert_ne!(d, first, "a reset draws anew");
        for k in 0..14 {
            let kp = scenes.scene(0).cfg.kp[k];
            assert!(
                (kp - nominal.kp[k] * d.kp_scale[k]).abs() < 1e-3,
                "joint {k}: kp {kp} from nominal {} × {}",
                nominal.kp[k],
                d.kp_scale[k]
            );
        }
        assert!(delays.iter().any(|&x| x != delays[0]) || delays[0] > 0, "delays drawn: {delays:?}");
        let ball = scenes.balls[0];
        assert_eq!(ball.params.rolling_resistance, d.ball.rolling_resistance);
        let c = scenes.scene(0).world.colliders.get(ball.collider).expect("ball collider");
        assert_eq!((c.friction(), c.restitution()), (d.ball.friction, d.ball.restitution));
    }

    #[test]
    fn pushes_fall_due_and_the_same_seed_gives_the_same_run() {
        let mut r = Randomization::none();
        r.push_interval_s = 0.1;
        r.push_impulse = 20.0;
        let opts = ScenesOptions { randomization: r, seed: 11, ..ScenesOptions::default() };
        let run = || {
            let mut scenes = RobotScenes::new(&t1(), 2, &Terrain::Flat, opts.clone()).expect("load");
            stiff_ankles(&mut scenes);
            let zero = vec![0.0; 2 * scenes.n_joints()];
            for _ in 0..25 {
                scenes.step(&zero);
            }
            scenes
        };
        let (a, b) = (run(), run());
        assert!(a.counters.pushes >= 4, "{:?}", a.counters);
        assert_eq!(a.state(0), b.state(0));
        assert_eq!(a.state(1), b.state(1));
        let mut calm = RobotScenes::new(&t1(), 1, &Terrain::Flat, plain()).expect("load");
        stiff_ankles(&mut calm);
        for _ in 0..25 {
            calm.step(&vec![0.0; calm.n_joints()]);
        }
        let (pa, pc) = (a.state(0).base_position, calm.state(0).base_position);
        let moved = ((pa[0] - pc[0]).powi(2) + (pa[1] - pc[1]).powi(2)).sqrt();
        assert!(moved > 0.005, "pushed base {pa:?} vs calm {pc:?}");
    }

    #[test]
    fn a_second_robot_runs_through_the_env_loop_with_its_own_feet_and_a_fixed_camera() {
        let g1 = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/g1/robot.toml");
        let mut scenes = RobotScenes::new(&g1, 2, &Terrain::Flat, ScenesOptions { seed: 3, ..ScenesOptions::default() }).expect("load G1");
        assert_eq!(scenes.n_joints(), 12);
        let zero = vec![0.0; 2 * 12];
        for _ in 0..20 {
            scenes.step(&zero);
        }
        let s = scenes.state(0);
        assert_eq!(s.feet.len(), 2);
        assert!(s.feet.iter().any(|f| f.in_contact), "the G1 has landed on its feet: {:?}", s.feet);
        // Its camera: on the pelvis, 0.42 m up, looking along the heading tipped down 30°.
        let (p, q) = (s.camera_position, s.camera_orientation);
        assert!((p[2] - s.base_position[2] - 0.42).abs() < 0.03, "camera {p:?}, base {:?}", s.base_position);
        let look = dribble_task::dribble::frames::rotate(q, [1.0, 0.0, 0.0]);
        let down = (-look[2]).asin().to_degrees();
        assert!((down - 30.0).abs() < 3.0, "the optical axis points {down}° down: {look:?}");
        assert!(s.q.iter().chain(&s.tau).all(|x| x.is_finite()));
    }

    #[test]
    fn options_out_of_range_are_refused_by_name() {
        let mut o = ScenesOptions { decimation: 0, action_scale: -1.0, ..ScenesOptions::default() };
        o.randomization.delay_s = [0.0, 0.05];
        let text = o.validate().join("\n");
        assert!(text.contains("decimation = 0"), "{text}");
        assert!(text.contains("action_scale = -1"), "{text}");
        let o = ScenesOptions { decimation: 5, ..ScenesOptions::default() };
        let text = o.validate().join("\n");
        assert!(text.contains("env.randomization.delay_s") && text.contains("0.0100 s"), "{text}");
    }
}
