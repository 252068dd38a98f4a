//! Multi-process tests of the training pipeline: the real broker, learner and worker binaries on
//! a small Pendulum config, each test in its own temp dir (its own runs and run id).
//!
//! The broker, learner and sim-worker binaries belong to other packages, so cargo does not
//! rebuild them for this test target: run `scripts/test.sh` (it builds every binary first) or
//! `cargo build --release --workspace --bins` before `cargo test -p dribble-tests`, or these
//! tests run yesterday's binaries.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use dribble_core::RunId;
use dribble_tests::{fields, Proc};

const T: Duration = Duration::from_secs(120);

fn broker_bin() -> PathBuf {
    // The broker, learner and sim-worker binaries sit side by side in the target directory.
    let here = PathBuf::from(env!("CARGO_BIN_EXE_transport-peer"));
    here.with_file_name("broker")
}

const SMALL: &str = r#"
[run]
name = "t"
workers = 2
max_iterations = 12
checkpoint_every = 3
keep_checkpoints = 2
learner_threads = 1

[env]
envs_per_worker = 4
horizon = 32

[ppo]
gamma = 0.9
epochs = 2
minibatches = 2

[model]
actor_hidden = [16, 16]
critic_hidden = [16, 16]
"#;

struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new(config: &str) -> Self {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::write(dir.path().join("config.toml"), config).expect("write config");
        Self { dir }
    }

    fn broker(&self, extra: &[&str]) -> Proc {
        let mut cmd = Command::new(broker_bin());
        cmd.current_dir(self.dir.path()).arg("train").arg("--config").arg("config.toml").args(extra);
        Proc::spawn(cmd)
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

/// A run of `config` trained to its end (it must exit 0): its fixture, run directory and id.
fn finished_run(config: &str) -> (Fixture, PathBuf, RunId) {
    let fx = Fixture::new(config);
    let mut b = fx.broker(&["--runs-dir", "runs"]);
    let (run_dir, run_id) = run_of(&mut b, fx.path());
    b.wait_line("event=done", T);
    assert!(b.wait_exit(T).success(), "{}", b.report());
    (fx, run_dir, run_id)
}

/// The run directory and the run id the broker announced.
fn run_of(p: &mut Proc, base: &Path) -> (PathBuf, RunId) {
    let line = p.wait_line("event=run_dir", T);
    let f = fields(&line);
    (base.join(&f["path"]), RunId::new(&f["run_id"]).expect("run id"))
}

fn pid_of(p: &mut Proc, child: &str) -> i32 {
    let line = p.wait_line(&format!("event=spawned child={child} "), T);
    fields(&line)["pid"].parse().expect("pid")
}

fn metrics_rows(run_dir: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(run_dir.join("metrics.csv")).unwrap_or_default();
    text.lines().skip(1).map(|l| l.split(',').map(|c| c.parse().unwrap_or(f64::NAN)).collect()).collect()
}

fn column(run_dir: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(run_dir.join("metrics.csv")).expect("metrics.csv");
    let header: Vec<&str> = text.lines().next().expect("header").split(',').collect();
    let i = header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    metrics_rows(run_dir).iter().map(|r| r[i]).collect()
}

/// Every row's `rewards/<term>` columns add up to its `charts/step_reward` (the chunks carry the
/// terms and the reward separately, so a term lost on the way, or one the env leaves out of
/// its reward, breaks the sum); returns the term names.
fn assert_terms_add_up(run_dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(run_dir.join("metrics.csv")).expect("metrics.csv");
    let header: Vec<String> = text.lines().next().expect("header").split(',').map(str::to_owned).collect();
    let terms: Vec<String> = header.iter().filter(|h| h.starts_with("rewards/")).cloned().collect();
    assert!(!terms.is_empty(), "no reward terms in {header:?}");
    let total = column(run_dir, "charts/step_reward");
    let sums: Vec<f64> = (0..total.len()).map(|r| terms.iter().map(|t| column(run_dir, t)[r]).sum()).collect();
    for (s, t) in sums.iter().zip(&total) {
        assert!(t.is_finite() && (s - t).abs() <= 1e-4 * t.abs().max(1.0), "the terms add up to {sums:?}, the reward is {total:?}");
    }
    terms
}

/// The tails of a run's logs, for failure messages.
fn logs_of(run_dir: &Path) -> String {
    let mut out = String::new();
    for name in ["learner.log", "learner.out", "worker-0.log", "worker-1.log"] {
        let text = std::fs::read_to_string(run_dir.join("logs").join(name)).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(15)..].join("\n");
        out.push_str(&format!("--- {name}\n{tail}\n"));
    }
    out
}

fn wait_for(what: &str, run_dir: &Path, timeout: Duration, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !cond() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}\n{}", logs_of(run_dir));
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn kill9(pid: i32) {
    // SAFETY: kill(2) on a pid the broker reported as its live child.
    unsafe {
        libc::kill(pid, libc::SIGKILL);
    }
}

