//! Closed pipes (issue 47): every binary that prints survives readers that went away — the
//! `| head -1` that read its line and left, a terminal closed under it. Each command runs
//! twice: once with its output read to the end (the exit code it should have, and output it
//! had to lose), once with stdout and stderr pipes whose read ends were closed before it
//! started, so that every write fails with EPIPE. The exit codes must match: a `println!` on a
//! closed pipe panics (101), which is what each of these binaries did before they printed
//! through `dribble_core::say!` / `note!` (checked 2026-12-25 against the binaries of commit
//! 5c1d396: 9 of the 12 commands below exited 101).
//!
//! `sim-worker` and `learner` print only into the run's log files (the broker gives them
//! their stdout); the broker's own stop line after its reader went away is checked by
//! `tests/tests/stops.rs` (the README's main job under Ctrl-C).

use std::path::PathBuf;
use std::process::{Command, Stdio};

fn bin(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_transport-peer")).with_file_name(name)
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Runs `name args` with its output read, then with both readers gone, and requires the same
/// exit code both times (and `code` the first time).
fn survives_closed_pipes(name: &str, args: &[&str], code: i32) {
    let command = || {
        let mut c = Command::new(bin(name));
        c.args(args).current_dir(root()).stdin(Stdio::null()).env_remove("RUST_BACKTRACE").env_remove("RUST_LIB_BACKTRACE");
        c
    };
    let read = command().output().expect("spawn");
    let shown = format!("{}{}", String::from_utf8_lossy(&read.stdout), String::from_utf8_lossy(&read.stderr));
    assert_eq!(read.status.code(), Some(code), "{name} {args:?} with its output read: {}\n{shown}", read.status);
    assert!(!shown.trim().is_empty(), "{name} {args:?} printed nothing, so a closed pipe would prove nothing");
    let (out_reader, out_writer) = std::io::pipe().expect("pipe");
    let (err_reader, err_writer) = std::io::pipe().expect("pipe");
    drop((out_reader, err_reader));
    let gone = command().stdout(out_writer).stderr(err_writer).status().expect("spawn");
    assert_eq!(
        gone.code(),
        Some(code),
        "{name} {args:?} with its readers gone: {gone} (101 is a panic on a write; with them read it printed:\n{shown})"
    );
}

fn scratch(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new().prefix(&format!("dribble-pipes-{tag}-")).tempdir().expect("tempdir")
}

#[test]
fn dribble_eval_survives_closed_pipes() {
    let out = scratch("eval");
    let out = out.path().to_str().expect("utf-8");
    survives_closed_pipes("dribble-eval", &["--checkpoint", "models/dribble-stage1", "--episodes", "1", "--out", out], 0);
    survives_closed_pipes("dribble-eval", &["--checkpoint", "/nonexistent"], 1);
}

#[test]
fn render_episode_and_step_study_survive_closed_pipes() {
    let out = scratch("render");
    let dir = out.path().to_str().expect("utf-8");
    survives_closed_pipes("render-episode", &["--run", "models/t1-stand", "--seconds", "0.2", "--out", dir], 0);
    survives_closed_pipes(
        "step-study",
        &["--policy", "models/t1-stand", "--dt", "0.005", "--episodes", "1", "--pushes", "0", "--out", dir],
        0,
    );
}

#[test]
fn the_benchmarks_survive_closed_pipes() {
    survives_closed_pipes("sim-bench", &["--seconds", "0.2", "--iterations", "1"], 0);
    survives_closed_pipes("ppo-bench", &["--envs", "64", "--steps", "4", "--repeats", "1", "--threads", "1"], 0);
    survives_closed_pipes("robot-io-bench", &["--cycles", "10"], 0);
}

#[test]
fn deploy_operator_and_the_rapier_robot_side_survive_closed_pipes() {
    survives_closed_pipes("deploy", &["--checkpoint", "/nonexistent"], 1);
    survives_closed_pipes("operator", &["--script", "/nonexistent.csv"], 1);
    let domain = format!("pipes{}", std::process::id());
    survives_closed_pipes("robot-rapier", &["--seconds", "0.3", "--domain", &domain], 0);
}

#[test]
fn the_broker_survives_closed_pipes() {
    survives_closed_pipes("broker", &["train", "--config", "/nonexistent.toml"], 2);
    survives_closed_pipes("broker", &["clean"], 0);
}
