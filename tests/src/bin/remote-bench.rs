//! Remote-host benchmark (root; everything inside network namespaces it makes and removes):
//!
//! 1. **Zenoh's own throughput** over the namespace link with the gateways' session configs
//!    (mutual TLS, user/password, the learner's ACL), `Block`, messages of one rollout chunk:
//!    the peer row.
//! 2. **The gateway path** at full speed: flood publishers on the worker host's iceoryx2 →
//!    host gateway → Zenoh → learner gateway → the learner host's iceoryx2 → a drain, chunks of
//!    the same size: rollout bandwidth, and its ratio to (1). Budget ≥ 0.8, nothing lost.
//! 3. **Training**: `broker train` with W workers on the learner host against the same W
//!    workers on the other host (`broker join`), env steps/s of each and the ratio; the weights
//!    latency to the remote host (learner publish → republished there) from its gateway.
//!
//! Run: `target/release/remote-bench [--config configs/dribble-stage1.toml] [--iterations 12]`
//! (about 3 minutes). The roles are this binary re-executed inside the namespaces.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use dribble_core::{Backpressure, RunId, Transport};
use dribble_task::config::TrainConfig;
use dribble_tests::netns::Hosts;
use dribble_tests::{fields, read_json, Proc};

/// Remote-host benchmark (Zenoh raw vs gateway path; training local vs remote).
#[derive(Parser, Debug)]
struct Args {
    /// Training config whose chunk size and task are measured.
    #[arg(long, default_value = "configs/dribble-stage1.toml")]
    config: PathBuf,
    /// Worker processes in the training comparison.
    #[arg(long, default_value_t = 2)]
    workers: usize,
    /// PPO iterations per training run (the first two are not timed).
    #[arg(long, default_value_t = 12)]
    iterations: u64,
    /// Chunks through the raw link and the gateway path.
    #[arg(long, default_value_t = 3000)]
    chunks: u64,
    /// Measure the link and the gateway path only (no training runs).
    #[arg(long)]
    no_training: bool,
    #[command(subcommand)]
    role: Option<Role>,
}

#[derive(Subcommand, Debug)]
enum Role {
    /// Zenoh sink with the learner gateway's session config.
    RawSink {
        #[arg(long)]
        listen: String,
        #[arg(long)]
        certs: PathBuf,
        #[arg(long)]
        messages: u64,
    },
    /// Zenoh source with a host gateway's session config.
    RawSource {
        #[arg(long)]
        endpoint: String,
        #[arg(long)]
        certs: PathBuf,
        #[arg(long)]
        messages: u64,
        #[arg(long)]
        size: usize,
    },
    /// An impostor with valid credentials (the ACL test): puts rollouts under another host's
    /// key and weights, which only the learner may put.
    Forge {
        #[arg(long)]
        endpoint: String,
        #[arg(long)]
        certs: PathBuf,
        #[arg(long)]
        host: String,
        #[arg(long)]
        victim: String,
        #[arg(long)]
        run: String,
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
    },
    /// Takes `chunks` chunks off the learner host's rollout service as fast as they come.
    Drain {
        #[arg(long)]
        config: PathBuf,
        #[arg(long)]
        run: String,
        #[arg(long)]
        chunks: u64,
    },
    /// Publishes `chunks` chunks as worker `worker` on a host's rollout service.
    Flood {
        #[arg(long)]
        config: PathBuf,
        #[arg(long)]
        run: String,
        #[arg(long)]
        worker: u32,
        #[arg(long)]
        chunks: u64,
    },
}

const RUN: &str = "bench";

fn read_config(path: &Path) -> Result<TrainConfig> {
    TrainConfig::from_toml(&std::fs::read_to_string(path)?).map_err(|e| anyhow::anyhow!("{e}"))
}

