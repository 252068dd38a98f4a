//! Other hosts' workers: the learner host's gateway child (`broker train` with `remote.listen`)
//! and `broker join`, which runs a worker host: its gateway plus N sim workers on the host's own
//! iceoryx2 domain. The gateways themselves are in `dribble-remote`.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use dribble_core::RunId;
use dribble_task::config::TrainConfig;

use crate::{die_with_parent, log_file, sibling_binary, timestamp, worker_child, BadInput, Outcome, Spawned, Supervised};

/// The line a worker host runs to join run `run_id` (printed by `broker train`).
#[must_use]
pub fn join_command(cfg: &TrainConfig, run_id: &RunId) -> String {
    format!(
        "target/release/broker join {} --run {run_id} --host <HOST> --workers <N> --certs <DIR with ca.pem, HOST.pem, HOST.key, HOST.password>",
        cfg.remote.listen
    )
}

fn child_with_log(label: &str, run: &RunId, log: PathBuf, args: Vec<String>) -> Result<Supervised> {
    let bin = std::env::current_exe()?;
    let child_log = log.clone();
    Ok(Supervised::new(
        label.to_owned(),
        run,
        log,
        Box::new(move || {
            let log = log_file(&child_log)?;
            let child =
                die_with_parent(&mut Command::new(&bin)).args(&args).stdout(log.try_clone()?).stderr(log).stdin(Stdio::null()).spawn()?;
            Ok(Spawned { child, tee: None })
        }),
    ))
}

/// The learner host's gateway as a supervised child of `broker train`.
pub(crate) fn learner_gateway_child(run_dir: &Path, run_id: &RunId) -> Result<Supervised> {
    let args = vec!["gateway-learner".into(), "--run-dir".into(), run_dir.display().to_string(), "--run-id".into(), run_id.to_string()];
    child_with_log("gateway", run_id, run_dir.join("logs").join("gateway.log"), args)
}

/// What `broker join` was asked.
#[derive(Debug, Clone)]
pub struct JoinArgs {
    /// The learner's endpoint.
    pub endpoint: String,
    /// The run id printed by `broker train`.
    pub run: String,
    /// This host's name (its certificate's CN).
    pub host: String,
    /// Sim-worker processes to run here.
    pub workers: u32,
    /// The host's certificates.
    pub certs: PathBuf,
    /// Where the host's run directory is created.
    pub runs_dir: PathBuf,
    /// Zenoh's block timeout, s.
    pub block_timeout_s: f64,
    /// Zenoh's link lease, s.
    pub lease_s: f64,
    /// Refused links before the host gives up (0: never).
    pub max_refusals: u32,
}

