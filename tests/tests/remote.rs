//! Workers on other hosts over Zenoh, with the real binaries: `broker train` with
//! `remote.listen`, `broker join` on the "other" host, the gateways between them.
//!
//! - Over loopback (any user): a host joins over mutual TLS, its chunks reach the learner, its
//!   weights version advances, and it leaves when the run ends; a host with another wire
//!   version, a wrong password or a certificate from another CA is refused, and the learner logs
//!   or counts each.
//! - Over network namespaces (root only, as CI runs): the learner and two worker hosts, each with
//!   its own network, IPC and mount namespaces; a link down past the lease drops that host and
//!   training goes on; the link back up rejoins it with the newest weights; a host on a slow
//!   link does not hold the learner up.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use dribble_tests::netns::Hosts;
use dribble_tests::{fields, read_json, Proc};

const T: Duration = Duration::from_secs(180);

fn broker_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_transport-peer")).with_file_name("broker")
}

/// The pendulum task, small networks, an unlimited run (stopped by the test).
fn config(listen: &str, certs: &Path, workers: usize, remote_workers: usize) -> String {
    format!(
        r#"
[run]
name = "remote"
workers = {workers}
max_iterations = 0
checkpoint_every = 1000
learner_threads = 1

[env]
kind = "pendulum"
envs_per_worker = 4
horizon = 64

[ppo]
epochs = 2
minibatches = 2

[model]
actor_hidden = [16, 16]
critic_hidden = [16, 16]

[remote]
listen = "{listen}"
certs_dir = "{}"
remote_workers = {remote_workers}
"#,
        certs.display()
    )
}

fn certs(dir: &Path, learner_address: &str, hosts: &str) -> PathBuf {
    let out = dir.join("certs");
    let status = Command::new(broker_bin())
        .args(["certs", "--out"])
        .arg(&out)
        .args(["--learner-address", learner_address, "--hosts", hosts])
        .output()
        .expect("broker certs");
    assert!(status.status.success(), "broker certs: {}", String::from_utf8_lossy(&status.stderr));
    out
}

/// A certificates directory for `host` whose key pair comes from another CA (the run's CA is
/// trusted, so only the learner can refuse it).
fn foreign_certs(dir: &Path, run_certs: &Path, host: &str) -> PathBuf {
    let other = dir.join("foreign");
    let out = Command::new(broker_bin())
        .args(["certs", "--out"])
        .arg(&other)
        .args(["--learner-address", "127.0.0.1", "--hosts", host])
        .output()
        .expect("broker certs");
    assert!(out.status.success());
    std::fs::copy(run_certs.join("ca.pem"), other.join("ca.pem.run")).expect("copy");
    std::fs::rename(other.join("ca.pem.run"), other.join("ca.pem")).expect("rename");
    std::fs::copy(run_certs.join(format!("{host}.password")), other.join(format!("{host}.password.run"))).expect("copy");
    std::fs::rename(other.join(format!("{host}.password.run")), other.join(format!("{host}.password"))).expect("rename");
    other
}

/// The run's certificates for `host` with a wrong password.
fn wrong_password(dir: &Path, run_certs: &Path, host: &str) -> PathBuf {
    let out = dir.join("badpw");
    std::fs::create_dir_all(&out).expect("mkdir");
    for f in ["ca.pem".to_owned(), format!("{host}.pem"), format!("{host}.key")] {
        std::fs::copy(run_certs.join(&f), out.join(&f)).expect("copy");
    }
    std::fs::write(out.join(format!("{host}.password")), format!("{host}:not-the-password\n")).expect("write");
    out
}

/// A temporary directory, kept when `DRIBBLE_KEEP_TEST_DIR` is set (to read the logs).
fn tempdir() -> tempfile::TempDir {
    let keep = std::env::var_os("DRIBBLE_KEEP_TEST_DIR").is_some();
    tempfile::Builder::new().prefix("dribble-remote-").disable_cleanup(keep).tempdir().expect("tempdir")
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").expect("bind").local_addr().expect("addr").port()
}

