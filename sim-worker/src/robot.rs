//! A legged robot in rapier: the MJCF model (e.g. `assets/t1/t1.xml`) loaded as a multibody
//! with a floating base, its actuated joints PD-driven at physics rate, on flat ground.
//!
//! What the MJCF does not say (joint order of the policy, default pose, gains, torque limits)
//! comes from the robot's config file next to it (`assets/t1/robot.toml`), so another robot is
//! another pair of files, not code.
//!
//! Actuation: each joint's rapier motor is a `ForceBased` position motor with stiffness `kp`,
//! damping `kd` and `max_force` = the torque limit: the PD law τ = kp·(q* − q) − kd·q̇, clipped,
//! solved implicitly at every substep (see the step-response test).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use rapier3d::prelude::*;
use rapier3d_mjcf::{MjcfLoaderOptions, MjcfMultibodyOptions, MjcfRobot};
use serde::Deserialize;

/// The robot's config file (TOML).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// MJCF file, relative to the config file.
    pub model: String,
    /// Actuated joints in the policy's order.
    pub joints: Vec<String>,
    /// Joint targets for action 0, rad.
    pub default_pose: Vec<f32>,
    /// PD stiffness per joint, N·m/rad.
    pub kp: Vec<f32>,
    /// PD damping per joint, N·m·s/rad.
    pub kd: Vec<f32>,
    /// Torque limit per joint, N·m.
    pub torque_limit: Vec<f32>,
    /// Height of the base at episode start, m.
    pub init_height: f32,
    /// Bodies whose contacts with the ground are the foot contacts (left, right), MJCF names.
    #[serde(default)]
    pub feet: Vec<String>,
    /// Where the head camera sits, if the robot has one.
    #[serde(default)]
    pub camera: Option<CameraMount>,
}

/// A camera fixed to a body: its pose is the body's pose times `offset` (m, in the body
/// frame); it looks along the body's +x, with +z up (the task turns that into pixels).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraMount {
    /// MJCF name of the body carrying the camera.
    pub body: String,
    /// Camera origin in that body's frame, m.
    pub offset: [f32; 3],
    /// The camera tipped down from the body's +x by this, degrees (a camera fixed to a trunk
    /// that has no head joints to look down with, e.g. the G1's). Default 0.
    #[serde(default)]
    pub pitch_deg: f32,
}

impl RobotConfig {
    /// Reads and checks a robot config.
    pub fn load(path: &Path) -> Result<(Self, PathBuf)> {
        let text = std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
        let cfg: Self = toml::from_str(&text).with_context(|| format!("parse {}", path.display()))?;
        let n = cfg.joints.len();
        for (field, len) in
            [("default_pose", cfg.default_pose.len()), ("kp", cfg.kp.len()), ("kd", cfg.kd.len()), ("torque_limit", cfg.torque_limit.len())]
        {
            if len != n {
                bail!("{}: {field} has {len} entries; allowed: one per joint ({n})", path.display());
            }
        }
        let model = path.parent().unwrap_or(Path::new(".")).join(&cfg.model);
        Ok((cfg, model))
    }
}

/// Physics fidelity knobs (the benchmark sweeps them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fidelity {
    /// Physics step, s.
    pub dt: f32,
    /// rapier solver iterations (substeps).
    pub solver_iterations: usize,
}

impl Default for Fidelity {
    fn default() -> Self {
        Self { dt: 0.002, solver_iterations: 4 }
    }
}

/// An empty world with gravity along −z and the fidelity's step and solver iterations.
#[must_use]
pub fn physics_world(fidelity: Fidelity) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -9.81);
    world.integration_parameters.dt = fidelity.dt;
    world.integration_parameters.num_solver_iterations = fidelity.solver_iterations;
    world
}