/// Runs `broker join`: the gateway, then (once joined) the workers, supervised until the run
/// is over or Ctrl-C. Returns the host's run directory.
pub fn join(args: &JoinArgs) -> Result<PathBuf> {
    dribble_remote::certs::check_host_name(&args.host).map_err(|e| BadInput(format!("--host: {e}")))?;
    if !(1..=64).contains(&args.workers) {
        return Err(BadInput(format!("--workers = {} is not allowed: 1 to 64", args.workers)).into());
    }
    if !args.endpoint.starts_with("tls/") {
        return Err(BadInput(format!("endpoint {:?} is not allowed: tls/<address>:<port> (mutual TLS only)", args.endpoint)).into());
    }
    dribble_core::RunId::new(&args.run).map_err(|e| BadInput(format!("--run {:?}: {e}", args.run)))?;
    let certs = args.certs.canonicalize().map_err(|e| BadInput(format!("--certs {}: {e}", args.certs.display())))?;
    for f in ["ca.pem".to_owned(), format!("{}.pem", args.host), format!("{}.key", args.host), format!("{}.password", args.host)] {
        if !certs.join(&f).is_file() {
            return Err(BadInput(format!(
                "--certs {}: {f} is missing (copy it from the learner host's `broker certs` output)",
                certs.display()
            ))
            .into());
        }
    }
    let dir = args.runs_dir.join(format!("join-{}-{}", args.host, timestamp()));
    fs::create_dir_all(dir.join("logs")).with_context(|| format!("create {}", dir.display()))?;
    let dir = dir.canonicalize()?;
    let local_run = RunId::unique(&args.host);
    dribble_core::signals::install();
    dribble_core::note!(
        "broker: joining run {} at {} as {} with {} workers ({})",
        args.run,
        args.endpoint,
        args.host,
        args.workers,
        dir.display()
    );
    dribble_core::say!("event=run_dir path={} run_id={local_run}", dir.display());

    let gw_args = vec![
        "gateway-host".into(),
        "--endpoint".into(),
        args.endpoint.clone(),
        "--run".into(),
        args.run.clone(),
        "--host".into(),
        args.host.clone(),
        "--workers".into(),
        args.workers.to_string(),
        "--certs".into(),
        certs.display().to_string(),
        "--dir".into(),
        dir.display().to_string(),
        "--local-run".into(),
        local_run.to_string(),
        "--block-timeout-s".into(),
        args.block_timeout_s.to_string(),
        "--lease-s".into(),
        args.lease_s.to_string(),
        "--max-refusals".into(),
        args.max_refusals.to_string(),
    ];
    let mut gateway = child_with_log("gateway", &local_run, dir.join("logs").join("gateway.log"), gw_args)?;
    gateway.primary = true;
    gateway.start()?;
    let mut children = vec![gateway];

    // The workers need the run's config, which the gateway receives when it has joined.
    let config_path = dir.join("config.toml");
    let mut report = Instant::now();
    while !config_path.exists() {
        if crate::stop_requested() {
            // Stopped before the join: the gateway's heartbeat and files go too.
            let (leftover, stopped) = crate::stop_and_clean(&mut children, &local_run);
            dribble_core::note!(
                "broker: host {} stopped (interrupted before joining); {}; shared-memory files left: {leftover}",
                args.host,
                stopped.line()
            );
            return Ok(dir);
        }
        if let Some(Spawned { child, .. }) = children[0].child.as_mut() {
            if let Some(status) = child.try_wait()? {
                let why = crate::last_error_line(&children[0].log).unwrap_or_else(|| crate::describe(status));
                let why = why.strip_prefix("error: ").unwrap_or(&why).to_owned();
                let log = children[0].log.clone();
                // A refused host leaves nothing behind either (the gateway's heartbeat file).
                crate::stop_and_clean(&mut children, &local_run);
                return Err(BadInput(format!("the gateway could not join: {why}; see {}", log.display())).into());
            }
        }
        if report.elapsed() > Duration::from_secs(10) {
            report = Instant::now();
            dribble_core::note!("broker: waiting for the learner at {}", args.endpoint);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let cfg = TrainConfig::from_toml(&fs::read_to_string(&config_path)?).map_err(|e| anyhow::anyhow!("the run's config: {e}"))?;
    let join: serde_json::Value = serde_json::from_str(&fs::read_to_string(dir.join("join.json"))?)?;
    let base = join["worker_base"].as_u64().context("join.json: worker_base")? as u32;
    let worker_bin = sibling_binary("sim-worker")?;
    for i in 0..args.workers {
        let mut w = worker_child(&worker_bin, &config_path, &local_run, base + i, &dir.join("logs"));
        w.start()?;
        children.push(w);
    }
    let (outcome, leftover, stopped) = crate::supervise_to_the_end(&mut children, &cfg.run, &local_run);
    dribble_core::note!(
        "broker: host {} stopped ({}); {}; shared-memory files left: {leftover}",
        args.host,
        match &outcome {
            Ok(Outcome::Finished) => "the run is over",
            Ok(Outcome::Interrupted) => "interrupted",
            Err(_) => "error",
        },
        stopped.line()
    );
    outcome?;
    Ok(dir)
}
