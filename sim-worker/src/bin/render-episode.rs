//! Renders an episode of a robot scene to PNG frames and an animated GIF, side and top views of
//! robot, ball and ground: zero action (default pose under PD) with an optional push, or — with
//! `--run` (alias `--checkpoint`: a run directory or a `models/<name>` directory) — a trained
//! policy (its mean action) from its checkpoint: `t1-stand`, or `dribble`, drawn with the ball,
//! the command arrow, the camera's view cone and the perceived ball, plus `perception.png`
//! (what the policy sees of the ball over the episode against the true ball).
//!
//! `target/release/render-episode --out runs/render --ankle-kp 400 --push 40`
//! `target/release/render-episode --out runs/render --run runs/t1-stand-<UTC time> --push 40`
//! `target/release/render-episode --out runs/render --checkpoint models/dribble-stage1 --seconds 20`
//! `target/release/render-episode --out runs/render --checkpoint models/dribble-stage2 --seconds 18 --commands "0:0.8,0 6:0.57,0.57 12:0.57,-0.57"`

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Parser;
use dribble_policy::{find_checkpoint, load_actor, LoadedActor};
use dribble_sim_worker::env::StepBuffers;
use dribble_sim_worker::playback::step_mean_action;
use dribble_sim_worker::randomization::Randomization;
use dribble_sim_worker::render::{draw_frame, write_png, FRAME};
use dribble_sim_worker::robot::Terrain;
use dribble_sim_worker::t1::{RobotScenes, ScenesOptions};
use dribble_sim_worker::t1_stand::{PolicyStep, T1Stand, OBS_DIM};
use dribble_sim_worker::worker::load_config;
use dribble_task::spec::T1_STAND;
use dribble_task::TaskKind;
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
    /// A `t1-stand` or `dribble` run (or `models/<name>`) directory: play its policy
    /// (`checkpoints/best`, else the newest).
    #[arg(long, alias = "checkpoint")]
    run: Option<PathBuf>,
    /// Seed of the played episode's randomization draw (`--run` only).
    #[arg(long, default_value_t = 7)]
    seed: u64,
    /// `dribble` only: a scripted ball-velocity command, `t:vx,vy` items (from t seconds on,
    /// world frame, m/s) separated by spaces, e.g. `"0:0.8,0 6:0.57,0.57 12:0.57,-0.57"`
    /// (straight, turn left, turn right). The ball then starts 0.5 m ahead and the task's own
    /// command draws are off.
    #[arg(long, value_parser = parse_commands)]
    commands: Option<Commands>,
}

/// A scripted command: (from t, [vx, vy]) in time order.
#[derive(Debug, Clone)]
struct Commands(Vec<(f32, [f32; 2])>);

impl Commands {
    /// The command at `t`.
    fn at(&self, t: f32) -> [f32; 2] {
        self.0.iter().rev().find(|(t0, _)| t >= *t0).map_or([0.0, 0.0], |(_, c)| *c)
    }
}

