//! The paper's evaluations in simulation (§IV-A, §IV-B) on a `dribble` policy, in rapier: the
//! turn test, dribble to a target, obstacle avoidance, and DexDribbler's ball-velocity tracking
//! error (ATE) on straight commands; and, for the walking stage (`configs/t1-walk.toml`), the
//! walk test of base-velocity tracking in eight directions and a scripted dribbler that drives
//! a walker through the others ([`WalkerScript`]). `dribble-eval --protocol …` runs them. Each
//! protocol's setup, scripted operator, judging and tables are `dribble_task::protocols`, the
//! line fits and outcome rules `dribble_task::evaluation`, both tested on constructed tracks;
//! this module runs the trials.
//!
//! Every trial is one env of a [`Dribble`] built for the protocol: flat ground, the robot at the
//! origin facing +x, the ball 0.5 m ahead, no command resampling (a scripted operator sets the
//! command every step — the paper's human with a joystick), the ball-lost rule off (the field
//! rule applies instead), the policy's mean action. A trial ends when its protocol says so or
//! when the robot falls.

use std::fmt::Write as _;

use anyhow::Result;
use dribble_core::rng::SplitMix;
use dribble_policy::Actor;
use dribble_task::dribble::frames::yaw_roll_pitch;
use dribble_task::dribble::DribbleConfig;
use dribble_task::evaluation::{velocity_tracking_error, TrackPoint};
use dribble_task::protocols::target::{
    judge_obstacle, judge_target, off_field, steer, Goal, TargetTrial, ATE_SPEEDS, OBSTACLE, OBSTACLE_TARGET, SUCCESS_M, TARGETS,
};
use dribble_task::protocols::turn::{
    commanded_track, headings_since_turn, start_waits, turn_results, HeadingRow, TurnOperator, TurnTrial, TURNS, TURN_CENTRE, TURN_RADIUS,
};
use dribble_task::protocols::walk::{judge_walk, walk_command, WalkTrial, WalkerScript, WALK_BALL_M, WALK_DIRECTIONS_DEG, WALK_S};
use dribble_task::protocols::{xy, Recording, BALL_START, DT};
use dribble_task::randomization::Randomization;
use dribble_task::spec::DRIBBLE;

use crate::dribble::{Dribble, N_METRICS};
use crate::env::StepBuffers;
use crate::playback::step_mean_action;
use crate::t1::SceneState;
use crate::t1_stand::PolicyStep;

/// What every protocol needs: the robot, the physics step, the policy and its task settings.
pub struct Bench<'a> {
    /// The robot config.
    pub robot: &'a std::path::Path,
    /// Physics step and decimation.
    pub step: PolicyStep,
    /// The policy's task settings (camera, gait, rewards — the protocol overrides spawn,
    /// commands, terrain and terminations).
    pub task: &'a DribbleConfig,
    /// Domain randomization for the trials (`None`: the nominal robot).
    pub randomization: Option<&'a Randomization>,
    /// The policy.
    pub actor: &'a Actor,
    /// Seed of the trials' draws.
    pub seed: u64,
    /// A scripted dribbler between the operator and a walking policy (`None`: the operator's
    /// ball-velocity command goes to the policy as it is).
    pub script: Option<WalkerScript>,
}

