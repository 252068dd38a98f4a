//! The turn test (paper §IV-A): its trigger circle and cases, the scripted operator that turns
//! the command once the ball enters the circle, the start waits that spread the roll-outs over
//! the gait cycle, and the judging and tables of its roll-outs.

use std::fmt::Write as _;

use dribble_core::rng::SplitMix;

use super::{Recording, BALL_START, DT};
use crate::dribble::frames::dir_to_heading;
use crate::evaluation::{first_inside, turn_result, TrackPoint, TurnResult};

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
                robot_deg: unwrap_deg(&mut last, crate::evaluation::angle_diff(yaw, before).to_degrees()),
                ball_distance_m: rec.robot.get(j).map_or(f64::NAN, |r| (rec.ball[j].x - r[0]).hypot(rec.ball[j].y - r[1])),
            }
        })
        .collect()
}

/// The ball's direction before the turn (rad) and [`heading_since_turn`]'s rows with their
/// sample index: (index, t since the turn, heading change).
pub type HeadingRows = (f64, Vec<(usize, f64, f64)>);

/// See [`HeadingRows`].
pub fn ball_heading_rows(track: &[TrackPoint]) -> Option<HeadingRows> {
    let k = first_inside(track, TURN_CENTRE, TURN_RADIUS)?;
    let before = crate::evaluation::fit_direction(&track[..k])?;
    let half = (0.25 / DT).round() as usize;
    let mut out = Vec::new();
    let mut last = 0.0;
    for j in k.saturating_sub(half * 4).max(half)..track.len().saturating_sub(half) {
        let (a, b) = (track[j - half], track[j + half]);
        if (b.x - a.x).hypot(b.y - a.y) < 0.02 {
            continue;
        }
        let rel = crate::evaluation::angle_diff((b.y - a.y).atan2(b.x - a.x), before).to_degrees();
        out.push((j, track[j].t - track[k].t, unwrap_deg(&mut last, rel)));
    }
    Some((before, out))
}

/// `deg` unwrapped: the turn of the circle nearest the `last` value, which it then becomes (a
/// NaN passes through and leaves `last` as it was).
pub fn unwrap_deg(last: &mut f64, deg: f64) -> f64 {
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
pub fn turn_table(trials: &[TurnTrial], pick: impl Fn(&TurnTrial) -> Option<TurnResult>) -> String {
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

#[cfg(test)]
mod tests {
    use super::*;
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
            track.iter().map(|p| crate::evaluation::angle_diff((20.0 * (p.t - t0).max(0.0)).to_radians(), 0.0)).collect();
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
}
