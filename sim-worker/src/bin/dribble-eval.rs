//! Evaluates a `dribble` policy (its mean action); given a Pendulum run, the deterministic
//! return over `--episodes` episodes of its final and its best policy (`--episodes 20`: the
//! learning check in docs/RESULTS.md).
//!
//! `--protocol episodes` (the default): N seeded training episodes, one per env, with the
//! run's randomization, terrain mix and camera: how many end within `reach_distance` of the
//! ball, how fast the robot closes on it, how often it falls and keeps the ball in view. Writes
//! `episodes.csv` (one row per episode) and `summary.md` into `--out`.
//!
//! `--protocol turn|target|obstacle|ate|all`: the paper's evaluations in rapier
//! (`dribble_sim_worker::protocols`): the turn test (20 roll-outs), dribble to three targets and
//! obstacle avoidance (15 trials each), the ball-velocity tracking error on straight commands;
//! a Markdown table, a CSV and a PNG of the ball tracks each, and `protocols.md` with all tables.
//! `--protocol walk`: the walking stage's test (`configs/t1-walk.toml`), base-velocity tracking
//! in eight directions (`walk.csv`, `walk-tracks.png` of the base's paths).
//!
//! `target/release/dribble-eval --checkpoint models/dribble-stage1 --episodes 50 --out runs/eval-s1`
//! `target/release/dribble-eval --checkpoint models/dribble-stage2 --protocol all --out runs/eval-s2`

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Parser, ValueEnum};
use dribble_policy::{checkpoint_at, find_checkpoint, load_actor};
use dribble_sim_worker::dribble::{Dribble, N_METRICS, OBS_DIM};
use dribble_sim_worker::env::StepBuffers;
use dribble_sim_worker::playback::step_mean_action;
use dribble_sim_worker::protocols::{self, Bench, Mark};
use dribble_sim_worker::robot::Terrain;
use dribble_sim_worker::t1_stand::PolicyStep;
use dribble_sim_worker::worker::load_config;
use dribble_task::spec::DRIBBLE;
use dribble_task::TaskKind;

/// Evaluate a dribble policy.
#[derive(Parser, Debug)]
struct Args {
    /// A `dribble` run or `models/<name>` directory (`checkpoints/best`, else the newest).
    #[arg(long, alias = "run")]
    checkpoint: PathBuf,
    /// Play the run's checkpoint of this iteration instead (`checkpoints/ckpt-<N>`): to judge
    /// a run checkpoint by checkpoint — its policies swing between them (`docs/RESULTS.md`).
    #[arg(long, value_name = "N")]
    iteration: Option<u64>,
    /// Episodes (one env each, all stepped together).
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..=1000))]
    episodes: u32,
    /// Seed of the episodes' draws (starts, terrains, randomization).
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Output directory.
    #[arg(long, default_value = "runs/dribble-eval")]
    out: PathBuf,
    /// What to run: training-like episodes, or one of the paper's protocols (or all of them).
    #[arg(long, value_enum, default_value_t = Protocol::Episodes)]
    protocol: Protocol,
    /// Protocols: trials per case / target (default the paper's: 5 per turn, 15 per target, 15
    /// obstacle trials, 5 per ATE speed, 5 per walk direction).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=200))]
    trials: Option<u32>,
    /// Protocols: drive a walking policy (`configs/t1-walk.toml`) through a scripted dribbler
    /// (`dribble_task::protocols::walk::WalkerScript`): the operator's ball-velocity command becomes the base
    /// velocity that walks the robot round the ball and through it — the paper's
    /// tele-operation baseline with a script for the operator.
    #[arg(long)]
    walker_script: bool,
    /// Play the policy symmetrized: the mean of its action and its mirrored action in the
    /// mirrored state (`task/src/mirror.rs`), exactly left–right symmetric (`docs/RESULTS.md`,
    /// round 14).
    #[arg(long)]
    symmetric: bool,
    /// Protocols: draw the run's domain randomization per trial (default: the nominal robot).
    #[arg(long)]
    randomize: bool,
    /// Protocols: the turn test fits its second line from this long after the turn on, s.
    #[arg(long, default_value_t = 1.0)]
    settle_s: f64,
    /// Protocols: the turn test holds the turned command this long, s (the paper-style window
    /// is 4 s; longer, e.g. 10, adds a table with the second line fitted over the hold's second
    /// half, to tell a slow turner from one that never turns; `turn-heading.png` shows both).
    #[arg(long, default_value_t = dribble_task::protocols::turn::TURN_HOLD_S, value_parser = hold_seconds)]
    turn_hold_s: f64,
    /// Protocols: the turn test's command speed before and after the turn, m/s (the paper's 1;
    /// slower tells a speed limit from a steering one).
    #[arg(long, default_value_t = 1.0, value_parser = turn_speed)]
    turn_speed: f32,
    /// Protocols: each turn-test roll-out first commands zero for a uniform draw in [0, this)
    /// s, so that the roll-outs reach the turn at different points of the gait cycle (0.8 s);
    /// 0 (the default): every roll-out starts at once, from the same pose at the same phase.
    #[arg(long, default_value_t = 0.0, value_parser = start_wait_seconds)]
    turn_start_wait_s: f64,
    /// The turn test's table from roll-outs run elsewhere (`scripts/turn_test_mujoco.sh`: MuJoCo
    /// through deploy): directories each with `case.toml` (turn_deg, speed, optionally the
    /// roll-out's start_wait_s) and `robot/robot.csv`; writes `turn.md`, `turn.csv` and
    /// `turn-tracks.png` into `--out`.
    #[arg(long, num_args = 1.., value_name = "DIR")]
    turn_tracks: Vec<PathBuf>,
    /// The dribble-to-target and obstacle tables from roll-outs run elsewhere
    /// (`scripts/target_test_mujoco.sh`): directories each with `case.toml` (task = "target"
    /// with target = its index in the three, or task = "obstacle") and `robot/robot.csv` and
    /// `robot/summary.toml` (collided); writes `target.md`, `obstacle.md`, their CSVs and tracks.
    #[arg(long, num_args = 1.., value_name = "DIR", conflicts_with = "turn_tracks")]
    target_tracks: Vec<PathBuf>,
    /// Run rapier at this physics step instead of the checkpoint's `env.dt`, s; the decimation
    /// follows so that the policy keeps its period (`env.dt` × `env.decimation`, 20 ms). 0.002
    /// is the physics-step study's reference: judge a policy trained at 10 ms there too — some
    /// of its turns are the coarse step's (`docs/RESULTS.md`, round 6).
    #[arg(long, value_name = "S", value_parser = physics_dt)]
    physics_dt: Option<f64>,
}