/// The ground under the robot.
#[derive(Debug, Clone, PartialEq)]
pub enum Terrain {
    /// A flat floor at z = 0.
    Flat,
    /// A heightfield over a `size` × `size` m square centred on the origin, vertices every
    /// `cell` m, each at a height drawn uniformly from [−amplitude, amplitude] (seeded).
    Rough { amplitude: f32, cell: f32, size: f32, seed: u64 },
    /// A plane through the origin rising by `angle` rad toward +x.
    Slope { angle: f32 },
}

impl Terrain {
    /// The vertex heights of a `Rough` terrain (row i at y = size/2 − i·cell, column j at
    /// x = −size/2 + j·cell), for tests and rendering.
    #[must_use]
    pub fn heights(&self) -> Option<(usize, Vec<f32>)> {
        let Terrain::Rough { amplitude, cell, size, seed } = *self else { return None };
        let n = (size / cell).round() as usize + 1;
        let mut rng = dribble_core::rng::SplitMix::new(seed);
        Some((n, (0..n * n).map(|_| rng.uniform(-amplitude, amplitude)).collect()))
    }

    /// The height of the terrain's mean surface at (x, y), m: 0 on flat and rough ground, the
    /// plane's height on a slope.
    #[must_use]
    pub fn nominal_height(&self, x: f32, _y: f32) -> f32 {
        match self {
            Terrain::Flat | Terrain::Rough { .. } => 0.0,
            Terrain::Slope { angle } => x * angle.tan(),
        }
    }

    /// The most the ground rises above [`Self::nominal_height`] anywhere, m.
    #[must_use]
    pub fn bump(&self) -> f32 {
        match self {
            Terrain::Rough { amplitude, .. } => *amplitude,
            _ => 0.0,
        }
    }

    /// The ground's fixed collider with Coulomb `friction`.
    pub fn collider(&self, friction: f32) -> ColliderBuilder {
        match self {
            Terrain::Flat => ColliderBuilder::cuboid(50.0, 50.0, 0.5).translation(Vector::new(0.0, 0.0, -0.5)),
            Terrain::Rough { cell, size, .. } => {
                // A triangle mesh over the grid (parry's heightfield missed some ray casts once
                // turned z-up; the mesh has no orientation to get wrong).
                let (n, h) = self.heights().unwrap_or((2, vec![0.0; 4]));
                let vertices: Vec<Vector> = (0..n * n)
                    .map(|k| Vector::new(-size / 2.0 + (k % n) as f32 * cell, size / 2.0 - (k / n) as f32 * cell, h[k]))
                    .collect();
                let mut indices = Vec::with_capacity(2 * (n - 1) * (n - 1));
                for i in 0..n - 1 {
                    for j in 0..n - 1 {
                        let (a, b, c, d) =
                            ((i * n + j) as u32, (i * n + j + 1) as u32, ((i + 1) * n + j) as u32, ((i + 1) * n + j + 1) as u32);
                        indices.push([a, c, b]);
                        indices.push([b, c, d]);
                    }
                }
                ColliderBuilder::trimesh(vertices, indices).unwrap_or_else(|_| ColliderBuilder::cuboid(50.0, 50.0, 0.5))
            }
            Terrain::Slope { angle } => ColliderBuilder::cuboid(50.0, 50.0, 0.5)
                .translation(Vector::new(0.5 * angle.sin(), 0.0, -0.5 * angle.cos()))
                .rotation(Vector::new(0.0, -angle, 0.0)),
        }
        .friction(friction)
    }
}

/// Sets every actuated joint's motor to PD-track `targets` (policy order) with gains `kp`, `kd`.
fn set_motors(world: &mut PhysicsWorld, multibody: MultibodyJointHandle, slots: &[JointSlot], targets: &[f32], kp: &[f32], kd: &[f32]) {
    let Some((mb, _)) = world.multibody_joints.get_mut(multibody) else { return };
    for (k, slot) in slots.iter().enumerate() {
        if let Some(link) = mb.link_mut(slot.link_id) {
            link.joint.data.set_motor_position(JointAxis::AngX, targets[k], kp[k], kd[k]);
        }
    }
}

