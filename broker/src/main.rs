use clap::{Parser, Subcommand};
use dribble_broker::{BadInput, TrainArgs, EXIT_BAD_INPUT};

/// Launch and supervise dribble training runs.
#[derive(Parser, Debug)]
#[command(version)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Start (or resume) a training run: learner + workers, supervised until done or Ctrl-C.
    Train {
        /// Config file (TOML, see configs/); the built-in default when absent.
        #[arg(long)]
        config: Option<std::path::PathBuf>,
        /// Run name (run.name); the run directory is <runs-dir>/<name>-<UTC timestamp>.
        #[arg(long)]
        name: Option<String>,
        /// Number of worker processes (run.workers), 1 to 64.
        #[arg(long)]
        workers: Option<usize>,
        /// Seed (run.seed).
        #[arg(long)]
        seed: Option<u64>,
        /// Override any config key: section.key=value (TOML value), repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Continue an existing run directory from its newest checkpoint.
        #[arg(long)]
        resume: Option<std::path::PathBuf>,
        /// Start a new run from another run's networks (a run directory, `models/<name>` or a
        /// weights file): actor, critic and normalisers, fresh optimizer — the stage switch, e.g.
        /// `--config configs/dribble-stage2.toml --init models/dribble-stage1`. `--set
        /// run.init_std=0.5` also resets the policy's standard deviation.
        #[arg(long)]
        init: Option<std::path::PathBuf>,
        /// Curriculum stage to start in (curriculum.start_stage): 2 collects with the stage-2
        /// task of `curriculum.stage2_config` from the first iteration — with `--init <stage-1
        /// checkpoint>` the paper's manual switch.
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=2))]
        stage: Option<u32>,
        /// Where new run directories are created.
        #[arg(long, default_value = "runs")]
        runs_dir: std::path::PathBuf,
    },
    /// Render runs' learning curves (metrics.csv) to a PNG; several runs are overlaid.
    Plot {
        /// Run directories.
        #[arg(required = true)]
        runs: Vec<std::path::PathBuf>,
        /// Output file (default <first run>/curves.png).
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Columns to draw, comma-separated (default: return, length, SPS, value loss, KL,
        /// clip fraction, entropy, learning rate, and the task's `episode/*` metrics).
        #[arg(long, value_delimiter = ',')]
        columns: Vec<String>,
        /// Legend label of each run, in order (repeatable).
        #[arg(long = "label")]
        labels: Vec<String>,
    },
}

fn main() {
    let cli = Cli::parse();
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    let result = match cli.command {
        Cmd::Train { config, name, workers, seed, set, resume, init, stage, runs_dir } => {
            dribble_broker::train(&TrainArgs { config, name, workers, seed, set, resume, init, stage, runs_dir })
        }
        Cmd::Plot { runs, out, columns, labels } => {
            dribble_broker::plot::plot(&dribble_broker::plot::PlotArgs { runs, out, columns, labels })
        }
    };
    match result {
        Ok(dir) => println!("event=done path={}", dir.display()),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(if e.is::<BadInput>() { EXIT_BAD_INPUT } else { 1 });
        }
    }
}
