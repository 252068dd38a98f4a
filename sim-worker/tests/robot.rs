//! The T1 model in rapier: mass, default pose, standing under PD.

use std::path::PathBuf;

use dribble_sim_worker::robot::{Fidelity, RobotScene};

fn t1() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml")
}

#[test]
fn the_t1_model_loads_with_the_makers_total_mass() {
    let scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    // 31.614 kg summed over the links of Booster's URDF.
    let m = scene.total_mass();
    assert!((m - 31.614).abs() < 0.05, "total mass {m}");
    assert_eq!(scene.cfg.joints.len(), 14);
}

#[test]
fn joints_start_at_the_default_pose() {
    let scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    let q = scene.joint_positions();
    for (k, (a, b)) in q.iter().zip(&scene.cfg.default_pose).enumerate() {
        assert!((a - b).abs() < 1e-4, "joint {} at {a}, default {b}", scene.cfg.joints[k]);
    }
}

/// Runs 10 s of zero action and returns (height after settling, final height, lowest height).
fn stand_for_10_s(scene: &mut RobotScene) -> (f32, f32, f32) {
    let steps = (10.0 / 0.002) as usize;
    for _ in 0..250 {
        scene.step();
    }
    let start = scene.base_position().z;
    let mut lowest = start;
    for _ in 250..steps {
        scene.step();
        lowest = lowest.min(scene.base_position().z);
    }
    (start, scene.base_position().z, lowest)
}

/// With the nominal ankle gains (kp 50) the T1 is not passively stable at the default pose, in
/// rapier and in MuJoCo alike (`scripts/mujoco_stand.py --ankle-kp 50` falls, `--ankle-kp 400`
/// stands). With stiff ankles it must stand: this checks the model, the contacts and the PD.
#[test]
fn with_stiff_ankles_and_zero_action_the_t1_stands_for_10_seconds() {
    let mut scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    scene.override_kp("Ankle", 400.0);
    let (start, end, lowest) = stand_for_10_s(&mut scene);
    assert!(start > 0.6, "trunk settled at {start}");
    assert!((end - start).abs() < 0.05 && (lowest - start).abs() < 0.05, "trunk from {start} to {end}, lowest {lowest}");
}

/// Why the T1's nominal gains (ankle kp 50) cannot hold the default pose without a policy. With the
/// feet flat, the robot above the ankles is an inverted pendulum about the ankle-pitch axes: a
/// lean θ costs gravity torque m·g·l·θ (m the mass above the ankles, l its COM height above the
/// axis) and the two ankles give back 2·kp·θ. With 2·kp < m·g·l the pose is statically
/// unstable in any simulator — MuJoCo falls the same way (`scripts/mujoco_stand.py --ankle-kp
/// 50`). On the robot the policy balances; the standing test above uses stiff ankles.
#[test]
fn the_nominal_ankle_gains_are_below_the_static_stability_bound_and_the_t1_falls_with_them() {
    let mut scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    let above = |n: &str| !n.starts_with("Ankle_Cross") && !n.ends_with("foot_link");
    let (m, com) = scene.mass_and_com(above);
    let ankle = scene.body_pose("Ankle_Cross_Left").expect("ankle body").translation;
    let l = com.z - ankle.z;
    let bound = m * 9.81 * l / 2.0;
    assert!((m - (31.614 - 2.0 * (0.073 + 0.685))).abs() < 0.01, "mass above the ankles {m}");
    assert!(l > 0.45 && l < 0.65, "COM {l} m above the ankle axis");
    let kp = scene.cfg.kp[scene.cfg.joints.iter().position(|j| j == "Left_Ankle_Pitch").expect("joint")];
    assert!(kp < bound, "ankle kp {kp} is below the bound {bound} N·m/rad");
    let (start, _, lowest) = stand_for_10_s(&mut scene);
    assert!(start - lowest > 0.2, "with kp {kp} < {bound} the T1 falls: trunk from {start} down to {lowest}");
}

#[test]
fn the_same_targets_give_bit_identical_trajectories() {
    let run = || {
        let mut scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
        let mut trace = Vec::new();
        for i in 0..1500 {
            let phase = i as f32 * 0.01;
            let q: Vec<f32> = scene.cfg.default_pose.iter().enumerate().map(|(k, q0)| q0 + 0.2 * (phase + k as f32).sin()).collect();
            scene.set_targets(&q);
            scene.step();
            trace.extend(scene.joint_positions().iter().map(|x| x.to_bits()));
            trace.push(scene.base_position().z.to_bits());
        }
        trace
    };
    assert!(run() == run(), "two runs with the same targets diverged");
}