/// Where one actuated joint lives in the multibody.
#[derive(Debug, Clone, Copy)]
struct JointSlot {
    link_id: usize,
}

/// One robot on its terrain.
pub struct RobotScene {
    /// The rapier world.
    pub world: PhysicsWorld,
    multibody: MultibodyJointHandle,
    root_body: RigidBodyHandle,
    slots: Vec<JointSlot>,
    /// The robot's config as in use (after any randomization draw).
    pub cfg: RobotConfig,
    /// The robot's config as loaded: each randomization draw starts again from it.
    nominal: RobotConfig,
    /// The base body's own mass properties as loaded (the draw's mass and CoM change them).
    nominal_base_mprops: MassProperties,
    /// Colliders of each foot (`cfg.feet` order).
    feet: Vec<Vec<ColliderHandle>>,
    /// The camera's body, its offset there and its downward pitch (rad).
    camera: Option<(RigidBodyHandle, Vector, f32)>,
    /// Every robot body with its MJCF name, in the model's order.
    bodies: Vec<(String, RigidBodyHandle)>,
    targets: Vec<f32>,
    push_pending: bool,
    /// Yaw of the base at reset, rad (0: facing +x).
    pub start_yaw: f32,
    /// Added to the config's `init_height` at reset (rough terrain), m.
    pub start_lift: f32,
}

/// One foot's contact with the ground, after the last physics step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FootContact {
    /// True when any contact point touches (a non-zero impulse or a penetration).
    pub in_contact: bool,
    /// Contact force on the foot, world frame, N (impulses of the last step over its dt).
    pub force: [f32; 3],
}

impl std::fmt::Debug for RobotScene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotScene").field("joints", &self.cfg.joints.len()).finish_non_exhaustive()
    }
}

impl RobotScene {
    /// Loads the robot of `config_path` onto a flat floor (friction 1), joints at the default pose.
    pub fn new(config_path: &Path, fidelity: Fidelity) -> Result<Self> {
        Self::with_terrain(config_path, fidelity, &Terrain::Flat, 1.0)
    }