#[test]
fn a_short_run_trains_checkpoints_and_resumes_where_it_stopped() {
    let fx = Fixture::new(SMALL);
    let mut b = fx.broker(&["--runs-dir", "runs"]);
    let (run_dir, run_id) = run_of(&mut b, fx.path());
    b.wait_line("event=done", T);
    assert!(b.wait_exit(T).success(), "{}", b.report());

    let versions = column(&run_dir, "charts/policy_version");
    assert_eq!(versions.len(), 12, "one metrics row per iteration");
    assert!(versions.windows(2).all(|w| w[1] == w[0] + 1.0), "policy version advances: {versions:?}");
    assert_eq!(column(&run_dir, "charts/refused_chunks").last(), Some(&0.0));
    let ckpts: Vec<String> = std::fs::read_dir(run_dir.join("checkpoints"))
        .expect("checkpoints dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert!(ckpts.iter().any(|c| c == "ckpt-00000012.safetensors"), "{ckpts:?}");
    assert!(ckpts.iter().filter(|c| c.ends_with(".msgpack") && c.starts_with("ckpt-")).count() <= 2, "keeps the last 2: {ckpts:?}");
    assert!(std::fs::read_dir(run_dir.join("tensorboard")).expect("tb dir").count() >= 1);
    assert!(run_id.leftover_files().is_empty());
    // Pendulum's reward terms are its negated cost parts: each one below 0 (a random policy
    // swings and pushes), and together the reward.
    for term in ["angle", "velocity", "torque"] {
        let v = column(&run_dir, &format!("rewards/{term}"));
        assert!(v.len() == 12 && v.iter().all(|x| *x < 0.0), "{term}: {v:?}");
    }
    assert_eq!(assert_terms_add_up(&run_dir).len(), 3);

    // Resume with a higher iteration limit: the count goes on from 12.
    let dir_arg = run_dir.to_string_lossy().into_owned();
    let mut b = fx.broker(&["--resume", &dir_arg, "--set", "run.max_iterations=15"]);
    b.wait_line("event=done", T);
    assert!(b.wait_exit(T).success(), "{}", b.report());
    let iters = column(&run_dir, "iteration");
    assert_eq!(iters[11..], [12.0, 13.0, 14.0, 15.0], "{iters:?}");

    // The stage switch: a new run from this run's networks, counting from 1, a new std.
    let mut b = fx.broker(&[
        "--runs-dir",
        "runs",
        "--name",
        "next",
        "--init",
        &dir_arg,
        "--set",
        "run.max_iterations=2",
        "--set",
        "run.init_std=0.5",
    ]);
    let (next_dir, _) = run_of(&mut b, fx.path());
    b.wait_line("event=done", T);
    assert!(b.wait_exit(T).success(), "{}", b.report());
    let out = std::fs::read_to_string(next_dir.join("logs/learner.out")).expect("learner.out");
    // A run directory gives its `best` checkpoint (else the newest), as for playing it.
    assert!(out.contains("initialised from=") && out.contains("checkpoints/best.safetensors") && out.contains("std=0.5"), "{out}");
    assert_eq!(column(&next_dir, "iteration"), [1.0, 2.0]);
    let std = column(&next_dir, "charts/action_std");
    assert!((std[0] - 0.5).abs() < 0.1, "the new std took: {std:?}");
    // Networks of other widths are refused, naming both.
    let mut b = fx.broker(&["--runs-dir", "runs", "--init", &dir_arg, "--set", "model.actor_hidden=[8]"]);
    let status = b.wait_exit(T);
    assert!(!status.success(), "a run with other widths accepted the networks");
    let err = b.stderr_text();
    assert!(err.contains("run.init_from") && err.contains("actor_hidden: [8]") && err.contains("actor_hidden: [16, 16]"), "{err}");
}

/// Learning, not just running: the README's Pendulum recipe (`configs/pendulum.toml`, seed 1)
/// for 100k env steps. The final policy's deterministic return over 20 episodes
/// (`dribble-eval`, the learning check's evaluation) is far above where the run started (the
/// first iterations' episodic return, about −1,100). The 200k-step check over five seeds is in
/// docs/RESULTS.md, "Pendulum learning check".
#[test]
fn the_pendulum_recipe_learns_its_return_clearly_improves() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let config = std::fs::read_to_string(root.join("configs/pendulum.toml")).expect("configs/pendulum.toml");
    let fx = Fixture::new(&config);
    let mut b = fx.broker(&["--runs-dir", "runs", "--seed", "1", "--set", "run.max_env_steps=100000"]);
    let (run_dir, run_id) = run_of(&mut b, fx.path());
    // 25 iterations of 10 epochs: half a minute alone, minutes beside the other tests on 2 cores
    // (a hang guard only).
    let long = Duration::from_secs(900);
    b.wait_line("event=done", long);
    assert!(b.wait_exit(long).success(), "{}", b.report());
    assert!(run_id.leftover_files().is_empty());
    let first = column(&run_dir, "charts/episodic_return")[..2].iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(first < -900.0, "the run started near a random policy's return: {first}");
    let eval = Command::new(broker_bin().with_file_name("dribble-eval"))
        .args(["--episodes", "20", "--seed", "12345", "--out"])
        .arg(fx.path().join("eval"))
        .arg("--run")
        .arg(&run_dir)
        .output()
        .expect("dribble-eval");
    let out = String::from_utf8_lossy(&eval.stdout);
    assert!(eval.status.success(), "{out}{}", String::from_utf8_lossy(&eval.stderr));
    let line = out.lines().find(|l| l.starts_with("event=pendulum_eval")).unwrap_or_else(|| panic!("no eval line: {out}"));
    let mean: f64 = fields(line)["mean_return"].parse().expect("mean_return");
    eprintln!("pendulum at 100k env steps: deterministic return {mean:.1}, first iterations {first:.1}");
    assert!(mean > -600.0, "the trained policy's deterministic return {mean} (started at {first})\n{}", logs_of(&run_dir));
}

