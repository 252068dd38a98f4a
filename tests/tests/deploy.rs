//! Multi-process tests of deployment: the real `deploy` binary against the real robot sides —
//! `robot-rapier` (Rust) and `scripts/robot_mujoco.py` (Python, MuJoCo) — over the robot
//! interface, each test in its own iceoryx2 domain and temp dir.
//!
//! The robot sides run in wall-clock time, so the tests take turns (one lock) and every timing
//! bound is loose enough for a loaded 2-core machine; nothing asserts a speed. Like the training
//! tests, they run the binaries `scripts/test.sh` built.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Duration;

use dribble_core::RunId;
use dribble_tests::Proc;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
const T: Duration = Duration::from_secs(90);
const STAND: &str = "models/t1-stand-clamped";

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn bin(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_transport-peer")).with_file_name(name)
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Side {
    Rapier,
    Mujoco,
}

fn robot_side(side: Side, domain: &RunId, out: &Path, extra: &[&str]) -> Proc {
    let mut cmd = match side {
        Side::Rapier => Command::new(bin("robot-rapier")),
        Side::Mujoco => {
            let mut c = Command::new(repo().join(".venv/bin/python"));
            c.arg(repo().join("scripts/robot_mujoco.py"));
            c
        }
    };
    cmd.current_dir(repo()).arg("--domain").arg(domain.as_str()).arg("--out").arg(out).args(extra);
    Proc::spawn(cmd)
}

fn deploy(domain: &RunId, checkpoint: &str, out: &Path, extra: &[&str]) -> Proc {
    let mut cmd = Command::new(bin("deploy"));
    cmd.current_dir(repo())
        .arg("--checkpoint")
        .arg(checkpoint)
        .arg("--domain")
        .arg(domain.as_str())
        .arg("--out")
        .arg(out)
        .arg("--no-plots")
        .args(extra);
    Proc::spawn(cmd)
}

/// `key = value` lines of a summary.toml (numbers and strings; arrays as text).
fn summary(path: &Path) -> HashMap<String, String> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    text.lines().filter_map(|l| l.split_once(" = ")).map(|(k, v)| (k.trim().to_owned(), v.trim().trim_matches('"').to_owned())).collect()
}

fn num(s: &HashMap<String, String>, key: &str) -> f64 {
    s.get(key).unwrap_or_else(|| panic!("no {key} in {s:?}")).parse().unwrap_or_else(|_| panic!("{key} = {:?} is not a number", s[key]))
}

/// A CSV as rows of named fields.
fn csv(path: &Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    let mut lines = text.lines();
    let names: Vec<&str> = lines.next().expect("header").split(',').collect();
    lines.map(|l| names.iter().zip(l.split(',')).map(|(n, v)| ((*n).to_owned(), v.to_owned())).collect()).collect()
}

fn f(row: &HashMap<String, String>, key: &str) -> f64 {
    row[key].parse().unwrap_or(f64::NAN)
}

