//! Renders an episode of a robot scene to PNG frames and an animated GIF: zero action (default
//! pose under PD), an optional push, side and top views of robot, ball and ground.
//!
//! `target/release/render-episode --out runs/render --ankle-kp 400 --push 40`

use std::path::PathBuf;

use anyhow::Result;
use clap::Parser;
use dribble_sim_worker::render::{draw_frame, write_png, FRAME};
use dribble_sim_worker::randomization::Randomization;
use dribble_sim_worker::robot::Terrain;
use dribble_sim_worker::t1::{RobotScenes, ScenesOptions};
use plotters::prelude::*;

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
    #[arg(long, default_value_t = 25)]
    fps: u32,
    /// Override the ankle kp (the facts' 50 does not stand passively).
    #[arg(long)]
    ankle_kp: Option<f32>,
    /// Sideways push on the trunk at t = 1 s, N·s (0 = none).
    #[arg(long, default_value_t = 0.0)]
    push: f32,
    /// Rough ground with this vertex noise amplitude, m (0 = flat).
    #[arg(long, default_value_t = 0.0)]
    rough: f32,
}

fn main() -> Result<()> {
    let a = Args::parse();
    std::fs::create_dir_all(&a.out)?;
    let terrain = if a.rough > 0.0 { Terrain::Rough { amplitude: a.rough, cell: 0.25, size: 10.0, seed: 1 } } else { Terrain::Flat };
    let opts = ScenesOptions { decimation: (((1.0 / a.fps as f32) / 0.002).round() as u32).max(1), randomization: Randomization::none(), ..ScenesOptions::default() };
    let mut scenes = RobotScenes::new(&a.robot, 1, &terrain, opts)?;
    if let Some(k) = a.ankle_kp {
        scenes.scene_mut(0).override_kp("Ankle", k);
    }
    let zero = vec![0.0; scenes.n_joints()];
    let frames = (a.seconds * a.fps as f32) as usize;
    let gif_path = a.out.join("episode.gif");
    let root = BitMapBackend::gif(&gif_path, FRAME, 1000 / a.fps)?.into_drawing_area();
    for f in 0..frames {
        if a.push != 0.0 && f == a.fps as usize {
            scenes.scene_mut(0).push_base(rapier3d::prelude::Vector::new(0.0, a.push, 0.0));
        }
        scenes.step(&zero);
        let centre = scenes.scene(0).base_position();
        let centre = rapier3d::prelude::Vector::new(centre.x, centre.y, 0.6);
        let label = format!("t = {:.2} s", (f + 1) as f32 / a.fps as f32);
        draw_frame(&root, &scenes.scene(0).world, centre, &label)?;
        root.present()?;
        if f % (a.fps as usize / 5).max(1) == 0 {
            write_png(&a.out.join(format!("frame-{f:04}.png")), &scenes.scene(0).world, centre, &label)?;
        }
    }
    println!("wrote {} and PNG frames in {}", gif_path.display(), a.out.display());
    Ok(())
}
