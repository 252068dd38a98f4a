//! The shipped stand policy run by `step-study` in rapier and by `scripts/sim2sim_mujoco.py` in
//! MuJoCo over the same episodes: both sides build the observation from the task table, map
//! actions the same way and apply the same pushes, so on the nominal robot the two engines
//! must agree (a wrong term, scale or order on either side makes the policy fall or drift).

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn the_stand_policy_behaves_alike_in_rapier_and_in_mujoco_on_the_nominal_robot() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = Command::new(env!("CARGO_BIN_EXE_step-study"))
        .current_dir(repo())
        .args(["--policy", "models/t1-stand", "--episodes", "3", "--no-randomization", "--dt", "0.002", "--out"])
        .arg(dir.path())
        .output()
        .expect("run step-study");
    assert!(out.status.success(), "step-study: {}", String::from_utf8_lossy(&out.stderr));
    let python = repo().join(".venv/bin/python");
    let out = Command::new(&python)
        .current_dir(repo())
        .args(["scripts/sim2sim_mujoco.py", "--run", "models/t1-stand", "--episodes"])
        .arg(dir.path().join("episodes.toml"))
        .arg("--reference")
        .arg(dir.path().join("traj-t1-stand-dt2.csv"))
        .output()
        .unwrap_or_else(|e| panic!("run {} (scripts/setup.sh installs mujoco into the venv): {e}", python.display()));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "sim2sim: {text}\n{}", String::from_utf8_lossy(&out.stderr));
    // | policy | engine | rapier fall rate | fall rate | episode s | contact changes | steps/core-s | height RMS cm | joint RMS deg | contacts agree |
    let row = text.lines().last().expect("a table row");
    let cells: Vec<f64> = row.split('|').skip(3).filter_map(|c| c.trim().parse().ok()).collect();
    assert_eq!(cells.len(), 8, "{row}");
    let (rapier_falls, falls, seconds, height_cm, joint_deg) = (cells[0], cells[1], cells[2], cells[5], cells[6]);
    assert_eq!((rapier_falls, falls), (0.0, 0.0), "nobody falls on the nominal robot: {row}");
    assert!((seconds - 10.0).abs() < 1e-9, "{row}");
    assert!(height_cm < 3.0 && joint_deg < 10.0, "the engines agree within 3 cm of trunk height and 10° of joints: {row}");
}