impl Bench<'_> {
    /// The protocol's task: the policy's with the trial setup.
    fn trial_task(&self, seconds: f64) -> DribbleConfig {
        let mut t = self.task.clone();
        t.terrain.flat = 1.0;
        t.terrain.rough = 0.0;
        t.terrain.slope = 0.0;
        t.start_yaw_deg = 0.0;
        t.ball_distance = [BALL_START[0], BALL_START[0]];
        t.ball_bearing_deg = [0.0, 0.0];
        t.command.resample_s = 3600.0;
        t.command.held_turn_share = 0.0;
        t.drill.share = 0.0;
        t.command.zero_share = 0.0;
        t.command.toward_ball_deg = 0.0;
        t.ball_lost_distance = 0.0;
        t.episode_s = (seconds + 1.0) as f32;
        t
    }

    /// Runs `n` trials of at most `seconds` together; `operator(i, t, env)` gives trial `i`'s
    /// command at `t` from the env's state, or `None` when the trial is over.
    pub fn run(&self, n: usize, seconds: f64, operator: impl FnMut(usize, f64, &Dribble) -> Option<[f32; 2]>) -> Result<Vec<Recording>> {
        self.run_task(&self.trial_task(seconds), n, seconds, operator)
    }

    /// [`Bench::run`] on a task of the caller's (the trial task changed, e.g. the ball elsewhere).
    fn run_task(
        &self,
        task: &DribbleConfig,
        n: usize,
        seconds: f64,
        mut operator: impl FnMut(usize, f64, &Dribble) -> Option<[f32; 2]>,
    ) -> Result<Vec<Recording>> {
        let mut env = Dribble::new(self.robot, self.step, n, self.seed, self.randomization, task)?;
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, n));
        let mut recs = vec![Recording::default(); n];
        let mut active = vec![true; n];
        // The operator's commands (with a script, not what the policy is given).
        let mut commands = vec![[0.0f32; 2]; n];
        let steps = (seconds / DT).round() as u32;
        for k in 0..steps {
            let t = f64::from(k) * DT;
            for (i, on) in active.iter_mut().enumerate() {
                if !*on {
                    continue;
                }
                match operator(i, t, &env) {
                    Some(c) => {
                        let s = env.state(i);
                        let base =
                            self.script.map_or(c, |w| w.base_command(xy(s.base_position), xy(s.ball_position), xy(s.ball_linvel), c));
                        env.set_command(i, base);
                        commands[i] = c;
                    }
                    None => *on = false,
                }
            }
            if !active.iter().any(|a| *a) {
                break;
            }
            step_mean_action(&mut env, self.actor, &mut b.slices());
            for i in 0..n {
                if !active[i] {
                    continue;
                }
                if b.terminated[i] == 1.0 || b.truncated[i] == 1.0 {
                    // The env has started a new episode: the trial is over.
                    recs[i].fell = b.episode_metrics[i * N_METRICS + 3] == 1.0;
                    active[i] = false;
                    continue;
                }
                let s = env.state(i);
                let r = &mut recs[i];
                r.ball.push(TrackPoint { t: t + DT, x: f64::from(s.ball_position[0]), y: f64::from(s.ball_position[1]) });
                r.robot.push([f64::from(s.base_position[0]), f64::from(s.base_position[1])]);
                r.robot_yaw.push(f64::from(yaw_roll_pitch(s.base_orientation)[0]));
                let c = commands[i];
                r.command.push([f64::from(c[0]), f64::from(c[1])]);
                r.ball_velocity.push([f64::from(s.ball_linvel[0]), f64::from(s.ball_linvel[1])]);
            }
        }
        Ok(recs)
    }
}

// ---------------------------------------------------------------------------------------------
// Turn test (§IV-A)

/// The turn test: the ball 0.5 m ahead of the robot, command +x at `speed` (the paper's 1 m/s;
/// each roll-out's command perturbed by up to ±0.1 m/s per axis); when the ball enters the
/// 0.4 m circle 1.5 m past its start the command turns by the case's angle ([`TurnOperator`]);
/// `hold_s` after the turn (the paper-style 4 s, or longer) or at 11 s + `hold_s` the roll-out
/// ends. `per_case` roll-outs per case (the paper: 5). The line after the turn is fitted from
/// `settle_s` after the turn on ([`turn_results`]). `start_wait_s` > 0: each roll-out first
/// commands zero for a uniform draw in [0, `start_wait_s`) (the policy at a zero command, its
/// gait clock running), so that the roll-outs reach the turn at different points of the gait
/// cycle instead of all at about the same one ([`start_waits`]); 0: every roll-out starts at once.
pub fn turn_test(bench: &Bench<'_>, per_case: usize, settle_s: f64, hold_s: f64, speed: f32, start_wait_s: f64) -> Result<Vec<TurnTrial>> {
    let n = TURNS.len() * per_case;
    let mut rng = SplitMix::new(bench.seed ^ 0x7475_726e);
    let noise: Vec<[f32; 2]> = (0..n).map(|_| [rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1)]).collect();
    let waits = start_waits(bench.seed, n, start_wait_s);
    let mut ops: Vec<TurnOperator> =
        (0..n).map(|i| TurnOperator::new([speed + noise[i][0], noise[i][1]], TURNS[i / per_case].1, hold_s)).collect();
    let recs = bench.run(n, 11.0 + hold_s + start_wait_s, |i, t, env| {
        if t < waits[i] {
            return Some([0.0, 0.0]);
        }
        let ball = env.state(i).ball_position;
        ops[i].command(t, [f64::from(ball[0]), f64::from(ball[1])])
    })?;
    Ok(recs
        .into_iter()
        .enumerate()
        .map(|(i, rec)| {
            let case = i / per_case;
            let speed = f64::from((speed + noise[i][0]).hypot(noise[i][1]));
            let (result, long_result) = turn_results(&commanded_track(&rec.ball, waits[i]), settle_s, hold_s, TURNS[case].1, speed);
            TurnTrial { case, speed, result, long_result, fell: rec.fell, start_wait_s: waits[i], recording: rec }
        })
        .collect())
}