/// The evaluations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Protocol {
    /// Episodes as in training (`--episodes`).
    Episodes,
    /// The turn test (paper §IV-A).
    Turn,
    /// Dribble to a target (§IV-B).
    Target,
    /// Obstacle avoidance (§IV-B).
    Obstacle,
    /// Ball-velocity tracking error on straight commands (DexDribbler's ATE).
    Ate,
    /// Turn, target, obstacle and ATE.
    All,
    /// Base-velocity tracking in eight directions with the ball far ahead: the walking stage's
    /// test (`configs/t1-walk.toml`), not part of `all`.
    Walk,
}

/// One episode's outcome.
#[derive(Debug, Clone, Default)]
struct Outcome {
    terrain: &'static str,
    start_distance: f32,
    end_distance: f32,
    min_distance: f32,
    /// First time within reach, s.
    reached_at: Option<f32>,
    fell: bool,
    seconds: f32,
    in_view_fraction: f32,
    /// Mean base velocity toward the ball while farther than 1 m, m/s.
    approach_speed: f32,
    /// Mean horizontal base speed, m/s.
    speed: f32,
}

fn dist(s: &dribble_sim_worker::t1::SceneState) -> f32 {
    ((s.ball_position[0] - s.base_position[0]).powi(2) + (s.ball_position[1] - s.base_position[1]).powi(2)).sqrt()
}

