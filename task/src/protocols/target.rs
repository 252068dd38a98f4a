//! Dribble to a target and obstacle avoidance (paper §IV-B), and DexDribbler's ball-velocity
//! tracking error on straight commands: the targets, the field, the post, the operator that
//! steers the ball to its goal, and the judging and tables of the trials.

use std::fmt::Write as _;

use super::{toward, Recording};
use crate::evaluation::{first_inside, target_outcome, TargetOutcome};

/// The three targets (m, the robot starts at the origin facing +x, the ball 0.5 m ahead): ahead,
/// ahead-left, ahead-right, each about 4 m from the ball.
pub const TARGETS: [[f32; 2]; 3] = [[4.5, 0.0], [3.5, 2.5], [3.5, -2.5]];

/// The field, ± this around the origin, m.
pub const FIELD_HALF: (f64, f64) = (7.0, 5.0);

/// True when (x, y) is outside the field.
pub fn off_field(x: f64, y: f64) -> bool {
    x.abs() > FIELD_HALF.0 || y.abs() > FIELD_HALF.1
}

/// Success radius, m (the paper's 1 m).
pub const SUCCESS_M: f64 = 1.0;

/// The approach circle of the failure rule, m (the paper's 3 m).
pub const APPROACH_M: f64 = 3.0;

/// How the operator treats its goal point: stop the ball near it (a target), or keep it rolling
/// through it (the obstacle task's waypoint beside the post).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Goal {
    Stop,
    Through,
}

/// The scripted operator of the target tasks: every 0.2 s a command from the ball toward the
/// goal point, 0.3 to 0.8 m/s (0.4 m/s per metre of distance); zero within 0.6 m of a goal to
/// stop at, at least 0.3 m/s toward a waypoint to pass through (a ball stopped short of the
/// waypoint beside the post stands before the post: `docs/RESULTS.md`, round 14).
pub fn steer(ball: [f32; 2], goal: [f32; 2], kind: Goal, held: &mut [f32; 2], t: f64) -> [f32; 2] {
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

/// The straight commands: +x at these speeds, m/s.
pub const ATE_SPEEDS: [f32; 2] = [0.5, 1.0];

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluation::TrackPoint;
    use crate::protocols::DT;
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
        use crate::evaluation::TargetOutcome::{LeftField, MissedAndLeft, Success, TimedOut};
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