/// The ball's and the robot's heading since the turn ([`headings_since_turn`]) of every
/// roll-out as CSV, and the ball's mean per case and 0.1 s bin as a plot with the commanded
/// angles (the robot's mean dotted).
pub fn turn_heading(path_csv: &std::path::Path, path_png: &std::path::Path, trials: &[TurnTrial]) -> Result<()> {
    use plotters::prelude::*;
    let mut csv = String::from("rollout,turn,t_since_turn_s,heading_change_deg,robot_heading_change_deg,ball_distance_m\n");
    let mut bins: Vec<std::collections::BTreeMap<i64, (f64, f64, usize)>> = vec![Default::default(); TURNS.len()];
    for (i, t) in trials.iter().enumerate() {
        for HeadingRow { t: ts, ball_deg: a, robot_deg: r, ball_distance_m: d } in headings_since_turn(&t.recording) {
            let _ = writeln!(csv, "{i},{},{ts:.2},{a:.2},{r:.2},{d:.3}", TURNS[t.case].0);
            let e = bins[t.case].entry((ts / 0.1).round() as i64).or_insert((0.0, 0.0, 0));
            e.0 += a;
            e.1 += r;
            e.2 += 1;
        }
    }
    std::fs::write(path_csv, csv)?;
    crate::render::register_font()?;
    let t1 = bins.iter().flat_map(|b| b.keys().last().copied()).max().unwrap_or(40) as f64 * 0.1;
    let root = BitMapBackend::new(path_png, (960, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "turn test: the ball's heading change since the turn (mean per case; dotted: the robot's; dashed: commanded)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(-1.0..t1.max(1.0), -120.0..120.0)?;
    chart.configure_mesh().x_desc("s since the turn").y_desc("degrees, left positive").label_style(("sans-serif", 14)).draw()?;
    let palette = [RGBColor(31, 119, 180), RGBColor(255, 127, 14), RGBColor(44, 160, 44), RGBColor(214, 39, 40)];
    for (c, (name, commanded)) in TURNS.iter().enumerate() {
        let colour = palette[c];
        let line: Vec<(f64, f64)> = bins[c].iter().map(|(k, (sum, _, n))| (*k as f64 * 0.1, sum / *n as f64)).collect();
        let robot: Vec<(f64, f64)> =
            bins[c].iter().map(|(k, (_, sum, n))| (*k as f64 * 0.1, sum / *n as f64)).filter(|p| p.1.is_finite()).collect();
        chart.draw_series(DashedLineSeries::new(robot, 2, 3, colour.stroke_width(1)))?;
        chart
            .draw_series(LineSeries::new(line, colour.stroke_width(2)))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3)));
        chart.draw_series(DashedLineSeries::new([(0.0, *commanded), (t1, *commanded)], 6, 4, colour.stroke_width(1)))?;
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).label_font(("sans-serif", 14)).draw()?;
    root.present()?;
    Ok(())
}

