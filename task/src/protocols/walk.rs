//! The walking stage's walk test (`configs/t1-walk.toml`: base-velocity tracking in eight
//! directions) and the scripted dribbler that drives a walking policy through the dribbling
//! protocols ([`WalkerScript`]).

use std::fmt::Write as _;

use super::Recording;
use crate::evaluation::angle_diff;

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
/// reward term (`dribble::terms::script_velocity`) pays a policy for walking at this command: the script as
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluation::TrackPoint;
    use crate::protocols::DT;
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
}
