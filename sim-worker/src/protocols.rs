//! The paper's evaluations in simulation (§IV-A, §IV-B) on a `dribble` policy, in rapier: the
//! turn test, dribble to a target, obstacle avoidance, and DexDribbler's ball-velocity tracking
//! error (ATE) on straight commands; and, for the walking stage (`configs/t1-walk.toml`), the
//! walk test of base-velocity tracking in eight directions and a scripted dribbler that drives
//! a walker through the others ([`WalkerScript`]). `dribble-eval --protocol …` runs them; the
//! arithmetic (line fits, outcome rules) is `dribble_core::evaluation`, tested on constructed
//! tracks.
//!
//! Every trial is one env of a [`Dribble`] built for the protocol: flat ground, the robot at the
//! origin facing +x, the ball 0.5 m ahead, no command resampling (a scripted operator sets the
//! command every step — the paper's human with a joystick), the ball-lost rule off (the field
//! rule applies instead), the policy's mean action. A trial ends when its protocol says so or
//! when the robot falls.

use std::fmt::Write as _;

use anyhow::Result;
use dribble_core::dribble::{dir_to_heading, yaw_roll_pitch, DribbleConfig};
use dribble_core::evaluation::{
    angle_diff, first_inside, target_outcome, turn_result, velocity_tracking_error, TargetOutcome, TrackPoint, TurnResult,
};
use dribble_core::randomization::Randomization;
use dribble_core::task::DRIBBLE;
use dribble_policy::Actor;

use crate::dribble::{Dribble, N_METRICS};
use crate::env::StepBuffers;
use crate::t1::SceneState;
use crate::t1_stand::PolicyStep;
use crate::worker::step_mean_action;
use dribble_core::rng::SplitMix;

/// The ball's start, m ahead of the robot.
pub const BALL_START: [f32; 2] = [0.5, 0.0];
/// Policy period, s.
const DT: f64 = 0.02;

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

/// One trial's recording, a sample per policy step while it ran.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The ball (xy, m; t in s from the start).
    pub ball: Vec<TrackPoint>,
    /// The robot's base (xy, m).
    pub robot: Vec<[f64; 2]>,
    /// The robot's base yaw, rad (world frame, wrapped).
    pub robot_yaw: Vec<f64>,
    /// The command, m/s.
    pub command: Vec<[f64; 2]>,
    /// The ball's velocity, m/s.
    pub ball_velocity: Vec<[f64; 2]>,
    /// The robot fell (the trial ended there).
    pub fell: bool,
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

/// A command of `speed` toward `to` from `from`.
fn toward(from: [f32; 2], to: [f32; 2], speed: f32) -> [f32; 2] {
    let d = [to[0] - from[0], to[1] - from[1]];
    let n = d[0].hypot(d[1]).max(1e-6);
    [speed * d[0] / n, speed * d[1] / n]
}

pub(crate) fn xy(p: [f32; 3]) -> [f32; 2] {
    [p[0], p[1]]
}

// ---------------------------------------------------------------------------------------------
// Turn test (§IV-A)

/// The turn test's trigger circle: its centre 1.5 m past the ball's start, and its radius, m.
pub const TURN_CENTRE: (f64, f64) = (BALL_START[0] as f64 + 1.5, 0.0);
/// See [`TURN_CENTRE`].
pub const TURN_RADIUS: f64 = 0.4;

/// The turn cases: (name, signed angle in degrees, left positive).
pub const TURNS: [(&str, f64); 4] = [("left 45°", 45.0), ("left 90°", 90.0), ("right 45°", -45.0), ("right 90°", -90.0)];

/// The paper-style window: the turn test's roll-out ends this long after the turn, s.
pub const TURN_HOLD_S: f64 = 4.0;

/// The turn test's scripted operator for one roll-out: `base` until the ball first enters the
/// trigger circle, then `base` turned by `angle_deg` (left positive) for `hold_s`, then `None`
/// (the roll-out is over).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnOperator {
    /// The command before the turn, m/s.
    pub base: [f32; 2],
    /// The turn, degrees, left positive.
    pub angle_deg: f64,
    /// How long the turned command is held, s.
    pub hold_s: f64,
    /// When the ball entered the circle, s (`None` until it does).
    pub turned_at: Option<f64>,
}

impl TurnOperator {
    /// An operator that has not turned yet.
    #[must_use]
    pub fn new(base: [f32; 2], angle_deg: f64, hold_s: f64) -> Self {
        Self { base, angle_deg, hold_s, turned_at: None }
    }

    /// The command at `t` with the ball at `ball` (m).
    pub fn command(&mut self, t: f64, ball: [f64; 2]) -> Option<[f32; 2]> {
        if self.turned_at.is_none() && (ball[0] - TURN_CENTRE.0).hypot(ball[1] - TURN_CENTRE.1) < TURN_RADIUS {
            self.turned_at = Some(t);
        }
        match self.turned_at {
            None => Some(self.base),
            Some(t0) if t - t0 > self.hold_s => None,
            // Turned by the angle: into the heading frame of −angle.
            Some(_) => Some(dir_to_heading(-self.angle_deg.to_radians() as f32, [self.base[0], self.base[1], 0.0])),
        }
    }
}

/// One turn-test roll-out.
#[derive(Debug, Clone)]
pub struct TurnTrial {
    /// Index into [`TURNS`].
    pub case: usize,
    /// The commanded speed (1 m/s with the perturbation), m/s.
    pub speed: f64,
    /// The result over the paper-style window ([`TURN_HOLD_S`]; `None`: the ball never reached
    /// the turn circle, or too short a track after).
    pub result: Option<TurnResult>,
    /// With a longer hold: the line after the turn fitted over its second half instead.
    pub long_result: Option<TurnResult>,
    /// The robot fell.
    pub fell: bool,
    /// The wait at zero command before the roll-out's first command, s ([`start_waits`]).
    pub start_wait_s: f64,
    /// The recording.
    pub recording: Recording,
}

/// A turn-test recording's results: the paper-style window (the track up to [`TURN_HOLD_S`]
/// after the ball entered the circle, the second line from `settle_s` on) and, for a track
/// held `hold_s` > [`TURN_HOLD_S`], the second line fitted from `hold_s / 2` after the turn on.
#[must_use]
pub fn turn_results(
    track: &[TrackPoint],
    settle_s: f64,
    hold_s: f64,
    commanded_deg: f64,
    speed: f64,
) -> (Option<TurnResult>, Option<TurnResult>) {
    let Some(k) = first_inside(track, TURN_CENTRE, TURN_RADIUS) else {
        return (None, None);
    };
    let t_turn = track[k].t;
    let window: Vec<TrackPoint> = track.iter().copied().take_while(|p| p.t <= t_turn + TURN_HOLD_S + 1e-9).collect();
    let paper = turn_result(&window, k, settle_s, commanded_deg, speed);
    let long = (hold_s > TURN_HOLD_S + 1e-9).then(|| turn_result(track, k, hold_s / 2.0, commanded_deg, speed)).flatten();
    (paper, long)
}

