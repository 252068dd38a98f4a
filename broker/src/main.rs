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
        /// Use this run id instead of a fresh one (letters, digits, `_`, `-`): hosts started
        /// before the run with `broker join --run <ID>` wait for it and join once it listens.
        #[arg(long)]
        run_id: Option<String>,
    },
    /// Make a run's certificates for remote hosts: a CA, the learner's key pair (SAN = the
    /// address hosts connect to), one key pair and password per host, the user list and host
    /// list the learner's ACL is built from.
    Certs {
        /// Output directory (created; existing files are never overwritten).
        #[arg(long)]
        out: std::path::PathBuf,
        /// Address(es) the hosts reach the learner by (IP or DNS name), comma-separated.
        #[arg(long, value_delimiter = ',', required = true)]
        learner_address: Vec<String>,
        /// Worker host names, comma-separated (each becomes a certificate CN and a user).
        #[arg(long, value_delimiter = ',', required = true)]
        hosts: Vec<String>,
        /// Validity of the certificates in days.
        #[arg(long, default_value_t = 365)]
        days: u32,
    },
    /// Join a running training run from another host: this host's gateway connects to the
    /// learner's endpoint, receives the run's config, and N sim workers collect for it.
    Join {
        /// The learner's endpoint, tls/<address>:<port> (remote.listen of the run).
        endpoint: String,
        /// The run id `broker train` printed (event=remote_listening run_id=...).
        #[arg(long)]
        run: String,
        /// This host's name: the CN of its certificate in --certs.
        #[arg(long)]
        host: String,
        /// Sim-worker processes to run here, 1 to 64.
        #[arg(long, default_value_t = 2)]
        workers: u32,
        /// Directory with ca.pem, HOST.pem, HOST.key and HOST.password.
        #[arg(long)]
        certs: std::path::PathBuf,
        /// Where this host's run directory is created.
        #[arg(long, default_value = "runs")]
        runs_dir: std::path::PathBuf,
        /// A blocked put waits this long before Zenoh closes the session, s.
        #[arg(long, default_value_t = 5.0)]
        block_timeout_s: f64,
        /// Link lease: a silent link is taken as lost after this long, s.
        #[arg(long, default_value_t = 10.0)]
        lease_s: f64,
        /// Give up (exit 2, naming the cause) after this many links the learner refused (a
        /// certificate not from the run's CA, a wrong password); 0 retries forever. An
        /// unreachable learner is always waited for.
        #[arg(long, default_value_t = 3)]
        max_refusals: u32,
    },
    /// The learner host's gateway (started by `broker train` when remote.listen is set).
    #[command(hide = true)]
    GatewayLearner {
        #[arg(long)]
        run_dir: std::path::PathBuf,
        #[arg(long)]
        run_id: String,
    },
    /// A worker host's gateway (started by `broker join`).
    #[command(hide = true)]
    GatewayHost {
        #[arg(long)]
        endpoint: String,
        #[arg(long)]
        run: String,
        #[arg(long)]
        host: String,
        #[arg(long)]
        workers: u32,
        #[arg(long)]
        certs: std::path::PathBuf,
        #[arg(long)]
        dir: std::path::PathBuf,
        #[arg(long)]
        local_run: String,
        #[arg(long, default_value_t = 5.0)]
        block_timeout_s: f64,
        #[arg(long, default_value_t = 10.0)]
        lease_s: f64,
        #[arg(long, default_value_t = 3)]
        max_refusals: u32,
        /// Write frames and the join with this wire version (tests of the refusal path).
        #[arg(long, hide = true)]
        wire_version: Option<u32>,
    },
    /// Remove the shared-memory, iceoryx2 and heartbeat files of runs whose processes are all
    /// gone (a broker killed with SIGKILL leaves them); says what was removed. `broker train`
    /// does this at every start too.
    Clean,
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
        /// The corner of each panel the legend goes in.
        #[arg(long, value_enum, default_value = "upper-left")]
        legend: dribble_broker::plot::Corner,
    },
}

fn main() {
    dribble_core::signals::install();
    let cli = Cli::parse();
    // Zenoh reports bad certificates and closed links at warn and a wrong password only at debug
    // (on the accepting side); its info lines are noise here.
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(
            "info,zenoh=warn,zenoh::net::routing=error,zenoh_transport=warn,zenoh_transport::unicast::establishment::accept=debug,zenoh_link_tls=warn",
        ));
    // The printed log has its filter; the watch (refused links, ACL denials, which Zenoh only
    // logs) has its own.
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    use tracing_subscriber::Layer as _;
    let printed = tracing_subscriber::fmt::layer()
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .with_writer(std::io::stderr)
        .with_filter(filter);
    tracing_subscriber::registry().with(printed).with(dribble_remote::watch::layer()).init();
    let result = match cli.command {
        Cmd::Train { config, name, workers, seed, set, resume, init, stage, runs_dir, run_id } => {
            dribble_broker::train(&TrainArgs { config, name, workers, seed, set, resume, init, stage, runs_dir, run_id })
        }
        Cmd::Clean => {
            let removed = dribble_broker::clean_dead_runs();
            if removed == 0 {
                dribble_core::note!("broker clean: no files of dead runs");
            }
            Ok(std::path::PathBuf::from("/dev/shm"))
        }
        Cmd::Plot { runs, out, columns, labels, legend } => {
            dribble_broker::plot::plot(&dribble_broker::plot::PlotArgs { runs, out, columns, labels, legend })
        }
        Cmd::Certs { out, learner_address, hosts, days } => {
            let args = dribble_remote::certs::CertsArgs { out: out.clone(), learner_addresses: learner_address, hosts, days };
            dribble_remote::certs::make(&args).map_err(|e| BadInput(format!("{e:#}")).into()).map(|files| {
                for f in &files {
                    dribble_core::note!("broker: wrote {}", f.display());
                }
                out
            })
        }
        Cmd::Join { endpoint, run, host, workers, certs, runs_dir, block_timeout_s, lease_s, max_refusals } => {
            dribble_broker::remote::join(&dribble_broker::remote::JoinArgs {
                endpoint,
                run,
                host,
                workers,
                certs,
                runs_dir,
                block_timeout_s,
                lease_s,
                max_refusals,
            })
        }
        Cmd::GatewayLearner { run_dir, run_id } => {
            dribble_remote::learner::run(&dribble_remote::learner::LearnerGatewayArgs { run_dir: run_dir.clone(), run_id })
                .map(|()| run_dir)
        }
        Cmd::GatewayHost { endpoint, run, host, workers, certs, dir, local_run, block_timeout_s, lease_s, max_refusals, wire_version } => {
            let args = dribble_remote::host::HostGatewayArgs {
                endpoint,
                run,
                host,
                workers,
                certs_dir: certs,
                dir: dir.clone(),
                local_run,
                block_timeout_s,
                lease_s,
                max_refusals,
                wire_version: wire_version.unwrap_or(dribble_core::WIRE_VERSION),
            };
            dribble_remote::host::run(&args).map(|()| dir)
        }
    };
    match result {
        Ok(dir) => dribble_core::say!("event=done path={}", dir.display()),
        Err(e) => {
            dribble_core::note!("error: {e:#}");
            std::process::exit(if e.is::<BadInput>() || e.is::<dribble_remote::Refused>() { EXIT_BAD_INPUT } else { 1 });
        }
    }
}