fn tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

struct Run {
    dir: PathBuf,
    id: String,
}

impl Run {
    fn status(&self) -> serde_json::Value {
        read_json(&self.dir.join("remote.json"))
    }

    fn host(&self, h: &str) -> serde_json::Value {
        self.status()["hosts"][h].clone()
    }

    fn iterations(&self) -> usize {
        std::fs::read_to_string(self.dir.join("metrics.csv")).map(|t| t.lines().count().saturating_sub(1)).unwrap_or(0)
    }

    fn logs(&self) -> String {
        let mut out = String::new();
        for name in ["gateway.log", "learner.log", "worker-0.log"] {
            out.push_str(&format!("--- {name}\n{}\n", tail(&self.dir.join("logs").join(name), 20)));
        }
        out.push_str(&format!("--- remote.json\n{}\n", self.status()));
        out
    }
}

fn start_train(cmd: Command, dir: &Path) -> (Proc, Run) {
    start_train_with(cmd, dir, &[])
}

fn start_train_with(mut cmd: Command, dir: &Path, extra: &[&str]) -> (Proc, Run) {
    cmd.current_dir(dir).args(["train", "--config", "config.toml", "--runs-dir"]).arg(dir.join("runs")).args(extra);
    let mut p = Proc::spawn(cmd);
    let f = fields(&p.wait_line("event=run_dir", T));
    let dir = PathBuf::from(&f["path"]);
    let f = fields(&p.wait_line("event=remote_listening", T));
    (p, Run { dir, id: f["run_id"].clone() })
}

fn join_args(cmd: &mut Command, endpoint: &str, run: &Run, host: &str, certs: &Path, runs: &Path) {
    cmd.args(["join", endpoint, "--run", &run.id, "--host", host, "--workers", "1", "--certs"]).arg(certs).arg("--runs-dir").arg(runs);
}

fn wait_for(what: &str, timeout: Duration, context: impl Fn() -> String, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + timeout;
    while !cond() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}\n{}", context());
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn u(v: &serde_json::Value) -> u64 {
    v.as_u64().unwrap_or(0)
}

/// A host started before its run (`broker join --run <id>` first, the learner `broker train
/// --run-id <id>` later): it waits for the unreachable learner — saying so, neither exiting nor
/// giving up — and joins once the run listens; its chunks make the run's iterations (the run
/// waits for its remote worker), and the run's end stops it.
#[test]
fn a_host_started_before_its_run_waits_for_the_learner_and_joins_once_it_listens() {
    let tmp = tempdir();
    let certs = certs(tmp.path(), "127.0.0.1", "hostb");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    std::fs::write(tmp.path().join("config.toml"), config(&endpoint, &certs, 1, 1)).expect("config");
    let id = format!("late-{}", std::process::id());
    let mut join = Command::new(broker_bin());
    join_args(&mut join, &endpoint, &Run { dir: PathBuf::new(), id: id.clone() }, "hostb", &certs, &tmp.path().join("hosts"));
    let mut host = Proc::spawn(join);
    let host_dir = PathBuf::from(&fields(&host.wait_line("event=run_dir", T))["path"]);
    let gw = || std::fs::read_to_string(host_dir.join("logs/gateway.log")).unwrap_or_default();
    // No learner yet: after 10 s the gateway says it waits (and is still there).
    wait_for(
        "the host saying it waits for the learner",
        T,
        || format!("{}\n{}", gw(), host.report()),
        || gw().contains("gateway: waiting for the learner at"),
    );
    assert!(!gw().contains("joined run"), "{}", gw());

    let (mut train, run) = start_train_with(Command::new(broker_bin()), tmp.path(), &["--run-id", &id]);
    assert_eq!(run.id, id, "the run took the given id");
    let ctx = || format!("{}\n--- host gateway\n{}", run.logs(), tail(&host_dir.join("logs/gateway.log"), 20));
    wait_for("the late learner's host joining", T, ctx, || gw().contains(&format!("gateway: joined run {id} as hostb")));
    wait_for("the host's chunks at the learner", T, ctx, || u(&run.host("hostb")["chunks"]) >= 3);
    wait_for("iterations made with the host's chunks", T, ctx, || run.iterations() >= 2);
    let h = run.host("hostb");
    assert_eq!((u(&h["refused"]), h["joined"].as_bool()), (0, Some(true)), "{}", ctx());

    // A second run under the same id while this one lives is refused, naming it.
    let mut twin = Command::new(broker_bin());
    twin.current_dir(tmp.path()).args(["train", "--config", "config.toml", "--run-id", &id, "--runs-dir"]).arg(tmp.path().join("runs2"));
    let out = twin.output().expect("a second broker train");
    assert!(!out.status.success(), "a second run took a live run's id");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("run {id} is already running")), "{err}");

    train.signal(libc::SIGINT);
    assert!(train.wait_exit(T).success(), "{}", train.report());
    assert!(host.wait_exit(T).success(), "{}", host.report());
    assert!(host.stderr_text().contains("the run is over"), "{}", host.report());
}