/// The part of a roll-out's ball track the turn test judges: from its first command on. The
/// start wait's zero command (`start_wait_s`, [`start_waits`]) is the protocol's device for
/// spreading the gait phase, not part of the trajectory — counted, the ball resting through it
/// lowered the mean speed against the 1 m/s command by the wait's share of the track (the paper
/// averages the ball's speed over each trajectory of the command).
#[must_use]
pub fn commanded_track(track: &[TrackPoint], start_wait_s: f64) -> Vec<TrackPoint> {
    track.iter().copied().filter(|p| p.t >= start_wait_s).collect()
}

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

/// Each of `n` roll-outs' wait before its first command, s: uniform in [0, `max_s`) from its own
/// stream of `seed` (the other draws of the trials unchanged), or all 0 for `max_s` 0.
#[must_use]
pub fn start_waits(seed: u64, n: usize, max_s: f64) -> Vec<f64> {
    if max_s <= 0.0 {
        return vec![0.0; n];
    }
    let mut rng = SplitMix::new(seed ^ 0x7761_6974);
    (0..n).map(|_| f64::from(rng.uniform(0.0, 1.0)) * max_s).collect()
}

/// The ball's heading against time since the turn, per roll-out that turned: the direction of
/// its displacement over ±0.25 s around each sample, relative to its heading before the turn
/// (the line fit), degrees, left positive, unwrapped; rows (t since the turn, s; angle).
#[must_use]
pub fn heading_since_turn(track: &[TrackPoint]) -> Vec<(f64, f64)> {
    ball_heading_rows(track).map_or_else(Vec::new, |(_, rows)| rows.into_iter().map(|(_, t, a)| (t, a)).collect())
}

/// One row of [`headings_since_turn`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingRow {
    /// Seconds since the turn.
    pub t: f64,
    /// The ball's heading change ([`heading_since_turn`]), degrees, left positive.
    pub ball_deg: f64,
    /// The robot's base yaw against the same reference, degrees, unwrapped (NaN where the
    /// recording has no yaw).
    pub robot_deg: f64,
    /// The robot–ball distance (xy, base to ball centre), m (NaN where the recording has no
    /// robot position).
    pub ball_distance_m: f64,
}

/// [`heading_since_turn`]'s rows with the robot beside them: its base yaw against the same
/// reference (the ball's direction before the turn) at the same samples and its distance to
/// the ball. The yaw tells a body that turns slowly from a ball that lags a body that turned;
/// the distance, a ball kept at the feet from one kicked ahead and chased.
#[must_use]
pub fn headings_since_turn(rec: &Recording) -> Vec<HeadingRow> {
    let Some((before, rows)) = ball_heading_rows(&rec.ball) else {
        return Vec::new();
    };
    let mut last = 0.0;
    rows.into_iter()
        .map(|(j, t, a)| {
            let yaw = rec.robot_yaw.get(j).copied().unwrap_or(f64::NAN);
            HeadingRow {
                t,
                ball_deg: a,
                robot_deg: unwrap_deg(&mut last, dribble_core::evaluation::angle_diff(yaw, before).to_degrees()),
                ball_distance_m: rec.robot.get(j).map_or(f64::NAN, |r| (rec.ball[j].x - r[0]).hypot(rec.ball[j].y - r[1])),
            }
        })
        .collect()
}

/// The ball's direction before the turn (rad) and [`heading_since_turn`]'s rows with their
/// sample index: (index, t since the turn, heading change).
type HeadingRows = (f64, Vec<(usize, f64, f64)>);

/// See [`HeadingRows`].
fn ball_heading_rows(track: &[TrackPoint]) -> Option<HeadingRows> {
    let k = first_inside(track, TURN_CENTRE, TURN_RADIUS)?;
    let before = dribble_core::evaluation::fit_direction(&track[..k])?;
    let half = (0.25 / DT).round() as usize;
    let mut out = Vec::new();
    let mut last = 0.0;
    for j in k.saturating_sub(half * 4).max(half)..track.len().saturating_sub(half) {
        let (a, b) = (track[j - half], track[j + half]);
        if (b.x - a.x).hypot(b.y - a.y) < 0.02 {
            continue;
        }
        let rel = dribble_core::evaluation::angle_diff((b.y - a.y).atan2(b.x - a.x), before).to_degrees();
        out.push((j, track[j].t - track[k].t, unwrap_deg(&mut last, rel)));
    }
    Some((before, out))
}

/// `deg` unwrapped: the turn of the circle nearest the `last` value, which it then becomes (a
/// NaN passes through and leaves `last` as it was).
fn unwrap_deg(last: &mut f64, deg: f64) -> f64 {
    if !deg.is_finite() {
        return deg;
    }
    *last = deg + 360.0 * ((*last - deg) / 360.0).round();
    *last
}

/// The turn test's table (the paper's: per case the mean direction change and its relative
/// error against the commanded turn, the mean ball speed and its relative error against the
/// mean commanded speed; over the roll-outs that reached the turn) and the per-roll-out CSV
/// (each roll-out's own errors). With a longer hold, a second table of the long window.
#[must_use]
pub fn turn_report(trials: &[TurnTrial]) -> (String, String) {
    let mut md = turn_table(trials, |t| t.result);
    if trials.iter().any(|t| t.long_result.is_some()) {
        md.push_str("\nThe long window (the turned command held longer, the second line fitted over the second half of the hold):\n\n");
        md.push_str(&turn_table(trials, |t| t.long_result));
    }
    let mut csv = String::from(
        "rollout,turn,commanded_speed_m_s,completed,change_deg,direction_rel_error,mean_speed_m_s,speed_rel_error,fell,long_change_deg,long_direction_rel_error,start_wait_s\n",
    );
    for (i, t) in trials.iter().enumerate() {
        let r = t.result;
        let f = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.4}"));
        let _ = writeln!(
            csv,
            "{i},{},{:.3},{},{},{},{},{},{},{},{},{:.2}",
            TURNS[t.case].0,
            t.speed,
            u8::from(r.is_some()),
            f(r.map(|r| r.change_deg)),
            f(r.map(|r| r.direction_rel_error)),
            f(r.map(|r| r.mean_speed)),
            f(r.map(|r| r.speed_rel_error)),
            u8::from(t.fell),
            f(t.long_result.map(|r| r.change_deg)),
            f(t.long_result.map(|r| r.direction_rel_error)),
            t.start_wait_s,
        );
    }
    (md, csv)
}

