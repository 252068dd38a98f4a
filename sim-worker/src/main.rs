use clap::Parser;

/// A simulation worker process (started by the broker).
#[derive(Parser, Debug)]
struct Cli {
    /// The run's resolved config (TOML).
    #[arg(long)]
    config: std::path::PathBuf,
    /// Run id: the iceoryx2 isolation domain (not needed with --standalone-s).
    #[arg(long, default_value = "")]
    run_id: String,
    /// This worker's index, 0-based.
    #[arg(long, default_value_t = 0)]
    worker_id: u32,
    /// Benchmark mode: step and infer for this many seconds without transport or learner, then
    /// print `standalone_sps=<env steps per second>`.
    #[arg(long)]
    standalone_s: Option<f64>,
    /// With --standalone-s: override a config key, section.key=value (as `broker train --set`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

fn main() -> anyhow::Result<()> {
    dribble_core::signals::install();
    let cli = Cli::parse();
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    if let Some(seconds) = cli.standalone_s {
        let mut cfg = dribble_sim_worker::worker::load_config(&cli.config)?;
        for kv in &cli.set {
            cfg.set(kv)?;
        }
        if let Some(e) = cfg.validate().first() {
            anyhow::bail!("{e}");
        }
        let (sps, stats) = dribble_sim_worker::worker::run_standalone(&cfg, cli.worker_id, seconds)?;
        dribble_core::say!("standalone_sps={sps:.1}");
        dribble_core::say!("standalone {}", stats.line());
        // Peak resident memory of this process (Linux).
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        let hwm_kb: u64 =
            status.lines().find_map(|l| l.strip_prefix("VmHWM:")).and_then(|v| v.split_whitespace().next()?.parse().ok()).unwrap_or(0);
        dribble_core::say!("standalone_peak_rss_mib={}", hwm_kb / 1024);
        return Ok(());
    }
    let args = dribble_sim_worker::worker::WorkerArgs { config: cli.config, run_id: cli.run_id, worker_id: cli.worker_id };
    let result = dribble_sim_worker::worker::run(&args);
    if dribble_core::signals::termination_requested() {
        dribble_sim_worker::worker::linger_if_asked();
    }
    match result {
        Ok(_) => Ok(()),
        // A stop that came while starting or in a wait that gave up: a stop, not a failure.
        Err(e) if dribble_core::signals::termination_requested() => {
            let by = dribble_core::signals::last().unwrap_or("a signal");
            dribble_core::say!("worker {} stopped by {by} ({e:#})", args.worker_id);
            Ok(())
        }
        Err(e) => Err(e),
    }
}