/// Waits (up to `tries` × 100 ms) until deploy's cycle log shows the policy in control.
fn wait_for_policy(cycles_csv: &Path, tries: u32) {
    for _ in 0..tries {
        if std::fs::read_to_string(cycles_csv).is_ok_and(|t| t.contains(",policy,")) {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn assert_clean(domain: &RunId) {
    // The last process out removes the domain's management segment; give it a moment.
    for _ in 0..50 {
        if domain.leftover_files().is_empty() {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("shared memory left behind: {:?}", domain.leftover_files());
}

/// The stand policy on one robot side: stands through 10 s of policy; a camera blackout flips
/// the in-view flag off and back on.
fn stand_and_see(side: Side) {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = RunId::unique("deploy-test");
    // Robot-side time: the ball 3 m ahead; a camera that sees it wherever the stand policy turns
    // its head (the widest field of view, 170°); no camera frames in 6–7 s. Targets are waited
    // for up to 15 ms, so a busy machine delays the robot's clock, not its actuation.
    let mut robot = robot_side(
        side,
        &domain,
        &dir.path().join("robot"),
        &["--seconds", "17", "--ball", "3,0", "--fov-scale", "3", "--blind", "6:7", "--wait-targets-ms", "15"],
    );
    // A busy machine must not read as a dead robot here (the stale rule has its own test).
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy"), &["--seconds", "14.5", "--ramp-s", "1", "--stale-cycles", "25"]);
    let line = dep.wait_line("deploy: ", T);
    assert!(dep.wait_exit(T).success(), "deploy failed: {line}\n{}", dep.report());
    let rline = robot.wait_line(&format!("robot-{}", if side == Side::Rapier { "rapier" } else { "mujoco" }), T);
    assert!(robot.wait_exit(T).success(), "{rline}\n{}", robot.report());

    // Stood: every state while the policy drove is upright, for at least 10 s.
    let rows = csv(&dir.path().join("robot/robot.csv"));
    let policy: Vec<_> = rows.iter().filter(|r| r["mode"] == "2").collect();
    assert!(policy.len() >= 500, "{side:?}: only {} states under the policy (10 s = 500)\n{rline}", policy.len());
    let lowest = policy.iter().map(|r| f(r, "base_z")).fold(f64::INFINITY, f64::min);
    assert!(lowest > 0.5, "{side:?}: the base went down to {lowest} m under the policy\n{rline}");

    // In view, then out (blackout), then in again.
    let cycles = csv(&dir.path().join("deploy/cycles.csv"));
    let flags: Vec<u8> = cycles.iter().filter(|r| r["mode"] == "policy").map(|r| r["ball_in_view"].parse().unwrap_or(9)).collect();
    let first_in = flags.iter().position(|&v| v == 1).unwrap_or_else(|| panic!("{side:?}: the ball was never in view"));
    let out_at = first_in + flags[first_in..].iter().position(|&v| v == 0).unwrap_or_else(|| panic!("{side:?}: the blackout never showed"));
    assert!(flags[out_at..].contains(&1), "{side:?}: the ball never came back into view after the blackout");
    drop((dep, robot));
    assert_clean(&domain);
}

/// A state blackout on one robot side: damping after 3 periods without state (never sooner),
/// then the ramp and the policy again when state returns.
fn stale_state(side: Side) {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = RunId::unique("deploy-stale");
    let mut robot = robot_side(side, &domain, &dir.path().join("robot"), &["--seconds", "9", "--pause-state", "4:4.5"]);
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy"), &["--seconds", "7", "--ramp-s", "0.5"]);
    let line = dep.wait_line("deploy: ", T);
    assert!(dep.wait_exit(T).success(), "deploy failed: {line}\n{}", dep.report());
    assert!(robot.wait_exit(T).success(), "{}", robot.report());
    let cycles = csv(&dir.path().join("deploy/cycles.csv"));
    let mode = |r: &HashMap<String, String>| r["mode"].clone();
    let first_damping = cycles.iter().position(|r| mode(r) == "damping").expect("a damping cycle");
    let gap = f(&cycles[first_damping], "t_s") - f(&cycles[first_damping - 1], "t_s");
    // 3 periods = 60 ms after the last state; a loaded machine may wake late, never early.
    assert!((0.055..0.5).contains(&gap), "{side:?}: damping came {gap} s after the last state (3 periods = 0.06 s)");
    assert!(
        cycles[first_damping..].iter().any(|r| mode(r) == "policy"),
        "{side:?}: the policy never took over again after the state returned"
    );
    let s = summary(&dir.path().join("deploy/summary.toml"));
    assert!(num(&s, "stale_damping") >= 1.0 && num(&s, "recoveries") >= 1.0, "{s:?}");
    // The summary names what was played.
    assert_eq!(s.get("symmetric").map(String::as_str), Some("false"), "{s:?}");
    assert!(s.get("checkpoint").is_some_and(|c| c.ends_with(".safetensors")), "{s:?}");
    drop((dep, robot));
    assert_clean(&domain);
}

#[test]
fn on_the_rapier_robot_side_a_stand_policy_stands_and_sees() {
    stand_and_see(Side::Rapier);
}

#[test]
fn on_the_mujoco_robot_side_a_stand_policy_stands_and_sees() {
    stand_and_see(Side::Mujoco);
}

#[test]
fn on_the_rapier_robot_side_stale_state_damps_and_recovers() {
    stale_state(Side::Rapier);
}

#[test]
fn on_the_mujoco_robot_side_stale_state_damps_and_recovers() {
    stale_state(Side::Mujoco);
}

#[test]
fn e_stop_damps_and_exits_and_ctrl_c_leaves_no_shared_memory() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = RunId::unique("deploy-estop");
    let script = dir.path().join("commands.csv");
    std::fs::write(&script, "t_s,vx,vy,buttons\n0,0.3,0,0\n4,0,0,1\n").expect("script");
    let mut robot = robot_side(Side::Rapier, &domain, &dir.path().join("robot"), &[]);
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy"), &["--ramp-s", "0.5"]);
    let mut op = Proc::spawn({
        let mut c = Command::new(bin("operator"));
        c.arg("--domain").arg(domain.as_str()).arg("--script").arg(&script);
        c
    });
    let line = dep.wait_line("deploy: ", T);
    assert!(line.contains("exit: E-stop"), "{line}\n{}", dep.report());
    assert!(dep.wait_exit(T).success(), "{}", dep.report());
    let cycles = csv(&dir.path().join("deploy/cycles.csv"));
    assert!(cycles.iter().any(|r| f(r, "cmd_vx") > 0.29), "the operator's command reached deploy");
    assert_eq!(cycles.last().expect("cycles")["mode"], "damping", "deploy's last targets are damping");
    assert!(op.wait_exit(T).success(), "{}", op.report());
    // Ctrl-C on the robot side: a clean exit, nothing left in shared memory.
    std::thread::sleep(Duration::from_millis(300));
    robot.signal(libc::SIGINT);
    let rline = robot.wait_line("robot-rapier:", T);
    assert!(robot.wait_exit(T).success(), "{rline}");
    assert!(rline.contains("exit: SIGINT"), "{rline}");
    let s = summary(&dir.path().join("robot/summary.toml"));
    assert_eq!(num(&s, "last_mode"), 0.0, "the robot side's last targets were damping: {s:?}");
    assert_clean(&domain);

    // Ctrl-C on deploy: damping, then a clean exit.
    let domain = RunId::unique("deploy-sigint");
    let mut robot = robot_side(Side::Mujoco, &domain, &dir.path().join("robot2"), &[]);
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy2"), &["--ramp-s", "0.5"]);
    // Wait until it has taken over (the cycle log grows), then interrupt both.
    wait_for_policy(&dir.path().join("deploy2/cycles.csv"), 300);
    dep.signal(libc::SIGINT);
    let line = dep.wait_line("deploy: ", T);
    assert!(line.contains("SIGINT"), "{line}\nrobot side: {}", robot.report());
    assert!(dep.wait_exit(T).success());
    robot.signal(libc::SIGINT);
    assert!(robot.wait_exit(T).success(), "{}", robot.report());
    assert_clean(&domain);
}

#[test]
fn a_robot_side_of_another_interface_version_is_refused_naming_both() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = RunId::unique("deploy-version");
    // A Python robot side that speaks version 99.
    let py = format!(
        "import sys, time; sys.path.insert(0, {scripts:?})\nimport dribble_robot_io as r\nl = r.RobotLink({d:?}, 't1', 'old')\np = l.publisher(r.RobotState)\nt0 = time.time()\nwhile time.time() - t0 < 6:\n    s = r.RobotState(); s.n_joints = 14; p.send(s, version=99); time.sleep(0.02)\np = None\nl.close()\n",
        scripts = repo().join("scripts").display().to_string(),
        d = domain.as_str()
    );
    let mut robot = Proc::spawn({
        let mut c = Command::new(repo().join(".venv/bin/python"));
        c.arg("-c").arg(py);
        c
    });
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy"), &["--wait-s", "3"]);
    let status = dep.wait_exit(T);
    assert!(!status.success(), "deploy accepted a robot of another version");
    let err = dep.stderr_text();
    assert!(err.contains("version 99") && err.contains("version 1"), "{err}");
    assert!(robot.wait_exit(T).success(), "{}", robot.report());
    assert_clean(&domain);
}

#[test]
fn a_checkpoint_whose_sizes_do_not_fit_is_refused_naming_both() {
    let dir = tempfile::tempdir().expect("tempdir");
    // The stand actor (48 observations) under the dribble task's config (86).
    let run = dir.path().join("run");
    std::fs::create_dir_all(run.join("checkpoints")).expect("mkdir");
    std::fs::copy(repo().join(STAND).join("checkpoints/best.safetensors"), run.join("checkpoints/best.safetensors")).expect("copy");
    std::fs::copy(repo().join("models/dribble-stage1/config.toml"), run.join("config.toml")).expect("copy");
    let domain = RunId::unique("deploy-sizes");
    let mut dep = deploy(&domain, &run.display().to_string(), &dir.path().join("deploy"), &[]);
    assert!(!dep.wait_exit(T).success());
    let err = dep.stderr_text();
    assert!(err.contains("takes 48 observations") && err.contains("builds 86"), "{err}");
}

#[test]
fn bad_flags_are_refused_naming_the_flag_the_value_and_the_range() {
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = RunId::unique("deploy-flags");
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy"), &["--ramp-s=-1"]);
    assert!(!dep.wait_exit(T).success());
    let err = dep.stderr_text();
    assert!(err.contains("--ramp-s = -1") && err.contains("0 to 60"), "{err}");
    // --symmetric plays a dribbling policy mirrored: the stand policy's actor is refused by width.
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy-sym"), &["--symmetric"]);
    assert!(!dep.wait_exit(T).success());
    let err = dep.stderr_text();
    assert!(err.contains("--symmetric") && err.contains("the actor has 48"), "{err}");
    let mut robot = robot_side(Side::Rapier, &domain, &dir.path().join("robot"), &["--dropout", "2"]);
    assert!(!robot.wait_exit(T).success());
    let err = robot.stderr_text();
    assert!(err.contains("--dropout = 2") && err.contains("0 to 1"), "{err}");
    let mut robot = robot_side(Side::Mujoco, &domain, &dir.path().join("robot2"), &["--fov-scale", "9"]);
    assert!(!robot.wait_exit(T).success());
    assert!(robot.stderr_text().contains("fov_scale = 9.0 is not allowed"), "{}", robot.stderr_text());
    let operator = |extra: &[&str]| {
        let mut c = Command::new(bin("operator"));
        c.arg("--domain").arg(domain.as_str()).arg("--gamepad").args(extra);
        Proc::spawn(c)
    };
    let mut op = operator(&["--max-speed", "5"]);
    assert_eq!(op.wait_exit(T).code(), Some(2), "{}", op.report());
    assert!(op.stderr_text().contains("--max-speed = 5 is not allowed: 0 to 3 m/s"), "{}", op.stderr_text());
    // Without a pad (CI has none) `--gamepad` says so and exits 2; with one it runs (stopped here).
    let mut op = operator(&[]);
    let deadline = std::time::Instant::now() + T;
    while std::time::Instant::now() < deadline && !op.stderr_text().contains("operator: gamepad ") && !op.stderr_text().contains("error:") {
        std::thread::sleep(Duration::from_millis(50));
    }
    if op.stderr_text().contains("operator: gamepad ") {
        eprintln!("a gamepad is connected here: the no-pad refusal is not exercised");
        op.signal(libc::SIGINT);
        assert!(op.wait_exit(T).success(), "{}", op.report());
    } else {
        assert_eq!(op.wait_exit(T).code(), Some(2), "{}", op.report());
        let err = op.stderr_text();
        assert!(err.contains("operator --gamepad: no gamepad"), "{err}");
    }
    assert_clean(&domain);
}

/// The MuJoCo ball (`scripts/mujoco_ball.py`, what `robot_mujoco.py` puts beside the robot)
/// against the pitch standard's ball-roll test and the analytic rolling shell, as
/// `sim-worker/src/ball.rs` holds rapier's: the judge in MuJoCo meets the ball the policy
/// trained on (`assets/ball.toml`, generated from the Rust constants).
#[test]
fn the_mujoco_ball_passes_the_pitch_standard_s_ball_roll_test() {
    let unit = Command::new(repo().join(".venv/bin/python"))
        .current_dir(repo())
        .args(["-m", "unittest", "scripts/test_mujoco_ball.py", "-v"])
        .output()
        .expect("python");
    assert!(unit.status.success(), "{}", String::from_utf8_lossy(&unit.stderr));
}

/// The bridge to the T1's SDK (`scripts/t1_sdk_bridge.py`) without a robot: its own tests (the
/// joint mapping against our MJCF and the SDK's enumeration, units, signs, each message through
/// the conversions, a dry run over the robot interface), then `deploy` driving a `--dry-run`
/// bridge: deploy's policy targets come out as the SDK's SERIAL LowCmd with the robot config's
/// gains, and when deploy stops the bridge damps.
#[test]
fn the_t1_sdk_bridge_maps_joints_and_messages_and_deploy_drives_its_dry_run() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let unit = Command::new(repo().join(".venv/bin/python"))
        .current_dir(repo())
        .args(["-m", "unittest", "scripts/test_t1_sdk_bridge.py", "-v"])
        .output()
        .expect("python");
    assert!(unit.status.success(), "{}", String::from_utf8_lossy(&unit.stderr));

    let dir = tempfile::tempdir().expect("tempdir");
    let domain = RunId::unique("t1-bridge");
    let mut bridge = Proc::spawn({
        let mut c = Command::new(repo().join(".venv/bin/python"));
        c.current_dir(repo()).arg("scripts/t1_sdk_bridge.py").args(["--dry-run", "--domain", domain.as_str()]);
        c
    });
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy"), &["--ramp-s", "0.5", "--seconds", "3"]);
    assert!(dep.wait_exit(T).success(), "{}", dep.report());
    let cycles = csv(&dir.path().join("deploy/cycles.csv"));
    assert!(cycles.iter().any(|r| r["mode"] == "policy"), "deploy's policy took over on the bridge's state");
    // Deploy has stopped: the bridge damps within its 100 ms timeout; then stop it.
    let deadline = std::time::Instant::now() + T;
    let damped_after_targets = |err: &str| {
        err.lines().any(|l| {
            l.split_once("no joint targets for 100 ms after ")
                .and_then(|(_, r)| r.split(' ').next()?.parse::<u64>().ok())
                .is_some_and(|n| n > 0)
        })
    };
    while !damped_after_targets(&bridge.stderr_text()) {
        assert!(std::time::Instant::now() < deadline, "the bridge did not damp after deploy stopped\n{}", bridge.report());
        std::thread::sleep(Duration::from_millis(50));
    }
    bridge.signal(libc::SIGINT);
    assert!(bridge.wait_exit(T).success(), "{}", bridge.report());
    assert!(bridge.stderr_text().contains("stopped (SIGINT/SIGTERM), damped"), "{}", bridge.stderr_text());
    let out = bridge.seen.join("\n");
    let policy_cmds = out.lines().filter(|l| l.starts_with("LowCmd SERIAL 23 motors") && l.contains(",kp=200,kd=5 ")).count();
    assert!(policy_cmds > 10, "{policy_cmds} LowCmds with the legs' gains:\n{}", &out[..out.len().min(3000)]);
    assert!(out.lines().last().is_some_and(|l| l.contains("kp=0,") && !l.contains("kp=200")), "the last LowCmd damps");
    assert_clean(&domain);
}

/// The operator's policy/damping switch (`BUTTON_DAMP`, the gamepad's Y): damping while it is
/// set, then a ramp back to the default pose and the policy again.
#[test]
fn the_operators_damping_switch_damps_then_ramps_back_to_the_policy() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = RunId::unique("deploy-damp");
    let script = dir.path().join("commands.csv");
    std::fs::write(&script, "t_s,vx,vy,buttons\n0,0,0,0\n1,0,0,2\n2.5,0,0,0\n").expect("script");
    let mut robot = robot_side(Side::Rapier, &domain, &dir.path().join("robot"), &[]);
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy"), &["--ramp-s", "0.5", "--seconds", "14"]);
    // The operator starts once the policy has taken over, so a slow start cannot reorder the modes.
    wait_for_policy(&dir.path().join("deploy/cycles.csv"), 600);
    let mut op = Proc::spawn({
        let mut c = Command::new(bin("operator"));
        c.arg("--domain").arg(domain.as_str()).arg("--script").arg(&script).args(["--linger-s", "30"]);
        c
    });
    assert!(dep.wait_exit(T).success(), "{}", dep.report());
    op.signal(libc::SIGINT);
    assert!(op.wait_exit(T).success(), "{}", op.report());
    robot.signal(libc::SIGINT);
    assert!(robot.wait_exit(T).success(), "{}", robot.report());
    // The modes in order, runs of equal modes collapsed (the last cycles are the exit's damping).
    let cycles = csv(&dir.path().join("deploy/cycles.csv"));
    let mut runs: Vec<String> = Vec::new();
    for r in &cycles {
        if runs.last() != Some(&r["mode"]) {
            runs.push(r["mode"].clone());
        }
    }
    let seq = runs.join(" ");
    assert!(seq.contains("policy damping ramp policy"), "modes: {seq}");
    let s = summary(&dir.path().join("deploy/summary.toml"));
    assert_eq!(num(&s, "operator_damping"), 1.0, "{s:?}");
    assert_clean(&domain);
}

/// The MuJoCo robot side as the operator of the paper's §IV-B tasks: it steers the shipped
/// dribbling policy's ball toward the first target (or past the post), ends the trial by its
/// rule and E-stops deploy; `dribble-eval --target-tracks` judges the recording by the rapier
/// protocols' rules and agrees with how the trial ended. Nothing here asserts that the policy
/// succeeds: under load the wall-clock robot side may run late and a trial may fail; the check
/// is that the operator, the E-stop and the judge tell one story.
#[test]
fn the_mujoco_side_plays_the_target_and_obstacle_operators_and_dribble_eval_judges_them() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let policy = "models/dribble-stage2-pitch-long";
    let mut trials = Vec::new();
    for (name, case, flags) in
        [("target0", "task = \"target\"\ntarget = 0\n", ["--target", "4.5,0"]), ("obstacle", "task = \"obstacle\"\n", ["--obstacle", "1"])]
    {
        let domain = RunId::unique("deploy-target");
        let out = dir.path().join(name);
        let mut robot = robot_side(
            Side::Mujoco,
            &domain,
            &out.join("robot"),
            &["--ball", "0.5,0", "--seconds", "60", "--trial-s", "20", flags[0], flags[1]],
        );
        let mut dep = deploy(&domain, policy, &out.join("deploy"), &["--seconds", "50"]);
        let line = dep.wait_line("deploy: ", Duration::from_secs(120));
        assert!(line.contains("exit: E-stop"), "the robot side ended the trial with the E-stop: {line}\n{}", robot.report());
        assert!(dep.wait_exit(T).success(), "{}", dep.report());
        let rline = robot.wait_line("robot-mujoco: ", T);
        assert!(robot.wait_exit(T).success(), "{rline}");
        std::fs::write(out.join("case.toml"), case).expect("case.toml");
        let s = summary(&out.join("robot/summary.toml"));
        trials.push((out, s));
        assert_clean(&domain);
    }
    let report = dir.path().join("report");
    let r = Command::new(bin("dribble-eval"))
        .current_dir(repo())
        .args(["--checkpoint", policy, "--target-tracks"])
        .args(trials.iter().map(|(d, _)| d))
        .arg("--out")
        .arg(&report)
        .output()
        .expect("dribble-eval");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for ((d, s), file) in trials.iter().zip(["target.csv", "obstacle.csv"]) {
        let rows = csv(&report.join(file));
        assert_eq!(rows.len(), 1, "{file}: one trial");
        let (exit, outcome) = (&s["exit"], &rows[0]["outcome"]);
        // The robot side's reason and the judge's outcome: the same trial seen twice.
        let reached_at = exit.strip_prefix("the ball reached the target at ").and_then(|t| t.trim_end_matches(" s").parse::<f64>().ok());
        let agree = match exit.as_str() {
            // The obstacle trial ends there: a success at that time.
            _ if reached_at.is_some() && file == "obstacle.csv" => {
                outcome == "success" && (f(&rows[0], "time_s") - reached_at.unwrap_or(0.0)).abs() < 0.1
            }
            // The target trial ends 2 s later: a success at that time, or the ball rolled out of the 1 m again.
            _ if reached_at.is_some() => {
                let (x, y) = (f(&rows[0], "final_ball_x"), f(&rows[0], "final_ball_y"));
                if outcome == "success" {
                    (f(&rows[0], "time_s") - reached_at.unwrap_or(0.0)).abs() < 0.1
                } else {
                    (x - 4.5).hypot(y) >= 1.0
                }
            }
            e if e.contains("left the field") => outcome == "left_field" || outcome == "missed_and_left",
            e if e.contains("touched the post") => num(s, "collided") == 1.0 && rows[0]["collided"] == "1",
            e if e.contains("--trial-s") => outcome != "success",
            _ => false,
        };
        assert!(agree, "{}: the robot side says {exit:?}, dribble-eval {:?}", d.display(), rows[0]);
        assert!(
            csv(&d.join("robot/robot.csv")).iter().filter(|r| r["mode"] == "2").count() > 50,
            "the trial under the policy was recorded"
        );
    }
    assert!(report.join("target-tracks.png").exists() && report.join("obstacle-tracks.png").exists());
}