/// One turn table over the results `pick` chooses.
fn turn_table(trials: &[TurnTrial], pick: impl Fn(&TurnTrial) -> Option<TurnResult>) -> String {
    let mut md = String::from(
        "| turn | completed | mean direction change | direction rel. error | mean ball speed | speed rel. error | falls |\n|---|---|---|---|---|---|---|\n",
    );
    let mean = |v: &[f64]| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    for (c, (name, commanded)) in TURNS.iter().enumerate() {
        let of: Vec<&TurnTrial> = trials.iter().filter(|t| t.case == c).collect();
        let done: Vec<(&TurnTrial, TurnResult)> = of.iter().filter_map(|t| pick(t).map(|r| (*t, r))).collect();
        // As the paper's table: the errors of the means (43.58° for 45° is 3.16 %).
        let change = mean(&done.iter().map(|(_, r)| r.change_deg).collect::<Vec<_>>());
        let dir = (change - commanded).abs() / commanded.abs();
        let speed = mean(&done.iter().map(|(_, r)| r.mean_speed).collect::<Vec<_>>());
        let asked = mean(&done.iter().map(|(t, _)| t.speed).collect::<Vec<_>>());
        let serr = (speed - asked).abs() / asked;
        let _ = writeln!(
            md,
            "| {name} | {} of {} | {change:.2}° | {:.2} % | {speed:.3} m/s | {:.1} % | {} |",
            done.len(),
            of.len(),
            100.0 * dir,
            100.0 * serr,
            of.iter().filter(|t| t.fell).count()
        );
    }
    md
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

/// The three targets (m, the robot starts at the origin facing +x, the ball 0.5 m ahead): ahead,
/// ahead-left, ahead-right, each about 4 m from the ball.
pub const TARGETS: [[f32; 2]; 3] = [[4.5, 0.0], [3.5, 2.5], [3.5, -2.5]];
/// The field, ± this around the origin, m.
pub const FIELD_HALF: (f64, f64) = (7.0, 5.0);
/// True when (x, y) is outside the field.
fn off_field(x: f64, y: f64) -> bool {
    x.abs() > FIELD_HALF.0 || y.abs() > FIELD_HALF.1
}

/// Success radius, m (the paper's 1 m).
pub const SUCCESS_M: f64 = 1.0;
/// The approach circle of the failure rule, m (the paper's 3 m).
pub const APPROACH_M: f64 = 3.0;

/// How the operator treats its goal point: stop the ball near it (a target), or keep it rolling
/// through it (the obstacle task's waypoint beside the post).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Goal {
    Stop,
    Through,
}

/// The scripted operator of the target tasks: every 0.2 s a command from the ball toward the
/// goal point, 0.3 to 0.8 m/s (0.4 m/s per metre of distance); zero within 0.6 m of a goal to
/// stop at, at least 0.3 m/s toward a waypoint to pass through (a ball stopped short of the
/// waypoint beside the post stands before the post: `docs/RESULTS.md`, round 14).
fn steer(ball: [f32; 2], goal: [f32; 2], kind: Goal, held: &mut [f32; 2], t: f64) -> [f32; 2] {
    if ((t / 0.2).round() * 0.2 - t).abs() < 1e-6 {
        let d = (goal[0] - ball[0]).hypot(goal[1] - ball[1]);
        *held = if kind == Goal::Stop && d < 0.6 { [0.0, 0.0] } else { toward(ball, goal, (0.4 * d).clamp(0.3, 0.8)) };
    }
    *held
}

/// How a target or obstacle trial ended.
#[derive(Debug, Clone)]
pub struct TargetTrial {
    /// Index into [`TARGETS`] (obstacle trials: 0).
    pub target: usize,
    /// The outcome by the paper's rules (a fall, a collision: `None`).
    pub outcome: Option<TargetOutcome>,
    /// The robot fell.
    pub fell: bool,
    /// The robot or the ball touched the obstacle.
    pub collided: bool,
    /// The recording.
    pub recording: Recording,
}

impl TargetTrial {
    /// Success and its time.
    #[must_use]
    pub fn success_time(&self) -> Option<f64> {
        match self.outcome {
            Some(TargetOutcome::Success { time_s }) => Some(time_s),
            _ => None,
        }
    }
}

/// Dribble to each target, `per_target` trials each (the paper: 15): a trial ends 2 s after
/// the ball first gets within 1 m of the target, at the time limit (40 s), or in a fall, and
/// is judged by `dribble_core::evaluation::target_outcome` (the ball's final distance under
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

/// A dribble-to-target trial judged by the paper's rules ([`target_outcome`]; a fall: no
/// outcome): the ball's track toward [`TARGETS`]`[target]`.
#[must_use]
pub fn judge_target(rec: Recording, target: usize) -> TargetTrial {
    let goal = TARGETS[target];
    let g = (f64::from(goal[0]), f64::from(goal[1]));
    let outcome = (!rec.fell).then(|| target_outcome(&rec.ball, g, SUCCESS_M, APPROACH_M, FIELD_HALF));
    TargetTrial { target, outcome, fell: rec.fell, collided: false, recording: rec }
}

/// The obstacle task's target and obstacle (a post of radius 0.25 m halfway), m.
pub const OBSTACLE_TARGET: [f32; 2] = [5.0, 0.0];
/// See [`OBSTACLE_TARGET`].
pub const OBSTACLE: ([f32; 2], f32) = ([2.75, 0.0], 0.25);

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

/// An obstacle trial judged: `reached`, when the ball first got within 1 m of the target (s;
/// `None`: take it from the track); success when it did with no collision, no fall and the ball
/// inside the field throughout.
#[must_use]
pub fn judge_obstacle(rec: Recording, collided: bool, reached: Option<f64>) -> TargetTrial {
    let goal = (f64::from(OBSTACLE_TARGET[0]), f64::from(OBSTACLE_TARGET[1]));
    let reached = reached.or_else(|| {
        let t0 = rec.ball.first().map_or(0.0, |p| p.t);
        first_inside(&rec.ball, goal, SUCCESS_M).map(|k| rec.ball[k].t - t0)
    });
    let out = rec.ball.iter().any(|p| off_field(p.x, p.y));
    let outcome = match (rec.fell || collided, reached, out) {
        (false, Some(t), false) => Some(TargetOutcome::Success { time_s: t }),
        (false, _, true) => Some(TargetOutcome::LeftField),
        (false, None, false) => Some(TargetOutcome::TimedOut),
        _ => None,
    };
    TargetTrial { target: 0, outcome, fell: rec.fell, collided, recording: rec }
}