fn main() -> Result<()> {
    let a = Args::parse();
    if !a.turn_tracks.is_empty() {
        return turn_from_tracks(&a);
    }
    if !a.target_tracks.is_empty() {
        return targets_from_tracks(&a);
    }
    if a.walker_script && matches!(a.protocol, Protocol::Episodes | Protocol::Walk) {
        let p = format!("{:?}", a.protocol).to_lowercase();
        bail!("--walker-script: drives the protocols that command a ball velocity (turn, target, obstacle, ate, all), not --protocol {p}");
    }
    let cfg = load_config(&a.checkpoint.join("config.toml"))?;
    if cfg.env.kind == TaskKind::Pendulum {
        if let Some(it) = a.iteration {
            bail!("--iteration {it}: a pendulum run is judged on its final and best checkpoints; leave --iteration out");
        }
        return pendulum(&a);
    }
    if cfg.env.kind != TaskKind::Dribble {
        bail!("{}: env.kind = {:?}; dribble-eval evaluates dribble policies", a.checkpoint.display(), cfg.env.kind.to_string());
    }
    let weights = match a.iteration {
        Some(it) => checkpoint_at(&a.checkpoint, it)?,
        None => find_checkpoint(&a.checkpoint)?,
    };
    let mut policy = load_actor(&weights)?;
    if policy.spec.obs_dim != OBS_DIM as i64 {
        bail!("{}: the actor takes {} observations; dribble has {OBS_DIM}", weights.display(), policy.spec.obs_dim);
    }
    if a.symmetric {
        policy.actor.symmetrize_dribble(&cfg.env.robot).context("--symmetric")?;
    }
    if a.protocol != Protocol::Episodes {
        return run_protocols(&a, &cfg, &weights, &policy.actor);
    }
    dribble_core::say!("evaluating {} over {} episodes (seed {})", weights.display(), a.episodes, a.seed);
    let n = a.episodes as usize;
    let r = cfg.env.randomize.then_some(&cfg.env.randomization);
    let d = &dribble_policy::checkpoint_task(&cfg, &weights);
    let mut env = Dribble::new(&cfg.env.robot, policy_step(a.physics_dt, &cfg.env)?, n, a.seed, r, d)?;
    let mut b = StepBuffers::new(&DRIBBLE.layout(1, n));
    let mut out: Vec<Outcome> = (0..n)
        .map(|i| Outcome {
            terrain: match env.terrain(i) {
                Terrain::Flat => "flat",
                Terrain::Rough { .. } => "rough",
                Terrain::Slope { .. } => "slope",
            },
            start_distance: dist(env.state(i)),
            min_distance: f32::INFINITY,
            ..Outcome::default()
        })
        .collect();
    let mut done = vec![false; n];
    let (mut approach, mut approach_steps, mut speed) = (vec![0.0f32; n], vec![0u32; n], vec![0.0f32; n]);
    let max_steps = (d.episode_s / 0.02).round() as u32;
    for k in 1..=max_steps {
        // After an end the env has restarted: the episode's last distance, in-view share and
        // length come from the metrics the step reports.
        step_mean_action(&mut env, &policy.actor, &mut b.slices());
        for i in 0..n {
            if done[i] {
                continue;
            }
            let o = &mut out[i];
            let ended = b.terminated[i] == 1.0 || b.truncated[i] == 1.0;
            let m = &b.episode_metrics[i * N_METRICS..(i + 1) * N_METRICS];
            let st = env.state(i);
            let dd = if ended { m[0] } else { dist(st) };
            o.min_distance = o.min_distance.min(dd);
            if dd < d.reach_distance && o.reached_at.is_none() {
                o.reached_at = Some(k as f32 * 0.02);
            }
            if !ended {
                let to = [st.ball_position[0] - st.base_position[0], st.ball_position[1] - st.base_position[1]];
                let v = [st.base_linvel[0], st.base_linvel[1]];
                speed[i] += (v[0] * v[0] + v[1] * v[1]).sqrt();
                if dd > 1.0 {
                    approach[i] += (v[0] * to[0] + v[1] * to[1]) / dd;
                    approach_steps[i] += 1;
                }
            }
            if ended {
                done[i] = true;
                o.end_distance = m[0];
                o.in_view_fraction = m[2];
                o.fell = b.terminated[i] == 1.0;
                o.seconds = m[5];
                o.approach_speed = approach[i] / approach_steps[i].max(1) as f32;
                o.speed = speed[i] / k as f32;
            }
        }
        if done.iter().all(|x| *x) {
            break;
        }
    }
    std::fs::create_dir_all(&a.out)?;
    let mut csv = String::from(
        "episode,terrain,start_distance_m,end_distance_m,min_distance_m,reached_at_s,fell,seconds,in_view_fraction,approach_speed_m_s,speed_m_s\n",
    );
    for (i, o) in out.iter().enumerate() {
        let _ = writeln!(
            csv,
            "{i},{},{:.3},{:.3},{:.3},{},{},{:.2},{:.3},{:.3},{:.3}",
            o.terrain,
            o.start_distance,
            o.end_distance,
            o.min_distance,
            o.reached_at.map_or(String::new(), |t| format!("{t:.2}")),
            u8::from(o.fell),
            o.seconds,
            o.in_view_fraction,
            o.approach_speed,
            o.speed
        );
    }
    std::fs::write(a.out.join("episodes.csv"), csv)?;
    let count = |f: &dyn Fn(&Outcome) -> bool| out.iter().filter(|o| f(o)).count();
    let mean = |f: &dyn Fn(&Outcome) -> f32| out.iter().map(f).sum::<f32>() / n as f32;
    let mut sorted: Vec<f32> = out.iter().map(|o| o.end_distance).collect();
    sorted.sort_by(f32::total_cmp);
    let reached_times: Vec<f32> = out.iter().filter_map(|o| o.reached_at).collect();
    let summary = format!(
        "# dribble-eval: {}\n\n{} episodes, seed {}, {} s each, randomization {}, terrain mix flat/rough/slope {}/{}/{}, field of view × {}\n\n\
         | metric | value |\n|---|---|\n\
         | ends within {} m of the ball | {} of {} |\n\
         | within {} m at some point | {} of {} (median first time {}) |\n\
         | falls | {} of {} |\n\
         | end distance, median [min, max] | {:.2} m [{:.2}, {:.2}] |\n\
         | start distance, mean | {:.2} m |\n\
         | speed toward the ball while > 1 m away, mean | {:.2} m/s |\n\
         | horizontal base speed, mean | {:.2} m/s |\n\
         | ball in view, mean share of the episode | {:.2} |\n",
        weights.display(),
        n,
        a.seed,
        d.episode_s,
        if cfg.env.randomize { "on" } else { "off" },
        d.terrain.flat,
        d.terrain.rough,
        d.terrain.slope,
        d.fov_scale,
        d.reach_distance,
        count(&|o| !o.fell && o.end_distance < d.reach_distance),
        n,
        d.reach_distance,
        reached_times.len(),
        n,
        median(&reached_times).map_or("-".to_owned(), |t| format!("{t:.1} s")),
        count(&|o| o.fell),
        n,
        sorted[n / 2],
        sorted[0],
        sorted[n - 1],
        mean(&|o| o.start_distance),
        mean(&|o| o.approach_speed),
        mean(&|o| o.speed),
        mean(&|o| o.in_view_fraction),
    );
    std::fs::write(a.out.join("summary.md"), &summary)?;
    dribble_core::say_part!("{summary}");
    dribble_core::say!("wrote {} and {}", a.out.join("episodes.csv").display(), a.out.join("summary.md").display());
    Ok(())
}