fn parse_commands(s: &str) -> Result<Commands, String> {
    let mut out: Vec<(f32, [f32; 2])> = Vec::new();
    for item in s.split_whitespace() {
        let bad = |why: &str| format!("--commands item {item:?}: {why}; expected t:vx,vy (seconds, m/s), e.g. 0:0.8,0");
        let (t, v) = item.split_once(':').ok_or_else(|| bad("no ':'"))?;
        let (vx, vy) = v.split_once(',').ok_or_else(|| bad("no ',' between vx and vy"))?;
        let num = |x: &str, what: &str| {
            x.trim().parse::<f32>().ok().filter(|v| v.is_finite()).ok_or_else(|| bad(&format!("{what} {x:?} is not a number")))
        };
        let (t, vx, vy) = (num(t, "t")?, num(vx, "vx")?, num(vy, "vy")?);
        if out.last().is_some_and(|(t0, _)| t <= *t0) || t < 0.0 {
            return Err(bad("times must start at 0 or later and increase"));
        }
        if vx.hypot(vy) > 3.0 {
            return Err(bad("speed above 3 m/s"));
        }
        out.push((t, [vx, vy]));
    }
    if out.is_empty() {
        return Err("--commands: no items; expected t:vx,vy items, e.g. \"0:0.8,0 6:0.57,0.57\"".into());
    }
    Ok(Commands(out))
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
        dribble_core::say!("playing {}", weights.display());
        let r = cfg.env.randomize.then_some(&cfg.env.randomization);
        let env = T1Stand::new(&cfg.env.robot, PolicyStep::of(&cfg.env), 1, seed, r)?;
        Ok(Self { env, policy, step: StepBuffers::new(&T1_STAND.layout(1, 1)), ret: 0.0, len: 0, fell: false })
    }

    /// One policy step with the mean action.
    fn step(&mut self) -> Result<()> {
        step_mean_action(&mut self.env, &self.policy.actor, &mut self.step.slices());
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
    if a.commands.is_some() && a.run.is_none() {
        bail!("--commands needs --run <a dribble run or models/<name>>: it scripts a dribble policy's command");
    }
    dribble_sim_worker::render::register_font()?;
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
        if load_config(&run.join("config.toml"))?.env.kind == TaskKind::Dribble {
            drop(root);
            return dribble_view::play(&a, run);
        }
        if a.commands.is_some() {
            bail!("--commands is for dribble policies; {} is not one", run.display());
        }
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
        dribble_core::say!("policy: {verdict}, return {:.1} over {} steps", p.ret, p.len);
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
    dribble_core::say!("wrote {} and PNG frames in {}", gif_path.display(), a.out.display());
    Ok(())
}

/// The dribbling task's rendering: ball, command, camera cone, perceived ball; and the
/// perception plot.
mod dribble_view {
    use std::path::Path;

    use anyhow::{bail, Result};
    use dribble_policy::{find_checkpoint, load_actor};
    use dribble_sim_worker::dribble::{Dribble, OBS_DIM};
    use dribble_sim_worker::env::StepBuffers;
    use dribble_sim_worker::playback::step_mean_action;
    use dribble_sim_worker::render::{draw_frame_views, write_png_views, Overlay, View, FRAME};
    use dribble_sim_worker::t1_stand::PolicyStep;
    use dribble_sim_worker::worker::load_config;
    use dribble_task::dribble::frames::rotate_inv;
    use dribble_task::dribble::frames::{to_heading, yaw_roll_pitch};
    use dribble_task::spec::DRIBBLE;
    use plotters::prelude::*;
    use rapier3d::prelude::Vector;

    use super::Args;

    const CAMERA: RGBColor = RGBColor(150, 60, 170);
    const SEEN: RGBColor = RGBColor(20, 150, 60);
    const HELD: RGBColor = RGBColor(140, 140, 140);
    const COMMAND: RGBColor = RGBColor(200, 30, 30);

    fn v(p: [f32; 3]) -> Vector {
        Vector::new(p[0], p[1], p[2])
    }

    /// `v` rotated by the unit quaternion `q` (xyzw).
    fn rotate(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
        rotate_inv([-q[0], -q[1], -q[2], q[3]], v)
    }

    /// One policy step's record for the perception plot.
    struct Sample {
        t: f32,
        truth: [f32; 2],
        seen: [f32; 2],
        in_view: bool,
    }