/// Success rate and mean time of successes, by group (`names`: one per target).
#[must_use]
pub fn target_report(trials: &[TargetTrial], names: &[String]) -> String {
    let mut md = String::from("| task | success | success rate | mean time | falls | collisions | missed and left | left field | timed out |\n|---|---|---|---|---|---|---|---|---|\n");
    let mut row = |name: &str, of: Vec<&TargetTrial>| {
        let times: Vec<f64> = of.iter().filter_map(|t| t.success_time()).collect();
        let count = |o: TargetOutcome| of.iter().filter(|t| t.outcome == Some(o)).count();
        let _ = writeln!(
            md,
            "| {name} | {} of {} | {:.1} % | {} | {} | {} | {} | {} | {} |",
            times.len(),
            of.len(),
            100.0 * times.len() as f64 / of.len().max(1) as f64,
            if times.is_empty() { "–".to_owned() } else { format!("{:.1} s", times.iter().sum::<f64>() / times.len() as f64) },
            of.iter().filter(|t| t.fell).count(),
            of.iter().filter(|t| t.collided).count(),
            count(TargetOutcome::MissedAndLeft),
            count(TargetOutcome::LeftField),
            count(TargetOutcome::TimedOut),
        );
    };
    for (k, name) in names.iter().enumerate() {
        row(name, trials.iter().filter(|t| t.target == k).collect());
    }
    if names.len() > 1 {
        row("all", trials.iter().collect());
    }
    md
}

// ---------------------------------------------------------------------------------------------
// Ball-velocity tracking error (DexDribbler's ATE)

/// The straight commands: +x at these speeds, m/s.
pub const ATE_SPEEDS: [f32; 2] = [0.5, 1.0];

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

/// Median [Q1, Q3] of the ATE per speed.
#[must_use]
pub fn ate_report(rows: &[(f32, Option<f64>, bool)]) -> String {
    let mut md = String::from("| command | trials | ATE median [Q1, Q3] | falls |\n|---|---|---|---|\n");
    for s in ATE_SPEEDS {
        let mut v: Vec<f64> = rows.iter().filter(|r| r.0 == s).filter_map(|r| r.1).collect();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v.get(((v.len() as f64 - 1.0) * p).round() as usize).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            md,
            "| +x at {s} m/s | {} | {:.2} [{:.2}, {:.2}] m/s | {} |",
            v.len(),
            q(0.5),
            q(0.25),
            q(0.75),
            rows.iter().filter(|r| r.0 == s && r.2).count()
        );
    }
    md
}

// ---------------------------------------------------------------------------------------------
// Base-velocity tracking (the walking stage, `configs/t1-walk.toml`)

/// The walk test's commands: base velocities this many degrees from the robot's start heading
/// (left positive) ...
pub const WALK_DIRECTIONS_DEG: [f64; 8] = [0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0];
/// ... at this speed, m/s, ...
pub const WALK_SPEED: f64 = 0.5;
/// ... held this long, s; the mean velocity is the base's displacement from [`WALK_SETTLE_S`]
/// on over the time it took.
pub const WALK_S: f64 = 8.0;
/// See [`WALK_S`].
pub const WALK_SETTLE_S: f64 = 2.0;
/// The ball lies this far ahead, m: in view, out of the way.
pub const WALK_BALL_M: f32 = 10.0;

/// One walk-test trial.
#[derive(Debug, Clone)]
pub struct WalkTrial {
    /// Index into [`WALK_DIRECTIONS_DEG`].
    pub case: usize,
    /// The base's mean velocity (xy, world = start heading frame) from [`WALK_SETTLE_S`] to the
    /// trial's end, m/s; `None` when the trial ended (a fall) less than 2 s after the settle time.
    pub velocity: Option<[f64; 2]>,
    /// The base's yaw at the end minus at the start, degrees (left positive).
    pub heading_change_deg: f64,
    /// The robot fell.
    pub fell: bool,
    /// The recording.
    pub recording: Recording,
}

/// Case `case`'s command, m/s (world frame; the robot starts facing +x).
#[must_use]
pub fn walk_command(case: usize) -> [f32; 2] {
    let a = WALK_DIRECTIONS_DEG[case].to_radians();
    [(WALK_SPEED * a.cos()) as f32, (WALK_SPEED * a.sin()) as f32]
}

/// A walk-test recording's mean velocity and heading change ([`WalkTrial`]).
#[must_use]
pub fn judge_walk(rec: Recording, case: usize) -> WalkTrial {
    // Sample k is at the ball track's time (the end of policy step k).
    let times: Vec<f64> = rec.ball.iter().map(|p| p.t).collect();
    let velocity = times.iter().position(|t| *t >= WALK_SETTLE_S - 1e-9).and_then(|k0| {
        let k1 = times.len() - 1;
        let span = times[k1] - times[k0];
        (span >= 2.0 - 1e-9).then(|| [(rec.robot[k1][0] - rec.robot[k0][0]) / span, (rec.robot[k1][1] - rec.robot[k0][1]) / span])
    });
    let heading_change_deg = match (rec.robot_yaw.first(), rec.robot_yaw.last()) {
        (Some(a), Some(b)) => angle_diff(*b, *a).to_degrees(),
        _ => 0.0,
    };
    WalkTrial { case, velocity, heading_change_deg, fell: rec.fell, recording: rec }
}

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