/// A Pendulum run's policies: the deterministic return over `--episodes` episodes of its final
/// policy (the newest checkpoint: the learning check's number) and of its best checkpoint;
/// printed, and written to `<out>/pendulum.md`.
fn pendulum(a: &Args) -> Result<()> {
    let dir = a.checkpoint.join("checkpoints");
    let newest = dribble_policy::complete_checkpoints(&dir).into_iter().max();
    let Some(newest) = newest else { bail!("no complete checkpoint in {}", dir.display()) };
    let mut text = String::new();
    let mut event = String::from("event=pendulum_eval");
    for (label, weights) in [("final", dribble_policy::checkpoint_weights(&dir, newest)), ("best", dir.join("best.safetensors"))] {
        if !weights.is_file() {
            continue;
        }
        let policy = load_actor(&weights)?;
        let returns = dribble_sim_worker::pendulum::evaluate(&policy.actor, a.episodes as usize, a.seed);
        let mean = returns.iter().sum::<f64>() / returns.len() as f64;
        let (min, max) = returns.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| (lo.min(*r), hi.max(*r)));
        let line = format!(
            "pendulum {label} policy {}: deterministic return over {} episodes (seed {}): mean {mean:.1}, min {min:.1}, max {max:.1}",
            weights.display(),
            returns.len(),
            a.seed
        );
        dribble_core::say!("{line}");
        writeln!(text, "{line}")?;
        let key = if label == "final" { String::new() } else { format!("{label}_") };
        write!(event, " {key}mean_return={mean:.3} {key}min_return={min:.3}")?;
    }
    dribble_core::say!("{event} episodes={}", a.episodes);
    std::fs::create_dir_all(&a.out)?;
    std::fs::write(a.out.join("pendulum.md"), text)?;
    Ok(())
}

fn median(xs: &[f32]) -> Option<f32> {
    let mut v = xs.to_vec();
    v.sort_by(f32::total_cmp);
    v.get(v.len() / 2).copied()
}