/// The humanoid through the whole pipeline: the T1 stand task (rapier multibody, randomization,
/// pushes) in two worker processes, the learner training on its 48/56-wide observations.
#[test]
fn the_t1_task_trains_through_the_pipeline() {
    let config = r#"
[run]
name = "t1"
workers = 2
max_iterations = 3
learner_threads = 1

[env]
kind = "t1-stand"
envs_per_worker = 2
horizon = 40

[ppo]
epochs = 1
minibatches = 2
max_policy_lag = 0

[model]
actor_hidden = [16, 16]
critic_hidden = [16, 16]
"#;
    let (fx, run_dir, run_id) = finished_run(config);
    assert_eq!(column(&run_dir, "charts/policy_version"), [1.0, 2.0, 3.0]);
    assert_eq!(column(&run_dir, "env_steps").last(), Some(&(3.0 * 2.0 * 2.0 * 40.0)));
    // The T1's nominal gains fall within about 1.5 s (75 steps): episodes end and are reported.
    let episodes = column(&run_dir, "charts/episodes");
    let lengths = column(&run_dir, "charts/episodic_length");
    assert!(episodes.iter().sum::<f64>() >= 1.0, "episodes {episodes:?}");
    assert!(lengths.iter().any(|l| *l > 10.0 && *l <= 120.0), "lengths {lengths:?}");
    assert!(column(&run_dir, "losses/value_loss").iter().all(|v| v.is_finite()));
    // The reward terms come through the chunks: alive is 1 on every step, the penalties ≤ 0.
    assert_eq!(column(&run_dir, "rewards/alive"), [1.0, 1.0, 1.0]);
    // A falling robot is off upright and height, and every motion costs: all strictly below 0.
    for term in ["upright", "height", "joint_velocity", "action_rate", "torque"] {
        let v = column(&run_dir, &format!("rewards/{term}"));
        assert!(v.iter().all(|x| *x < 0.0 && x.is_finite()), "{term}: {v:?}");
    }
    assert_terms_add_up(&run_dir);
    assert!(run_id.leftover_files().is_empty());

    // The trained actor plays back from the run's checkpoint and is drawn.
    let out = fx.path().join("render");
    let render = broker_bin().with_file_name("render-episode");
    let r = Command::new(render)
        .args(["--seconds", "0.4", "--fps", "25", "--out"])
        .arg(&out)
        .arg("--run")
        .arg(&run_dir)
        .output()
        .expect("run render-episode");
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{text}{}", String::from_utf8_lossy(&r.stderr));
    assert!(text.contains("playing ") && text.contains("policy: "), "{text}");
    assert!(out.join("episode.gif").metadata().expect("gif").len() > 1000);
}

/// The dribbling task through the whole pipeline: two worker processes with the T1, the ball,
/// the virtual camera and the gait clock (rough and sloped ground in the mix), the learner on
/// its 86/130-wide observations; reward terms and episode metrics reach the metrics file, and
/// the trained actor plays back with the ball, camera cone and perception plot drawn.
/// A dribble run with short episodes (0.4 s, so every batch ends some) and a stage 2 that
/// spawns the ball within 1.5 m, sees it with the real field of view and weights the
/// ball-velocity rewards.
const STAGED: &str = r#"
[run]
name = "staged"
workers = 2
max_iterations = 5
checkpoint_every = 5
learner_threads = 1

[env]
kind = "dribble"
envs_per_worker = 3
horizon = 50

[env.dribble]
episode_s = 0.4

[env.dribble.terrain]
flat = 1.0
rough = 0.0
slope = 0.0

[env.dribble.rewards]
ball_velocity_projected = 0.0

[ppo]
epochs = 1
minibatches = 2
max_policy_lag = 0

[model]
actor_hidden = [16, 16]
critic_hidden = [16, 16]

[curriculum]
auto_switch = true
min_episode_fraction = 0.5
max_end_distance = 100.0
min_in_view_fraction = 0.0
sustain_iterations = 2

[curriculum.stage2]
stage = 2
episode_s = 0.4
ball_distance = [0.5, 1.5]
fov_scale = 1.0

[curriculum.stage2.terrain]
flat = 1.0
rough = 0.0
slope = 0.0