/// Per direction: the mean velocity along the command and across it (left of it positive), the
/// mean ‖v̄ − v_cmd‖ / ‖v_cmd‖, the mean |heading change|, falls; and the mean error over all.
#[must_use]
pub fn walk_report(trials: &[WalkTrial]) -> String {
    let mut md = String::from(
        "| command | trials | along (m/s) | across (m/s) | error ‖v̄ − v_cmd‖ / ‖v_cmd‖ | heading change | falls |\n|---|---|---|---|---|---|---|\n",
    );
    let mut all = Vec::new();
    for (case, deg) in WALK_DIRECTIONS_DEG.iter().enumerate() {
        let of: Vec<&WalkTrial> = trials.iter().filter(|t| t.case == case).collect();
        let c = walk_command(case).map(f64::from);
        let u = [c[0] / WALK_SPEED, c[1] / WALK_SPEED];
        let rows: Vec<(f64, f64, f64)> = of
            .iter()
            .filter_map(|t| t.velocity)
            .map(|v| (v[0] * u[0] + v[1] * u[1], u[0] * v[1] - u[1] * v[0], (v[0] - c[0]).hypot(v[1] - c[1]) / WALK_SPEED))
            .collect();
        all.extend(rows.iter().map(|r| r.2));
        let mean = |f: fn(&(f64, f64, f64)) -> f64| rows.iter().map(f).sum::<f64>() / rows.len() as f64;
        let turn = of.iter().map(|t| t.heading_change_deg.abs()).sum::<f64>() / of.len().max(1) as f64;
        let name = if *deg == 0.0 {
            "forward".to_string()
        } else if deg.abs() == 180.0 {
            "backward".to_string()
        } else if *deg > 0.0 {
            format!("left {deg}°")
        } else {
            format!("right {}°", -deg)
        };
        let _ = writeln!(
            md,
            "| {name} at {WALK_SPEED} m/s | {} | {:+.2} | {:+.2} | {:.0} % | {turn:.0}° | {} |",
            rows.len(),
            mean(|r| r.0),
            mean(|r| r.1),
            100.0 * mean(|r| r.2),
            of.iter().filter(|t| t.fell).count()
        );
    }
    let _ = writeln!(
        md,
        "| all | {} | | | {:.0} % | | {} |",
        all.len(),
        100.0 * all.iter().sum::<f64>() / all.len() as f64,
        trials.iter().filter(|t| t.fell).count()
    );
    md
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

/// A scripted dribbler on a walking policy (`configs/t1-walk.toml`): the paper's "direct
/// tele-operation" baseline (§IV-B: a walking policy under base-velocity commands, an operator
/// who aligns the robot with the ball), with a script for the operator. It turns the
/// operator's ball-velocity command c into the base velocity the walker tracks. The push
/// direction d̂ is ĉ turned further by `servo` × the angle from the ball's velocity to ĉ (at
/// most ±`servo_max_deg`; ĉ itself while the ball rolls slower than 0.1 m/s), so that a ball
/// rolling off the command is pushed back across it. Toward the push point p = ball −
/// `behind_m`·d̂ at `gain`·(p − base), plus ‖c‖·d̂ as the robot nears p (weight
/// exp(−(‖p − base‖ / 0.25 m)²)), so that at p it walks through the ball; on the ball's wrong
/// side (not behind it along d̂, and within `behind_m` + 0.25 m) it is pushed away from the
/// ball across d̂, round it rather than through it. A zero command stands. At most `max_speed`.
/// It reads the ball's true position and velocity, not the camera's. The `script_velocity`
/// reward term (`dribble::raw_terms`) pays a policy for walking at this command: the script as
/// a teacher.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkerScript {
    /// How far behind the ball the base stands to push it, m.
    pub behind_m: f32,
    /// Gain toward the push point, 1/s.
    pub gain: f32,
    /// The largest base velocity commanded, m/s.
    pub max_speed: f32,
    /// The push direction's turn per radian of the ball's direction error.
    pub servo: f32,
    /// ... at most this far, degrees.
    pub servo_max_deg: f32,
}

impl Default for WalkerScript {
    fn default() -> Self {
        Self { behind_m: 0.3, gain: 1.5, max_speed: 0.6, servo: 0.5, servo_max_deg: 30.0 }
    }
}

impl WalkerScript {
    /// The base velocity for the base at `base` and the ball at `ball` rolling at `ball_velocity`
    /// (xy, m, m/s) under the ball command `command` (m/s).
    #[must_use]
    pub fn base_command(&self, base: [f32; 2], ball: [f32; 2], ball_velocity: [f32; 2], command: [f32; 2]) -> [f32; 2] {
        let speed = command[0].hypot(command[1]);
        if speed < 1e-3 {
            return [0.0, 0.0];
        }
        let c = if ball_velocity[0].hypot(ball_velocity[1]) > 0.1 {
            // The angle from the ball's velocity to the command, left positive.
            let err = (ball_velocity[0] * command[1] - ball_velocity[1] * command[0])
                .atan2(ball_velocity[0] * command[0] + ball_velocity[1] * command[1]);
            let m = self.servo_max_deg.to_radians();
            let (sn, cs) = (self.servo * err).clamp(-m, m).sin_cos();
            [(cs * command[0] - sn * command[1]) / speed, (sn * command[0] + cs * command[1]) / speed]
        } else {
            [command[0] / speed, command[1] / speed]
        };
        let p = [ball[0] - self.behind_m * c[0], ball[1] - self.behind_m * c[1]];
        let e = [p[0] - base[0], p[1] - base[1]];
        let near = (-(e[0].hypot(e[1]) / 0.25).powi(2)).exp();
        let mut v = [self.gain * e[0] + speed * near * c[0], self.gain * e[1] + speed * near * c[1]];
        let rb = [base[0] - ball[0], base[1] - ball[1]];
        let behind = -(rb[0] * c[0] + rb[1] * c[1]);
        let reach = self.behind_m + 0.25;
        let d = rb[0].hypot(rb[1]);
        if behind < 0.5 * self.behind_m && d < reach {
            // Away from the ball across the command; straight ahead of it, to the left.
            let along = rb[0] * c[0] + rb[1] * c[1];
            let mut n = [rb[0] - along * c[0], rb[1] - along * c[1]];
            let m = n[0].hypot(n[1]);
            n = if m > 1e-3 { [n[0] / m, n[1] / m] } else { [-c[1], c[0]] };
            let push = 2.0 * self.gain * (reach - d);
            v = [v[0] + push * n[0], v[1] + push * n[1]];
        }
        let s = v[0].hypot(v[1]);
        if s > self.max_speed {
            v = [v[0] * self.max_speed / s, v[1] * self.max_speed / s];
        }
        v
    }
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
            step: PolicyStep::of(&dribble_core::config::EnvConfig::default()),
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

