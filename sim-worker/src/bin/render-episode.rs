//! Renders an episode of a robot scene to PNG frames and an animated GIF, side and top views of
//! robot, ball and ground: zero action (default pose under PD) with an optional push, or — with
//! `--run` — a trained `t1-stand` policy (its mean action) from the run's checkpoint.
//!
//! `target/release/render-episode --out runs/render --ankle-kp 400 --push 40`
//! `target/release/render-episode --out runs/render --run runs/t1-stand-<UTC time> --push 40`

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Parser;
use dribble_core::task::T1_STAND;
use dribble_core::TaskKind;
use dribble_policy::{find_checkpoint, load_actor, LoadedActor};
use dribble_sim_worker::env::{StepBuffers, VecEnv};
use dribble_sim_worker::randomization::Randomization;
use dribble_sim_worker::render::{draw_frame, write_png, FRAME};
use dribble_sim_worker::robot::Terrain;
use dribble_sim_worker::t1::{RobotScenes, ScenesOptions};
use dribble_sim_worker::t1_stand::{PolicyStep, T1Stand, OBS_DIM};
use dribble_sim_worker::worker::load_config;
use plotters::prelude::*;
use tch::Tensor;

/// Render a robot episode to images.
#[derive(Parser, Debug)]
struct Args {
    /// Robot config.
    #[arg(long, default_value = "assets/t1/robot.toml")]
    robot: PathBuf,
    /// Output directory (frames, episode.gif).
    #[arg(long, default_value = "runs/render")]
    out: PathBuf,
    /// Simulated seconds.
    #[arg(long, default_value_t = 3.0)]
    seconds: f32,
    /// Frames per simulated second.
    #[arg(long, default_value_t = 25, value_parser = clap::value_parser!(u32).range(1..=100))]
    fps: u32,
    /// Override the ankle kp (the T1's 50 does not stand passively; see docs/ARCHITECTURE.md).
    #[arg(long)]
    ankle_kp: Option<f32>,
    /// Sideways push on the trunk at t = 1 s, N·s (0 = none).
    #[arg(long, default_value_t = 0.0)]
    push: f32,
    /// Rough ground with this vertex noise amplitude, m (0 = flat; zero-action mode only).
    #[arg(long, default_value_t = 0.0)]
    rough: f32,
    /// A `t1-stand` run directory: play its policy (`checkpoints/best`, else the newest).
    #[arg(long)]
    run: Option<PathBuf>,
    /// Seed of the played episode's randomization draw (`--run` only).
    #[arg(long, default_value_t = 7)]
    seed: u64,
}

/// A trained actor and the env it was trained on.
struct Player {
    env: T1Stand,
    policy: LoadedActor,
    step: StepBuffers,
    ret: f32,
    len: u32,
    fell: bool,
}

impl Player {
    fn load(run: &std::path::Path, seed: u64) -> Result<Self> {
        let cfg_path = run.join("config.toml");
        let cfg = load_config(&cfg_path)?;
        if cfg.env.kind != TaskKind::T1Stand {
            bail!("{}: env.kind = {:?}; --run plays t1-stand runs only", cfg_path.display(), cfg.env.kind.to_string());
        }
        let weights = find_checkpoint(run)?;
        let policy = load_actor(&weights)?;
        if policy.spec.obs_dim != OBS_DIM as i64 {
            bail!("{}: the actor takes {} observations; t1-stand has {OBS_DIM}", weights.display(), policy.spec.obs_dim);
        }
        println!("playing {}", weights.display());
        let r = cfg.env.randomize.then_some(&cfg.env.randomization);
        let env = T1Stand::new(&cfg.env.robot, PolicyStep::of(&cfg.env), 1, seed, r)?;
        Ok(Self { env, policy, step: StepBuffers::new(&T1_STAND.layout(1, 1)), ret: 0.0, len: 0, fell: false })
    }

    /// One policy step with the mean action.
    fn step(&mut self) -> Result<()> {
        let mut s = self.step.slices();
        self.env.observe(&mut s);
        let obs = Tensor::from_slice(s.obs).view([1, OBS_DIM as i64]);
        let mean = tch::no_grad(|| self.policy.actor.mean_action(&obs));
        mean.view([-1]).copy_data(s.action, s.action.len());
        self.env.step(&mut s);
        if !self.fell {
            self.ret += self.step.reward[0];
            self.len += 1;
            self.fell = self.step.terminated[0] == 1.0;
        }
        Ok(())
    }
}

fn main() -> Result<()> {
    let a = Args::parse();
    std::fs::create_dir_all(&a.out)?;
    let frames = (a.seconds * a.fps as f32) as usize;
    let gif_path = a.out.join("episode.gif");
    let root = BitMapBackend::gif(&gif_path, FRAME, 1000 / a.fps)?.into_drawing_area();
    let frame = |f: usize, world: &rapier3d::prelude::PhysicsWorld, base: rapier3d::prelude::Vector| -> Result<()> {
        let centre = rapier3d::prelude::Vector::new(base.x, base.y, 0.6);
        let label = format!("t = {:.2} s", (f + 1) as f32 / a.fps as f32);
        draw_frame(&root, world, centre, &label)?;
        root.present()?;
        if f.is_multiple_of((a.fps as usize / 5).max(1)) {
            write_png(&a.out.join(format!("frame-{f:04}.png")), world, centre, &label)?;
        }
        Ok(())
    };
    let push = rapier3d::prelude::Vector::new(0.0, a.push, 0.0);
    if let Some(run) = &a.run {
        if !50u32.is_multiple_of(a.fps) {
            bail!("--fps {} is not allowed with --run: a divisor of the policy's 50 Hz", a.fps);
        }
        let mut p = Player::load(run, a.seed)?;
        for f in 0..frames {
            if a.push != 0.0 && f == a.fps as usize {
                p.env.scenes_mut().scene_mut(0).push_base(push);
            }
            for _ in 0..50 / a.fps {
                p.step()?;
            }
            let scene = p.env.scenes().scene(0);
            frame(f, &scene.world, scene.base_position())?;
        }
        let verdict = if p.fell { format!("fell after {:.2} s", p.len as f32 * 0.02) } else { "stood the whole time".to_owned() };
        println!("policy: {verdict}, return {:.1} over {} steps", p.ret, p.len);
    } else {
        let terrain = if a.rough > 0.0 { Terrain::Rough { amplitude: a.rough, cell: 0.25, size: 10.0, seed: 1 } } else { Terrain::Flat };
        let opts = ScenesOptions {
            decimation: (((1.0 / a.fps as f32) / 0.002).round() as u32).max(1),
            randomization: Randomization::none(),
            ..ScenesOptions::default()
        };
        let mut scenes = RobotScenes::new(&a.robot, 1, &terrain, opts)?;
        if let Some(k) = a.ankle_kp {
            scenes.scene_mut(0).override_kp("Ankle", k);
        }
        let zero = vec![0.0; scenes.n_joints()];
        for f in 0..frames {
            if a.push != 0.0 && f == a.fps as usize {
                scenes.scene_mut(0).push_base(push);
            }
            scenes.step(&zero);
            frame(f, &scenes.scene(0).world, scenes.scene(0).base_position())?;
        }
    }
    println!("wrote {} and PNG frames in {}", gif_path.display(), a.out.display());
    Ok(())
}