[curriculum.stage2.rewards]
ref_joint_pos = 0.0
ball_velocity_projected = 3.0
"#;

#[test]
fn the_automatic_switch_moves_a_run_to_stage_2_once_its_thresholds_held() {
    let fx = Fixture::new(STAGED);
    let mut b = fx.broker(&["--runs-dir", "runs"]);
    let (run_dir, run_id) = run_of(&mut b, fx.path());
    b.wait_line("event=done", T);
    assert!(b.wait_exit(T).success(), "{}", b.report());
    // Held after iterations 1 and 2 (every batch meets the thresholds): the weights of
    // iteration 2 carry stage 2, so the batches from iteration 3 on are collected in it.
    assert_eq!(column(&run_dir, "curriculum/stage"), [1.0, 1.0, 2.0, 2.0, 2.0], "{}", logs_of(&run_dir));
    assert_eq!(column(&run_dir, "curriculum/switch_held"), [1.0, 2.0, 2.0, 2.0, 2.0]);
    let start = column(&run_dir, "episode/ball_distance_start");
    assert!(start[..2].iter().all(|d| (9.0..=11.0).contains(d)), "stage 1 spawns ~10 m away: {start:?}");
    assert!(start[2..].iter().all(|d| (0.5..=1.5).contains(d)), "stage 2 within 1.5 m (the window restarts at the switch): {start:?}");
    let projected = column(&run_dir, "rewards/ball_velocity_projected");
    assert!(projected[..2].iter().all(|x| *x == 0.0) && projected[2..].iter().all(|x| *x > 0.0), "{projected:?}");
    let reference = column(&run_dir, "rewards/ref_joint_pos");
    assert!(reference[..2].iter().all(|x| *x > 0.0) && reference[2..].iter().all(|x| *x == 0.0), "{reference:?}");
    let logs = std::fs::read_to_string(run_dir.join("logs/learner.log")).unwrap_or_default()
        + &std::fs::read_to_string(run_dir.join("logs/learner.out")).unwrap_or_default();
    assert!(logs.contains("event=stage_switch from=1 to=2 iteration=2"), "{logs}");
    for w in ["worker-0", "worker-1"] {
        let text = std::fs::read_to_string(run_dir.join(format!("logs/{w}.log"))).unwrap_or_default()
            + &std::fs::read_to_string(run_dir.join(format!("logs/{w}.out"))).unwrap_or_default();
        assert!(text.contains("event=stage_switch") && text.contains("from=1 to=2 policy_version=2"), "{w}: {text}");
    }
    // The run directory's config holds stage 2's settings (a resume needs nothing else).
    let resolved = std::fs::read_to_string(run_dir.join("config.toml")).expect("config");
    assert!(resolved.contains("[curriculum.stage2]"), "{resolved}");
    assert!(run_id.leftover_files().is_empty());

    // The manual switch: a new run in stage 2 from the first iteration, from this run's networks.
    let dir_arg = run_dir.display().to_string();
    let mut m = fx.broker(&[
        "--runs-dir",
        "runs",
        "--stage",
        "2",
        "--init",
        &dir_arg,
        "--set",
        "run.max_iterations=2",
        "--set",
        "curriculum.auto_switch=false",
    ]);
    let (manual_dir, _) = run_of(&mut m, fx.path());
    m.wait_line("event=done", T);
    assert!(m.wait_exit(T).success(), "{}", m.report());
    assert_eq!(column(&manual_dir, "curriculum/stage"), [2.0, 2.0]);
    let start = column(&manual_dir, "episode/ball_distance_start");
    assert!(start.iter().all(|d| (0.5..=1.5).contains(d)), "{start:?}");
    assert!(column(&manual_dir, "rewards/ball_velocity_projected").iter().all(|x| *x > 0.0));
    // Stage 2 without its settings is refused by name.
    let plain = fx.path().join("plain.toml");
    std::fs::write(&plain, STAGED.split("[curriculum.stage2]").next().expect("head")).expect("write");
    let out = Command::new(broker_bin()).current_dir(fx.path()).args(["train", "--config", "plain.toml"]).output().expect("broker");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("curriculum.stage2") && err.contains("stage2_config"), "{err}");
}