    #[test]
    fn the_walk_test_takes_the_mean_velocity_after_the_settle_time_in_the_command_s_frame() {
        // A base that stands for the settle time, then walks at `v`, turning its yaw by `yaw_rate`;
        // `steps` policy steps recorded.
        let walked = |v: [f64; 2], yaw_rate: f64, steps: usize| {
            let mut r = Recording::default();
            for k in 0..steps {
                let t = (k + 1) as f64 * DT;
                let moving = (t - WALK_SETTLE_S).max(0.0);
                r.ball.push(TrackPoint { t, x: 10.0, y: 0.0 });
                r.robot.push([v[0] * moving, v[1] * moving]);
                r.robot_yaw.push(yaw_rate * t);
            }
            r
        };
        let steps = (WALK_S / DT).round() as usize;
        // Left 90° (case 2) walked at 0.4 m/s left and 0.1 m/s forward, yaw drifting −0.05 rad/s.
        let left = judge_walk(walked([0.1, 0.4], -0.05, steps), 2);
        let v = left.velocity.expect("a whole trial");
        assert!((v[0] - 0.1).abs() < 1e-9 && (v[1] - 0.4).abs() < 1e-9, "{v:?}");
        assert!((left.heading_change_deg - (-0.05 * (WALK_S - DT)).to_degrees()).abs() < 1e-9);
        // Backward (case 4) exactly on the command.
        let back = judge_walk(walked([-WALK_SPEED, 0.0], 0.0, steps), 4);
        // A fall 1 s after the settle time leaves too short a span for a velocity.
        let mut fall = walked([0.5, 0.0], 0.0, ((WALK_SETTLE_S + 1.0) / DT) as usize);
        fall.fell = true;
        let fall = judge_walk(fall, 0);
        assert!(fall.velocity.is_none() && fall.fell);
        let md = walk_report(&[left, back, fall]);
        // Left 90°: along +0.4 of 0.5 m/s, 0.1 m/s to the right of it; ‖(0.1, −0.1)‖ / 0.5 = 28 %.
        assert!(md.contains("| left 90° at 0.5 m/s | 1 | +0.40 | -0.10 | 28 % | 23° | 0 |"), "{md}");
        assert!(md.contains("| backward at 0.5 m/s | 1 | +0.50 | +0.00 | 0 % | 0° | 0 |"), "{md}");
        assert!(md.contains("| forward at 0.5 m/s | 0 |") && md.contains("| all | 2 | | | 14 % | | 1 |"), "{md}");
        let right = walk_command(6);
        assert!(right[0].abs() < 1e-6 && (right[1] + 0.5).abs() < 1e-6, "{right:?}");
    }

    #[test]
    fn the_walker_script_walks_to_the_push_point_round_the_ball_and_through_it_along_the_command() {
        let w = WalkerScript::default();
        let ball = [2.0, 1.0];
        // At the push point 0.3 m behind the ball: walk on at the command's speed, along it.
        let v = w.base_command([1.7, 1.0], ball, [0.0, 0.0], [0.5, 0.0]);
        assert!((v[0] - 0.5).abs() < 1e-6 && v[1].abs() < 1e-6, "{v:?}");
        // A zero command stands.
        assert_eq!(w.base_command([1.7, 1.0], ball, [0.0, 0.0], [0.0, 0.0]), [0.0, 0.0]);
        // Far behind on the line: toward the push point at the cap, the command's part ~0.
        let v = w.base_command([-3.0, 1.0], ball, [0.0, 0.0], [0.5, 0.0]);
        assert!((v[0] - w.max_speed).abs() < 1e-5 && v[1].abs() < 1e-6, "{v:?}");
        // The command turns left 90° with the robot behind the ball along the old one: the push
        // point is at the ball's right, (2, 0.7); the robot goes right and back, round the ball
        // (gain·(0.3, −0.3) and the push 2·gain·(0.55 − 0.3) straight back), not into it.
        let v = w.base_command([1.7, 1.0], ball, [0.0, 0.0], [0.0, 1.0]);
        let raw = [1.5 * 0.3 - 2.0 * 1.5 * 0.25, -1.5 * 0.3 + 1.0 * (-(0.3f32.hypot(0.3) / 0.25).powi(2)).exp()];
        let k = (w.max_speed / raw[0].hypot(raw[1])).min(1.0);
        assert!((v[0] - k * raw[0]).abs() < 1e-5 && (v[1] - k * raw[1]).abs() < 1e-5, "{v:?} against {raw:?}");
        assert!(v[0] < 0.0 && v[1] < 0.0);
        // Mirror: a right turn goes round the other side.
        let m = w.base_command([1.7, 1.0], ball, [0.0, 0.0], [0.0, -1.0]);
        assert!((m[0] - v[0]).abs() < 1e-6 && (m[1] + v[1]).abs() < 1e-6, "{m:?}");
        // Straight ahead of the ball along a reversed command (−x): pushed to the command's left
        // (−y) rather than through the ball, never faster than the cap.
        let v = w.base_command([1.9, 1.0], ball, [0.0, 0.0], [-0.5, 0.0]);
        assert!(v[1] < -0.4 && v[0].hypot(v[1]) <= w.max_speed + 1e-6, "{v:?}");
        // A ball rolling 20° right of a +x command is pushed from 10° further round (servo ½):
        // at the push point for that direction the robot walks along it, 10° left of +x.
        let d = 10f32.to_radians();
        let at = [ball[0] - 0.3 * d.cos(), ball[1] - 0.3 * d.sin()];
        let rolling = [0.5 * 20f32.to_radians().cos(), -0.5 * 20f32.to_radians().sin()];
        let v = w.base_command(at, ball, rolling, [0.5, 0.0]);
        assert!((v[0] - 0.5 * d.cos()).abs() < 1e-5 && (v[1] - 0.5 * d.sin()).abs() < 1e-5, "{v:?}");
        // ... at most 30° however far off it rolls; a ball slower than 0.1 m/s is not servoed.
        let far = w.base_command(at, ball, [-0.5, -0.1], [0.5, 0.0]);
        let slow = w.base_command([1.7, 1.0], ball, [0.0, -0.09], [0.5, 0.0]);
        assert!(far[1] > 0.0 && (slow[0] - 0.5).abs() < 1e-6 && slow[1].abs() < 1e-6, "{far:?} {slow:?}");
    }

    #[test]
    fn the_turn_table_gives_the_errors_of_the_means_as_the_paper_does() {
        let trial = |case: usize, change_deg: f64, mean_speed: f64| TurnTrial {
            case,
            speed: 1.0,
            result: Some(TurnResult { change_deg, direction_rel_error: 0.0, mean_speed, speed_rel_error: 0.0 }),
            long_result: None,
            fell: false,
            start_wait_s: 0.0,
            recording: Recording::default(),
        };
        // Left 45°: changes of 42.58° and 44.58° (mean 43.58°, the paper's 3.16 %), speeds 0.85
        // and 0.946 (mean 0.898, 10.2 %); one right-45° roll-out that never turned.
        let trials = [
            trial(0, 42.58, 0.85),
            trial(0, 44.58, 0.946),
            TurnTrial {
                case: 2,
                speed: 1.0,
                result: None,
                long_result: None,
                fell: true,
                start_wait_s: 0.0,
                recording: Recording::default(),
            },
        ];
        let (md, csv) = turn_report(&trials);
        assert!(md.contains("| left 45° | 2 of 2 | 43.58° | 3.16 % | 0.898 m/s | 10.2 % | 0 |"), "{md}");
        assert!(md.contains("| right 45° | 0 of 1 |") && md.contains("| 1 |"), "{md}");
        assert_eq!(csv.lines().count(), 4);
    }

