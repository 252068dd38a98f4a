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
    dribble_core::signals::install();
    let cli = Cli::parse();
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    let result = dribble_learner::train::run(&LearnerArgs { run_dir: cli.run_dir, run_id: cli.run_id });
    if let Err(e) = &result {
        if dribble_core::signals::termination_requested() && !e.is::<BadInput>() {
            // A stop while starting (no iteration yet, so no checkpoint to write): not a failure.
            let by = dribble_core::signals::last().unwrap_or("a signal");
            dribble_core::say!("learner stopped by {by} before its first iteration ({e:#})");
            return;
        }
    }
    if let Err(e) = result {
        dribble_core::note!("error: {e:#}");
        std::process::exit(if e.is::<BadInput>() { EXIT_BAD_INPUT } else { 1 });
    }
}