#[test]
fn the_dribble_task_trains_through_the_pipeline() {
    let config = r#"
[run]
name = "dribble"
workers = 2
max_iterations = 3
learner_threads = 1

[env]
kind = "dribble"
envs_per_worker = 3
horizon = 50

[env.dribble.terrain]
flat = 1.0
rough = 1.0
slope = 1.0

[ppo]
epochs = 1
minibatches = 2
max_policy_lag = 0

[model]
actor_hidden = [16, 16]
critic_hidden = [16, 16]
"#;
    let (fx, run_dir, run_id) = finished_run(config);
    assert_eq!(column(&run_dir, "charts/policy_version"), [1.0, 2.0, 3.0]);
    assert_eq!(column(&run_dir, "env_steps").last(), Some(&(3.0 * 2.0 * 3.0 * 50.0)));
    assert!(column(&run_dir, "losses/value_loss").iter().all(|v| v.is_finite()));
    // Untrained, the T1 falls within 3 s: episodes end, far from the ball spawned ~10 m away.
    let ends = column(&run_dir, "episode/ball_distance_end");
    let last = *ends.last().expect("rows");
    assert!((8.0..=12.0).contains(&last), "robot–ball distance at episode end {ends:?}");
    assert_eq!(column(&run_dir, "episode/fell").last(), Some(&1.0));
    let in_view = *column(&run_dir, "episode/in_view_fraction").last().expect("rows");
    assert!((0.0..=1.0).contains(&in_view) && in_view > 0.3, "the doubled view sees the ball most of the time: {in_view}");
    // Reward terms: the camera ones positive, stage 2's ball-velocity term at weight 0.
    for term in ["ball_in_view", "ball_centered", "orientation", "contact_pattern"] {
        let v = column(&run_dir, &format!("rewards/{term}"));
        assert!(v.iter().all(|x| *x > 0.0), "{term}: {v:?}");
    }
    assert_eq!(column(&run_dir, "rewards/ball_velocity"), [0.0, 0.0, 0.0]);
    assert!(column(&run_dir, "rewards/action_rate").iter().all(|x| *x < 0.0));
    assert_terms_add_up(&run_dir);
    // The envs' counters reach metrics.csv: a fresh policy's actions (std e^−1 around ~0) pass
    // the ±1 clip in ~0.7 % of 12,600 entries, and no more are counted than the workers did.
    let clipped: f64 = column(&run_dir, "counts/actions_clipped").iter().sum();
    let by_workers: u64 = (0..2)
        .map(|w| {
            let log = std::fs::read_to_string(run_dir.join("logs").join(format!("worker-{w}.log"))).unwrap_or_default();
            log.lines()
                .filter(|l| l.starts_with("worker ") && l.contains(" stopped"))
                .filter_map(|l| l.split_whitespace().find_map(|t| t.strip_prefix("actions_clipped=")).and_then(|v| v.parse::<u64>().ok()))
                .sum::<u64>()
        })
        .sum();
    assert!(
        clipped > 0.0 && clipped <= by_workers as f64,
        "clipped {clipped} in metrics.csv, {by_workers} by the workers\n{}",
        logs_of(&run_dir)
    );
    assert_eq!(column(&run_dir, "counts/ball_lost"), [0.0, 0.0, 0.0], "stage 1 has no ball-lost rule");
    assert!(run_id.leftover_files().is_empty());

    let out = fx.path().join("render");
    let render = broker_bin().with_file_name("render-episode");
    let r = Command::new(render)
        .args(["--seconds", "0.4", "--fps", "25", "--out"])
        .arg(&out)
        .arg("--checkpoint")
        .arg(&run_dir)
        .output()
        .expect("run render-episode");
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{text}{}", String::from_utf8_lossy(&r.stderr));
    assert!(text.contains("playing ") && text.contains("policy: "), "{text}");
    assert!(out.join("episode.gif").metadata().expect("gif").len() > 1000);
    assert!(out.join("perception.png").metadata().expect("perception plot").len() > 1000);
}

/// The shape of each tensor in a safetensors file (its JSON header).
fn tensor_shapes(path: &Path) -> std::collections::BTreeMap<String, Vec<u64>> {
    let bytes = std::fs::read(path).expect("read safetensors");
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).expect("safetensors header");
    header
        .as_object()
        .expect("header object")
        .iter()
        .filter_map(|(k, v)| Some((k.clone(), v.get("shape")?.as_array()?.iter().filter_map(serde_json::Value::as_u64).collect())))
        .collect()
}

#[test]
fn the_dribble_task_trains_on_the_g1_with_sizes_from_its_joints() {
    // The paper's §IV-C: the same task on another robot. The G1's 12 leg joints (no head
    // joints, a camera fixed to the pelvis) give an actor of 80 inputs and 12 actions.
    let config = r#"
[run]
name = "g1"
workers = 1
max_iterations = 2
learner_threads = 1

[env]
kind = "dribble"
robot = "assets/g1/robot.toml"
envs_per_worker = 3
horizon = 40

[env.dribble]
base_height_target = 0.72
fall_height = 0.5

[ppo]
epochs = 1
minibatches = 2

[model]
actor_hidden = [16, 16]
critic_hidden = [16, 16]
"#;
    let (_fx, run_dir, run_id) = finished_run(config);
    assert_eq!(column(&run_dir, "charts/policy_version"), [1.0, 2.0]);
    assert!(column(&run_dir, "losses/value_loss").iter().all(|v| v.is_finite()));
    let shapes = tensor_shapes(&run_dir.join("checkpoints/ckpt-00000002.safetensors"));
    assert_eq!(shapes.get("actor.obs_norm.mean"), Some(&vec![80]), "{shapes:?}");
    assert_eq!(shapes.get("critic.obs_norm.mean"), Some(&vec![123]), "{shapes:?}");
    assert_eq!(shapes.get("actor.log_std"), Some(&vec![12]), "{shapes:?}");
    // The pelvis camera, tipped down, sees the ball 9–11 m ahead while the robot stands.
    let in_view: Vec<f64> = column(&run_dir, "rewards/ball_in_view");
    assert!(in_view.iter().all(|x| *x > 0.0), "ball_in_view {in_view:?}");
    assert!(run_id.leftover_files().is_empty());
}