    /// Loads the robot of `config_path` onto `terrain` with ground friction `friction`.
    pub fn with_terrain(config_path: &Path, fidelity: Fidelity, terrain: &Terrain, friction: f32) -> Result<Self> {
        let (cfg, model_path) = RobotConfig::load(config_path)?;
        let opts = MjcfLoaderOptions { skip_plane_geoms: true, ..MjcfLoaderOptions::default() };
        let (robot, _model) =
            MjcfRobot::from_file(&model_path, opts).map_err(|e| anyhow::anyhow!("load {}: {e:?}", model_path.display()))?;
        let joint_names: Vec<Option<String>> = robot.joints.iter().map(|j| j.name.clone()).collect();
        let body_names: Vec<Option<String>> = robot.bodies.iter().map(|b| b.name.clone()).collect();

        let mut world = physics_world(fidelity);
        let handles = robot.insert_using_multibody_joints(
            &mut world.bodies,
            &mut world.colliders,
            &mut world.multibody_joints,
            &mut world.impulse_joints,
            MjcfMultibodyOptions::DISABLE_SELF_CONTACTS | MjcfMultibodyOptions::SKIP_JOINT_MOTORS,
        );
        world.insert_collider(terrain.collider(friction), None);

        let mut slots = Vec::with_capacity(cfg.joints.len());
        let mut multibody = None;
        for name in &cfg.joints {
            let i = joint_names
                .iter()
                .position(|n| n.as_deref() == Some(name.as_str()))
                .with_context(|| format!("joint {name:?} of {} is not in {}", config_path.display(), model_path.display()))?;
            let h = handles.joints[i].joint.with_context(|| format!("joint {name:?} was not inserted as a multibody joint"))?;
            let (_, link_id) = world.multibody_joints.get(h).context("multibody joint handle")?;
            multibody.get_or_insert(h);
            slots.push(JointSlot { link_id });
        }
        let multibody = multibody.context("no actuated joints")?;
        let body_named = |name: &str| {
            body_names
                .iter()
                .position(|b| b.as_deref() == Some(name))
                .and_then(|i| handles.bodies[i].as_ref())
                .with_context(|| format!("body {name:?} of {} is not in {}", config_path.display(), model_path.display()))
        };
        let mut feet = Vec::with_capacity(cfg.feet.len());
        for name in &cfg.feet {
            feet.push(body_named(name)?.colliders.iter().map(|c| c.handle).collect());
        }
        let camera = match &cfg.camera {
            Some(c) => Some((body_named(&c.body)?.body, Vector::new(c.offset[0], c.offset[1], c.offset[2]), c.pitch_deg.to_radians())),
            None => None,
        };
        let root_body = {
            let (mb, _) = world.multibody_joints.get(multibody).context("multibody")?;
            mb.root().rigid_body_handle()
        };
        let colliders = &world.colliders;
        for (_, b) in world.bodies.iter_mut() {
            b.set_linear_damping(0.0);
            b.set_angular_damping(0.0);
            b.recompute_mass_properties_from_colliders(colliders);
        }
        let bodies =
            body_names.iter().zip(&handles.bodies).filter_map(|(n, h)| Some((n.clone().unwrap_or_default(), h.as_ref()?.body))).collect();
        let targets = cfg.default_pose.clone();
        let nominal_base_mprops = world.bodies.get(root_body).map(|b| b.mass_properties().local_mprops).unwrap_or_default();
        let nominal = cfg.clone();
        let mut scene = Self {
            world,
            multibody,
            root_body,
            slots,
            cfg,
            nominal,
            nominal_base_mprops,
            feet,
            camera,
            bodies,
            targets,
            push_pending: false,
            start_yaw: 0.0,
            start_lift: 0.0,
        };
        scene.configure_multibody();
        scene.reset();
        Ok(scene)
    }

    /// Motor model and torque limits; the targets and gains follow in `reset` (`apply_targets`).
    fn configure_multibody(&mut self) {
        let Some((mb, _)) = self.world.multibody_joints.get_mut(self.multibody) else { return };
        // rapier puts 0.1 damping on every free angular DoF, the floating base's included.
        mb.damping_mut().fill(0.0);
        for (k, slot) in self.slots.iter().enumerate() {
            if let Some(link) = mb.link_mut(slot.link_id) {
                let j = &mut link.joint.data;
                j.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
                j.set_motor_max_force(JointAxis::AngX, self.cfg.torque_limit[k]);
            }
        }
    }

    /// Resets this robot in place (no world rebuild): base upright at (0, 0, `init_height`),
    /// joints at the default pose, every velocity zero, targets at the default pose.
    pub fn reset(&mut self) {
        let Some((mb, _)) = self.world.multibody_joints.get_mut(self.multibody) else { return };
        let mut disp: Vec<Real> = vec![0.0; mb.ndofs()];
        for (k, slot) in self.slots.iter().enumerate() {
            if let Some(link) = mb.link(slot.link_id) {
                disp[link.assembly_id()] = self.cfg.default_pose[k] - link.joint().coords()[3];
            }
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        // The floating base: lift the root body to the start height and let the forward
        // kinematics read the root pose from it.
        if let Some(root) = self.world.bodies.get_mut(self.root_body) {
            let at = Vector::new(0.0, 0.0, self.cfg.init_height + self.start_lift);
            root.set_position(Pose::new(at, Vector::new(0.0, 0.0, self.start_yaw)), true);
        }
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, false);
        for (_, b) in self.world.bodies.iter_mut() {
            if b.is_dynamic() {
                b.set_linvel(Vector::ZERO, false);
                b.set_angvel(Vector::ZERO, false);
                b.reset_forces(false);
                b.reset_torques(false);
            }
        }
        self.targets.clone_from(&self.cfg.default_pose);
        self.apply_targets();
    }

