//! Physics benchmark of the robot scene: simulated seconds per core-second and policy steps per
//! core-second for the T1 in rapier, per solver-iteration setting, each with whether the
//! standing check passes. `scripts/bench_physics.sh` runs it next to MuJoCo on the same MJCF.

use std::path::PathBuf;

use clap::Parser;
use dribble_sim_worker::process_cpu_seconds;
use dribble_sim_worker::randomization::Randomization;
use dribble_sim_worker::robot::{physics_world, Fidelity, RobotScene, Terrain};
use dribble_sim_worker::t1::{RobotScenes, ScenesOptions};

/// Times the T1 standing scene in rapier.
#[derive(Parser, Debug)]
struct Args {
    /// Robot config.
    #[arg(long, default_value = "assets/t1/robot.toml")]
    robot: PathBuf,
    /// Simulated seconds per setting.
    #[arg(long, default_value_t = 10.0)]
    seconds: f32,
    /// Physics step, s.
    #[arg(long, default_value_t = 0.002)]
    dt: f32,
    /// Physics steps per policy step (policy at 50 Hz with dt 2 ms: 10).
    #[arg(long, default_value_t = 10)]
    decimation: u32,
    /// Solver iterations to measure.
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2, 4])]
    iterations: Vec<usize>,
    /// Override the ankle kp (N·m/rad); the nominal 50 does not stand passively (see README).
    #[arg(long)]
    ankle_kp: Option<f32>,
    /// Skip the impulse-joint rows (for profiling the multibody alone).
    #[arg(long)]
    no_impulse: bool,
    /// Also time M robot + ball scenes in this process (RobotScenes), one row per M.
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 8])]
    scenes: Vec<usize>,
}

/// "Stands": the trunk height stays within 5 cm of its height at step `settle` (after the
/// landing) for the rest of the run, and that height is above 0.6 m.
struct StandCheck {
    settle: usize,
    start_z: f32,
    worst: f32,
}

impl StandCheck {
    fn new(settle: usize) -> Self {
        Self { settle, start_z: f32::NAN, worst: 0.0 }
    }

    fn observe(&mut self, step: usize, z: f32) {
        if step == self.settle {
            self.start_z = z;
        } else if step > self.settle {
            self.worst = self.worst.max((z - self.start_z).abs());
        }
    }

    fn stands(&self) -> bool {
        self.start_z > 0.6 && self.worst < 0.05
    }
}