    #[test]
    fn the_start_waits_spread_over_the_gait_cycle_or_are_all_zero() {
        assert_eq!(start_waits(7, 3, 0.0), vec![0.0; 3]);
        let w = start_waits(7, 400, 0.8);
        assert!(w.iter().all(|x| (0.0..0.8).contains(x)), "{w:?}");
        // Spread over the cycle: every tenth of it drawn, none much more than its share.
        let mut bins = [0usize; 10];
        for x in &w {
            bins[(x / 0.08) as usize] += 1;
        }
        assert!(bins.iter().all(|&b| (15..=70).contains(&b)), "{bins:?}");
        assert_eq!(w, start_waits(7, 400, 0.8), "the same seed, the same waits");
        assert_ne!(w, start_waits(8, 400, 0.8));
    }

    #[test]
    fn the_turn_operator_turns_once_when_the_ball_enters_the_circle_and_holds_for_its_window() {
        let close = |c: Option<[f32; 2]>, want: [f32; 2]| c.is_some_and(|c| (c[0] - want[0]).abs() < 1e-6 && (c[1] - want[1]).abs() < 1e-6);
        // The circle: 0.4 m around (2.0, 0).
        assert_eq!(TURN_CENTRE, (2.0, 0.0));
        let mut op = TurnOperator::new([1.0, 0.0], 90.0, TURN_HOLD_S);
        assert_eq!(op.command(0.0, [0.5, 0.0]), Some([1.0, 0.0]));
        assert_eq!(op.command(1.0, [1.59, 0.0]), Some([1.0, 0.0]), "0.41 m from the centre: not yet");
        assert!(close(op.command(1.1, [1.7, 0.1]), [0.0, 1.0]), "inside: turned left");
        assert_eq!(op.turned_at, Some(1.1));
        // Held where the ball goes (out of the circle and back), never triggered again.
        assert!(close(op.command(3.0, [5.0, 5.0]), [0.0, 1.0]) && close(op.command(3.1, [2.0, 0.0]), [0.0, 1.0]));
        assert_eq!(op.turned_at, Some(1.1));
        assert!(close(op.command(5.1, [5.0, 5.0]), [0.0, 1.0]), "4 s after the turn: the last command");
        assert_eq!(op.command(5.12, [5.0, 5.0]), None, "then the roll-out is over");
        // A right turn of a perturbed command: rotated by −45°, its speed kept.
        let mut op = TurnOperator::new([1.0, 0.1], -45.0, 10.0);
        let s = std::f32::consts::FRAC_1_SQRT_2;
        assert!(close(op.command(2.0, [2.3, 0.0]), [s * 1.1, s * (0.1 - 1.0)]), "{:?}", op.command(2.0, [2.3, 0.0]));
        assert!(op.command(11.9, [0.0, 0.0]).is_some() && op.command(12.1, [0.0, 0.0]).is_none(), "a 10 s hold");
    }

    /// A constructed ball track: +x at 1 m/s from the ball's start into the circle, then 0.5 s
    /// going −y (a touch during the settle time), then `mid_deg` until 4 s after the turn, then
    /// `late_deg` until `hold_s` after it.
    fn turning_track(mid_deg: f64, late_deg: f64, hold_s: f64) -> Vec<TrackPoint> {
        let (mut x, mut y, mut t) = (f64::from(BALL_START[0]), 0.0, 0.0);
        let mut track = vec![];
        let mut turned: Option<f64> = None;
        while turned.is_none_or(|t0| t <= t0 + hold_s + 1e-9) {
            t += DT;
            let since = turned.map(|t0| t - t0);
            let a: f64 = match since {
                None => 0.0,
                Some(s) if s <= 0.5 => -90.0,
                Some(s) if s <= TURN_HOLD_S => mid_deg,
                Some(_) => late_deg,
            };
            x += DT * a.to_radians().cos();
            y += DT * a.to_radians().sin();
            track.push(TrackPoint { t, x, y });
            if turned.is_none() && (x - TURN_CENTRE.0).hypot(y - TURN_CENTRE.1) < TURN_RADIUS {
                turned = Some(t);
            }
        }
        track
    }

