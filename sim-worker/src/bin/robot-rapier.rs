use clap::Parser;
use dribble_sim_worker::robot_side::{run, RobotSideArgs};

/// The rapier robot side of the robot interface: our T1 scene in wall-clock time, publishing
/// robot/<name>/state and ball, applying robot/<name>/joint_targets (deploy drives it).
#[derive(Parser, Debug)]
#[command(name = "robot-rapier")]
struct Cli {
    #[command(flatten)]
    args: RobotSideArgs,
}

fn main() {
    let cli = Cli::parse();
    tracing_subscriber::fmt().with_writer(std::io::stderr).init();
    match run(&cli.args) {
        Ok(s) => dribble_core::say!(
            "robot-rapier: {} states, {} targets ({} late), state→targets p50 {:.0} µs p99 {:.0} µs max {:.0} µs; {} frames ({} with the ball); base height {:.3} m (lowest {:.3}); exit: {}",
            s.states, s.targets, s.late_targets, s.latency_us[0], s.latency_us[1], s.latency_us[2], s.frames, s.frames_with_ball, s.final_base_height, s.min_base_height, s.exit
        ),
        Err(e) => {
            dribble_core::note!("error: {e:#}");
            std::process::exit(1);
        }
    }
}