/// The paper's protocols (`--protocol`), each written as `<name>.md`, `<name>.csv` and
/// `<name>-tracks.png`, all tables together in `protocols.md`.
fn run_protocols(
    a: &Args,
    cfg: &dribble_task::config::TrainConfig,
    weights: &std::path::Path,
    actor: &dribble_policy::Actor,
) -> Result<()> {
    use std::fmt::Write as _;
    let task = &dribble_policy::checkpoint_task(cfg, weights);
    let step = policy_step(a.physics_dt, &cfg.env)?;
    let bench = Bench {
        robot: &cfg.env.robot,
        step,
        task,
        randomization: a.randomize.then_some(&cfg.env.randomization),
        actor,
        seed: a.seed,
        script: a.walker_script.then(dribble_task::protocols::walk::WalkerScript::default),
    };
    std::fs::create_dir_all(&a.out)?;
    let all = a.protocol == Protocol::All;
    let mut report = format!(
        "# dribble-eval protocols: {}\n\nrapier, dt {} s × {}, flat ground, {}, field of view × {}, seed {}; the policy's mean action{}; a scripted operator (`task/src/protocols/`){}.\n",
        weights.display(),
        step.dt,
        step.decimation,
        if a.randomize { "domain randomization on" } else { "the nominal robot" },
        task.fov_scale,
        a.seed,
        if a.symmetric { ", symmetrized (`--symmetric`)" } else { "" },
        if a.walker_script { "; the policy walks at the base velocity of a scripted dribbler (`--walker-script`)" } else { "" }
    );
    let started = std::time::Instant::now();
    if all || a.protocol == Protocol::Turn {
        let per = a.trials.unwrap_or(5) as usize;
        dribble_core::say!("turn test: {} roll-outs", 4 * per);
        let trials = protocols::turn_test(&bench, per, a.settle_s, a.turn_hold_s, a.turn_speed, a.turn_start_wait_s)?;
        let (md, csv) = dribble_task::protocols::turn::turn_report(&trials);
        std::fs::write(a.out.join("turn.csv"), csv)?;
        let _ = write!(report, "\n## Turn test (paper §IV-A)\n\nBall 0.5 m ahead, command +x at {} m/s (±0.1 per axis per roll-out); the command turns when the ball enters the 0.4 m circle 1.5 m on and is held {} s; lines fitted before the turn and from {} s after it to 4 s after it.{} Paper (MuJoCo, 1 m/s): direction errors 2.16–3.20 %, speed errors 10.3–10.4 %.\n\n{md}", a.turn_speed, a.turn_hold_s, a.settle_s, if a.turn_start_wait_s > 0.0 { format!(" Each roll-out first commands zero for a random 0–{} s (the gait phase at the turn varies); its track is judged from the first command on.", a.turn_start_wait_s) } else { String::new() });
        protocols::turn_tracks_png(&a.out.join("turn-tracks.png"), &trials)?;
        protocols::turn_heading(&a.out.join("turn-heading.csv"), &a.out.join("turn-heading.png"), &trials)?;
    }
    if all || a.protocol == Protocol::Target {
        let per = a.trials.unwrap_or(15) as usize;
        dribble_core::say!("dribble to target: {} trials", 3 * per);
        let trials = protocols::dribble_to_target(&bench, per)?;
        report.push_str(&target_section(&a.out, &trials, "in simulation")?);
    }
    if all || a.protocol == Protocol::Obstacle {
        let n = a.trials.unwrap_or(15) as usize;
        dribble_core::say!("obstacle avoidance: {n} trials");
        let trials = protocols::obstacle_avoidance(&bench, n)?;
        report.push_str(&obstacle_section(&a.out, &trials, "in simulation")?);
    }
    if all || a.protocol == Protocol::Ate {
        let per = a.trials.unwrap_or(5) as usize;
        dribble_core::say!("tracking error: {} trials", 2 * per);
        let rows = protocols::tracking_error(&bench, per)?;
        let md = dribble_task::protocols::target::ate_report(&rows);
        let mut csv = String::from("trial,command_m_s,ate_m_s,fell\n");
        for (i, (s, e, f)) in rows.iter().enumerate() {
            let _ = writeln!(csv, "{i},{s},{},{}", e.map_or(String::new(), |x| format!("{x:.4}")), u8::from(*f));
        }
        std::fs::write(a.out.join("ate.csv"), csv)?;
        let _ = write!(report, "\n## Ball-velocity tracking error (DexDribbler's ATE)\n\nBall 0.5 m ahead, a straight +x command for 10 s; per trial the mean of ‖v_cmd − v_ball‖. DexDribbler (Go1): 0.37–1.51 m/s median by scenario.\n\n{md}");
    }
    if a.protocol == Protocol::Walk {
        let per = a.trials.unwrap_or(5) as usize;
        dribble_core::say!("walk test: {} trials", dribble_task::protocols::walk::WALK_DIRECTIONS_DEG.len() * per);
        let trials = protocols::walk_test(&bench, per)?;
        let mut csv = String::from("trial,direction_deg,vx_m_s,vy_m_s,heading_change_deg,fell\n");
        for (i, t) in trials.iter().enumerate() {
            let v = t.velocity.map_or(String::from(","), |v| format!("{:.4},{:.4}", v[0], v[1]));
            let _ = writeln!(
                csv,
                "{i},{},{v},{:.1},{}",
                dribble_task::protocols::walk::WALK_DIRECTIONS_DEG[t.case],
                t.heading_change_deg,
                u8::from(t.fell)
            );
        }
        std::fs::write(a.out.join("walk.csv"), csv)?;
        protocols::walk_tracks_png(&a.out.join("walk-tracks.png"), &trials)?;
        let _ = write!(
            report,
            "\n## Walk test (base-velocity tracking)\n\nThe robot facing +x, the ball {} m ahead, a base velocity of {} m/s commanded at each angle from the heading for {} s; the mean velocity from {} s on (along the command, and across it, left positive), and the heading change over the trial.\n\n{}",
            dribble_task::protocols::walk::WALK_BALL_M,
            dribble_task::protocols::walk::WALK_SPEED,
            dribble_task::protocols::walk::WALK_S,
            dribble_task::protocols::walk::WALK_SETTLE_S,
            dribble_task::protocols::walk::walk_report(&trials)
        );
    }
    let _ = writeln!(report, "\n({:.0} s wall time on this machine)", started.elapsed().as_secs_f64());
    std::fs::write(a.out.join("protocols.md"), &report)?;
    dribble_core::say_part!("{report}");
    dribble_core::say!("wrote {}", a.out.join("protocols.md").display());
    Ok(())
}