/// The MuJoCo robot side as the turn test's operator with a start wait (`--turn-start-wait`,
/// what `scripts/turn_test_mujoco.sh --start-wait` draws per roll-out): deploy sees a zero
/// command for the wait after the policy takes over and the turn test's command after it, the
/// robot side's summary records the wait, and `dribble-eval --turn-tracks` carries it into
/// turn.csv's `start_wait_s`. The robot side runs in wall-clock time and may run late under
/// load, which lengthens the wait seen by deploy, never shortens it: only the lower bound is
/// asserted, and nothing about the turn itself.
#[test]
fn the_mujoco_side_s_turn_operator_waits_at_zero_before_the_command_and_the_judge_records_it() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let policy = "models/dribble-stage2-pitch-long";
    let domain = RunId::unique("deploy-turn");
    let out = dir.path().join("turn90-1");
    let mut robot = robot_side(
        Side::Mujoco,
        &domain,
        &out.join("robot"),
        &["--ball", "0.5,0", "--seconds", "25", "--turn", "90", "--turn-start-wait", "1.0"],
    );
    let mut dep = deploy(&domain, policy, &out.join("deploy"), &["--seconds", "40"]);
    let rline = robot.wait_line("robot-mujoco: ", Duration::from_secs(120));
    assert!(robot.wait_exit(T).success(), "{rline}");
    assert!(dep.wait_exit(T).success(), "{}", dep.report());
    assert_eq!(num(&summary(&out.join("robot/summary.toml")), "turn_start_wait_s"), 1.0);
    // deploy's cycles under the policy: zero first, then the command (+x, or turned +y).
    let policy_rows: Vec<(f64, f64)> = csv(&out.join("deploy/cycles.csv"))
        .iter()
        .filter(|r| r["mode"] == "policy")
        .map(|r| (f(r, "t_s"), f(r, "cmd_vx").hypot(f(r, "cmd_vy"))))
        .collect();
    let t0 = policy_rows.first().expect("cycles under the policy").0;
    let first_command = policy_rows.iter().find(|(_, s)| *s > 0.5).expect("the turn test's command after the wait");
    assert!(first_command.0 - t0 >= 0.9, "the command came {:.2} s after the takeover; the wait is 1 s", first_command.0 - t0);
    assert!(policy_rows.iter().take_while(|(t, _)| *t < first_command.0).all(|(_, s)| *s == 0.0), "zero until the command");
    // dribble-eval judges the recording with the wait `case.toml` gives it.
    let report = dir.path().join("report");
    let judge = |wait: &str| {
        std::fs::write(out.join("case.toml"), format!("turn_deg = 90.0\nspeed = 1.0\nstart_wait_s = {wait}\n")).expect("case.toml");
        Command::new(bin("dribble-eval"))
            .current_dir(repo())
            .args(["--checkpoint", policy, "--turn-tracks"])
            .arg(&out)
            .arg("--out")
            .arg(&report)
            .output()
            .expect("dribble-eval")
    };
    let r = judge("1.0");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let rows = csv(&report.join("turn.csv"));
    assert_eq!(rows.len(), 1, "one roll-out: {rows:?}");
    assert_eq!(f(&rows[0], "start_wait_s"), 1.0, "{rows:?}");
    // A wait out of range in case.toml is refused by name.
    let r = judge("9.0");
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success() && err.contains("start_wait_s = 9") && err.contains("0 to 5 s"), "{err}");
    assert_clean(&domain);
}

