//! Multi-process tests of the iceoryx2 transport: real `transport-peer` processes exchanging real
//! shared memory, each test in its own run id (its own iceoryx2 prefix) so they run in parallel.

use std::process::Command;
use std::time::Duration;

use dribble_core::run::node_census;
use dribble_core::RunId;
use dribble_tests::{field_u64, fields, Proc};

const PEER: &str = env!("CARGO_BIN_EXE_transport-peer");
const T: Duration = Duration::from_secs(60);

fn peer(run: &RunId, args: &[&str]) -> Proc {
    let mut cmd = Command::new(PEER);
    cmd.arg("--run").arg(run.as_str()).args(args);
    Proc::spawn(cmd)
}

fn publish(run: &RunId, worker: u32, chunks: u64, extra: &[&str]) -> Proc {
    let w = worker.to_string();
    let c = chunks.to_string();
    let mut args = vec!["publish", "--worker", &w, "--chunks", &c];
    args.extend_from_slice(extra);
    peer(run, &args)
}

fn subscribe(run: &RunId, publishers: u32, chunks_each: u64, extra: &[&str]) -> Proc {
    let p = publishers.to_string();
    let c = chunks_each.to_string();
    let mut args = vec!["subscribe", "--publishers", &p, "--chunks-each", &c];
    args.extend_from_slice(extra);
    peer(run, &args)
}

#[test]
fn two_publishers_deliver_every_chunk_intact_and_in_order() {
    let run = RunId::unique("two-pub");
    let mut sub = subscribe(&run, 2, 1000, &[]);
    sub.wait_line("ready", T);
    let mut a = publish(&run, 0, 1000, &[]);
    let mut b = publish(&run, 1, 1000, &[]);
    let line = sub.wait_line("subscribed", T);
    let f = fields(&line);
    assert_eq!(f["received"], "2000", "{line}");
    assert_eq!(f["per_publisher"], "1000,1000", "{line}");
    assert_eq!(f["corrupted"], "0", "{line}");
    assert_eq!(f["out_of_order"], "0", "{line}");
    assert_eq!(f["refused"], "0", "{line}");
    for p in [&mut a, &mut b] {
        let line = p.wait_line("published", T);
        assert_eq!(field_u64(&line, "sent"), 1000, "{line}");
        assert_eq!(field_u64(&line, "dropped"), 0, "{line}");
        assert!(p.wait_exit(T).success(), "{}", p.report());
    }
    assert!(sub.wait_exit(T).success());
}

#[test]
fn a_late_weights_subscriber_gets_the_newest_weights_at_once() {
    let run = RunId::unique("late-weights");
    let mut publisher = peer(&run, &["weights-publish", "--version", "7", "--hold-s", "60"]);
    publisher.wait_line("published version=7", T);
    // A second publication from a restarted learner supersedes the first.
    publisher.kill_and_reap();
    let mut publisher = peer(&run, &["weights-publish", "--version", "8", "--hold-s", "60"]);
    publisher.wait_line("published version=8", T);
    let mut sub = peer(&run, &["weights-subscribe", "--timeout-s", "5"]);
    let line = sub.wait_line("weights", T);
    assert_eq!(field_u64(&line, "version"), 8, "{line}");
    assert_eq!(fields(&line)["intact"], "true", "{line}");
    assert!(sub.wait_exit(T).success());
    stop_and_check_clean(&mut publisher, &run);
}

/// Stops a holding peer with SIGINT and checks that the run left no file behind (the killed
/// predecessor's resources were reclaimed by the restarted peer).
fn stop_and_check_clean(p: &mut Proc, run: &RunId) {
    p.signal(libc::SIGINT);
    assert!(p.wait_exit(T).success(), "{}", p.report());
    let left = run.leftover_files();
    assert!(left.is_empty(), "files of the run remain: {left:?}");
}

#[test]
fn a_waiting_weights_subscriber_gets_the_weights_of_a_restarted_publisher() {
    let run = RunId::unique("restarted-weights");
    let mut publisher = peer(&run, &["weights-publish", "--version", "5", "--hold-s", "60"]);
    publisher.wait_line("published version=5", T);
    let mut sub = peer(&run, &["weights-subscribe", "--timeout-s", "20", "--until-version", "9"]);
    sub.wait_line("got version=5", T);
    publisher.kill_and_reap();
    // The restarted learner comes back with an older version from its checkpoint and newer ones.
    let mut publisher = peer(&run, &["weights-publish", "--version", "9", "--hold-s", "60"]);
    publisher.wait_line("published version=9", T);
    let line = sub.wait_line("weights", T);
    assert_eq!(field_u64(&line, "version"), 9, "{line}");
    assert!(sub.wait_exit(T).success());
    stop_and_check_clean(&mut publisher, &run);
}