    /// The side and top views of env 0 now, with `trail` the base's path so far.
    fn views(env: &Dribble, trail: &[Vector]) -> (View, View) {
        let s = env.state(0);
        let cam = env.camera();
        let (hfov, vfov) = (cam.intrinsics.hfov_deg().to_radians() as f32 / 2.0, cam.intrinsics.vfov_deg().to_radians() as f32 / 2.0);
        let q = s.camera_orientation;
        let (f, l, u) = (rotate(q, [1.0, 0.0, 0.0]), rotate(q, [0.0, 1.0, 0.0]), rotate(q, [0.0, 0.0, 1.0]));
        let c = v(s.camera_position);
        let base = v(s.base_position);
        let ball = v(s.ball_position);
        let dist = ((ball.x - base.x).powi(2) + (ball.y - base.y).powi(2)).sqrt();
        let half = (0.5 * dist + 1.0).clamp(2.0, 7.0);
        let ray = |a: [f32; 3], b: [f32; 3], angle: f32, len: f32| {
            let (sn, cs) = angle.sin_cos();
            c + len * Vector::new(cs * a[0] + sn * b[0], cs * a[1] + sn * b[1], cs * a[2] + sn * b[2])
        };
        let cone = |a: [f32; 3], b: [f32; 3], angle: f32, len: f32| vec![ray(a, b, angle, len), c, ray(a, b, -angle, len)];
        // What the policy believes: the held detection (heading frame at capture) placed with
        // the present pose.
        let per = &env.sensor(0).perception;
        let yaw = yaw_roll_pitch(s.base_orientation)[0];
        let (sy, cy) = yaw.sin_cos();
        let (hx, hy) = (per.position().x as f32, per.position().y as f32);
        let believed = Vector::new(base.x + cy * hx - sy * hy, base.y + sy * hx + cy * hy, ball.z);
        let cmd = env.command(0);
        let mut top = Overlay::default();
        top.lines.push((trail.to_vec(), HELD));
        top.lines.push((cone(f, l, hfov, 2.0 * half), CAMERA));
        top.lines.push((vec![ball, ball + Vector::new(cmd[0], cmd[1], 0.0)], COMMAND));
        top.dots.push((ball, RGBColor(230, 120, 30), 5));
        top.dots.push((believed, if per.in_view() { SEEN } else { HELD }, -8));
        let hb = to_heading(s.base_position, yaw, s.ball_position);
        top.notes = vec![
            format!("command ({:+.2}, {:+.2}) m/s (red arrow, 1 s of it)", cmd[0], cmd[1]),
            format!("ball {:.2} m away, bearing {:+.0} deg", dist, hb[1].atan2(hb[0]).to_degrees()),
            format!("perceived: {} (ring)", if per.in_view() { "in view" } else { "held, out of view" }),
        ];
        let mut side = Overlay::default();
        side.lines.push((cone(f, u, vfov, 1.5), CAMERA));
        let top_centre = Vector::new(0.5 * (base.x + ball.x), 0.5 * (base.y + ball.y), 0.0);
        (View { centre: Vector::new(base.x, base.y, 0.6), half: 1.2, overlay: side }, View { centre: top_centre, half, overlay: top })
    }

