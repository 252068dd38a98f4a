use clap::Parser;
use dribble_learner::train::{BadInput, LearnerArgs, EXIT_BAD_INPUT};

/// The PPO learner process (started by the broker).
#[derive(Parser, Debug)]
struct Cli {
    /// Run directory holding config.toml; checkpoints and metrics are written there.
    #[arg(long)]
    run_dir: std::path::PathBuf,
    /// Run id: the iceoryx2 isolation domain.
    #[arg(long)]
    run_id: String,
}

fn main() {
    let cli = Cli::parse();
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    if let Err(e) = dribble_learner::train::run(&LearnerArgs { run_dir: cli.run_dir, run_id: cli.run_id }) {
        eprintln!("error: {e:#}");
        std::process::exit(if e.is::<BadInput>() { EXIT_BAD_INPUT } else { 1 });
    }
}