/// The turn test's ball tracks, one colour per case, with the trigger circle.
pub fn turn_tracks_png(path: &std::path::Path, trials: &[TurnTrial]) -> Result<()> {
    let groups: Vec<String> = TURNS.iter().map(|t| t.0.to_owned()).collect();
    let tracks: Vec<_> = trials.iter().map(|t| (&t.recording, t.case)).collect();
    let marks: Vec<Mark> = vec![(TURN_CENTRE, TURN_RADIUS, "turn".into())];
    tracks_png(path, "turn test: ball tracks (× a fall)", &tracks, &groups, &marks)
}

// ---------------------------------------------------------------------------------------------
// Dribble to a target, obstacle avoidance (§IV-B)

/// Dribble to each target, `per_target` trials each (the paper: 15): a trial ends 2 s after
/// the ball first gets within 1 m of the target, at the time limit (40 s), or in a fall, and
/// is judged by `dribble_task::evaluation::target_outcome` (the ball's final distance under
/// 1 m; the 3 m miss rule; the field).
pub fn dribble_to_target(bench: &Bench<'_>, per_target: usize) -> Result<Vec<TargetTrial>> {
    let n = TARGETS.len() * per_target;
    let mut held = vec![[0.0f32; 2]; n];
    let mut reached: Vec<Option<f64>> = vec![None; n];
    let recs = bench.run(n, 40.0, |i, t, env| {
        let s = env.state(i);
        let goal = TARGETS[i / per_target];
        let ball = xy(s.ball_position);
        if reached[i].is_none() && f64::from((ball[0] - goal[0]).hypot(ball[1] - goal[1])) < SUCCESS_M {
            reached[i] = Some(t);
        }
        let out = off_field(f64::from(ball[0]), f64::from(ball[1]));
        match reached[i] {
            Some(t0) if t - t0 > 2.0 => None,
            _ if out => None,
            _ => Some(steer(ball, goal, Goal::Stop, &mut held[i], t)),
        }
    })?;
    Ok(recs.into_iter().enumerate().map(|(i, rec)| judge_target(rec, i / per_target)).collect())
}

/// True when the ball (radius 0.11 m), the robot's base (0.2 m) or a foot (0.1 m) overlaps the
/// obstacle.
fn collides(s: &SceneState, feet: &[[f32; 3]]) -> bool {
    let (c, r) = OBSTACLE;
    let near = |p: [f32; 2], margin: f32| (p[0] - c[0]).hypot(p[1] - c[1]) < r + margin;
    near(xy(s.ball_position), 0.11) || near(xy(s.base_position), 0.2) || feet.iter().any(|f| near([f[0], f[1]], 0.1))
}

/// Obstacle avoidance, `trials` trials (the paper: 15): a post between the ball and the target;
/// the operator steers the ball past it on one side (alternating by trial) through a waypoint
/// 1 m beside it, then to the target. Success: the ball within 1 m of the target without any
/// overlap of robot or ball with the post and without leaving the field; the time then.
pub fn obstacle_avoidance(bench: &Bench<'_>, trials: usize) -> Result<Vec<TargetTrial>> {
    let mut held = vec![[0.0f32; 2]; trials];
    let mut collided = vec![false; trials];
    let mut reached: Vec<Option<f64>> = vec![None; trials];
    // The operator runs before every step on the state after the last one: the check is there.
    let recs = bench.run(trials, 40.0, |i, t, env| {
        let s = env.state(i);
        let ball = xy(s.ball_position);
        if collides(s, &env.scenes().scene(i).foot_positions()) {
            collided[i] = true;
        }
        let side = if i % 2 == 0 { 1.0 } else { -1.0 };
        let waypoint = [OBSTACLE.0[0], OBSTACLE.0[1] + side * 1.0];
        let (goal, kind) = if ball[0] < OBSTACLE.0[0] { (waypoint, Goal::Through) } else { (OBSTACLE_TARGET, Goal::Stop) };
        if reached[i].is_none() && f64::from((ball[0] - OBSTACLE_TARGET[0]).hypot(ball[1] - OBSTACLE_TARGET[1])) < SUCCESS_M {
            reached[i] = Some(t);
        }
        let out = off_field(f64::from(ball[0]), f64::from(ball[1]));
        if collided[i] || reached[i].is_some() || out {
            None
        } else {
            Some(steer(ball, goal, kind, &mut held[i], t))
        }
    })?;
    Ok(recs.into_iter().enumerate().map(|(i, rec)| judge_obstacle(rec, collided[i], reached[i])).collect())
}