/// `--physics-dt`: 0.5 to 20 ms.
fn physics_dt(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a physics step in seconds"))?;
    if (0.0005..=0.02).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} s; allowed: 0.0005 to 0.02 s"))
    }
}

/// The physics step to run: the checkpoint's, or `--physics-dt` with the decimation that keeps
/// the policy's period (which the step must divide).
fn policy_step(physics_dt: Option<f64>, env: &dribble_task::config::EnvConfig) -> Result<PolicyStep> {
    let Some(dt) = physics_dt else {
        return Ok(PolicyStep::of(env));
    };
    let period = env.dt * f64::from(env.decimation);
    let decimation = (period / dt).round();
    if decimation < 1.0 || (decimation * dt - period).abs() > 1e-9 {
        bail!("--physics-dt {dt}: must divide the policy's period, env.dt × env.decimation = {period} s (e.g. 0.002, 0.005, 0.01)");
    }
    Ok(PolicyStep { dt: dt as f32, decimation: decimation as u32 })
}

/// `--turn-speed`: 0.3 to 1.5 m/s (the perturbation is ±0.1 per axis).
fn turn_speed(s: &str) -> Result<f32, String> {
    let v: f32 = s.parse().map_err(|_| format!("{s:?} is not a speed in m/s"))?;
    if (0.3..=1.5).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} m/s; allowed: 0.3 to 1.5 m/s"))
    }
}

/// A number of seconds from `lo` to `hi`.
fn seconds_in(s: &str, lo: f64, hi: f64) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number of seconds"))?;
    seconds_within(v, lo, hi)
}

/// `v` seconds, if from `lo` to `hi`.
fn seconds_within(v: f64, lo: f64, hi: f64) -> Result<f64, String> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} s; allowed: {lo} to {hi} s"))
    }
}

/// The longest start wait of a turn-test roll-out, s (`--turn-start-wait-s`, and a robot side's
/// `start_wait_s` under `--turn-tracks`).
const START_WAIT_MAX_S: f64 = 5.0;

/// `--turn-start-wait-s`: 0 to 5 s.
fn start_wait_seconds(s: &str) -> Result<f64, String> {
    seconds_in(s, 0.0, START_WAIT_MAX_S)
}

/// `--turn-hold-s`: from the paper-style 4 s to 60 s.
fn hold_seconds(s: &str) -> Result<f64, String> {
    seconds_in(s, dribble_task::protocols::turn::TURN_HOLD_S, 60.0)
}

/// The dribble-to-target section of `protocols.md`; writes `target.csv` and `target-tracks.png`
/// into `out`.
fn target_section(out: &std::path::Path, trials: &[dribble_task::protocols::target::TargetTrial], engine: &str) -> Result<String> {
    let names: Vec<String> = dribble_task::protocols::target::TARGETS.iter().map(|t| format!("target ({}, {})", t[0], t[1])).collect();
    let md = dribble_task::protocols::target::target_report(trials, &names);
    std::fs::write(out.join("target.csv"), outcomes_csv(trials))?;
    let tracks: Vec<_> = trials.iter().map(|t| (&t.recording, t.target)).collect();
    let marks: Vec<Mark> = dribble_task::protocols::target::TARGETS
        .iter()
        .zip(&names)
        .map(|(t, n)| ((f64::from(t[0]), f64::from(t[1])), 1.0, n.clone()))
        .collect();
    protocols::tracks_png(&out.join("target-tracks.png"), "dribble to target: ball tracks (× a fall)", &tracks, &names, &marks)?;
    Ok(format!("\n## Dribble to target (paper §IV-B, {engine})\n\nSuccess: the ball ends within 1 m of the target (the trial ends 2 s after it first gets there, or at 40 s); failure: it enters the 3 m circle, never reaches 1 m and leaves; it leaves the field (±{} × ±{} m); the robot falls. Paper (real robot, 15 trials): 86.7 %, 22.0 s.\n\n{md}", dribble_task::protocols::target::FIELD_HALF.0, dribble_task::protocols::target::FIELD_HALF.1))
}

