use clap::Parser;

/// A simulation worker process (started by the broker).
#[derive(Parser, Debug)]
struct Cli {
    /// The run's resolved config (TOML).
    #[arg(long)]
    config: std::path::PathBuf,
    /// Run id: the iceoryx2 isolation domain.
    #[arg(long)]
    run_id: String,
    /// This worker's index, 0-based.
    #[arg(long)]
    worker_id: u32,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    let args = dribble_sim_worker::worker::WorkerArgs { config: cli.config, run_id: cli.run_id, worker_id: cli.worker_id };
    dribble_sim_worker::worker::run(&args).map(|_| ())
}