#[test]
fn a_killed_worker_is_restarted_and_training_goes_on() {
    let fx = Fixture::new(&SMALL.replace("max_iterations = 12", "max_iterations = 0"));
    let mut b = fx.broker(&["--runs-dir", "runs"]);
    let (run_dir, _run_id) = run_of(&mut b, fx.path());
    let _learner = pid_of(&mut b, "learner");
    let w0 = pid_of(&mut b, "worker-0");
    wait_for("3 iterations", &run_dir, T, || metrics_rows(&run_dir).len() >= 3);
    kill9(w0);
    b.wait_line("event=exited child=worker-0", T);
    b.wait_line("event=spawned child=worker-0", T);
    let before = metrics_rows(&run_dir).len();
    wait_for("more iterations after the restart", &run_dir, T, || metrics_rows(&run_dir).len() >= before + 5);
    b.signal(libc::SIGINT);
    assert!(b.wait_exit(T).success(), "{}", b.report());
    assert_eq!(column(&run_dir, "charts/refused_chunks").last(), Some(&0.0), "no corrupted chunk reached the learner");
    let iters = column(&run_dir, "iteration");
    assert!(iters.windows(2).all(|w| w[1] == w[0] + 1.0), "{iters:?}");
}

/// A hung process (here a frozen one: SIGSTOP) is not an exit `waitpid` sees; its stale
/// heartbeat gives it away, and the broker kills and restarts it.
#[test]
fn a_hung_worker_is_found_by_its_heartbeat_killed_and_restarted() {
    // 20 s: a hung worker is still found well within T, and a healthy child beats far more often
    // than that on a loaded 2-core machine (the learner between minibatches, its disk I/O on its
    // own thread; a worker once per chunk). The workers run at nice 0 here: at the default nice 10
    // beside CPU hogs and the other tests, a live worker once went 4 s without a beat (its chunk
    // starved) and was taken for the hung one.
    let config = SMALL.replace("max_iterations = 12", "max_iterations = 0\nhang_timeout_s = 20.0\nworker_nice = 0");
    let fx = Fixture::new(&config);
    let mut b = fx.broker(&["--runs-dir", "runs"]);
    let (run_dir, _run_id) = run_of(&mut b, fx.path());
    let _learner = pid_of(&mut b, "learner");
    let _w0 = pid_of(&mut b, "worker-0");
    let w1 = pid_of(&mut b, "worker-1");
    wait_for("3 iterations", &run_dir, T, || metrics_rows(&run_dir).len() >= 3);
    // SAFETY: kill(2) on a pid the broker reported as its live child.
    unsafe {
        libc::kill(w1, libc::SIGSTOP);
    }
    let hung = b.wait_line("event=hung child=", T);
    assert!(hung.contains(&format!("pid={w1}")), "the frozen worker is the one found: {hung}");
    b.wait_line("event=exited child=worker-1", T);
    b.wait_line("event=spawned child=worker-1", T);
    let before = metrics_rows(&run_dir).len();
    wait_for("more iterations after the restart", &run_dir, T, || metrics_rows(&run_dir).len() >= before + 3);
    b.signal(libc::SIGINT);
    assert!(b.wait_exit(T).success(), "{}", b.report());
    assert!(b.report().contains("hung: 1"), "{}", b.report());
}

#[test]
fn a_killed_learner_resumes_from_its_checkpoint() {
    let fx = Fixture::new(&SMALL.replace("max_iterations = 12", "max_iterations = 0"));
    let mut b = fx.broker(&["--runs-dir", "runs"]);
    let (run_dir, _run_id) = run_of(&mut b, fx.path());
    let learner = pid_of(&mut b, "learner");
    // A complete checkpoint: `ckpt-N.msgpack` is renamed into place after its weights. (Any
    // `.msgpack` matched the writer's `.tmp-ckpt-N.msgpack` too: a kill then left no complete
    // checkpoint, the learner rightly started over, and the test waited for a resume.)
    let has_checkpoint = || {
        std::fs::read_dir(run_dir.join("checkpoints")).is_ok_and(|d| {
            d.flatten().any(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.starts_with("ckpt-") && name.ends_with(".msgpack")
            })
        })
    };
    wait_for("a checkpoint", &run_dir, T, has_checkpoint);
    kill9(learner);
    b.wait_line("event=exited child=learner", T);
    b.wait_line("event=spawned child=learner", T);
    wait_for("the resumed learner's report", &run_dir, T, || {
        std::fs::read_to_string(run_dir.join("logs/learner.out")).is_ok_and(|s| s.contains("resumed iteration="))
    });
    let rows_at_resume = metrics_rows(&run_dir).len();
    wait_for("iterations after the resume", &run_dir, T, || metrics_rows(&run_dir).len() >= rows_at_resume + 3);
    b.signal(libc::SIGINT);
    assert!(b.wait_exit(T).success(), "{}", b.report());
    let out = std::fs::read_to_string(run_dir.join("logs/learner.out")).expect("learner.out");
    let resumed: u64 = out
        .lines()
        .find_map(|l| l.strip_prefix("resumed iteration=").and_then(|r| r.split_whitespace().next()).and_then(|n| n.parse().ok()))
        .expect("resume line");
    assert!(resumed >= 3, "resumed from iteration {resumed}");
    // The iterations between the checkpoint and the kill were trained again: each one appears
    // once in metrics.csv, and TensorBoard has one event file, rebuilt on the resume.
    let iters = column(&run_dir, "iteration");
    let want: Vec<f64> = (1..=iters.len()).map(|i| i as f64).collect();
    assert_eq!(iters, want, "every iteration once, in order");
    let tb = std::fs::read_dir(run_dir.join("tensorboard")).expect("tb dir").count();
    assert_eq!(tb, 1, "one TensorBoard event file after the resume");
}