fn run_role(role: Role) -> Result<()> {
    match role {
        Role::RawSink { listen, certs, messages } => {
            let (bytes, secs) = dribble_remote::probe::raw_sink(&listen, &certs, RUN, messages, Duration::from_secs(300))?;
            dribble_core::say!("raw bytes={bytes} secs={secs}");
        }
        Role::RawSource { endpoint, certs, messages, size } => {
            dribble_remote::probe::raw_source(&endpoint, &certs, "w", RUN, messages, size)?;
        }
        Role::Forge { endpoint, certs, host, victim, run, seconds } => {
            dribble_remote::probe::forge(&endpoint, &certs, &host, &victim, &run, seconds)?;
        }
        Role::Drain { config, run, chunks } => {
            let cfg = read_config(&config)?;
            let t = Transport::open(&RunId::new(&run)?, "drain")?;
            let mut sub = t.rollout_subscriber(&cfg.rollout_spec())?;
            dribble_core::say!("drain_ready=1");
            let (mut n, mut bytes, mut first) = (0u64, 0u64, None::<Instant>);
            while n < chunks {
                if let Some(s) = sub.receive_timeout(Duration::from_secs(60))? {
                    first.get_or_insert_with(Instant::now);
                    bytes += std::mem::size_of_val(s.payload()) as u64;
                    n += 1;
                } else {
                    bail!("drained {n} of {chunks} chunks, then nothing for 60 s");
                }
            }
            let secs = first.map_or(0.0, |t| t.elapsed().as_secs_f64());
            dribble_core::say!("drain bytes={bytes} secs={secs} gaps={} refused={}", sub.gaps(), sub.refused());
        }
        Role::Flood { config, run, worker, chunks } => {
            let cfg = read_config(&config)?;
            let t = Transport::open(&RunId::new(&run)?, &format!("flood-{worker}"))?;
            let mut p = t.rollout_publisher(&cfg.rollout_spec(), worker, Backpressure::Block)?;
            // Chunks as they lie in shared memory: the gateways' capacity is measured, not a
            // producer's (filling 1.5 MiB per chunk would take a core of the two away).
            for _ in 0..chunks {
                p.loan()?.send()?;
            }
        }
    }
    Ok(())
}

fn me() -> PathBuf {
    std::env::current_exe().expect("current exe")
}

fn broker() -> PathBuf {
    me().with_file_name("broker")
}

fn gbit(bytes: u64, secs: f64) -> f64 {
    bytes as f64 * 8.0 / secs / 1e9
}

/// Mean env steps/s over the iterations after the first two (metrics.csv `charts/SPS`).
fn mean_sps(run_dir: &Path) -> Result<f64> {
    let text = std::fs::read_to_string(run_dir.join("metrics.csv")).context("metrics.csv")?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("header")?.split(',').collect();
    let i = header.iter().position(|h| *h == "charts/SPS").context("no charts/SPS column")?;
    let v: Vec<f64> = lines.skip(2).filter_map(|l| l.split(',').nth(i)?.parse().ok()).collect();
    if v.is_empty() {
        bail!("fewer than 3 iterations in {}", run_dir.display());
    }
    Ok(v.iter().sum::<f64>() / v.len() as f64)
}