#[test]
fn joint_limits_hold_under_targets_far_outside_them() {
    let mut scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    // Knee range [0, 2.34], hip pitch [-1.8, 1.57] (t1.xml): ask for far beyond both ends.
    let knees: Vec<usize> = scene.cfg.joints.iter().enumerate().filter(|(_, n)| n.contains("Knee")).map(|(i, _)| i).collect();
    for target in [-3.0f32, 4.0] {
        let mut q = scene.cfg.default_pose.clone();
        for &k in &knees {
            q[k] = target;
        }
        scene.set_targets(&q);
        for _ in 0..1000 {
            scene.step();
            for &k in &knees {
                let qk = scene.joint_positions()[k];
                assert!((-0.02..=2.36).contains(&qk), "knee at {qk} for target {target}");
            }
        }
    }
}

/// The rapier motor (implicit PD) against the analytic response of I·q̈ = kp·(q* − q) − kd·q̇.
#[test]
fn a_joint_step_response_follows_the_analytic_pd() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/assets/hinge.toml");
    let mut scene = RobotScene::new(&path, Fidelity { dt: 0.002, solver_iterations: 4 }).expect("load hinge");
    let (inertia, kp, kd, target) = (0.1f64, 20.0f64, 0.5f64, 0.5f64);
    scene.set_targets(&[target as f32]);
    let wn = (kp / inertia).sqrt();
    let zeta = kd / (2.0 * (kp * inertia).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let mut worst = 0f64;
    for i in 1..=500 {
        scene.step();
        let t = i as f64 * 0.002;
        let analytic = target * (1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin()));
        let q = f64::from(scene.joint_positions()[0]);
        assert!(q.is_finite(), "q = {q} at t = {t}");
        worst = worst.max((q - analytic).abs());
    }
    // 5 % of the step over the first second (overshoot 57 %, two oscillations).
    println!("largest deviation from the analytic PD: {worst:.5} rad");
    assert!(worst < 0.025, "largest deviation from the analytic PD: {worst} rad");
}

#[test]
fn new_targets_take_effect_after_the_actuation_delay() {
    let trace = |targets_offset: f32, delay: u32| {
        let mut scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
        let q: Vec<f32> = scene.cfg.default_pose.iter().map(|x| x + targets_offset).collect();
        let mut out = Vec::new();
        scene.policy_step(&q, 10, delay, |_| {}, |s| out.push(s.joint_positions()[5]));
        out
    };
    let held = trace(0.0, 0); // the old targets for the whole policy step
    let delayed = trace(0.3, 4); // new targets from substep 4 on
    assert_eq!(held[..4], delayed[..4], "before the delay the robot moves as with the old targets");
    assert!(held[4..].iter().zip(&delayed[4..]).all(|(a, b)| a != b), "from substep 4 the new targets act");
    let immediate = trace(0.3, 0);
    assert_ne!(immediate[0], held[0], "without delay the new targets act at once");
}

#[test]
fn a_fallen_robot_is_reset_in_place_to_the_start_state() {
    let fresh = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    let mut scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    scene.override_kp("Ankle", 400.0);
    for _ in 0..250 {
        scene.step();
    }
    // Knock it over: 60 N·s sideways at the trunk.
    scene.push_base(rapier3d::prelude::Vector::new(0.0, 60.0, 0.0));
    for _ in 0..1500 {
        scene.step();
    }
    assert!(scene.base_position().z < 0.3, "expected a fall, trunk at {}", scene.base_position().z);
    scene.reset();
    assert!((scene.base_position() - fresh.base_position()).length() < 1e-5, "{:?} vs {:?}", scene.base_position(), fresh.base_position());
    for (a, b) in scene.joint_positions().iter().zip(fresh.joint_positions()) {
        assert!((a - b).abs() < 1e-5);
    }
    assert!(scene.joint_velocities().iter().all(|v| v.abs() < 1e-6));
    // And it behaves like a fresh robot (same gains): the same landing height after 0.5 s.
    let mut fresh = fresh;
    fresh.override_kp("Ankle", 400.0);
    for _ in 0..250 {
        scene.step();
        fresh.step();
    }
    let (a, b) = (scene.base_position().z, fresh.base_position().z);
    assert!((a - b).abs() < 0.005, "after reset {a}, fresh {b}");
}