    /// Sets kp of every joint whose name contains `name_part` (experiments, benchmarks), in the
    /// config in use and in the loaded one that randomization draws start from.
    pub fn override_kp(&mut self, name_part: &str, kp: f32) {
        for cfg in [&mut self.nominal, &mut self.cfg] {
            for (n, k) in cfg.joints.iter().zip(cfg.kp.iter_mut()) {
                if n.contains(name_part) {
                    *k = kp;
                }
            }
        }
        self.apply_targets();
    }

    /// Sets the joint position targets (policy order), rad.
    pub fn set_targets(&mut self, q: &[f32]) {
        self.targets.copy_from_slice(q);
        self.apply_targets();
    }

    /// One physics step under targets `q` with the gains `kp`, `kd` (the robot interface's
    /// joint-target message; kp 0 is damping), running `before` ahead of it (ball losses).
    /// Returns false, without stepping, when the dynamics are no longer finite.
    pub fn substep_with_gains(&mut self, q: &[f32], kp: &[f32], kd: &[f32], before: impl FnOnce(&mut PhysicsWorld)) -> bool {
        if !self.dynamics_finite() {
            return false;
        }
        self.targets.copy_from_slice(q);
        set_motors(&mut self.world, self.multibody, &self.slots, q, kp, kd);
        before(&mut self.world);
        self.step();
        true
    }

    fn apply_targets(&mut self) {
        set_motors(&mut self.world, self.multibody, &self.slots, &self.targets, &self.cfg.kp, &self.cfg.kd);
    }

    /// One policy step: `decimation` physics steps, the new `targets` taking effect at substep
    /// `delay_substeps` (the actuation delay; before it the previous targets hold, as in
    /// booster_gym). `before_substep` runs ahead of every physics step (e.g. ball losses),
    /// `after_substep` sees the scene after it. Stops early and returns `false` when the
    /// dynamics are no longer finite (stepping on would panic inside rapier).
    pub fn policy_step(
        &mut self,
        targets: &[f32],
        decimation: u32,
        delay_substeps: u32,
        mut before_substep: impl FnMut(&mut PhysicsWorld),
        mut after_substep: impl FnMut(&Self),
    ) -> bool {
        for s in 0..decimation {
            if !self.dynamics_finite() {
                return false;
            }
            if s == delay_substeps.min(decimation - 1) {
                self.set_targets(targets);
            }
            before_substep(&mut self.world);
            self.step();
            after_substep(self);
        }
        true
    }

    /// Applies one env's randomization draw: base mass and CoM, Kp/Kd/torque-limit multipliers,
    /// joint offsets on the default pose (calibration error), the robot colliders' friction.
    /// Every draw starts from the config as loaded, so draws never compound. Action scale,
    /// delay and pushes are the caller's to apply (see `t1::RobotScenes`). Resets the robot.
    pub fn apply_randomization(&mut self, d: &crate::randomization::Draw) {
        let m = self.nominal_base_mprops;
        if let Some(b) = self.world.bodies.get_mut(self.root_body) {
            let com = m.local_com + Vector::new(d.base_com_offset[0], d.base_com_offset[1], d.base_com_offset[2]);
            let mass = (m.mass() + d.base_mass_delta).max(0.1);
            let props = MassProperties::with_principal_inertia_frame(com, mass, m.principal_inertia(), m.principal_inertia_local_frame);
            b.set_additional_mass_properties(props, true);
        }
        // The robot's own bodies only: a ball in the same world keeps its parameters.
        for (_, h) in &self.bodies {
            let Some(b) = self.world.bodies.get_mut(*h) else { continue };
            for c in b.colliders().to_vec() {
                if let Some(c) = self.world.colliders.get_mut(c) {
                    c.set_friction(d.friction);
                }
            }
            let b = &mut self.world.bodies[*h];
            b.recompute_mass_properties_from_colliders(&self.world.colliders);
        }
        self.cfg.clone_from(&self.nominal);
        for k in 0..self.cfg.joints.len() {
            self.cfg.kp[k] *= d.kp_scale[k];
            self.cfg.kd[k] *= d.kd_scale[k];
            self.cfg.torque_limit[k] *= d.torque_scale[k];
            self.cfg.default_pose[k] += d.joint_offset[k];
        }
        self.configure_multibody();
        self.reset();
    }