#[test]
fn a_host_joins_over_mutual_tls_trains_and_impostors_are_refused() {
    let tmp = tempdir();
    let certs = certs(tmp.path(), "127.0.0.1", "hostb,hostc");
    let endpoint = format!("tls/127.0.0.1:{}", free_port());
    std::fs::write(tmp.path().join("config.toml"), config(&endpoint, &certs, 2, 1)).expect("config");
    let (mut train, run) = start_train(Command::new(broker_bin()), tmp.path());

    let mut join = Command::new(broker_bin());
    join_args(&mut join, &endpoint, &run, "hostb", &certs, &tmp.path().join("hosts"));
    let mut host = Proc::spawn(join);
    let host_dir = PathBuf::from(&fields(&host.wait_line("event=run_dir", T))["path"]);
    let host_status = || read_json(&host_dir.join("remote.json"));
    let ctx = || format!("{}\n--- host gateway\n{}\n{}", run.logs(), tail(&host_dir.join("logs/gateway.log"), 20), host_status());

    wait_for("the host's chunks at the learner", T, ctx, || u(&run.host("hostb")["chunks"]) >= 5);
    let v0 = u(&host_status()["weights_version"]);
    wait_for("the host's weights version to advance", T, ctx, || u(&host_status()["weights_version"]) >= v0 + 3);
    let h = run.host("hostb");
    assert_eq!((u(&h["gaps"]), u(&h["refused"]), h["joined"].as_bool()), (0, 0, Some(true)), "{}", ctx());
    assert_eq!(u(&h["slot"]), 0);
    assert!(std::fs::read_to_string(host_dir.join("logs/worker-64.log")).is_ok(), "the host's worker runs as id 64\n{}", ctx());

    // Another wire version: refused at the join, named, counted, not retried (exit 2).
    let gateway_host = |certs: &Path, name: &str, extra: &[&str]| {
        let dir = tmp.path().join(format!("gw-{name}"));
        std::fs::create_dir_all(&dir).expect("mkdir");
        let mut c = Command::new(broker_bin());
        c.args(["gateway-host", "--endpoint", &endpoint, "--run", &run.id, "--host", "hostc", "--workers", "1", "--certs"])
            .arg(certs)
            .arg("--dir")
            .arg(&dir)
            .args(["--local-run", &format!("imp{}-{name}", std::process::id())])
            .args(extra);
        Proc::spawn(c)
    };
    let mut old = gateway_host(&certs, "wire", &["--wire-version", "3"]);
    assert_eq!(old.wait_exit(T).code(), Some(2), "{}", old.report());
    assert!(old.stderr_text().contains("wire version 3 refused"), "{}", old.report());
    wait_for("the refused join counted", T, ctx, || u(&run.status()["refused_joins"]) >= 1);

    // A wrong password and a certificate from another CA, through `broker join` as a user runs
    // it: each host is told the cause within a few tries and gives up with exit 2, leaving no
    // file; the learner logs the refusal (naming the host where it can) and counts it.
    let gw_log = run.dir.join("logs/gateway.log");
    let log_has = |s: &str| std::fs::read_to_string(&gw_log).unwrap_or_default().contains(s);
    for (name, dir, cause, said) in [
        ("badpw", wrong_password(tmp.path(), &certs, "hostc"), "password", "refused this host's password"),
        ("foreign", foreign_certs(tmp.path(), &certs, "hostc"), "certificate", "refused this host's certificate"),
    ] {
        let mut c = Command::new(broker_bin());
        join_args(&mut c, &endpoint, &run, "hostc", &dir, &tmp.path().join(format!("hosts-{name}")));
        let mut refused = Proc::spawn(c);
        let local = dribble_core::RunId::new(&fields(&refused.wait_line("event=run_dir", T))["run_id"]).expect("id");
        assert_eq!(refused.wait_exit(T).code(), Some(2), "{name}: {}", refused.report());
        let err = refused.stderr_text();
        assert!(err.contains(said) && err.contains("gave up after 3 refused links"), "{name}: {}", refused.report());
        let mut left = local.leftover_files();
        left.extend(Some(dribble_core::heartbeat::path(&local, "gateway")).filter(|p| p.exists()));
        assert!(left.is_empty(), "{name}: files left {left:?}");
        wait_for(&format!("the learner counting the refused {cause}"), T, ctx, || u(&run.status()[format!("refused_{cause}s")]) >= 1);
    }
    assert!(log_has("refused a host's link (password): wrong password; the host is hostc"), "{}", ctx());
    assert!(log_has("refused a TLS link from 127.0.0.1:") && log_has("invalid peer certificate"), "{}", ctx());
    assert!(!log_has("open file limit"), "the misleading hint is gone\n{}", ctx());
    assert!(run.host("hostc").is_null(), "an impostor joined\n{}", ctx());

    // Valid credentials, forbidden keys: hostc puts rollouts as hostb and puts weights. The ACL
    // drops both at the learner, which counts each denied put (a forged frame under hostb's key
    // would count as refused).
    let denied = |r: &Run| u(&r.status()["acl_denied"]["Put"]);
    let denied_before = denied(&run);
    let forge = Command::new(PathBuf::from(env!("CARGO_BIN_EXE_remote-bench")))
        .args(["forge", "--endpoint", &endpoint, "--certs"])
        .arg(&certs)
        .args(["--host", "hostc", "--victim", "hostb", "--run", &run.id, "--seconds", "4"])
        .output()
        .expect("remote-bench forge");
    assert!(forge.status.success(), "{}", String::from_utf8_lossy(&forge.stderr));
    let forged: u64 = fields(String::from_utf8_lossy(&forge.stdout).lines().find(|l| l.starts_with("forged=")).expect("forged="))["forged"]
        .parse()
        .expect("count");
    assert!(forged > 0, "the impostor never put");
    wait_for("the learner counting the forged rollouts as denied puts", T, ctx, || denied(&run) >= denied_before + forged);
    let h = run.host("hostb");
    assert_eq!((u(&h["refused"]), u(&h["gaps"])), (0, 0), "a forged chunk reached the learner\n{}", ctx());
    assert!(!tail(&host_dir.join("logs/gateway.log"), 200).contains("refused weights"), "forged weights reached hostb\n{}", ctx());

    // A joined host stopped as users stop it: Ctrl-C (SIGINT to its process group), and
    // SIGTERM to `timeout` around it. Each time the gateway and the worker stop on their own
    // (their stop lines, and the host's stop line saying that none needed the broker's
    // SIGKILL), join exits 0 within 10 s of the signal and no file of the host is left.
    for under_timeout in [false, true] {
        let mut c = if under_timeout {
            let mut c = Command::new("timeout");
            c.arg("600").arg(broker_bin());
            c
        } else {
            Command::new(broker_bin())
        };
        join_args(&mut c, &endpoint, &run, "hostc", &certs, &tmp.path().join(format!("hosts-stop-{under_timeout}")));
        std::os::unix::process::CommandExt::process_group(&mut c, 0);
        let mut p = Proc::spawn(c);
        let f = fields(&p.wait_line("event=run_dir", T));
        let (dir, local) = (PathBuf::from(&f["path"]), dribble_core::RunId::new(&f["run_id"]).expect("id"));
        let chunks = u(&run.host("hostc")["chunks"]);
        wait_for("hostc's chunks at the learner", T, ctx, || u(&run.host("hostc")["chunks"]) >= chunks + 2);
        let (how, sig) = if under_timeout { ("SIGTERM to timeout", libc::SIGTERM) } else { ("Ctrl-C", libc::SIGINT) };
        let signalled = std::time::Instant::now();
        if under_timeout {
            p.signal(sig);
        } else {
            // SAFETY: kill(2) on the process group this test started.
            unsafe { libc::kill(-(p.pid() as i32), sig) };
        }
        assert!(p.wait_exit(T).success(), "{how}: {}", p.report());
        let took = signalled.elapsed();
        assert!(took <= Duration::from_secs(10), "{how}: join took {took:?} to stop\n{}", p.report());
        assert!(p.stderr_text().contains("children stopped on their own in"), "{how}: {}", p.report());
        let w = u(&read_json(&dir.join("join.json"))["worker_base"]);
        let gw = std::fs::read_to_string(dir.join("logs/gateway.log")).unwrap_or_default();
        let worker = std::fs::read_to_string(dir.join(format!("logs/worker-{w}.log"))).unwrap_or_default();
        assert!(gw.contains("gateway: stopped by SIG"), "{how}: gateway.log\n{gw}\n{}", p.report());
        assert!(worker.contains(&format!("worker {w} stopped by SIG")), "{how}: worker-{w}.log\n{worker}\n{}", p.report());
        assert!(p.stderr_text().contains("host hostc stopped (interrupted)"), "{how}: {}", p.report());
        let mut left = local.leftover_files();
        let labels = ["gateway".to_owned(), format!("worker-{w}")];
        left.extend(labels.iter().map(|l| dribble_core::heartbeat::path(&local, l)).filter(|p| p.exists()));
        assert!(left.is_empty(), "{how}: files left {left:?}");
    }

    // The run ends: the host hears of it and stops by itself.
    train.signal(libc::SIGINT);
    assert!(train.wait_exit(T).success(), "{}", train.report());
    assert!(host.wait_exit(T).success(), "{}", host.report());
    assert!(host.stderr_text().contains("the run is over"), "{}", host.report());
    assert!(run.iterations() > 0);
    // The impostor's gateway was started without a broker: remove its heartbeat file.
    let _ = std::fs::remove_file(dribble_core::heartbeat::path(
        &dribble_core::RunId::new(&format!("imp{}-wire", std::process::id())).expect("id"),
        "gateway",
    ));
}