/// The obstacle section of `protocols.md`; writes `obstacle.csv` and `obstacle-tracks.png`.
fn obstacle_section(out: &std::path::Path, trials: &[dribble_task::protocols::target::TargetTrial], engine: &str) -> Result<String> {
    let names = vec!["obstacle".to_owned()];
    let md = dribble_task::protocols::target::target_report(trials, &names);
    std::fs::write(out.join("obstacle.csv"), outcomes_csv(trials))?;
    let (p, r) = dribble_task::protocols::target::OBSTACLE;
    let t = dribble_task::protocols::target::OBSTACLE_TARGET;
    let tracks: Vec<_> = trials.iter().map(|t| (&t.recording, 0)).collect();
    let marks: Vec<Mark> =
        vec![((f64::from(p[0]), f64::from(p[1])), f64::from(r), "post".into()), ((f64::from(t[0]), f64::from(t[1])), 1.0, "target".into())];
    protocols::tracks_png(&out.join("obstacle-tracks.png"), "obstacle avoidance: ball tracks (× a fall)", &tracks, &names, &marks)?;
    Ok(format!("\n## Obstacle avoidance (paper §IV-B, {engine})\n\nA post of radius {r} m at ({}, {}) between the ball and the target ({}, {}); the operator steers past it on alternating sides through a point 1 m beside it. Success: the ball within 1 m of the target with no overlap of robot or ball with the post, inside the field. Paper (real robot, 15 trials): 93.3 %, 31.4 s.\n\n{md}", p[0], p[1], t[0], t[1]))
}

/// One row per target or obstacle trial.
fn outcomes_csv(trials: &[dribble_task::protocols::target::TargetTrial]) -> String {
    use std::fmt::Write as _;
    let mut csv = String::from("trial,target,outcome,time_s,fell,collided,final_ball_x,final_ball_y\n");
    for (i, t) in trials.iter().enumerate() {
        let outcome = match t.outcome {
            Some(dribble_task::evaluation::TargetOutcome::Success { .. }) => "success",
            Some(dribble_task::evaluation::TargetOutcome::MissedAndLeft) => "missed_and_left",
            Some(dribble_task::evaluation::TargetOutcome::LeftField) => "left_field",
            Some(dribble_task::evaluation::TargetOutcome::TimedOut) => "timed_out",
            None if t.collided => "collided",
            None => "fell",
        };
        let last = t.recording.ball.last();
        let _ = writeln!(
            csv,
            "{i},{},{outcome},{},{},{},{},{}",
            t.target,
            t.success_time().map_or(String::new(), |x| format!("{x:.2}")),
            u8::from(t.fell),
            u8::from(t.collided),
            last.map_or(String::new(), |p| format!("{:.3}", p.x)),
            last.map_or(String::new(), |p| format!("{:.3}", p.y))
        );
    }
    csv
}

/// A TOML file as a table; errors name the file.
fn read_table(path: &std::path::Path) -> Result<toml::Table> {
    let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    text.parse().map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
}

/// A robot side's `robot/robot.csv` in `dir` as a recording: the part under the policy (mode
/// 2), time from its first row; a fall where the base is below 0.45 m.
fn robot_recording(dir: &std::path::Path) -> Result<dribble_task::protocols::Recording> {
    use dribble_task::evaluation::TrackPoint;
    let path = dir.join("robot/robot.csv");
    let csv = std::fs::read_to_string(&path).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let mut lines = csv.lines();
    let names: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |n: &str| names.iter().position(|h| *h == n).ok_or_else(|| anyhow::anyhow!("{}: no column {n}", path.display()));
    let (t, bx, by, z, mode) = (col("t_s")?, col("ball_x")?, col("ball_y")?, col("base_z")?, col("mode")?);
    let (x, y, yaw) = (col("base_x")?, col("base_y")?, col("yaw")?);
    let mut rec = dribble_task::protocols::Recording::default();
    let mut t0 = None;
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        if v.len() != names.len() || v[mode] != 2.0 {
            continue;
        }
        let start = *t0.get_or_insert(v[t]);
        rec.ball.push(TrackPoint { t: v[t] - start, x: v[bx], y: v[by] });
        rec.robot.push([v[x], v[y]]);
        rec.robot_yaw.push(v[yaw]);
        rec.fell |= v[z] < 0.45;
    }
    Ok(rec)
}