// ---------------------------------------------------------------------------------------------
// Ball-velocity tracking error (DexDribbler's ATE)

/// ATE on straight commands: `per_speed` trials per speed of 10 s each; per trial the mean of
/// ‖v_cmd − v_ball‖ over its steps (a fall ends the trial; its steps so far count).
pub fn tracking_error(bench: &Bench<'_>, per_speed: usize) -> Result<Vec<(f32, Option<f64>, bool)>> {
    let n = ATE_SPEEDS.len() * per_speed;
    let recs = bench.run(n, 10.0, |i, _, _| Some([ATE_SPEEDS[i / per_speed], 0.0]))?;
    Ok(recs
        .into_iter()
        .enumerate()
        .map(|(i, r)| (ATE_SPEEDS[i / per_speed], velocity_tracking_error(&r.command, &r.ball_velocity), r.fell))
        .collect())
}

// ---------------------------------------------------------------------------------------------
// Base-velocity tracking (the walking stage, `configs/t1-walk.toml`)

/// The walk test: the robot at the origin facing +x, the ball [`WALK_BALL_M`] ahead, a base
/// velocity of [`WALK_SPEED`] commanded in each of [`WALK_DIRECTIONS_DEG`] for [`WALK_S`];
/// `per_case` trials per direction.
pub fn walk_test(bench: &Bench<'_>, per_case: usize) -> Result<Vec<WalkTrial>> {
    let mut task = bench.trial_task(WALK_S);
    task.ball_distance = [WALK_BALL_M, WALK_BALL_M];
    let n = WALK_DIRECTIONS_DEG.len() * per_case;
    let recs = bench.run_task(&task, n, WALK_S, |i, _, _| Some(walk_command(i / per_case)))?;
    Ok(recs.into_iter().enumerate().map(|(i, rec)| judge_walk(rec, i / per_case)).collect())
}

/// The base's paths, one colour per direction, as a PNG.
pub fn walk_tracks_png(path: &std::path::Path, trials: &[WalkTrial]) -> Result<()> {
    let bases: Vec<Recording> = trials
        .iter()
        .map(|t| {
            let r = &t.recording;
            let ball = r.robot.iter().zip(&r.ball).map(|(p, b)| TrackPoint { t: b.t, x: p[0], y: p[1] }).collect();
            Recording { ball, fell: r.fell, ..Recording::default() }
        })
        .collect();
    let tracks: Vec<(&Recording, usize)> = bases.iter().zip(trials).map(|(r, t)| (r, t.case)).collect();
    let groups: Vec<String> = WALK_DIRECTIONS_DEG.iter().map(|d| format!("{d}°")).collect();
    tracks_png(path, "walk test: the base's paths (× a fall)", &tracks, &groups, &[])
}

// ---------------------------------------------------------------------------------------------
// Plots

/// A circle drawn on a track plot: centre, radius (m), label.
pub type Mark = ((f64, f64), f64, String);