#[test]
fn a_publisher_killed_mid_stream_is_cleaned_up_by_the_next_start() {
    let run = RunId::unique("sigkill");
    let mut sub = subscribe(&run, 1, 0, &["--idle-timeout-s", "60"]);
    sub.wait_line("ready", T);
    let mut victim = publish(&run, 0, 0, &["--pace-ms", "1"]);
    victim.wait_line("ready", T);
    std::thread::sleep(Duration::from_millis(300));
    // A crashed run: both ends die without cleaning up.
    victim.kill_and_reap();
    sub.kill_and_reap();
    let (alive, dead) = node_census(&run).expect("census");
    assert_eq!((alive, dead), (0, 2), "both killed nodes should be left dead");
    assert!(!run.leftover_files().is_empty(), "SIGKILL should leave resources behind");

    // The next start of the run removes them and works, with the same worker id.
    let mut sub = subscribe(&run, 1, 200, &[]);
    sub.wait_line("ready", T);
    let (_, dead) = node_census(&run).expect("census");
    assert_eq!(dead, 0, "the new start should have removed the dead nodes");
    let mut fresh = publish(&run, 0, 200, &[]);
    let line = sub.wait_line("subscribed", T);
    assert_eq!(field_u64(&line, "received"), 200, "{line}");
    assert_eq!(field_u64(&line, "corrupted"), 0, "{line}");
    assert_eq!(field_u64(&line, "out_of_order"), 0, "{line}");
    assert!(fresh.wait_exit(T).success(), "{}", fresh.report());
    assert!(sub.wait_exit(T).success(), "{}", sub.report());
    let left = run.leftover_files();
    assert!(left.is_empty(), "after clean exits nothing of the run may remain: {left:?}");
}

#[test]
fn two_runs_in_parallel_do_not_see_each_other() {
    let run_a = RunId::unique("iso-a");
    let run_b = RunId::unique("iso-b");
    let mut sub_a = subscribe(&run_a, 1, 300, &[]);
    let mut sub_b = subscribe(&run_b, 1, 200, &[]);
    sub_a.wait_line("ready", T);
    sub_b.wait_line("ready", T);
    // Same worker id and same service names in both runs.
    let mut pa = publish(&run_a, 0, 300, &[]);
    let mut pb = publish(&run_b, 0, 200, &[]);
    let la = sub_a.wait_line("subscribed", T);
    let lb = sub_b.wait_line("subscribed", T);
    assert_eq!(field_u64(&la, "received"), 300, "{la}");
    assert_eq!(field_u64(&lb, "received"), 200, "{lb}");
    assert_eq!(field_u64(&la, "out_of_order"), 0, "{la}");
    assert_eq!(field_u64(&lb, "out_of_order"), 0, "{lb}");
    // Each subscriber checks every float against its own run's publisher, so any crossing shows.
    assert_eq!(field_u64(&la, "corrupted"), 0, "{la}");
    assert_eq!(field_u64(&lb, "corrupted"), 0, "{lb}");
    assert!(pa.wait_exit(T).success() && pb.wait_exit(T).success());
    assert!(sub_a.wait_exit(T).success() && sub_b.wait_exit(T).success());
    for run in [&run_a, &run_b] {
        let left = run.leftover_files();
        assert!(left.is_empty(), "files of {run} remain: {left:?}");
    }
}

#[test]
fn a_sample_with_another_wire_version_is_refused_with_both_versions_named() {
    let run = RunId::unique("wire");
    let mut sub = subscribe(&run, 1, 5, &["--idle-timeout-s", "3"]);
    sub.wait_line("ready", T);
    let mut bad = publish(&run, 0, 5, &["--wire-version", "99"]);
    let line = sub.wait_line("subscribed", T);
    assert_eq!(field_u64(&line, "received"), 0, "{line}");
    assert_eq!(field_u64(&line, "refused"), 5, "{line}");
    sub.wait_exit(T);
    let err = sub.stderr_text();
    assert!(err.contains("wire version 99"), "{err}");
    assert!(err.contains(&format!("wire version {}", dribble_core::WIRE_VERSION)), "{err}");
    bad.wait_exit(T);
}

#[test]
fn after_sigint_no_file_of_the_run_remains() {
    let run = RunId::unique("sigint");
    let mut sub = subscribe(&run, 1, 0, &["--idle-timeout-s", "60"]);
    sub.wait_line("ready", T);
    let mut publisher = publish(&run, 0, 0, &["--pace-ms", "1"]);
    publisher.wait_line("ready", T);
    let mut w = peer(&run, &["weights-publish", "--version", "1", "--hold-s", "60"]);
    w.wait_line("published", T);
    std::thread::sleep(Duration::from_millis(200));
    assert!(!run.leftover_files().is_empty(), "the run should have files while it runs");
    for p in [&publisher, &sub, &w] {
        p.signal(libc::SIGINT);
    }
    for p in [&mut publisher, &mut sub, &mut w] {
        assert!(p.wait_exit(T).success(), "{}", p.report());
    }
    let left = run.leftover_files();
    assert!(left.is_empty(), "files of the run remain after SIGINT: {left:?}");
}