    /// Pushes the base with a linear impulse (N·s), applied as a force over the next physics
    /// step (rapier integrates multibody links from forces; a body impulse would be overwritten
    /// by the generalized velocities).
    pub fn push_base(&mut self, impulse: Vector) {
        let dt = self.world.integration_parameters.dt;
        if let Some(b) = self.world.bodies.get_mut(self.root_body) {
            b.add_force(impulse / dt, true);
        }
        self.push_pending = true;
    }

    /// Advances one physics step.
    pub fn step(&mut self) {
        self.world.step();
        if self.push_pending {
            // rapier keeps user forces until they are reset: a push lasts one step.
            if let Some(b) = self.world.bodies.get_mut(self.root_body) {
                b.reset_forces(false);
            }
            self.push_pending = false;
        }
    }

    /// Joint positions (policy order), rad.
    #[must_use]
    pub fn joint_positions(&self) -> Vec<f32> {
        let (mut q, mut qd) = (Vec::new(), Vec::new());
        self.read_joints(&mut q, &mut qd);
        q
    }

    /// Joint velocities (policy order), rad/s.
    #[must_use]
    pub fn joint_velocities(&self) -> Vec<f32> {
        let (mut q, mut qd) = (Vec::new(), Vec::new());
        self.read_joints(&mut q, &mut qd);
        qd
    }

    /// Joint positions (rad) and velocities (rad/s) in policy order into `q` and `qd`, reusing
    /// their storage.
    pub fn read_joints(&self, q: &mut Vec<f32>, qd: &mut Vec<f32>) {
        q.clear();
        qd.clear();
        let Some((mb, _)) = self.world.multibody_joints.get(self.multibody) else { return };
        for s in &self.slots {
            match mb.link(s.link_id) {
                Some(l) => {
                    q.push(l.joint().coords()[3]);
                    qd.push(mb.joint_velocity(l)[0]);
                }
                None => {
                    q.push(f32::NAN);
                    qd.push(f32::NAN);
                }
            }
        }
    }

    /// The base's pose and velocities: (position, orientation quaternion xyzw, linear
    /// velocity, angular velocity), world frame.
    #[must_use]
    pub fn base_state(&self) -> (Vector, [f32; 4], Vector, Vector) {
        let nan = Vector::splat(f32::NAN);
        self.world.bodies.get(self.root_body).map_or((nan, [f32::NAN; 4], nan, nan), |b| {
            let q = b.rotation();
            (b.translation(), [q.x, q.y, q.z, q.w], b.linvel(), b.angvel())
        })
    }

    /// True when anything the robot's state is made of is not finite, or the base flew off
    /// (more than 100 m away or faster than 100 m/s): the state is not to be trained on.
    #[must_use]
    pub fn is_broken(&self) -> bool {
        let (p, q, v, w) = self.base_state();
        let finite = p.is_finite() && q.iter().all(|x| x.is_finite()) && v.is_finite() && w.is_finite();
        !finite
            || p.length() > 100.0
            || v.length() > 100.0
            || !self.dynamics_finite()
            || self
                .world
                .multibody_joints
                .get(self.multibody)
                .is_some_and(|(mb, _)| mb.links().any(|l| !l.joint().coords().iter().all(|x| x.is_finite())))
    }