#[test]
fn a_rough_terrain_has_its_vertices_at_the_generated_heights() {
    use dribble_sim_worker::robot::Terrain;
    let terrain = Terrain::Rough { amplitude: 0.05, cell: 0.25, size: 10.0, seed: 7 };
    let mut scene = RobotScene::with_terrain(&t1(), Fidelity::default(), &terrain, 0.8).expect("load T1");
    scene.step();
    let (n, h) = terrain.heights().expect("rough");
    // Vertices away from the robot's feet (it stands at the origin).
    for (i, j) in [(2usize, 3usize), (30, 5), (7, 33), (38, 38)] {
        let (x, y) = (-5.0 + j as f32 * 0.25, 5.0 - i as f32 * 0.25);
        let got = scene.ground_height(x, y).expect("on the terrain");
        assert!((got - h[i * n + j]).abs() < 1e-3, "vertex ({i}, {j}) at ({x}, {y}): ray {got}, grid {}", h[i * n + j]);
    }
}

#[test]
fn a_slope_rises_toward_plus_x() {
    use dribble_sim_worker::robot::Terrain;
    let angle = 0.1f32;
    let mut scene = RobotScene::with_terrain(&t1(), Fidelity::default(), &Terrain::Slope { angle }, 0.8).expect("load T1");
    scene.step();
    for x in [-3.0f32, 2.0, 4.0] {
        let z = scene.ground_height(x, 3.0).expect("on the slope");
        assert!((z - x * angle.tan()).abs() < 1e-3, "at x {x}: {z}, expected {}", x * angle.tan());
    }
}

#[test]
fn with_stiff_ankles_the_t1_stands_on_mildly_rough_ground_and_a_slope() {
    use dribble_sim_worker::robot::Terrain;
    for terrain in [Terrain::Rough { amplitude: 0.01, cell: 0.25, size: 10.0, seed: 3 }, Terrain::Slope { angle: 0.05 }] {
        let mut scene = RobotScene::with_terrain(&t1(), Fidelity::default(), &terrain, 1.0).expect("load T1");
        scene.override_kp("Ankle", 400.0);
        let (start, end, lowest) = stand_for_10_s(&mut scene);
        assert!(start > 0.55, "{terrain:?}: trunk settled at {start}");
        assert!((end - start).abs() < 0.05 && (lowest - start).abs() < 0.05, "{terrain:?}: trunk from {start} to {end}, lowest {lowest}");
    }
}

#[test]
fn a_randomization_draw_changes_mass_and_gains_by_what_it_drew() {
    use dribble_core::rng::SplitMix;
    use dribble_sim_worker::randomization::{Randomization, Sample};
    let base = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    let mut scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    let d = Randomization::default().draw(&mut SplitMix::new(9), 14);
    scene.apply_randomization(&d);
    let dm = scene.total_mass() - base.total_mass();
    assert!((dm - d.base_mass_delta).abs() < 1e-3, "mass changed by {dm}, drew {}", d.base_mass_delta);
    for k in 0..14 {
        assert!((scene.cfg.kp[k] - base.cfg.kp[k] * d.kp_scale[k]).abs() < 1e-4);
        assert!((scene.cfg.default_pose[k] - base.cfg.default_pose[k] - d.joint_offset[k]).abs() < 1e-6);
    }
    // The robot starts from the offset pose.
    for (q, p) in scene.joint_positions().iter().zip(&scene.cfg.default_pose) {
        assert!((q - p).abs() < 1e-4);
    }
}

#[test]
fn a_second_robot_loads_from_its_own_files_with_no_code_change() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../assets/g1/robot.toml");
    let mut scene = RobotScene::new(&path, Fidelity::default()).expect("load G1 legs");
    assert_eq!(scene.cfg.joints.len(), 12);
    let m = scene.total_mass();
    assert!((m - 32.11).abs() < 0.01, "G1 legs mass {m} (Unitree's URDF: 32.11 kg)");
    for (q, p) in scene.joint_positions().iter().zip(&scene.cfg.default_pose) {
        assert!((q - p).abs() < 1e-4);
    }
    for _ in 0..200 {
        scene.step();
    }
    assert!(!scene.is_broken());
    assert!(scene.base_position().z > 0.5, "pelvis at {}", scene.base_position().z);
}

#[test]
fn a_frame_of_the_scene_is_written_as_a_png() {
    let dir = std::env::temp_dir().join(format!("dribble-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let scene = RobotScene::new(&t1(), Fidelity::default()).expect("load T1");
    let path = dir.join("frame.png");
    dribble_sim_worker::render::write_png(&path, &scene.world, rapier3d::prelude::Vector::new(0.0, 0.0, 0.6), "t = 0").expect("render");
    let bytes = std::fs::read(&path).expect("png written");
    assert_eq!(&bytes[1..4], b"PNG");
    assert!(bytes.len() > 2000, "a frame with a robot in it is more than a blank image: {} bytes", bytes.len());
    let _ = std::fs::remove_dir_all(&dir);
}
