//! Evaluates a `dribble` policy (its mean action) over N seeded episodes, one per env, with the
//! run's randomization, terrain mix and camera: how many end within `reach_distance` of the
//! ball, how fast the robot closes on it, how often it falls and keeps the ball in view. Writes
//! `episodes.csv` (one row per episode) and `summary.md` into `--out`.
//!
//! `target/release/dribble-eval --checkpoint models/dribble-stage1 --episodes 50 --out runs/eval-s1`

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Parser;
use dribble_core::task::DRIBBLE;
use dribble_core::TaskKind;
use dribble_policy::{find_checkpoint, load_actor};
use dribble_sim_worker::dribble::{Dribble, N_METRICS, OBS_DIM};
use dribble_sim_worker::env::StepBuffers;
use dribble_sim_worker::robot::Terrain;
use dribble_sim_worker::t1_stand::PolicyStep;
use dribble_sim_worker::worker::{load_config, step_mean_action};

/// Evaluate a dribble policy.
#[derive(Parser, Debug)]
struct Args {
    /// A `dribble` run or `models/<name>` directory (`checkpoints/best`, else the newest).
    #[arg(long, alias = "run")]
    checkpoint: PathBuf,
    /// Episodes (one env each, all stepped together).
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..=1000))]
    episodes: u32,
    /// Seed of the episodes' draws (starts, terrains, randomization).
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Output directory.
    #[arg(long, default_value = "runs/dribble-eval")]
    out: PathBuf,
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
    let cfg = load_config(&a.checkpoint.join("config.toml"))?;
    if cfg.env.kind != TaskKind::Dribble {
        bail!("{}: env.kind = {:?}; dribble-eval evaluates dribble policies", a.checkpoint.display(), cfg.env.kind.to_string());
    }
    let weights = find_checkpoint(&a.checkpoint)?;
    let policy = load_actor(&weights)?;
    if policy.spec.obs_dim != OBS_DIM as i64 {
        bail!("{}: the actor takes {} observations; dribble has {OBS_DIM}", weights.display(), policy.spec.obs_dim);
    }
    println!("evaluating {} over {} episodes (seed {})", weights.display(), a.episodes, a.seed);
    let n = a.episodes as usize;
    let r = cfg.env.randomize.then_some(&cfg.env.randomization);
    let d = &cfg.env.dribble;
    let mut env = Dribble::new(&cfg.env.robot, PolicyStep::of(&cfg.env), n, a.seed, r, d)?;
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
    print!("{summary}");
    println!("wrote {} and {}", a.out.join("episodes.csv").display(), a.out.join("summary.md").display());
    Ok(())
}

fn median(xs: &[f32]) -> Option<f32> {
    let mut v = xs.to_vec();
    v.sort_by(f32::total_cmp);
    v.get(v.len() / 2).copied()
}