/// `--target-tracks`: the dribble-to-target and obstacle tables from robot-side recordings,
/// judged by the rules of the rapier protocols (`dribble_task::protocols::target::judge_target`, `judge_obstacle`).
fn targets_from_tracks(a: &Args) -> Result<()> {
    let (mut targets, mut obstacle) = (Vec::new(), Vec::new());
    for dir in &a.target_tracks {
        let case_path = dir.join("case.toml");
        let case = read_table(&case_path)?;
        let rec = robot_recording(dir)?;
        match case.get("task").and_then(toml::Value::as_str) {
            Some("target") => {
                let k = case.get("target").and_then(toml::Value::as_integer).unwrap_or(-1);
                let Some(k) = usize::try_from(k).ok().filter(|k| *k < dribble_task::protocols::target::TARGETS.len()) else {
                    bail!(
                        "{}: target = {k}; allowed: 0 to {} (the index into the three targets)",
                        case_path.display(),
                        dribble_task::protocols::target::TARGETS.len() - 1
                    );
                };
                targets.push(dribble_task::protocols::target::judge_target(rec, k));
            }
            Some("obstacle") => {
                let summary_path = dir.join("robot/summary.toml");
                let summary = read_table(&summary_path)?;
                let Some(collided) = summary.get("collided").and_then(toml::Value::as_integer) else {
                    bail!("{}: no collided = 0|1 (an obstacle trial's robot side writes it)", summary_path.display());
                };
                obstacle.push(dribble_task::protocols::target::judge_obstacle(rec, collided != 0, None));
            }
            other => bail!("{}: task = {other:?}; allowed: \"target\" or \"obstacle\"", case_path.display()),
        }
    }
    std::fs::create_dir_all(&a.out)?;
    let mut report = String::from("# dribble-eval protocols from robot-side recordings (`--target-tracks`)\n");
    if !targets.is_empty() {
        let md = target_section(&a.out, &targets, "robot-side recordings")?;
        std::fs::write(a.out.join("target.md"), &md)?;
        report.push_str(&md);
    }
    if !obstacle.is_empty() {
        let md = obstacle_section(&a.out, &obstacle, "robot-side recordings")?;
        std::fs::write(a.out.join("obstacle.md"), &md)?;
        report.push_str(&md);
    }
    std::fs::write(a.out.join("protocols.md"), &report)?;
    dribble_core::say_part!("{report}");
    dribble_core::say!("wrote {}", a.out.join("protocols.md").display());
    Ok(())
}

/// `--turn-tracks`: the turn test's table from robot-side recordings (`robot.csv`: the ball's
/// truth at every state message; the roll-out is the part under the policy, mode 2).
fn turn_from_tracks(a: &Args) -> Result<()> {
    let mut trials = Vec::new();
    for dir in &a.turn_tracks {
        let case_path = dir.join("case.toml");
        let case = read_table(&case_path)?;
        let num = |k: &str| case.get(k).and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)));
        let (Some(turn_deg), Some(speed)) = (num("turn_deg"), num("speed")) else {
            bail!("{}: needs turn_deg and speed", case_path.display());
        };
        let Some(case) = dribble_task::protocols::turn::TURNS.iter().position(|t| (t.1 - turn_deg).abs() < 1e-6) else {
            bail!("{}: turn_deg = {turn_deg}; the cases are ±45 and ±90", dir.display());
        };
        // The robot side's start wait (turn_test_mujoco.sh --start-wait), 0 where none was drawn.
        let start_wait_s = seconds_within(num("start_wait_s").unwrap_or(0.0), 0.0, START_WAIT_MAX_S)
            .map_err(|e| anyhow::anyhow!("{}: start_wait_s = {e}", case_path.display()))?;
        let rec = robot_recording(dir)?;
        let track = dribble_task::protocols::turn::commanded_track(&rec.ball, start_wait_s);
        let (result, long_result) = dribble_task::protocols::turn::turn_results(&track, a.settle_s, a.turn_hold_s, turn_deg, speed);
        trials.push(dribble_task::protocols::turn::TurnTrial {
            case,
            speed,
            result,
            long_result,
            fell: rec.fell,
            start_wait_s,
            recording: rec,
        });
    }
    std::fs::create_dir_all(&a.out)?;
    let (md, csv) = dribble_task::protocols::turn::turn_report(&trials);
    std::fs::write(a.out.join("turn.csv"), csv)?;
    std::fs::write(a.out.join("turn.md"), &md)?;
    protocols::turn_tracks_png(&a.out.join("turn-tracks.png"), &trials)?;
    protocols::turn_heading(&a.out.join("turn-heading.csv"), &a.out.join("turn-heading.png"), &trials)?;
    dribble_core::say_part!("{md}");
    dribble_core::say!("wrote {}", a.out.join("turn.md").display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn physics_dt_keeps_the_policy_period_and_names_a_step_that_does_not_divide_it() {
        let env = dribble_task::config::EnvConfig { dt: 0.01, decimation: 2, ..Default::default() };
        let step = |dt: Option<f64>| policy_step(dt, &env).map(|s| (s.dt, s.decimation));
        assert_eq!(step(None).expect("the checkpoint's"), (0.01, 2));
        assert_eq!(step(Some(0.002)).expect("the reference"), (0.002, 10));
        assert_eq!(step(Some(0.005)).expect("5 ms"), (0.005, 4));
        let e = step(Some(0.003)).expect_err("3 ms does not divide 20 ms").to_string();
        assert!(e.contains("--physics-dt 0.003") && e.contains("0.02 s"), "{e}");
        assert!(physics_dt("0.05").expect_err("too coarse").contains("allowed: 0.0005 to 0.02 s"));
        assert!(physics_dt("fast").is_err());
    }
}
