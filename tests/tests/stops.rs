//! Stop means stop: real runs (the broker, learner and worker binaries) stopped the ways runs are
//! stopped in practice — a terminal's Ctrl-C (SIGINT to the whole process group) at a random
//! moment, twice in quick succession, SIGTERM to the broker alone, SIGINT to `timeout` — and
//! each time every process is gone within 10 s of the signal, each child stopped on its own
//! (its own stop line, printed after its teardown, and the broker's stop line saying that none
//! needed its SIGKILL), nothing was restarted after the stop, the final checkpoint resumes, and
//! no file of the run is left. A child slow to stop is killed at the broker's deadline and a
//! second Ctrl-C kills it at once, and the stop line says which. SIGTERM to one worker alone
//! restarts that worker while the run goes on.
//!
//! Like the other multi-process tests these run the release binaries `scripts/test.sh` builds.

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use dribble_core::RunId;
use dribble_tests::{fields, Proc};

/// The tests here run one at a time: a broker's start removes the files of dead runs, so
/// another test's start must not come between a SIGKILL and the check of what it left.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Generous deadlines: a loaded 2-core machine may be slow; a process that ignores its stop
/// never ends at all (the broker's own SIGKILL fallback is caught by the stop lines instead).
const T: Duration = Duration::from_secs(120);

fn bin(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_transport-peer")).with_file_name(name)
}

const PENDULUM: &str = r#"
[run]
name = "stop"
workers = 2
max_iterations = 0
checkpoint_every = 2
keep_checkpoints = 2
learner_threads = 1

[env]
envs_per_worker = 4
horizon = 64

[ppo]
epochs = 4
minibatches = 2

[model]
actor_hidden = [16, 16]
critic_hidden = [16, 16]
"#;

/// The dribbling stage-1 task (the README's main job) with small networks and few envs.
fn dribble() -> String {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join("configs/dribble-stage1.toml")).expect("stage-1 config");
    let mut cfg = dribble_task::config::TrainConfig::from_toml(&text).expect("stage-1 config");
    cfg.run.name = "stop-dribble".into();
    cfg.run.max_env_steps = 0;
    cfg.run.checkpoint_every = 2;
    cfg.env.envs_per_worker = 2;
    cfg.env.horizon = 16;
    cfg.env.robot = root.join("assets/t1/robot.toml");
    cfg.model.actor_hidden = vec![32, 32];
    cfg.model.critic_hidden = vec![32, 32];
    cfg.curriculum.stage2_config = String::new();
    cfg.to_toml()
}

/// How a run is stopped.
#[derive(Debug, Clone, Copy)]
enum Stop {
    /// SIGINT to the broker's process group (a terminal's Ctrl-C), `after` the first iteration.
    GroupInt { after: Duration },
    /// The same, as soon as the broker has spawned its children (before any iteration).
    GroupIntAtStart,
    /// Two SIGINTs to the group 50 ms apart (one press: the stop is as graceful).
    GroupIntTwice,
    /// A second press 1 s after the first: the stop becomes immediate (a final checkpoint
    /// may be skipped; the periodic ones stay).
    SecondPress,
    /// SIGTERM to the broker alone.
    BrokerTerm,
    /// The broker under `timeout 600`; SIGINT to `timeout`.
    UnderTimeout,
}

struct Run {
    dir: tempfile::TempDir,
    proc: Proc,
    run_dir: PathBuf,
    run_id: RunId,
    pids: Vec<(String, i32)>,
}

fn start(config: &str, under_timeout: bool) -> Run {
    start_with(config, under_timeout, &[])
}

/// Every process of a stopped run is gone within this long of the stop signal.
const STOP_WITHIN: Duration = Duration::from_secs(10);

/// `start` with environment variables for the broker and its children.
fn start_with(config: &str, under_timeout: bool, env: &[(&str, &str)]) -> Run {
    let dir = tempfile::tempdir().expect("tempdir");
    let base = dir.path().to_path_buf();
    std::fs::write(base.join("config.toml"), config).expect("config");
    let mut cmd = if under_timeout {
        let mut c = Command::new("timeout");
        c.arg("600").arg(bin("broker"));
        c
    } else {
        Command::new(bin("broker"))
    };
    cmd.current_dir(&base).args(["train", "--config", "config.toml", "--runs-dir", "runs"]).envs(env.iter().copied());
    // Its own process group, as a shell gives a job: the group is what a Ctrl-C reaches.
    cmd.process_group(0);
    let mut proc = Proc::spawn(cmd);
    let f = fields(&proc.wait_line("event=run_dir", T));
    let (run_dir, run_id) = (base.join(&f["path"]), RunId::new(&f["run_id"]).expect("run id"));
    let mut pids = Vec::new();
    for child in ["learner", "worker-0", "worker-1"] {
        let line = proc.wait_line(&format!("event=spawned child={child} "), T);
        pids.push((child.to_owned(), fields(&line)["pid"].parse().expect("pid")));
    }
    Run { dir, proc, run_dir, run_id, pids }
}

