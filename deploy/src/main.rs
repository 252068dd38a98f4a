use clap::Parser;
use dribble_deploy::run::{run, DeployArgs};

/// Runs a trained policy on a robot (or a simulator standing in for it) over the robot
/// interface: reads robot/<name>/state, ball and command, sends robot/<name>/joint_targets at
/// the policy's rate. Ramps to the default pose first; damps on stale state, E-stop or Ctrl-C.
/// Writes cycles.csv, summary.toml and plots to --out.
#[derive(Parser, Debug)]
#[command(name = "deploy")]
struct Cli {
    #[command(flatten)]
    args: DeployArgs,
    /// Do not draw the plots at the end.
    #[arg(long)]
    no_plots: bool,
}

fn main() {
    let cli = Cli::parse();
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    if let Some(dir) = &cli.args.plot_dir {
        match dribble_deploy::plots::draw(dir) {
            Ok(()) => dribble_core::say!("deploy: plots in {}", dir.display()),
            Err(e) => {
                dribble_core::note!("error: {e:#}");
                std::process::exit(1);
            }
        }
        return;
    }
    match run(&cli.args) {
        Ok(sum) => {
            dribble_core::say!("deploy: {} cycles ({} under the policy); exit: {}", sum.cycles, sum.policy_cycles, sum.exit);
            dribble_core::say!(
                "deploy: state→targets p50 {:.0} µs p99 {:.0} µs max {:.0} µs; jitter p99 {:.0} µs; observation + inference p50 {:.0} µs",
                sum.state_to_targets_us[0],
                sum.state_to_targets_us[1],
                sum.state_to_targets_us[2],
                sum.jitter_us[1],
                sum.compute_us[0]
            );
            if !cli.no_plots {
                if let Some(out) = &sum.out {
                    if let Err(e) = dribble_deploy::plots::draw(out) {
                        dribble_core::note!("warning: plots: {e:#}");
                    }
                }
            }
        }
        Err(e) => {
            dribble_core::note!("error: {e:#}");
            std::process::exit(1);
        }
    }
}
