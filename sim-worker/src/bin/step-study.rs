//! The physics-step study: how much of a policy's behaviour survives a larger physics step.
//!
//! Runs trained `t1-stand` policies (their mean action) over N seeded episodes with the run's
//! randomization and a scripted push schedule at each dt (decimation keeping the policy at
//! 50 Hz), and reports per (policy, dt): fall rate, episode length, trunk-height and joint
//! divergence from the first dt (the 2 ms reference, same seeds and pushes), foot-contact
//! agreement and contact changes, and policy steps per core-second; then, without a policy, the
//! ball's stopping distance and a PD step response at each dt.
//!
//! It also writes what the MuJoCo sim2sim check (`scripts/sim2sim_mujoco.py`) replays: the
//! episodes' randomization draws and pushes (`episodes.toml`) and each run's trajectories
//! (`traj-<policy>-dt<ms>.csv`).
//!
//! `target/release/step-study --policy models/t1-stand --policy runs/<dt-10-ms run> --episodes 20`

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Parser;
use dribble_core::rng::SplitMix;
use dribble_policy::{find_checkpoint, load_actor, LoadedActor};
use dribble_sim_worker::ball::{Ball, BallParams};
use dribble_sim_worker::env::StepBuffers;
use dribble_sim_worker::playback::step_mean_action;
use dribble_sim_worker::process_cpu_seconds;
use dribble_sim_worker::robot::{Fidelity, RobotScene};
use dribble_sim_worker::t1_stand::{PolicyStep, T1Stand, ACT_DIM, MAX_EPISODE_STEPS, OBS_DIM};
use dribble_sim_worker::worker::load_config;
use dribble_task::config::{TrainConfig, POLICY_PERIOD_S};
use dribble_task::spec::T1_STAND;
use dribble_task::TaskKind;
use rapier3d::prelude::Vector;

/// Run trained policies at several physics steps and compare their behaviour.
#[derive(Parser, Debug)]
struct Args {
    /// A `t1-stand` run directory (its `config.toml` and `checkpoints/best`); repeat for a
    /// cross-evaluation. Each runs with its own config's robot and randomization.
    #[arg(long, required = true)]
    policy: Vec<PathBuf>,
    /// Physics steps, s; the first is the reference the others are compared with.
    #[arg(long, value_delimiter = ',', default_values_t = [0.002f32, 0.004, 0.005, 0.01])]
    dt: Vec<f32>,
    /// Episodes per (policy, dt), each with its own randomization draw and pushes.
    #[arg(long, default_value_t = 20)]
    episodes: usize,
    /// Seed of the episodes' draws and pushes (the same for every policy and dt).
    #[arg(long, default_value_t = 1000)]
    seed: u64,
    /// Pushes per episode, at evenly spaced times; each a horizontal impulse on the trunk of
    /// a drawn direction and a size uniform in [0.5, 1] × this, N·s.
    #[arg(long, default_value_t = 3)]
    pushes: u32,
    /// Largest push, N·s (the training config's randomization pushes up to 5 N·s).
    #[arg(long, default_value_t = 10.0)]
    push_impulse: f32,
    /// Nominal robot in every episode (no randomization draw; pushes still as scripted).
    #[arg(long)]
    no_randomization: bool,
    /// Where the tables, episodes.toml and the trajectories go.
    #[arg(long, default_value = "runs/step-study")]
    out: PathBuf,
}