fn rows(run_dir: &Path) -> usize {
    std::fs::read_to_string(run_dir.join("metrics.csv")).map_or(0, |t| t.lines().count().saturating_sub(1))
}

fn wait_rows(run: &Run, n: usize) {
    let deadline = Instant::now() + T;
    while rows(&run.run_dir) < n {
        assert!(Instant::now() < deadline, "no {n} iterations in {T:?}\n{}", run.proc.report());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(pid: i32, sig: i32) {
    // SAFETY: kill(2) on a process (group) this test started.
    unsafe {
        libc::kill(pid, sig);
    }
}

fn alive(pid: i32) -> bool {
    // SAFETY: signal 0 only checks whether the process exists (zombies of the broker are reaped
    // by it; the broker itself is reaped by `wait_exit`).
    unsafe { libc::kill(pid, 0) == 0 }
}

fn log(run: &Run, name: &str) -> String {
    std::fs::read_to_string(run.run_dir.join("logs").join(name)).unwrap_or_default()
}

/// The files of the run still there: shared memory, iceoryx2's, heartbeats.
fn files_left(run: &Run) -> Vec<PathBuf> {
    let mut left = run.run_id.leftover_files();
    for (label, _) in &run.pids {
        let beat = dribble_core::heartbeat::path(&run.run_id, label);
        if beat.exists() {
            left.push(beat);
        }
    }
    left
}

/// Stops `run` by `how` and checks everything a stop must leave; returns the run directory
/// (and the temp dir that holds it).
fn stop_and_check(mut run: Run, how: Stop) -> (tempfile::TempDir, PathBuf) {
    let group = -(run.proc.pid() as i32);
    let restarts_before = run.proc.stderr_text().matches("broker: restarting").count();
    // When the (first) stop signal went.
    let mut signalled = Instant::now();
    match how {
        Stop::GroupInt { after } => {
            wait_rows(&run, 1);
            std::thread::sleep(after);
            signalled = Instant::now();
            signal(group, libc::SIGINT);
        }
        Stop::GroupIntAtStart => signal(group, libc::SIGINT),
        Stop::GroupIntTwice | Stop::SecondPress => {
            wait_rows(&run, if matches!(how, Stop::SecondPress) { 3 } else { 1 });
            signalled = Instant::now();
            signal(group, libc::SIGINT);
            std::thread::sleep(Duration::from_millis(if matches!(how, Stop::SecondPress) { 1000 } else { 50 }));
            signal(group, libc::SIGINT);
        }
        Stop::BrokerTerm => {
            wait_rows(&run, 1);
            signalled = Instant::now();
            signal(run.proc.pid() as i32, libc::SIGTERM);
        }
        Stop::UnderTimeout => {
            wait_rows(&run, 1);
            signalled = Instant::now();
            // `timeout` passes the signal on to the broker (and to its group).
            signal(run.proc.pid() as i32, libc::SIGINT);
        }
    }
    let status = run.proc.wait_exit(T);
    let report = run.proc.report();
    let ctx = format!("{how:?}\n{report}");
    // (`timeout` exits with its child's status for a signal it passed on.)
    assert!(status.success(), "the broker exits 0 after a stop: {status:?}\n{ctx}");
    assert!(!report.contains("panicked"), "no panic: {ctx}");
    let deadline = Instant::now() + Duration::from_secs(30);
    for (label, pid) in &run.pids {
        while alive(*pid) {
            assert!(Instant::now() < deadline, "{label} ({pid}) still running after the broker exited: {ctx}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    let took = signalled.elapsed();
    assert!(took <= STOP_WITHIN, "every process gone within {STOP_WITHIN:?} of the stop signal, not {took:?}: {ctx}");
    eprintln!("  every process gone {:.2} s after the signal", took.as_secs_f64());
    assert_eq!(report.matches("broker: restarting").count(), restarts_before, "nothing restarted after the stop: {ctx}");
    assert!(report.contains("broker: stopped (interrupted)"), "{ctx}");
    if !matches!(how, Stop::SecondPress) {
        // The broker's SIGKILL fallback fires only at its deadline, and its stop line says so.
        assert!(report.contains("children stopped on their own in"), "no child needed the broker's SIGKILL: {ctx}");
        // Each child stopped on its own, with its stop line: none needed the broker's SIGKILL.
        for w in ["worker-0", "worker-1"] {
            let l = log(&run, &format!("{w}.log"));
            assert!(l.contains(&format!("{} stopped by SIG", w.replace('-', " "))), "{w}'s stop line: {l}\n{ctx}");
        }
        let out = log(&run, "learner.out");
        let began = rows(&run.run_dir) > 0;
        if began {
            assert!(out.contains("learner stopped by SIG") && out.contains("final checkpoint written"), "learner.out: {out}\n{ctx}");
        }
    }
    let left = files_left(&run);
    assert!(left.is_empty(), "files of the run left: {left:?}\n{ctx}");
    (run.dir, run.run_dir)
}

/// A stopped run resumes from its final checkpoint (`exact`: the last iteration logged) and
/// goes on past it.
fn resumes(run_dir: &Path, exact: bool) {
    let before = rows(run_dir);
    let mut cmd = Command::new(bin("broker"));
    cmd.arg("train").arg("--resume").arg(run_dir).args(["--set", &format!("run.max_iterations={}", before + 2)]);
    let mut p = Proc::spawn(cmd);
    p.wait_line("event=done", T);
    assert!(p.wait_exit(T).success(), "{}", p.report());
    let out = std::fs::read_to_string(run_dir.join("logs/learner.out")).unwrap_or_default();
    let resumed: usize = out
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix("resumed iteration=").and_then(|r| r.split_whitespace().next()).and_then(|n| n.parse().ok()))
        .expect("a resume line");
    assert!(resumed >= 1 && resumed <= before, "resumed at {resumed} of {before} iterations");
    if exact {
        assert_eq!(resumed, before, "the final checkpoint holds the last iteration logged");
    }
    assert_eq!(rows(run_dir), before + 2, "metrics cut back to the checkpoint, then 2 more");
}

/// 20 stops: 17 Pendulum runs, 3 dribbling stage-1 runs; every way above, at moments drawn
/// from a fixed seed (printed, so a failure can be replayed).
#[test]
fn twenty_runs_stopped_in_every_usual_way_stop_cleanly_and_leave_nothing() {
    let _serial = serial();
    let mut seed = 0x5eed_u64;
    let mut draw = move || {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        Duration::from_millis((seed >> 33) % 1500)
    };
    let mut plan: Vec<(bool, Stop)> = Vec::new();
    for _ in 0..8 {
        plan.push((false, Stop::GroupInt { after: draw() }));
    }
    plan.extend([(false, Stop::GroupIntAtStart), (false, Stop::GroupIntAtStart)]);
    plan.extend([(false, Stop::GroupIntTwice), (false, Stop::SecondPress)]);
    plan.extend([(false, Stop::BrokerTerm), (false, Stop::BrokerTerm)]);
    plan.extend([(false, Stop::UnderTimeout), (false, Stop::UnderTimeout), (false, Stop::UnderTimeout)]);
    plan.extend([(true, Stop::GroupInt { after: draw() }), (true, Stop::BrokerTerm), (true, Stop::UnderTimeout)]);
    assert_eq!(plan.len(), 20);
    let dribble = dribble();
    for (k, (is_dribble, how)) in plan.into_iter().enumerate() {
        eprintln!("stop {k}: {} {how:?}", if is_dribble { "dribble" } else { "pendulum" });
        let run = start(if is_dribble { &dribble } else { PENDULUM }, matches!(how, Stop::UnderTimeout));
        let (_dir, run_dir) = stop_and_check(run, how);
        // Every stop after an iteration resumes (one before any has no checkpoint to go on from).
        if rows(&run_dir) > 0 {
            resumes(&run_dir, !matches!(how, Stop::SecondPress));
        }
    }
}

/// A stop whose children are slow (each worker lingers 60 s after its stop): a second Ctrl-C
/// a second after the first kills them at once — the broker says so, exits 0 within 2 s of
/// the second press, and its stop line names the children it killed.
#[test]
fn a_second_ctrl_c_makes_a_slow_stop_immediate_and_the_stop_line_says_so() {
    let _serial = serial();
    let mut run = start_with(PENDULUM, false, &[("DRIBBLE_TEST_STOP_LINGER_S", "60")]);
    wait_rows(&run, 1);
    let group = -(run.proc.pid() as i32);
    signal(group, libc::SIGINT);
    std::thread::sleep(Duration::from_secs(1));
    let second = Instant::now();
    signal(group, libc::SIGINT);
    let status = run.proc.wait_exit(T);
    let took = second.elapsed();
    let report = run.proc.report();
    assert!(status.success(), "{status:?}\n{report}");
    assert!(took <= Duration::from_secs(2), "exit {took:?} after the second press\n{report}");
    assert!(report.contains("broker: a second signal: killing the children now"), "{report}");
    assert!(report.contains("children killed by a second signal: worker-0 worker-1"), "{report}");
    let left = files_left(&run);
    assert!(left.is_empty(), "files of the run left: {left:?}\n{report}");
}

/// A child that does not stop on its own (each worker lingers 60 s after its stop) is killed
/// at the broker's 10 s deadline, and the stop line says so: the line every other stop test
/// requires to read "children stopped on their own" cannot hide the SIGKILL.
#[test]
fn a_child_that_does_not_stop_is_killed_at_the_deadline_and_the_stop_line_says_so() {
    let _serial = serial();
    let mut run = start_with(PENDULUM, false, &[("DRIBBLE_TEST_STOP_LINGER_S", "60")]);
    wait_rows(&run, 1);
    let signalled = Instant::now();
    signal(-(run.proc.pid() as i32), libc::SIGINT);
    let status = run.proc.wait_exit(T);
    let took = signalled.elapsed();
    let report = run.proc.report();
    assert!(status.success(), "{status:?}\n{report}");
    assert!(took >= Duration::from_secs(10) && took < Duration::from_secs(60), "killed at the deadline, not after {took:?}\n{report}");
    assert!(report.contains("children killed at the 10 s deadline: worker-0 worker-1"), "{report}");
    assert!(!report.contains("children stopped on their own"), "{report}");
    let left = files_left(&run);
    assert!(left.is_empty(), "files of the run left: {left:?}\n{report}");
}

/// SIGTERM to one worker alone, more times than the crash-loop rule's K (5, within its 300 s
/// window): each time that worker is restarted and the run goes on — a stop is not a crash.
#[test]
fn sigterm_to_one_worker_restarts_that_worker_and_the_run_goes_on() {
    let _serial = serial();
    let mut run = start(PENDULUM, false);
    wait_rows(&run, 2);
    let k = 5; // PENDULUM keeps the default `run.crash_loop_exits`
    for n in 1..=k + 1 {
        let (_, w1) = run.pids[2].clone();
        signal(w1, libc::SIGTERM);
        run.proc.wait_line("event=exited child=worker-1 status=stopped", T);
        let line = run.proc.wait_line("event=spawned child=worker-1 ", T);
        let new_pid: i32 = fields(&line)["pid"].parse().expect("pid");
        assert_ne!(new_pid, w1);
        run.pids[2].1 = new_pid;
        let before = rows(&run.run_dir);
        wait_rows(&run, before + 2);
        let l = log(&run, "worker-1.log");
        assert_eq!(l.matches("worker 1 stopped by SIGTERM").count(), n, "stop {n}: {l}");
    }
    assert!(!run.proc.report().contains("crash_loop"), "{}", run.proc.report());
    stop_and_check(run, Stop::GroupInt { after: Duration::ZERO });
}

#[test]
fn a_killed_broker_leaves_files_that_the_next_run_and_broker_clean_remove() {
    let _serial = serial();
    let mut run = start(PENDULUM, false);
    wait_rows(&run, 1);
    // SIGKILL to the whole group: nobody gets to clean up.
    signal(-(run.proc.pid() as i32), libc::SIGKILL);
    run.proc.wait_exit(T);
    let deadline = Instant::now() + T;
    while run.pids.iter().any(|(_, p)| alive(*p)) {
        assert!(Instant::now() < deadline, "children still alive");
        std::thread::sleep(Duration::from_millis(20));
    }
    let left = files_left(&run);
    assert!(!left.is_empty(), "a SIGKILL leaves the run's files (else this test shows nothing)");
    // The next run removes them at its start, and says so.
    let next = start(PENDULUM, false);
    let left = files_left(&run);
    assert!(left.is_empty(), "files of the killed run left: {left:?}\n{}", next.proc.report());
    let said = format!("files of run {}", run.run_id);
    let deadline = Instant::now() + T;
    while !next.proc.stderr_text().contains(&said) {
        assert!(Instant::now() < deadline, "the next broker says what it removed: {}", next.proc.report());
        std::thread::sleep(Duration::from_millis(20));
    }
    stop_and_check(next, Stop::GroupInt { after: Duration::ZERO });
    // And `broker clean` finds nothing more to do.
    let mut clean = Proc::spawn({
        let mut c = Command::new(bin("broker"));
        c.arg("clean");
        c
    });
    assert!(clean.wait_exit(T).success(), "{}", clean.report());
}

/// `broker clean` on planted files (heartbeat files named as a run's, `<stem>-<pid>-<nanos>`):
/// a dead run (its pid gone), a live run (its pid alive and older than its files) and a dead
/// run whose pid was reused (alive, but started after the run's files were written). Only
/// the live run's file stays: a wrong pid decision either deletes a live run's memory or
/// leaves a dead one's for ever.
#[test]
fn broker_clean_removes_dead_runs_and_keeps_a_live_one_whose_pid_is_alive() {
    let _serial = serial();
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).expect("clock").as_nanos();
    let gone = {
        let mut c = Command::new("true").spawn().expect("true");
        let pid = c.id();
        c.wait().expect("wait");
        pid
    };
    let me = std::process::id();
    let plant = |what: &str, pid: u32, age: Duration| {
        let id = RunId::new(&format!("cleantest{what}-{pid}-{nanos}")).expect("run id");
        let path = dribble_core::heartbeat::path(&id, "learner");
        let f = std::fs::File::create(&path).expect("plant");
        f.set_modified(std::time::SystemTime::now() - age).expect("mtime");
        path
    };
    let dead = plant("dead", gone, Duration::ZERO);
    let live = plant("live", me, Duration::ZERO);
    // This test process started within the last day; files from 30 days ago cannot be its.
    let reused = plant("reused", me, Duration::from_secs(30 * 86_400));
    let mut clean = Proc::spawn({
        let mut c = Command::new(bin("broker"));
        c.arg("clean");
        c
    });
    let status = clean.wait_exit(T);
    let report = clean.report();
    let (dead_left, live_left, reused_left) = (dead.exists(), live.exists(), reused.exists());
    for p in [&dead, &live, &reused] {
        let _ = std::fs::remove_file(p);
    }
    assert!(status.success(), "{report}");
    assert!(!dead_left, "a dead run's file is removed: {report}");
    assert!(!reused_left, "a run whose pid was reused by a younger process is dead: {report}");
    assert!(live_left, "a live run's file stays: {report}");
}

/// The README's main job stopped as a terminal stops it: Ctrl-C to the script's process group,
/// with the broker's output piped through `tee`. It ends with the broker's stop line and the
/// learning curves, exit 0, and no panic.
#[test]
fn ctrl_c_of_the_launch_script_ends_quietly_with_the_stop_line_and_the_curves() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut cmd = Command::new("bash");
    cmd.arg(root.join("scripts/launch.sh"))
        .args(["--pendulum", "--name", "ctrlc", "--", "--runs-dir"])
        .arg(dir.path())
        .env("DRIBBLE_SKIP_SETUP", "1")
        .process_group(0);
    let mut p = Proc::spawn(cmd);
    let f = fields(&p.wait_line("event=run_dir", T));
    let run_dir = PathBuf::from(&f["path"]);
    let deadline = Instant::now() + T;
    while rows(&run_dir) < 2 {
        assert!(Instant::now() < deadline, "no iterations: {}", p.report());
        std::thread::sleep(Duration::from_millis(20));
    }
    signal(-(p.pid() as i32), libc::SIGINT);
    let status = p.wait_exit(T);
    let report = p.report();
    assert!(status.success(), "{status:?}\n{report}");
    assert!(!report.contains("panicked") && !report.contains("Broken pipe"), "no crash report: {report}");
    assert!(report.contains("broker: stopped (interrupted)"), "{report}");
    assert!(report.contains("learning curves:") && run_dir.join("curves.png").exists(), "{report}");
}