/// The learner on a full disk (its run directory on a 120 KiB tmpfs, mounted in a mount
/// namespace of the test's own): the error names the file and the filesystem, the broker stops
/// after `run.crash_loop_exits` alike exits instead of restarting forever, and no temp file
/// is left.
#[test]
fn a_full_disk_stops_the_run_with_the_file_and_device_named() {
    let config = SMALL.replace("max_iterations = 12", "max_iterations = 0\ncrash_loop_exits = 3\ncrash_loop_window_s = 600.0");
    let fx = Fixture::new(&config);
    let (runs, copy) = (fx.path().join("runs"), fx.path().join("after"));
    std::fs::create_dir_all(&runs).expect("runs dir");
    // Inside the namespace: mount, train until the broker gives up, then copy the run out.
    let script = r#"mount -t tmpfs -o size=120k tmpfs "$1" || exit 97
"$2" train --config config.toml --runs-dir "$1"
code=$?
cp -a "$1" "$3"
exit $code"#;
    let mut cmd = Command::new("unshare");
    cmd.current_dir(fx.path())
        .args(["--mount", "--propagation", "private", "sh", "-c", script, "sh"])
        .arg(&runs)
        .arg(broker_bin())
        .arg(&copy);
    let mut b = Proc::spawn(cmd);
    let status = b.wait_exit(Duration::from_secs(300));
    assert_ne!(status.code(), Some(97), "mounting a tmpfs needs CAP_SYS_ADMIN (root, as in CI): {}", b.report());
    assert_eq!(status.code(), Some(1), "{}", b.report());
    let err = b.stderr_text();
    assert!(err.contains("giving up") && err.contains("run.crash_loop_exits = 3"), "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    assert!(err.contains("tmpfs") && err.contains("bytes free"), "the filesystem is named: {err}");
    let files = ["metrics.csv", ".safetensors", ".msgpack", "tfevents"];
    let named_file = err.lines().filter(|l| l.contains("No space left")).any(|l| files.iter().any(|f| l.contains(f)));
    assert!(named_file, "the file is named: {err}");
    let run_dir = std::fs::read_dir(&copy).expect("copied runs").flatten().next().expect("a run dir").path();
    let mut temps = Vec::new();
    for sub in ["", "checkpoints"] {
        for e in std::fs::read_dir(run_dir.join(sub)).into_iter().flatten().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(".tmp") || name.ends_with(".tmp") {
                temps.push(name);
            }
        }
    }
    assert!(temps.is_empty(), "temp files left: {temps:?}");
    let restarts = err.matches("broker: restarting learner").count();
    assert!(restarts <= 10, "{restarts} restarts: {err}");
}

#[test]
fn ctrl_c_stops_every_child_and_leaves_no_shared_memory() {
    let fx = Fixture::new(&SMALL.replace("max_iterations = 12", "max_iterations = 0"));
    let mut b = fx.broker(&["--runs-dir", "runs"]);
    let (run_dir, run_id) = run_of(&mut b, fx.path());
    let pids: Vec<i32> = ["learner", "worker-0", "worker-1"].iter().map(|c| pid_of(&mut b, c)).collect();
    wait_for("2 iterations", &run_dir, T, || metrics_rows(&run_dir).len() >= 2);
    b.signal(libc::SIGINT);
    assert!(b.wait_exit(T).success(), "{}", b.report());
    for pid in pids {
        // SAFETY: signal 0 only checks whether the process exists.
        let alive = unsafe { libc::kill(pid, 0) } == 0;
        assert!(!alive, "child {pid} still running after the broker exited");
    }
    // Each child stopped on its own (its stop line), not by the broker's SIGKILL after 15 s.
    let log = |name: &str| std::fs::read_to_string(run_dir.join("logs").join(name)).unwrap_or_default();
    for w in [0, 1] {
        assert!(log(&format!("worker-{w}.log")).contains(&format!("worker {w} stopped by SIG")), "worker {w}\n{}", logs_of(&run_dir));
    }
    let out = log("learner.out");
    assert!(out.contains("learner stopped by SIG") && out.contains("final checkpoint written"), "{out}");
    let mut left = run_id.leftover_files();
    left.extend(["learner", "worker-0", "worker-1"].map(|l| dribble_core::heartbeat::path(&run_id, l)).into_iter().filter(|p| p.exists()));
    assert!(left.is_empty(), "files of the run remain: {left:?}");
}