    /// True while the multibody's generalized velocities are finite. rapier panics inside
    /// `step` (a NaN reaches `f32::clamp` in the joint-motor constraint) when they are not, so
    /// the stepping loop checks this before every physics step.
    #[must_use]
    pub fn dynamics_finite(&self) -> bool {
        self.world.multibody_joints.get(self.multibody).is_some_and(|(mb, _)| mb.generalized_velocity().iter().all(|x| x.is_finite()))
    }

    /// Sets the multibody's generalized velocity to NaN: only for tests of the quarantine.
    #[doc(hidden)]
    pub fn inject_nan_for_tests(&mut self) {
        if let Some((mb, _)) = self.world.multibody_joints.get_mut(self.multibody) {
            mb.generalized_velocity_mut()[0] = f32::NAN;
        }
    }

    /// Base (trunk) position, m.
    #[must_use]
    pub fn base_position(&self) -> Vector {
        self.world.bodies.get(self.root_body).map_or(Vector::splat(f32::NAN), |b| b.translation())
    }

    /// Height of the ground under (x, y), by a ray cast that ignores the robot (`None` off the
    /// terrain). Valid after the first step (the broad phase is built by `step`).
    #[must_use]
    pub fn ground_height(&self, x: f32, y: f32) -> Option<f32> {
        let ray = Ray::new(Vector::new(x, y, 10.0), Vector::new(0.0, 0.0, -1.0));
        self.world.cast_ray(&ray, 100.0, true, QueryFilter::exclude_dynamic()).map(|(_, toi)| 10.0 - toi)
    }

    /// Mass (kg) and world centre of mass (m) of the robot bodies whose MJCF name passes `keep`.
    #[must_use]
    pub fn mass_and_com(&self, keep: impl Fn(&str) -> bool) -> (f32, Vector) {
        let (mut m, mut c) = (0.0, Vector::ZERO);
        for (name, h) in &self.bodies {
            if let Some(b) = self.world.bodies.get(*h).filter(|_| keep(name)) {
                m += b.mass();
                // From the pose: world_com is refreshed only by a step.
                c += (b.position() * b.mass_properties().local_mprops.local_com) * b.mass();
            }
        }
        (m, c / m)
    }

    /// World pose of the robot body with this MJCF name.
    #[must_use]
    pub fn body_pose(&self, name: &str) -> Option<Pose> {
        let (_, h) = self.bodies.iter().find(|(n, _)| n == name)?;
        self.world.bodies.get(*h).map(|b| *b.position())
    }

    /// The robot's config as loaded, before any randomization draw (what a policy may know).
    #[must_use]
    pub fn nominal(&self) -> &RobotConfig {
        &self.nominal
    }

    /// The joint targets in effect (policy order), rad.
    #[must_use]
    pub fn targets(&self) -> &[f32] {
        &self.targets
    }

    /// Joint torques (policy order), N·m: the PD law τ = kp·(q* − q) − kd·q̇ at the present
    /// state and targets, clipped to the torque limit. rapier's motor applies this law
    /// implicitly within the step (with the end-of-step velocity), so this is the explicit
    /// reading of the same law, as the peers log it.
    #[must_use]
    pub fn joint_torques(&self) -> Vec<f32> {
        let (mut q, mut qd, mut tau) = (Vec::new(), Vec::new(), Vec::new());
        self.read_joints(&mut q, &mut qd);
        self.torques_into(&q, &qd, &mut tau);
        tau
    }

    /// [`Self::joint_torques`] at joint positions `q` and velocities `qd` already read, into `tau`.
    pub fn torques_into(&self, q: &[f32], qd: &[f32], tau: &mut Vec<f32>) {
        tau.clear();
        tau.extend((0..q.len()).map(|k| {
            let lim = self.cfg.torque_limit[k];
            (self.cfg.kp[k] * (self.targets[k] - q[k]) - self.cfg.kd[k] * qd[k]).clamp(-lim, lim)
        }));
    }