/// The ball tracks (xy, one colour per group) with circles (targets, the turn trigger, the
/// post), equal axes, as a PNG.
pub fn tracks_png(path: &std::path::Path, title: &str, tracks: &[(&Recording, usize)], groups: &[String], marks: &[Mark]) -> Result<()> {
    use plotters::prelude::*;
    crate::render::register_font()?;
    let pts = tracks.iter().flat_map(|(r, _)| r.ball.iter().map(|p| (p.x, p.y)));
    let marks_pts = marks.iter().flat_map(|((x, y), r, _)| [(x - r, y - r), (x + r, y + r)]);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (x, y) in pts.chain(marks_pts).chain([(0.0, 0.0)]) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    // Equal scale: widen the narrower axis.
    let (w, h) = (x1 - x0 + 1.0, y1 - y0 + 1.0);
    let side = w.max(h * 1.5);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (x0, x1, y0, y1) = (cx - side / 2.0, cx + side / 2.0, cy - side / 3.0, cy + side / 3.0);
    let root = BitMapBackend::new(path, (960, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart.configure_mesh().x_desc("x, m").y_desc("y, m").label_style(("sans-serif", 14)).draw()?;
    let palette = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    for (g, name) in groups.iter().enumerate() {
        let colour = palette[g % palette.len()];
        let mut first = true;
        for (rec, _) in tracks.iter().filter(|(_, k)| *k == g) {
            let s = chart.draw_series(LineSeries::new(rec.ball.iter().map(|p| (p.x, p.y)), colour.stroke_width(2)))?;
            if std::mem::take(&mut first) {
                s.label(name.as_str()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(3)));
            }
            if rec.fell {
                if let Some(p) = rec.ball.last() {
                    chart.draw_series([Cross::new((p.x, p.y), 6, colour.stroke_width(2))])?;
                }
            }
        }
    }
    for ((x, y), r, label) in marks {
        let ring: Vec<(f64, f64)> =
            (0..=64).map(|k| f64::from(k) / 64.0 * std::f64::consts::TAU).map(|a| (x + r * a.cos(), y + r * a.sin())).collect();
        chart.draw_series(LineSeries::new(ring, BLACK.stroke_width(1)))?;
        chart.draw_series([Text::new(label.clone(), (*x + r, *y + r), ("sans-serif", 14))])?;
    }
    chart.draw_series([Circle::new((f64::from(BALL_START[0]), 0.0), 4, BLACK.filled())])?;
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).label_font(("sans-serif", 14)).draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dribble_policy::ActorSpec;
    use tch::{nn, Device};

    fn actor(vs: &nn::VarStore) -> Actor {
        let spec = ActorSpec { obs_dim: DRIBBLE.obs as i64, act_dim: DRIBBLE.act as i64, hidden: vec![8], init_log_std: -1.0 };
        Actor::new(vs.root() / "actor", &spec)
    }

    #[test]
    fn a_trial_starts_behind_the_ball_follows_its_operator_and_ends_when_told() {
        let vs = nn::VarStore::new(Device::Cpu);
        let actor = actor(&vs);
        let robot = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml");
        let task = DribbleConfig::default();
        let bench = Bench {
            robot: &robot,
            step: PolicyStep::of(&dribble_task::config::EnvConfig::default()),
            task: &task,
            randomization: None,
            actor: &actor,
            seed: 3,
            script: None,
        };
        let mut first = Vec::new();
        // Trial 0 ends after 0.2 s (10 steps); trial 1 runs its 0.5 s with a turning command.
        let recs = bench
            .run(2, 0.5, |i, t, env| {
                if t == 0.0 {
                    first.push((env.state(i).base_position, env.state(i).ball_position));
                }
                match i {
                    0 if t >= 0.2 - 1e-9 => None,
                    0 => Some([0.25, 0.0]),
                    _ => Some(if t < 0.25 { [1.0, 0.0] } else { [0.0, 1.0] }),
                }
            })
            .expect("trials");
        for (base, ball) in &first {
            assert!(base[0].abs() < 0.05 && base[1].abs() < 0.05, "robot at the origin: {base:?}");
            assert!((ball[0] - base[0] - BALL_START[0]).abs() < 0.01 && (ball[1] - base[1]).abs() < 0.01, "ball 0.5 m ahead: {ball:?}");
        }
        assert_eq!(recs[0].ball.len(), 10);
        assert!(recs[0].command.iter().all(|c| *c == [0.25, 0.0]));
        assert_eq!(recs[1].ball.len(), 25);
        assert_eq!(recs[1].command[0], [1.0, 0.0]);
        assert_eq!(recs[1].command[24], [0.0, 1.0]);
        assert!((recs[1].ball[24].t - 0.5).abs() < 1e-9, "t is the time after the step");
    }
}