/// The robot path under faults (issue 47): `robot-rapier` behind `robot-faults`, every fault
/// kind at 1 % of the state and ball messages each (drop, delay up to 100 ms, duplicate,
/// reorder, NaN, ±inf, out-of-range values, wrong version, size, joint count and stamp) and a
/// 1 s state outage every 5–15 s, for 66 s, deploy driving the stand policy. The relay checks
/// every joint target deploy sends: none non-finite, outside the joint limits or for another
/// joint count. Deploy damps in every outage and the policy drives again after each. Every
/// value and header fault injected is counted by deploy by its kind, never more: a count short
/// of the injected one only by messages the transport lost, which deploy counts as missed.
/// A false refusal of a healthy state (a bound too tight) would count more than was injected.
#[test]
fn deploy_stays_safe_and_counts_every_fault_a_robot_side_sends() {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let dir = tempfile::tempdir().expect("tempdir");
    let domain = RunId::unique("deploy-faults");
    let long = Duration::from_secs(240);
    let mut robot = robot_side(
        Side::Rapier,
        &domain,
        &dir.path().join("robot"),
        &["--robot", "t1-raw", "--seconds", "80", "--ball", "2,0", "--wait-targets-ms", "20"],
    );
    let mut relay = Proc::spawn({
        let mut c = Command::new(bin("robot-faults"));
        c.current_dir(repo()).arg("--domain").arg(domain.as_str()).arg("--out").arg(dir.path().join("faults"));
        c.args(["--inner", "t1-raw", "--robot", "t1", "--all", "0.01", "--outage-every-s", "10", "--outage-s", "1"]);
        c.args(["--seconds", "66", "--seed", "7"]);
        c
    });
    // Deploy outlives the relay (its last faults are all read); after the relay it damps.
    let mut dep = deploy(&domain, STAND, &dir.path().join("deploy"), &["--seconds", "72", "--ramp-s", "0.5", "--wait-s", "60"]);
    let rl = relay.wait_line("robot-faults: ", long);
    assert!(relay.wait_exit(long).success(), "{rl}\n{}", relay.report());
    let line = dep.wait_line("deploy: ", long);
    assert!(dep.wait_exit(long).success(), "deploy failed: {line}\n{}", dep.report());
    assert!(line.contains("--seconds 72 reached"), "{line}");
    robot.signal(libc::SIGINT);
    assert!(robot.wait_exit(T).success(), "{}", robot.report());

    let fs = summary(&dir.path().join("faults/summary.toml"));
    let ds = summary(&dir.path().join("deploy/summary.toml"));
    let (fv, dv) = (|k: &str| num(&fs, k) as u64, |k: &str| num(&ds, k) as u64);
    assert!(fs["exit"].contains("--seconds 66 reached"), "{fs:?}");
    // Safe: every target deploy sent, checked by another process.
    assert!(fv("targets") > 500, "deploy sent only {} targets: {fs:?}", fv("targets"));
    for k in ["targets_unsafe_non_finite", "targets_unsafe_out_of_limits", "targets_unsafe_joints"] {
        assert_eq!(fv(k), 0, "{k}: {fs:?}");
    }
    assert_eq!(dv("targets_non_finite"), 0, "the last-word guard had to replace a NaN target: {ds:?}");
    // Every kind injected, into both message kinds.
    let kinds = ["drop", "delay", "duplicate", "reorder", "nan", "inf", "out_of_range", "version", "size", "joints", "stamp"];
    for k in kinds {
        assert!(fv(&format!("state_{k}")) > 0, "no state_{k} injected: {fs:?}");
        if k != "joints" {
            assert!(fv(&format!("ball_{k}")) > 0, "no ball_{k} injected: {fs:?}");
        }
    }
    // Damped in every outage, back to the policy after each.
    let outages = fv("outages");
    assert!(outages >= 3, "only {outages} outages in 66 s at one per 5–15 s: {fs:?}");
    assert_eq!((fv("outages_damped"), fv("outages_back_to_policy")), (outages, outages), "{fs:?}");
    assert!(dv("stale_damping") >= outages && dv("recoveries") >= outages, "{ds:?}");
    // The counts match what was injected, by kind.
    let account = |what: &str, pairs: &[(u64, u64)], missed: u64| {
        for (k, &(counted, injected)) in pairs.iter().enumerate() {
            assert!(
                counted <= injected,
                "{what} #{k}: deploy counted {counted}, {injected} injected: a healthy message refused?\n{ds:?}\n{fs:?}"
            );
        }
        let short: u64 = pairs.iter().map(|(c, i)| i - c).sum();
        assert!(short <= missed, "{what}: {short} injected faults neither counted nor among the {missed} missed\n{ds:?}\n{fs:?}");
    };
    account(
        "state",
        &[
            (dv("state_refused"), fv("state_version") + fv("state_size")),
            (dv("state_non_finite"), fv("state_nan") + fv("state_inf")),
            (dv("state_out_of_range"), fv("state_out_of_range")),
            (dv("state_joints"), fv("state_joints")),
            (dv("state_stamp"), fv("state_stamp")),
        ],
        dv("state_missed"),
    );
    account(
        "ball",
        &[
            (dv("detections_refused"), fv("ball_version") + fv("ball_size")),
            (dv("detections_non_finite"), fv("ball_nan") + fv("ball_inf")),
            (dv("detections_out_of_range"), fv("ball_out_of_range")),
            (dv("detections_stamp"), fv("ball_stamp")),
        ],
        dv("detections_missed"),
    );
    println!("fault campaign: relay {fs:?}\ndeploy {ds:?}");
    drop((dep, relay, robot));
    assert_clean(&domain);
}