/// Episode `e`'s scripted pushes: (policy step, impulse x, impulse y).
fn push_schedule(seed: u64, e: usize, pushes: u32, size: f32) -> Vec<(u32, f32, f32)> {
    let mut rng = SplitMix::new(seed ^ 0x5055_5348 ^ (e as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    (1..=pushes)
        .map(|k| {
            let step = MAX_EPISODE_STEPS * k / (pushes + 1);
            let angle = rng.uniform(-std::f32::consts::PI, std::f32::consts::PI);
            let s = size * rng.uniform(0.5, 1.0);
            (step, s * angle.cos(), s * angle.sin())
        })
        .collect()
}

/// One episode's record, one row per policy step while it lasted.
#[derive(Debug, Default, Clone)]
struct Track {
    height: Vec<f32>,
    q: Vec<[f32; ACT_DIM]>,
    contact: Vec<[bool; 2]>,
    fell: bool,
}

/// A policy's run at one dt.
struct Played {
    tracks: Vec<Track>,
    cpu_s: f64,
    policy_steps: u64,
}

fn decimation_for(dt: f32) -> Result<u32> {
    let d = (POLICY_PERIOD_S as f32 / dt).round() as u32;
    if d == 0 || (d as f32 * dt - POLICY_PERIOD_S as f32).abs() > 1e-6 {
        bail!("--dt {dt} is not allowed: {POLICY_PERIOD_S} s (the 50 Hz policy step) must be a whole number of physics steps");
    }
    Ok(d)
}

fn study_config(cfg: &TrainConfig, a: &Args) -> dribble_task::randomization::Randomization {
    let mut r = if cfg.env.randomize && !a.no_randomization {
        cfg.env.randomization.clone()
    } else {
        dribble_task::randomization::Randomization::none()
    };
    // The study's own scripted pushes replace the random ones (the same in every run).
    r.push_interval_s = 0.0;
    r
}

/// Plays `policy` for one episode per env at `dt`, all envs at once.
fn play(cfg: &TrainConfig, policy: &LoadedActor, dt: f32, a: &Args) -> Result<Played> {
    let step = PolicyStep { dt, decimation: decimation_for(dt)? };
    let r = study_config(cfg, a);
    let n = a.episodes;
    let mut env = T1Stand::new(&cfg.env.robot, step, n, a.seed, Some(&r))?;
    let schedules: Vec<_> = (0..n).map(|e| push_schedule(a.seed, e, a.pushes, a.push_impulse)).collect();
    let mut b = StepBuffers::new(&T1_STAND.layout(1, n));
    let mut tracks = vec![Track::default(); n];
    let mut alive = vec![true; n];
    let start = process_cpu_seconds();
    let mut policy_steps = 0;
    for t in 0..MAX_EPISODE_STEPS {
        for (e, sched) in schedules.iter().enumerate() {
            for &(_, x, y) in sched.iter().filter(|p| p.0 == t) {
                env.scenes_mut().scene_mut(e).push_base(Vector::new(x, y, 0.0));
            }
        }
        step_mean_action(&mut env, &policy.actor, &mut b.slices());
        policy_steps += n as u64;
        for e in 0..n {
            if !alive[e] {
                continue;
            }
            if b.terminated[e] == 1.0 {
                tracks[e].fell = true;
                alive[e] = false;
                continue;
            }
            let st = env.scenes().state(e);
            let tr = &mut tracks[e];
            tr.height.push(st.base_position[2]);
            tr.q.push(st.q.clone().try_into().map_err(|_| anyhow::anyhow!("the robot has {} joints, not {ACT_DIM}", st.q.len()))?);
            tr.contact.push([st.feet[0].in_contact, st.feet[1].in_contact]);
        }
        if alive.iter().all(|x| !x) {
            break;
        }
    }
    Ok(Played { tracks, cpu_s: process_cpu_seconds() - start, policy_steps })
}

/// The metrics of one run against the reference run.
#[derive(Debug, Clone, Copy)]
struct Metrics {
    fall_rate: f64,
    mean_len_s: f64,
    height_rms_cm: f64,
    joint_rms_deg: f64,
    contact_agree: f64,
    contact_changes: f64,
    steps_per_core_s: f64,
}

fn metrics(p: &Played, reference: &Played) -> Metrics {
    let n = p.tracks.len() as f64;
    let (mut h2, mut q2, mut agree, mut common) = (0.0f64, 0.0f64, 0.0f64, 0usize);
    let mut changes = 0usize;
    for (t, r) in p.tracks.iter().zip(&reference.tracks) {
        let k = t.height.len().min(r.height.len());
        for i in 0..k {
            h2 += f64::from(t.height[i] - r.height[i]).powi(2);
            q2 += t.q[i].iter().zip(&r.q[i]).map(|(a, b)| f64::from(a - b).powi(2)).sum::<f64>() / ACT_DIM as f64;
            agree += if t.contact[i] == r.contact[i] { 1.0 } else { 0.0 };
        }
        common += k;
        changes += t.contact.windows(2).map(|w| usize::from(w[0][0] != w[1][0]) + usize::from(w[0][1] != w[1][1])).sum::<usize>();
    }
    let c = common.max(1) as f64;
    Metrics {
        fall_rate: p.tracks.iter().filter(|t| t.fell).count() as f64 / n,
        mean_len_s: p.tracks.iter().map(|t| t.height.len() as f64 + f64::from(u8::from(t.fell))).sum::<f64>() / n * POLICY_PERIOD_S,
        height_rms_cm: (h2 / c).sqrt() * 100.0,
        joint_rms_deg: (q2 / c).sqrt().to_degrees(),
        contact_agree: agree / c,
        contact_changes: changes as f64 / n,
        steps_per_core_s: p.policy_steps as f64 / p.cpu_s,
    }
}

/// Ball rolled at 2 m/s over flat ground with the nominal ball: distance until it stops.
fn ball_stopping_distance(robot: &Path, dt: f32) -> Result<f32> {
    let mut scene = RobotScene::new(robot, Fidelity { dt, solver_iterations: 1 })?;
    let params = BallParams::default();
    let start = Vector::new(0.0, 5.0, params.radius);
    let ball = Ball::insert(&mut scene.world, params, start);
    // Let it settle, then roll it (spin matching the speed: no sliding phase).
    for _ in 0..(0.2 / dt) as usize {
        ball.apply_losses(&mut scene.world, dt);
        scene.world.step();
    }
    let b = scene.world.bodies.get_mut(ball.body).context("ball")?;
    let p0 = b.translation();
    b.set_linvel(Vector::new(2.0, 0.0, 0.0), true);
    b.set_angvel(Vector::new(0.0, 2.0 / params.radius, 0.0), true);
    for _ in 0..(30.0 / dt) as usize {
        ball.apply_losses(&mut scene.world, dt);
        scene.world.step();
        if scene.world.bodies[ball.body].linvel().length() < 0.01 {
            break;
        }
    }
    let p = scene.world.bodies[ball.body].translation();
    Ok((p - p0).length())
}

/// A 0.3 rad step of the head-yaw target on the standing T1 (ankle kp 400 so that it stands
/// without a policy): (ms to 90 %, overshoot %, error at one policy step, error at 100 ms).
fn pd_step_response(robot: &Path, dt: f32) -> Result<(f32, f32, f32, f32)> {
    let mut scene = RobotScene::new(robot, Fidelity { dt, solver_iterations: 1 })?;
    scene.override_kp("Ankle", 400.0);
    let k = scene.cfg.joints.iter().position(|j| j.contains("Head_yaw") || j.contains("AAHead_yaw")).context("no head-yaw joint")?;
    for _ in 0..(1.0 / dt) as usize {
        scene.step();
    }
    let q0 = scene.joint_positions()[k];
    let mut targets = scene.targets().to_vec();
    let step = 0.3;
    targets[k] += step;
    scene.set_targets(&targets);
    let (mut rise, mut peak, mut at_20, mut at_100) = (f32::NAN, 0.0f32, f32::NAN, f32::NAN);
    let n = (0.3 / dt).round() as usize;
    for i in 1..=n {
        scene.step();
        let t_ms = i as f32 * dt * 1000.0;
        let x = (scene.joint_positions()[k] - q0) / step;
        peak = peak.max(x);
        if rise.is_nan() && x >= 0.9 {
            rise = t_ms;
        }
        if (t_ms - 20.0).abs() < 1e-3 {
            at_20 = 1.0 - x;
        }
        if (t_ms - 100.0).abs() < 1e-3 {
            at_100 = 1.0 - x;
        }
    }
    Ok((rise, (peak - 1.0).max(0.0) * 100.0, at_20 * 100.0, at_100 * 100.0))
}

fn label_of(run: &Path) -> String {
    run.file_name().map_or_else(|| "policy".to_owned(), |n| n.to_string_lossy().into_owned())
}

fn write_track_csv(path: &Path, tracks: &[Track]) -> Result<()> {
    let mut text = String::from("episode,step,height");
    for k in 0..ACT_DIM {
        write!(text, ",q{k}")?;
    }
    text.push_str(",contact_0,contact_1,fell\n");
    for (e, t) in tracks.iter().enumerate() {
        for i in 0..t.height.len() {
            write!(text, "{e},{i},{}", t.height[i])?;
            for q in t.q[i] {
                write!(text, ",{q}")?;
            }
            writeln!(text, ",{},{},{}", u8::from(t.contact[i][0]), u8::from(t.contact[i][1]), u8::from(t.fell))?;
        }
    }
    std::fs::write(path, text).with_context(|| format!("write {}", path.display()))
}

/// The episodes' draws (as the 2 ms reference applies them) and pushes, for the MuJoCo replay.
fn write_episodes(path: &Path, cfg: &TrainConfig, a: &Args) -> Result<()> {
    let r = study_config(cfg, a);
    let env = T1Stand::new(&cfg.env.robot, PolicyStep { dt: a.dt[0], decimation: decimation_for(a.dt[0])? }, a.episodes, a.seed, Some(&r))?;
    let list = |v: &[f32]| format!("[{}]", v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(", "));
    let mut text = format!(
        "# step-study episodes: randomization draws and scripted pushes (impulse N·s on the trunk at the start of policy step `step`).\n# Written by target/release/step-study --seed {} --episodes {} --pushes {} --push-impulse {}\nseed = {}\nmax_steps = {MAX_EPISODE_STEPS}\n",
        a.seed, a.episodes, a.pushes, a.push_impulse, a.seed
    );
    for e in 0..a.episodes {
        let d = env.scenes().draw(e);
        writeln!(text, "\n[[episode]]")?;
        writeln!(text, "action_scale = {}\nfriction = {}\nbase_mass_delta = {}", d.action_scale, d.friction, d.base_mass_delta)?;
        writeln!(text, "base_com_offset = {}", list(&d.base_com_offset))?;
        writeln!(text, "kp_scale = {}\nkd_scale = {}", list(&d.kp_scale), list(&d.kd_scale))?;
        writeln!(text, "torque_scale = {}\njoint_offset = {}\ndelay_s = {}", list(&d.torque_scale), list(&d.joint_offset), d.delay_s)?;
        let pushes: Vec<String> =
            push_schedule(a.seed, e, a.pushes, a.push_impulse).iter().map(|(s, x, y)| format!("[{s}, {x}, {y}]")).collect();
        writeln!(text, "pushes = [{}]", pushes.join(", "))?;
    }
    std::fs::write(path, text).with_context(|| format!("write {}", path.display()))
}

fn main() -> Result<()> {
    let a = Args::parse();
    tch::set_num_threads(1);
    if a.episodes == 0 {
        bail!("--episodes 0 is not allowed: at least 1");
    }
    for &dt in &a.dt {
        decimation_for(dt)?;
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("create {}", a.out.display()))?;
    let mut table = String::from(
        "| policy (trained at) | dt ms | fall rate | episode s | trunk height RMS vs ref, cm | joint RMS vs ref, deg | foot contact agrees with ref | contact changes / episode | policy steps / core-s |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut first_cfg = None;
    for run in &a.policy {
        let cfg = load_config(&run.join("config.toml"))?;
        if cfg.env.kind != TaskKind::T1Stand {
            bail!("{}: env.kind = {}; the study plays t1-stand policies", run.display(), cfg.env.kind);
        }
        let policy = load_actor(&find_checkpoint(run)?)?;
        if policy.spec.obs_dim != OBS_DIM as i64 {
            bail!("{}: the actor takes {} observations; t1-stand has {OBS_DIM}", run.display(), policy.spec.obs_dim);
        }
        let label = label_of(run);
        let trained = format!("{:.0} ms", cfg.env.dt * 1000.0);
        let mut reference = None;
        for &dt in &a.dt {
            let p = play(&cfg, &policy, dt, &a)?;
            write_track_csv(&a.out.join(format!("traj-{label}-dt{}.csv", (dt * 1000.0).round())), &p.tracks)?;
            let m = metrics(&p, reference.as_ref().unwrap_or(&p));
            let row = format!(
                "| {label} ({trained}) | {:.0} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.1} | {:.0} |\n",
                dt * 1000.0,
                m.fall_rate,
                m.mean_len_s,
                m.height_rms_cm,
                m.joint_rms_deg,
                m.contact_agree,
                m.contact_changes,
                m.steps_per_core_s
            );
            dribble_core::note_part!("{row}");
            table.push_str(&row);
            reference.get_or_insert(p);
        }
        first_cfg.get_or_insert(cfg);
    }
    let cfg = first_cfg.context("no policy")?;
    write_episodes(&a.out.join("episodes.toml"), &cfg, &a)?;
    table.push_str("\n| dt ms | ball stopping distance from 2 m/s, m | head-yaw step: ms to 90 % | overshoot % | error at 20 ms, % | error at 100 ms, % |\n|---|---|---|---|---|---|\n");
    for &dt in &a.dt {
        let d = ball_stopping_distance(&cfg.env.robot, dt)?;
        let (rise, over, e20, e100) = pd_step_response(&cfg.env.robot, dt)?;
        writeln!(table, "| {:.0} | {d:.3} | {rise:.0} | {over:.1} | {e20:.1} | {e100:.1} |", dt * 1000.0)?;
    }
    std::fs::write(a.out.join("table.md"), &table)?;
    dribble_core::say!("{table}");
    dribble_core::say!("wrote {}/table.md, episodes.toml and traj-*.csv", a.out.display());
    Ok(())
}