/// The same robot with impulse joints (maximal coordinates), self-contacts off like the
/// multibody, started at the default pose at `init_height` or, `settled`, from the stiff-ankled
/// multibody's stance 3 s after landing; returns (sim s / core-s,
/// policy steps / core-s, stands, trunk height at 1 s, final trunk height).
fn impulse_joint_run(a: &Args, iterations: usize, settled: bool) -> anyhow::Result<(f64, f64, bool, f32, f32)> {
    use rapier3d::prelude::*;
    use rapier3d_mjcf::{MjcfLoaderOptions, MjcfRobot};
    let (cfg, model) = dribble_sim_worker::robot::RobotConfig::load(&a.robot)?;
    let (robot, _) = MjcfRobot::from_file(&model, MjcfLoaderOptions { skip_plane_geoms: true, ..MjcfLoaderOptions::default() })
        .map_err(|e| anyhow::anyhow!("load {}: {e:?}", model.display()))?;
    let names: Vec<Option<String>> = robot.joints.iter().map(|j| j.name.clone()).collect();
    // (child body index, axis in the child frame, armature) of every joint.
    let armatures: Vec<(usize, Vector, f32)> = robot.joints.iter().map(|j| (j.link2, j.joint.local_axis2(), j.armature_per_dof)).collect();
    let fidelity = Fidelity { dt: a.dt, solver_iterations: iterations };
    let mut world = physics_world(fidelity);
    let handles = robot.insert_using_impulse_joints(&mut world.bodies, &mut world.colliders, &mut world.impulse_joints);
    world.insert_collider(Terrain::Flat.collider(1.0), None);
    let trunk = handles.bodies.iter().flatten().next().map(|b| b.body).ok_or_else(|| anyhow::anyhow!("no bodies"))?;
    // No self-contacts (the multibody loader's DISABLE_SELF_CONTACTS): robot colliders are in
    // group 1 and collide with everything but group 1.
    let robot_groups = InteractionGroups::new(Group::GROUP_1, Group::ALL ^ Group::GROUP_1, InteractionTestMode::And);
    for h in handles.bodies.iter().flatten().flat_map(|b| b.colliders.iter().map(|c| c.handle)) {
        if let Some(c) = world.colliders.get_mut(h) {
            c.set_collision_groups(robot_groups);
        }
    }
    // Start at the default pose: every body where the multibody scene's reset puts it (same
    // loader, same body order).
    let mut posed = RobotScene::new(&a.robot, fidelity)?;
    if settled {
        // Let the (stiff-ankled) multibody land and settle for 3 s, then start from its state.
        posed.override_kp("Ankle", 400.0);
        for _ in 0..(3.0 / a.dt) as usize {
            posed.step();
        }
    }
    let poses: Vec<Pose> = posed.world.bodies.iter().filter(|(_, b)| b.is_dynamic()).map(|(_, b)| *b.position()).collect();
    let robot_bodies: Vec<RigidBodyHandle> = handles.bodies.iter().flatten().map(|b| b.body).collect();
    for &h in &robot_bodies {
        world.bodies[h].set_linear_damping(0.0);
        world.bodies[h].set_angular_damping(0.0);
    }
    // Armature (reflected rotor inertia) as inertia of the child body about the joint axis: the
    // maximal-coordinates stand-in for the multibody's per-DoF armature.
    world.step(); // computes the bodies' mass properties
    for &(link2, axis, arm) in &armatures {
        let Some(h) = handles.bodies[link2].as_ref().map(|b| b.body) else { continue };
        let b = &mut world.bodies[h];
        let m = b.mass_properties().local_mprops;
        let extra = MassProperties::with_principal_inertia_frame(
            m.local_com,
            0.0,
            Vector::new(arm, 0.0, 0.0),
            Rotation::from_rotation_arc(Vector::X, axis.normalize()),
        );
        b.set_additional_mass_properties(m + extra, true);
        b.recompute_mass_properties_from_colliders(&world.colliders);
    }
    for (&h, p) in robot_bodies.iter().zip(&poses) {
        let b = &mut world.bodies[h];
        b.set_position(*p, true);
        b.set_linvel(Vector::ZERO, true);
        b.set_angvel(Vector::ZERO, true);
    }
    for (k, name) in cfg.joints.iter().enumerate() {
        let i = names.iter().position(|n| n.as_deref() == Some(name.as_str())).ok_or_else(|| anyhow::anyhow!("joint {name}"))?;
        let kp = if name.contains("Ankle") { a.ankle_kp.unwrap_or(cfg.kp[k]) } else { cfg.kp[k] };
        if let Some(j) = world.impulse_joints.get_mut(handles.joints[i].joint, true) {
            j.data.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
            j.data.set_motor_max_force(JointAxis::AngX, cfg.torque_limit[k]);
            j.data.set_motor_position(JointAxis::AngX, cfg.default_pose[k], kp, cfg.kd[k]);
        }
    }
    let steps = (a.seconds / a.dt) as usize;
    let t0 = process_cpu_seconds();
    let mut check = StandCheck::new(500);
    for i in 0..steps {
        world.step();
        check.observe(i, world.bodies[trunk].translation().z);
    }
    let cpu = process_cpu_seconds() - t0;
    let end_z = world.bodies[trunk].translation().z;
    Ok((f64::from(a.seconds) / cpu, steps as f64 / f64::from(a.decimation) / cpu, check.stands(), check.start_z, end_z))
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    dribble_core::say!("| engine | joints | solver iterations | dt | sim s / core-s | policy steps / core-s | stands 10 s |");
    dribble_core::say!("|---|---|---|---|---|---|---|");
    for &it in &a.iterations {
        let mut scene = RobotScene::new(&a.robot, Fidelity { dt: a.dt, solver_iterations: it })?;
        if let Some(k) = a.ankle_kp {
            scene.override_kp("Ankle", k);
        }
        let steps = (a.seconds / a.dt) as usize;
        let t0 = process_cpu_seconds();
        let mut check = StandCheck::new(250);
        for i in 0..steps {
            scene.step();
            check.observe(i, scene.base_position().z);
        }
        let cpu = process_cpu_seconds() - t0;
        let sim = f64::from(a.seconds);
        let stands = check.stands();
        dribble_core::say!(
            "| rapier 0.36.1 | multibody | {it} | {} | {:.1} | {:.0} | {} |",
            a.dt,
            sim / cpu,
            (steps as f64 / f64::from(a.decimation)) / cpu,
            if stands { "yes" } else { "no" }
        );
    }
    for settled in [false, true].into_iter().filter(|_| !a.no_impulse) {
        for &it in &a.iterations {
            let (sim, pol, stands, z1, z2) = impulse_joint_run(&a, it, settled)?;
            let verdict = if stands { "yes".to_owned() } else { format!("no (trunk {z1:.2} m at 1 s, {z2:.2} m at the end)") };
            let joints = if settled { "impulse, settled start" } else { "impulse" };
            dribble_core::say!("| rapier 0.36.1 | {joints} | {it} | {} | {sim:.1} | {pol:.0} | {verdict} |", a.dt);
        }
    }
    for &m in &a.scenes {
        let it = a.iterations.first().copied().unwrap_or(1);
        let fid = Fidelity { dt: a.dt, solver_iterations: it };
        let opts =
            ScenesOptions { fidelity: fid, decimation: a.decimation, randomization: Randomization::none(), ..ScenesOptions::default() };
        let mut scenes = RobotScenes::new(&a.robot, m, &Terrain::Flat, opts)?;
        if let Some(k) = a.ankle_kp {
            for i in 0..m {
                scenes.scene_mut(i).override_kp("Ankle", k);
            }
        }
        let zero = vec![0.0; m * scenes.n_joints()];
        let policy_steps = (a.seconds / (a.dt * a.decimation as f32)) as usize;
        let t0 = process_cpu_seconds();
        for _ in 0..policy_steps {
            scenes.step(&zero);
        }
        let cpu = process_cpu_seconds() - t0;
        let stands = (0..m).all(|i| (scenes.state(i).base_position[2] - 0.66).abs() < 0.05);
        let scenes_label = if m == 1 { "1 scene".to_owned() } else { format!("{m} scenes") };
        dribble_core::say!(
            "| rapier 0.36.1, robot + ball, {scenes_label} per process | multibody | {it} | {} | {:.1} | {:.0} | {} |",
            a.dt,
            f64::from(a.seconds) * m as f64 / cpu,
            (policy_steps * m) as f64 / cpu,
            if stands { "yes" } else { "no" }
        );
    }
    Ok(())
}