    /// Plays the dribbling policy of `run` for `a.seconds` and writes the GIF, PNG frames and
    /// `perception.png`.
    pub fn play(a: &Args, run: &Path) -> Result<()> {
        if !50u32.is_multiple_of(a.fps) {
            bail!("--fps {} is not allowed with --run: a divisor of the policy's 50 Hz", a.fps);
        }
        let cfg = load_config(&run.join("config.toml"))?;
        let weights = find_checkpoint(run)?;
        let policy = load_actor(&weights)?;
        if policy.spec.obs_dim != OBS_DIM as i64 {
            bail!("{}: the actor takes {} observations; dribble has {OBS_DIM}", weights.display(), policy.spec.obs_dim);
        }
        dribble_core::say!("playing {}", weights.display());
        let r = cfg.env.randomize.then_some(&cfg.env.randomization);
        // Start facing +x (the side view looks along y): the yaw draw is the only change.
        let mut task = dribble_task::dribble::DribbleConfig { start_yaw_deg: 0.0, ..dribble_policy::checkpoint_task(&cfg, &weights) };
        if a.commands.is_some() {
            // The scripted command: the ball 0.5 m ahead, nothing drawn, no ball-lost end.
            task.ball_distance = [0.5, 0.5];
            task.ball_bearing_deg = [0.0, 0.0];
            task.command.resample_s = 3600.0;
            task.command.held_turn_share = 0.0;
            task.drill.share = 0.0;
            task.ball_lost_distance = 0.0;
            task.episode_s = task.episode_s.max(a.seconds + 1.0);
        }
        let mut env = Dribble::new(&cfg.env.robot, PolicyStep::of(&cfg.env), 1, a.seed, r, &task)?;
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
        let gif_path = a.out.join("episode.gif");
        let root = BitMapBackend::gif(&gif_path, FRAME, 1000 / a.fps)?.into_drawing_area();
        let frames = (a.seconds * a.fps as f32) as usize;
        let (mut samples, mut trail) = (Vec::new(), Vec::new());
        let (mut ret, mut steps, mut ended) = (0.0, 0u32, None);
        'outer: for f in 0..frames {
            for _ in 0..50 / a.fps {
                if let Some(script) = &a.commands {
                    env.set_command(0, script.at(steps as f32 * 0.02));
                }
                step_mean_action(&mut env, &policy.actor, &mut b.slices());
                ret += b.reward[0];
                steps += 1;
                if b.terminated[0] == 1.0 || b.truncated[0] == 1.0 {
                    let d = b.episode_metrics[0];
                    let how = if b.terminated[0] == 1.0 { "fell" } else { "time-out" };
                    ended = Some(format!("{how} after {:.2} s, {d:.2} m from the ball", steps as f32 * 0.02));
                    break 'outer;
                }
                let st = env.state(0);
                let yaw = yaw_roll_pitch(st.base_orientation)[0];
                let per = &env.sensor(0).perception;
                samples.push(Sample {
                    t: steps as f32 * 0.02,
                    truth: to_heading(st.base_position, yaw, st.ball_position),
                    seen: [per.position().x as f32, per.position().y as f32],
                    in_view: per.in_view(),
                });
                trail.push(Vector::new(st.base_position[0], st.base_position[1], 0.0));
            }
            let (side, top) = views(&env, &trail);
            let label = format!("t = {:.2} s", steps as f32 * 0.02);
            draw_frame_views(&root, &env.scenes().scene(0).world, &side, &top, &label)?;
            root.present()?;
            if f.is_multiple_of((a.fps as usize).max(1)) {
                write_png_views(&a.out.join(format!("frame-{f:04}.png")), &env.scenes().scene(0).world, &side, &top, &label)?;
            }
        }
        let verdict = ended.unwrap_or_else(|| {
            let s = env.state(0);
            let d = ((s.ball_position[0] - s.base_position[0]).powi(2) + (s.ball_position[1] - s.base_position[1]).powi(2)).sqrt();
            format!("still going after {:.2} s, {d:.2} m from the ball", steps as f32 * 0.02)
        });
        dribble_core::say!("policy: {verdict}, return {ret:.1} over {steps} steps");
        plot_perception(&a.out.join("perception.png"), &samples)?;
        dribble_core::say!(
            "wrote {}, {} and PNG frames in {}",
            gif_path.display(),
            a.out.join("perception.png").display(),
            a.out.display()
        );
        Ok(())
    }

    /// The ball in the heading frame over the episode: true (lines) against perceived (dots,
    /// green in view, grey held), x and y, with the in-view flag.
    fn plot_perception(path: &Path, samples: &[Sample]) -> Result<()> {
        let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
        root.fill(&WHITE)?;
        let areas = root.split_evenly((3, 1));
        let t_end = samples.last().map_or(1.0, |s| s.t).max(0.1);
        for (k, area) in areas.iter().enumerate().take(2) {
            let get = |p: [f32; 2]| p[k];
            let (lo, hi) =
                samples.iter().flat_map(|s| [get(s.truth), get(s.seen)]).fold((f32::MAX, f32::MIN), |(a, b), x| (a.min(x), b.max(x)));
            let (lo, hi) = if lo > hi { (-1.0, 1.0) } else { (lo - 0.2, hi + 0.2) };
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!("ball {} in the heading frame, m: true (line), perceived (dots)", ["x (ahead)", "y (left)"][k]),
                    ("sans-serif", 16),
                )
                .margin(6)
                .x_label_area_size(24)
                .y_label_area_size(40)
                .build_cartesian_2d(0f32..t_end, lo..hi)?;
            chart.configure_mesh().x_desc("s").draw()?;
            chart.draw_series(LineSeries::new(samples.iter().map(|s| (s.t, get(s.truth))), BLACK.stroke_width(2)))?;
            chart.draw_series(
                samples.iter().map(|s| Circle::new((s.t, get(s.seen)), 2, if s.in_view { SEEN.filled() } else { HELD.filled() })),
            )?;
        }
        let mut chart = ChartBuilder::on(&areas[2])
            .caption("in-view flag the policy observes", ("sans-serif", 16))
            .margin(6)
            .x_label_area_size(24)
            .y_label_area_size(40)
            .build_cartesian_2d(0f32..t_end, -0.1f32..1.1)?;
        chart.configure_mesh().x_desc("s").draw()?;
        chart.draw_series(LineSeries::new(samples.iter().map(|s| (s.t, if s.in_view { 1.0 } else { 0.0 })), SEEN.stroke_width(2)))?;
        root.present()?;
        Ok(())
    }
}