    #[test]
    fn the_turn_results_split_at_circle_entry_fit_after_the_settle_time_and_the_long_window_late() {
        let track = turning_track(30.0, 45.0, 10.0);
        let (paper, long) = turn_results(&track, 1.0, 10.0, 45.0, 1.0);
        let (paper, long) = (paper.expect("the ball turned"), long.expect("a 10 s hold"));
        assert!((paper.change_deg - 30.0).abs() < 0.5, "the paper-style window sees 1–4 s: {paper:?}");
        assert!((paper.direction_rel_error - 15.0 / 45.0).abs() < 0.01, "{paper:?}");
        assert!((long.change_deg - 45.0).abs() < 0.5, "the long window sees 5–10 s: {long:?}");
        assert!((paper.mean_speed - 1.0).abs() < 0.02 && paper.speed_rel_error < 0.02, "{paper:?}");
        // A right turn: negative; no long window without a long hold.
        let track = turning_track(-40.0, -40.0, TURN_HOLD_S);
        let (paper, long) = turn_results(&track, 1.0, TURN_HOLD_S, -45.0, 1.0);
        assert!((paper.expect("turned").change_deg + 40.0).abs() < 0.5 && long.is_none());
        // A start wait's rest before the command is not judged: with it counted, the mean speed
        // fell by the wait's share of the track; trimmed, it is the trajectory's own.
        let rest = 0.8;
        let mut waited: Vec<TrackPoint> = (0..40).map(|k| TrackPoint { t: f64::from(k) * rest / 40.0, x: 0.0, y: 0.0 }).collect();
        waited.extend(turning_track(30.0, 45.0, 10.0).into_iter().map(|p| TrackPoint { t: p.t + rest, ..p }));
        let counted = turn_results(&waited, 1.0, 10.0, 45.0, 1.0).0.expect("turned");
        let judged = turn_results(&commanded_track(&waited, rest), 1.0, 10.0, 45.0, 1.0).0.expect("turned");
        assert!(counted.mean_speed < judged.mean_speed - 0.03 && (judged.mean_speed - 1.0).abs() < 0.02, "{counted:?} / {judged:?}");
        assert!((judged.change_deg - 30.0).abs() < 0.5, "{judged:?}");
        // A ball that never reaches the circle: nothing.
        let beside: Vec<TrackPoint> = (0..200).map(|k| TrackPoint { t: f64::from(k) * DT, x: 0.5, y: f64::from(k) * 0.01 }).collect();
        assert_eq!(turn_results(&beside, 1.0, 10.0, 90.0, 1.0), (None, None));
        // The heading against time: −90° in the touch, 30° after it, 45° late.
        let track = turning_track(30.0, 45.0, 10.0);
        let h = heading_since_turn(&track);
        let at = |s: f64| h.iter().min_by(|a, b| (a.0 - s).abs().total_cmp(&(b.0 - s).abs())).expect("samples").1;
        assert!(at(-0.5).abs() < 0.5 && (at(2.5) - 30.0).abs() < 0.5 && (at(7.0) - 45.0).abs() < 0.5, "{:?}", [at(-0.5), at(2.5), at(7.0)]);
        assert!(at(0.25) < -60.0, "the touch: {}", at(0.25));
        // The robot's heading beside it, against the ball's line before the turn: a body that
        // faces +x until the turn and then yaws left at 20°/s, wrapping past 180°.
        let k = first_inside(&track, TURN_CENTRE, TURN_RADIUS).expect("turned");
        let t0 = track[k].t;
        let robot_yaw: Vec<f64> =
            track.iter().map(|p| dribble_core::evaluation::angle_diff((20.0 * (p.t - t0).max(0.0)).to_radians(), 0.0)).collect();
        // The robot 0.4 m behind the ball along x at every sample.
        let robot = track.iter().map(|p| [p.x - 0.4, p.y]).collect();
        let rec = Recording { robot, robot_yaw, ball: track, ..Recording::default() };
        let rows = headings_since_turn(&rec);
        assert_eq!(rows.len(), h.len(), "the ball's rows, each with the robot beside it");
        assert!(rows.iter().all(|r| (r.ball_distance_m - 0.4).abs() < 1e-9), "the robot–ball distance: {:?}", rows.first());
        let robot_at = |s: f64| rows.iter().min_by(|a, b| (a.t - s).abs().total_cmp(&(b.t - s).abs())).expect("rows").robot_deg;
        assert!(robot_at(-0.5).abs() < 0.5 && (robot_at(2.0) - 40.0).abs() < 0.5, "{:?}", [robot_at(-0.5), robot_at(2.0)]);
        assert!((robot_at(9.5) - 190.0).abs() < 0.5, "unwrapped past 180°: {}", robot_at(9.5));
    }

    /// A recording of the ball along straight segments through `points` at 1 m/s.
    fn ball_through(points: &[(f64, f64)]) -> Recording {
        let mut rec = Recording::default();
        let mut t = 0.0;
        for w in points.windows(2) {
            let ((x0, y0), (x1, y1)) = (w[0], w[1]);
            let n = ((x1 - x0).hypot(y1 - y0) / DT).round().max(1.0) as usize;
            for k in 0..n {
                let s = k as f64 / n as f64;
                rec.ball.push(TrackPoint { t, x: x0 + s * (x1 - x0), y: y0 + s * (y1 - y0) });
                t += DT;
            }
        }
        rec
    }

    #[test]
    fn target_and_obstacle_trials_are_judged_by_the_papers_rules() {
        use dribble_core::evaluation::TargetOutcome::{LeftField, MissedAndLeft, Success, TimedOut};
        // Straight to (4.5, 0), stopping 0.3 m short: a success, first within 1 m after 3 m.
        let t = judge_target(ball_through(&[(0.5, 0.0), (4.2, 0.0)]), 0);
        assert!(matches!(t.outcome, Some(Success { time_s }) if (time_s - 3.0).abs() < 0.05), "{:?}", t.outcome);
        // Into the 3 m circle, 1.5 m beside the target and out again sideways: missed.
        assert_eq!(judge_target(ball_through(&[(0.5, 0.0), (4.5, 1.5), (4.5, 4.9)]), 0).outcome, Some(MissedAndLeft));
        // A fall: no outcome.
        let mut fell = ball_through(&[(0.5, 0.0), (4.2, 0.0)]);
        fell.fell = true;
        assert_eq!(judge_target(fell, 0).outcome, None);
        // Obstacle: past the post on the left and to (5, 0) — success, its time taken from the
        // track when the operator gave none; the same path touching the post — no outcome.
        let around = || ball_through(&[(0.5, 0.0), (2.75, 1.0), (4.5, 0.0)]);
        let ok = judge_obstacle(around(), false, None);
        assert!(matches!(ok.outcome, Some(Success { .. })) && !ok.collided, "{:?}", ok.outcome);
        let hit = judge_obstacle(around(), true, None);
        assert_eq!((hit.outcome, hit.collided), (None, true));
        // Off the field, or never near the target.
        assert_eq!(judge_obstacle(ball_through(&[(0.5, 0.0), (2.75, 4.0), (2.75, 6.0)]), false, None).outcome, Some(LeftField));
        assert_eq!(judge_obstacle(ball_through(&[(0.5, 0.0), (2.0, 2.0)]), false, None).outcome, Some(TimedOut));
    }

    #[test]
    fn the_target_operator_steers_the_ball_to_its_goal_stops_near_a_target_and_passes_a_waypoint() {
        let mut held = [0.0; 2];
        let c = steer([0.0, 0.0], [3.0, 4.0], Goal::Stop, &mut held, 0.0);
        assert!((c[0] - 0.48).abs() < 1e-6 && (c[1] - 0.64).abs() < 1e-6, "0.8 m/s toward the goal 5 m away: {c:?}");
        // Held between its 0.2 s updates.
        assert_eq!(steer([1.0, 0.0], [3.0, 4.0], Goal::Stop, &mut held, 0.1), c);
        let near = steer([1.0, 0.0], [1.5, 0.0], Goal::Stop, &mut held, 0.2);
        assert_eq!(near, [0.0, 0.0], "within 0.6 m: stop");
        let slow = steer([0.0, 0.0], [1.0, 0.0], Goal::Stop, &mut held, 0.4);
        assert!((slow[0] - 0.4).abs() < 1e-6, "0.4 m/s per metre: {slow:?}");
        // A waypoint is passed through: 0.3 m/s toward it however near.
        let through = steer([2.4, -0.7], [2.75, -1.0], Goal::Through, &mut held, 0.6);
        assert!((through[0].hypot(through[1]) - 0.3).abs() < 1e-6 && through[0] > 0.0 && through[1] < 0.0, "{through:?}");
    }
}