    /// Each foot's contact (`cfg.feet` order) with the ground (colliders on no body or on a
    /// fixed body; the ball and the robot itself do not count).
    #[must_use]
    pub fn foot_contacts(&self) -> Vec<FootContact> {
        let mut out = Vec::new();
        self.foot_contacts_into(&mut out);
        out
    }

    /// [`Self::foot_contacts`] into `out`, reusing its storage.
    pub fn foot_contacts_into(&self, out: &mut Vec<FootContact>) {
        let dt = self.world.integration_parameters.dt;
        let ground = |c: ColliderHandle| {
            self.world.colliders.get(c).is_some_and(|c| c.parent().is_none_or(|b| self.world.bodies.get(b).is_some_and(|b| b.is_fixed())))
        };
        out.clear();
        out.extend(self.feet.iter().map(|colliders| {
            let (mut touching, mut f) = (false, Vector::ZERO);
            for &c in colliders {
                for pair in self.world.narrow_phase.contact_pairs_with(c) {
                    let other = if pair.collider1 == c { pair.collider2 } else { pair.collider1 };
                    // rapier's solver contacts include speculative ones up to the prediction
                    // distance (2 cm): a foot lifted less than that is still "active". Touching
                    // means a point at or inside the surface, or one that carried an impulse.
                    let touching_now = pair.manifolds().iter().flat_map(|m| m.points.iter()).any(|p| p.dist <= 0.0 || p.data.impulse > 0.0);
                    if !ground(other) || !touching_now {
                        continue;
                    }
                    // total_impulse pushes collider2 away from collider1.
                    let sign = if pair.collider2 == c { 1.0 } else { -1.0 };
                    f += sign * pair.total_impulse() / dt;
                    touching = true;
                }
            }
            FootContact { in_contact: touching, force: [f.x, f.y, f.z] }
        }));
    }

    /// The head camera's pose in the world (position; orientation as the carrying body's
    /// tipped down by the mount's `pitch_deg`, quaternion xyzw), if the robot has a camera.
    #[must_use]
    pub fn camera_pose(&self) -> Option<([f32; 3], [f32; 4])> {
        let (body, offset, pitch) = self.camera?;
        let b = self.world.bodies.get(body)?;
        let p = b.position() * offset;
        let q = b.rotation();
        // q ⊗ (rotation by `pitch` about the body's +y: +x tips toward −z, down).
        let (s, c) = (0.5 * pitch).sin_cos();
        let (x, y, z, w) = (q.x, q.y, q.z, q.w);
        let turned = [x * c - z * s, y * c + w * s, z * c + x * s, w * c - y * s];
        Some(([p.x, p.y, p.z], turned))
    }

    /// Each actuated joint's position limits (policy order), rad (±∞ for an unlimited joint).
    #[must_use]
    pub fn joint_limits(&self) -> Vec<[f32; 2]> {
        let Some((mb, _)) = self.world.multibody_joints.get(self.multibody) else { return Vec::new() };
        self.slots
            .iter()
            .map(|s| {
                mb.link(s.link_id)
                    .and_then(|l| l.joint.data.limits(JointAxis::AngX))
                    .map_or([f32::NEG_INFINITY, f32::INFINITY], |l| [l.min, l.max])
            })
            .collect()
    }

    /// World position of the origin of each foot body (`cfg.feet` order), m.
    #[must_use]
    pub fn foot_positions(&self) -> Vec<[f32; 3]> {
        self.feet
            .iter()
            .map(|c| {
                c.first().and_then(|c| self.world.colliders.get(*c)).and_then(|c| c.parent()).and_then(|b| self.world.bodies.get(b)).map_or(
                    [f32::NAN; 3],
                    |b| {
                        let p = b.translation();
                        [p.x, p.y, p.z]
                    },
                )
            })
            .collect()
    }

    /// Sum of the masses of the robot's bodies (not of a ball in the same world), kg.
    #[must_use]
    pub fn total_mass(&self) -> f32 {
        self.mass_and_com(|_| true).0
    }
}