#[test]
fn hosts_in_network_namespaces_train_drop_out_on_link_loss_and_rejoin() {
    if let Some(why) = dribble_tests::netns::unavailable() {
        eprintln!("SKIPPED: the multi-host test {why}");
        assert!(std::env::var_os("DRIBBLE_REQUIRE_MULTIHOST").is_none(), "DRIBBLE_REQUIRE_MULTIHOST is set but the test {why}");
        return;
    }
    let tmp = tempdir();
    let hosts = Hosts::new(&["learner", "a", "b"]);
    // The learner listens on its end of both links; each host dials its own.
    let (via_a, via_b) = (hosts.hub_address("a"), hosts.hub_address("b"));
    let certs = certs(tmp.path(), &format!("{via_a},{via_b}"), "a,b");
    // One worker on the learner host, one on each other host; a batch is 3 chunks from anyone.
    std::fs::write(tmp.path().join("config.toml"), config("tls/0.0.0.0:7447", &certs, 3, 2)).expect("config");
    let (mut train, run) = start_train(hosts.command("learner", &broker_bin(), tmp.path()), tmp.path());

    let mut joined = Vec::new();
    for h in ["a", "b"] {
        let mut c = hosts.command(h, &broker_bin(), tmp.path());
        join_args(&mut c, &format!("tls/{}:7447", hosts.hub_address(h)), &run, h, &certs, &tmp.path().join(format!("host-{h}")));
        let mut p = Proc::spawn(c);
        let dir = PathBuf::from(&fields(&p.wait_line("event=run_dir", T))["path"]);
        joined.push((p, dir));
    }
    let version_on = |i: usize| u(&read_json(&joined[i].1.join("remote.json"))["weights_version"]);
    let ctx = || {
        let mut s = run.logs();
        for (i, (_, d)) in joined.iter().enumerate() {
            s.push_str(&format!(
                "--- host {i} gateway\n{}\n{}\n",
                tail(&d.join("logs/gateway.log"), 15),
                read_json(&d.join("remote.json"))
            ));
        }
        s
    };
    for h in ["a", "b"] {
        wait_for(&format!("chunks from host {h}"), T, ctx, || u(&run.host(h)["chunks"]) >= 3);
    }
    let (va, vb) = (version_on(0), version_on(1));
    wait_for("the weights version to advance on both hosts", T, ctx, || version_on(0) >= va + 3 && version_on(1) >= vb + 3);

    // Host a's link goes down for longer than the block timeout and the lease: a is dropped,
    // training goes on with the learner host's worker and host b.
    hosts.set_link("a", false);
    let down = Instant::now();
    wait_for("host a dropped", T, ctx, || u(&run.host("a")["drops"]) >= 1 && run.host("a")["joined"] == false);
    let (it, b_chunks) = (run.iterations(), u(&run.host("b")["chunks"]));
    wait_for("training to go on without host a", T, ctx, || run.iterations() >= it + 5 && u(&run.host("b")["chunks"]) > b_chunks);
    assert!(down.elapsed() > Duration::from_secs(5), "dropped after {:?}, within the block timeout", down.elapsed());
    let a_chunks = u(&run.host("a")["chunks"]);

    // The link comes back: a rejoins, gets the newest weights and contributes again.
    hosts.set_link("a", true);
    wait_for("host a rejoined", T, ctx, || u(&run.host("a")["joins"]) >= 2 && run.host("a")["joined"] == true);
    let v = u(&run.status()["weights_version"]);
    wait_for("host a's chunks and weights after the rejoin", T, ctx, || u(&run.host("a")["chunks"]) > a_chunks + 2 && version_on(0) >= v);
    assert!(u(&read_json(&joined[0].1.join("remote.json"))["joins"]) >= 2, "{}", ctx());
    assert_eq!(u(&run.host("b")["drops"]), 0, "host b never lost its link\n{}", ctx());
    assert_eq!(u(&run.host("b")["gaps"]), 0, "{}", ctx());

    // A slow host cannot stall the learner: host b's link is cut to 2 Mbit/s (tbf).
    hosts.rate_limit("b", "2mbit");
    let it = run.iterations();
    wait_for("training to go on beside a slow host", T, ctx, || run.iterations() >= it + 20);

    train.signal(libc::SIGINT);
    assert!(train.wait_exit(T).success(), "{}", train.report());
    for (p, _) in &mut joined {
        assert!(p.wait_exit(T).success(), "{}", p.report());
    }
}