fn main() -> Result<()> {
    let args = Args::parse();
    if let Some(role) = args.role {
        return run_role(role);
    }
    if let Some(why) = dribble_tests::netns::unavailable() {
        bail!("remote-bench {why}");
    }
    let repo = std::env::current_dir()?;
    let config_path = repo.join(&args.config).canonicalize().with_context(|| format!("--config {}", args.config.display()))?;
    let tmp = tempfile_dir()?;
    let dir = tmp.as_path();
    let hosts = Hosts::new(&["learner", "w"]);
    let via = hosts.hub_address("w");
    let endpoint = format!("tls/{via}:7447");
    let certs = dir.join("certs");
    let out = Command::new(broker()).args(["certs", "--out"]).arg(&certs).args(["--learner-address", &via, "--hosts", "w"]).output()?;
    if !out.status.success() {
        bail!("broker certs: {}", String::from_utf8_lossy(&out.stderr));
    }

    // The run config: the task's, with the remote section pointing at this link.
    let mut cfg = read_config(&config_path)?;
    cfg.resolve_robot_path(config_path.parent(), Some(&repo)).map_err(|e| anyhow::anyhow!("{e}"))?;
    // The configs are written elsewhere: a relative stage-2 file is read from beside this one.
    let s2 = &cfg.curriculum.stage2_config;
    if !s2.is_empty() && Path::new(s2).is_relative() {
        cfg.curriculum.stage2_config = config_path.parent().unwrap_or(&repo).join(s2).display().to_string();
    }
    cfg.remote.listen = endpoint.clone();
    cfg.remote.certs_dir = certs.display().to_string();
    let chunk_bytes = cfg.rollout_spec().chunk_len * 4;
    dribble_core::note!("remote-bench: chunks of {:.2} MiB ({})", chunk_bytes as f64 / 1048576.0, args.config.display());

    // 1. Zenoh raw.
    let mut sink = Proc::spawn({
        let mut c = hosts.command("learner", &me(), dir);
        c.args(["raw-sink", "--listen", &endpoint, "--certs"]).arg(&certs).args(["--messages", &args.chunks.to_string()]);
        c
    });
    sink.wait_line("sink_ready", Duration::from_secs(60));
    let mut source = Proc::spawn({
        let mut c = hosts.command("w", &me(), dir);
        c.args(["raw-source", "--endpoint", &endpoint, "--certs"]).arg(&certs).args([
            "--messages",
            &args.chunks.to_string(),
            "--size",
            &chunk_bytes.to_string(),
        ]);
        c
    });
    let line = sink.wait_line("raw ", Duration::from_secs(300));
    let f = fields(&line);
    let (raw_bytes, raw_secs): (u64, f64) = (f["bytes"].parse()?, f["secs"].parse()?);
    let _ = source.wait_exit(Duration::from_secs(60));
    let raw = gbit(raw_bytes, raw_secs);
    dribble_core::note!("remote-bench: zenoh raw {raw:.2} Gbit/s");

    // 2. The gateway path at full speed.
    let run_dir = dir.join("gw-run");
    std::fs::create_dir_all(run_dir.join("logs"))?;
    let mut gw_cfg = cfg.clone();
    gw_cfg.remote.remote_workers = gw_cfg.run.workers;
    std::fs::write(run_dir.join("config.toml"), gw_cfg.to_toml())?;
    let learner_run = format!("{RUN}-l");
    let mut drain = Proc::spawn({
        let mut c = hosts.command("learner", &me(), dir);
        c.args(["drain", "--config"]).arg(run_dir.join("config.toml")).args(["--run", &learner_run, "--chunks", &args.chunks.to_string()]);
        c
    });
    drain.wait_line("drain_ready", Duration::from_secs(60));
    let _lgw = Proc::spawn({
        let mut c = hosts.command("learner", &broker(), dir);
        c.args(["gateway-learner", "--run-dir"]).arg(&run_dir).args(["--run-id", &learner_run]);
        c
    });
    let host_dir = dir.join("gw-host");
    std::fs::create_dir_all(&host_dir)?;
    let host_run = format!("{RUN}-w");
    let _hgw = Proc::spawn({
        let mut c = hosts.command("w", &broker(), dir);
        c.args(["gateway-host", "--endpoint", &endpoint, "--run", &learner_run, "--host", "w", "--workers", "2", "--certs"])
            .arg(&certs)
            .arg("--dir")
            .arg(&host_dir)
            .args(["--local-run", &host_run]);
        c
    });
    let join = host_dir.join("join.json");
    let t0 = Instant::now();
    while !join.exists() {
        if t0.elapsed() > Duration::from_secs(60) {
            bail!("the host gateway did not join");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let base = read_json(&join)["worker_base"].as_u64().context("worker_base")?;
    let per = args.chunks.div_ceil(2);
    let floods: Vec<Proc> = (0..2)
        .map(|i| {
            let mut c = hosts.command("w", &me(), dir);
            c.args(["flood", "--config"]).arg(host_dir.join("config.toml")).args([
                "--run",
                &host_run,
                "--worker",
                &(base + i).to_string(),
                "--chunks",
                &per.to_string(),
            ]);
            Proc::spawn(c)
        })
        .collect();
    let line = drain.wait_line("drain ", Duration::from_secs(300));
    let f = fields(&line);
    let (gw_bytes, gw_secs): (u64, f64) = (f["bytes"].parse()?, f["secs"].parse()?);
    let gw = gbit(gw_bytes, gw_secs);
    let status = read_json(&run_dir.join("remote.json"));
    let gaps = status["hosts"]["w"]["gaps"].as_u64().unwrap_or(0) + f["gaps"].parse::<u64>().unwrap_or(0);
    drop(floods);
    drop(_hgw);
    drop(_lgw);
    dribble_core::note!("remote-bench: gateway path {gw:.2} Gbit/s ({:.2} × raw), gaps {gaps}", gw / raw);

    if args.no_training {
        return Ok(());
    }
    // 3. Training: W workers on the learner host, then the same W on the other host.
    let train = |remote: bool| -> Result<(f64, serde_json::Value)> {
        let mut c = cfg.clone();
        c.run.workers = args.workers;
        c.run.max_iterations = args.iterations;
        c.run.max_env_steps = 0;
        c.run.init_from.clear();
        c.remote.remote_workers = if remote { args.workers } else { 0 };
        if !remote {
            // The baseline is a plain run: no gateway, nothing listening.
            c.remote.listen.clear();
            c.remote.certs_dir.clear();
        }
        let name = if remote { "remote" } else { "local" };
        let cdir = dir.join(format!("train-{name}"));
        std::fs::create_dir_all(&cdir)?;
        std::fs::write(cdir.join("config.toml"), c.to_toml())?;
        let mut tr = Proc::spawn({
            let mut cmd = hosts.command("learner", &broker(), &cdir);
            cmd.args(["train", "--config", "config.toml", "--name", name, "--runs-dir"]).arg(cdir.join("runs"));
            cmd
        });
        let run_dir = PathBuf::from(&fields(&tr.wait_line("event=run_dir", Duration::from_secs(120)))["path"]);
        let mut host = None;
        if remote {
            let id = fields(&tr.wait_line("event=remote_listening", Duration::from_secs(120)))["run_id"].clone();
            let mut cmd = hosts.command("w", &broker(), &cdir);
            cmd.args(["join", &endpoint, "--run", &id, "--host", "w", "--workers", &args.workers.to_string(), "--certs"])
                .arg(&certs)
                .arg("--runs-dir")
                .arg(cdir.join("host"));
            let mut p = Proc::spawn(cmd);
            let d = PathBuf::from(&fields(&p.wait_line("event=run_dir", Duration::from_secs(120)))["path"]);
            host = Some((p, d));
        }
        let st = tr.wait_exit(Duration::from_secs(1800));
        if !st.success() {
            bail!("training ({name}) failed:\n{}", tr.report());
        }
        let mut latency = serde_json::Value::Null;
        if let Some((mut p, d)) = host {
            let _ = p.wait_exit(Duration::from_secs(60));
            latency = read_json(&d.join("remote.json"));
        }
        Ok((mean_sps(&run_dir)?, latency))
    };
    let (local_sps, _) = train(false)?;
    dribble_core::note!("remote-bench: training, {} workers on the learner host: {local_sps:.0} env steps/s", args.workers);
    let (remote_sps, host_status) = train(true)?;
    let n = host_status["weights_received"].as_f64().unwrap_or(0.0).max(1.0);
    let lat_mean = host_status["weights_latency_sum_s"].as_f64().unwrap_or(f64::NAN) / n * 1e3;
    let lat_max = host_status["weights_latency_max_s"].as_f64().unwrap_or(f64::NAN) * 1e3;
    let sent = host_status["bytes_sent"].as_f64().unwrap_or(0.0);

    dribble_core::say!("| measurement | value | peer | ratio |");
    dribble_core::say!("|---|---|---|---|");
    dribble_core::say!(
        "| Zenoh raw, {:.2} MiB puts, mTLS + usrpwd + ACL, Block | {raw:.2} Gbit/s | — | — |",
        chunk_bytes as f64 / 1048576.0
    );
    dribble_core::say!("| gateway path (iceoryx2 → host gateway → Zenoh → learner gateway → iceoryx2), {} chunks, gaps {gaps} | {gw:.2} Gbit/s | Zenoh raw {raw:.2} Gbit/s | {:.2} |", args.chunks, gw / raw);
    dribble_core::say!(
        "| training, {} workers on the other host (`{}`) | {remote_sps:.0} env steps/s | same workers on the learner host: {local_sps:.0} | {:.2} |",
        args.workers,
        args.config.display(),
        remote_sps / local_sps
    );
    dribble_core::say!("| weights to the other host, learner publish → republished there ({n:.0} broadcasts) | mean {lat_mean:.2} ms, max {lat_max:.1} ms | — | — |");
    dribble_core::say!("| rollout bytes the other host sent during its training run | {:.1} MB | — | — |", sent / 1e6);
    Ok(())
}

/// A directory for this run under the system temp dir (removed by hand; it holds the logs).
fn tempfile_dir() -> Result<PathBuf> {
    let d = std::env::temp_dir().join(format!("remote-bench-{}", std::process::id()));
    std::fs::create_dir_all(&d)?;
    Ok(d)
}