fn refused(config: &str, extra: &[&str], expect: &[&str]) {
    let fx = Fixture::new(config);
    let mut args = vec!["--runs-dir", "runs"];
    args.extend_from_slice(extra);
    let mut b = fx.broker(&args);
    let status = b.wait_exit(T);
    assert_eq!(status.code(), Some(2), "{}", b.report());
    let err = b.stderr_text();
    for e in expect {
        assert!(err.contains(e), "expected {e:?} in:\n{err}");
    }
}

#[test]
fn an_unknown_config_key_is_refused_with_its_name() {
    refused(&format!("{SMALL}\n[extra]\nfoo = 1\n"), &[], &["extra"]);
    refused(&SMALL.replace("gamma = 0.9", "gamma = 0.9\ngama = 0.9"), &[], &["gama"]);
}

#[test]
fn out_of_range_values_are_refused_with_field_value_and_range() {
    refused(SMALL, &["--workers", "0"], &["run.workers = 0", "1 to 64"]);
    refused(SMALL, &["--set", "ppo.learning_rate=-0.001"], &["ppo.learning_rate = -0.001", "greater than 0"]);
}

#[test]
fn an_unknown_task_or_a_missing_robot_file_is_refused_by_name() {
    refused(&SMALL.replace("[env]", "[env]\nkind = \"walk\""), &[], &["kind = \"walk\"", "pendulum", "t1-stand"]);
    let t1 = SMALL.replace("[env]", "[env]\nkind = \"t1-stand\"\nrobot = \"nope/robot.toml\"");
    refused(&t1, &[], &["env.robot", "nope/robot.toml", "looked for"]);
}

/// `[learner] device = "cuda"`: on a machine where libtorch sees no GPU the learner refuses it
/// at its start (exit 2, naming the field and what is allowed here) and nothing keeps running;
/// where it sees one, the run trains on it.
#[test]
fn a_cuda_learner_is_refused_without_a_gpu_and_trains_with_one() {
    let fx = Fixture::new(&SMALL.replace("max_iterations = 12", "max_iterations = 2"));
    let mut b = fx.broker(&["--runs-dir", "runs", "--set", "learner.device=\"cuda\""]);
    let (run_dir, run_id) = run_of(&mut b, fx.path());
    let status = b.wait_exit(T);
    let learner_log = std::fs::read_to_string(run_dir.join("logs/learner.log")).unwrap_or_default();
    match status.code() {
        Some(2) => {
            let said = format!("{}{learner_log}", b.stderr_text());
            for e in ["learner.device = \"cuda\"", "no CUDA device", "allowed here"] {
                assert!(said.contains(e), "expected {e:?} in:\n{said}");
            }
        }
        Some(0) => {
            let out = std::fs::read_to_string(run_dir.join("logs/learner.out")).unwrap_or_default();
            assert!(out.contains("on Cuda(0)"), "exit 0 but the learner did not say it ran on the GPU:\n{out}");
        }
        _ => panic!("learner.device=cuda: neither refused (2) nor trained (0): {status:?}\n{}", b.report()),
    }
    assert!(run_id.leftover_files().is_empty(), "{:?}", run_id.leftover_files());
}

#[test]
fn a_missing_config_file_is_refused() {
    let fx = Fixture::new(SMALL);
    let mut cmd = Command::new(broker_bin());
    cmd.current_dir(fx.path()).args(["train", "--config", "nope.toml"]);
    let mut b = Proc::spawn(cmd);
    assert_eq!(b.wait_exit(T).code(), Some(2), "{}", b.report());
    assert!(b.stderr_text().contains("nope.toml"), "{}", b.stderr_text());
}

#[test]
fn resuming_with_other_network_sizes_is_refused_and_nothing_keeps_running() {
    let fx = Fixture::new(&SMALL.replace("max_iterations = 12", "max_iterations = 3"));
    let mut b = fx.broker(&["--runs-dir", "runs"]);
    let (run_dir, run_id) = run_of(&mut b, fx.path());
    b.wait_line("event=done", T);
    b.wait_exit(T);
    let dir_arg = run_dir.to_string_lossy().into_owned();
    let mut b = fx.broker(&["--resume", &dir_arg, "--set", "model.actor_hidden=[32, 16]", "--set", "run.max_iterations=6"]);
    let status = b.wait_exit(T);
    assert_eq!(status.code(), Some(2), "{}", b.report());
    let log = std::fs::read_to_string(run_dir.join("logs/learner.log")).expect("learner.log");
    assert!(log.contains("checkpoint") && log.contains("actor_hidden"), "{log}");
    assert!(run_id.leftover_files().is_empty());
}
