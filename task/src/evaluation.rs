//! The paper's dribbling evaluations as arithmetic on ball tracks, independent of any simulator
//! (`../shared/reference/dribbling-peers.md` §1.8): the turn test's direction change and speed
//! errors, the dribble-to-target success rules, and DexDribbler's ball-velocity tracking error.
//! The evaluation command (the stage-2 issue) runs episodes and feeds their tracks here.

/// One sample of a ball track: time (s) and position (m, world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Seconds.
    pub t: f64,
    /// World x, m.
    pub x: f64,
    /// World y, m.
    pub y: f64,
}

/// The direction (rad, world frame) of the line that fits `points` best (total least squares:
/// the principal axis), pointing from the first point toward the last. `None` for fewer than two
/// points or points that do not move.
#[must_use]
pub fn fit_direction(points: &[TrackPoint]) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) = (points.iter().map(|p| p.x).sum::<f64>() / n, points.iter().map(|p| p.y).sum::<f64>() / n);
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for p in points {
        let (dx, dy) = (p.x - mx, p.y - my);
        sxx += dx * dx;
        syy += dy * dy;
        sxy += dx * dy;
    }
    if sxx + syy < 1e-12 {
        return None;
    }
    // The principal axis of the 2 × 2 scatter matrix.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (first, last) = (points[0], points[points.len() - 1]);
    let along = (last.x - first.x) * theta.cos() + (last.y - first.y) * theta.sin();
    Some(if along < 0.0 { theta + std::f64::consts::PI } else { theta })
}

/// `a − b` wrapped to (−π, π].
#[must_use]
pub fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    if d > std::f64::consts::PI {
        d - std::f64::consts::TAU
    } else {
        d
    }
}

/// The turn test's result for one roll-out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnResult {
    /// Direction change, degrees, positive to the left (counter-clockwise).
    pub change_deg: f64,
    /// |change − commanded| / |commanded|.
    pub direction_rel_error: f64,
    /// Mean ball speed over the whole track, m/s (path length over time).
    pub mean_speed: f64,
    /// |mean speed − commanded speed| / commanded speed.
    pub speed_rel_error: f64,
}

/// The turn test (paper §IV-A) on one track: a line fitted to the points before the turn (index
/// `turn` — the ball entering the turn circle), one to the points from `settle_s` after the turn
/// on; the angle between them against `commanded_deg` (signed, left positive); the mean speed
/// against `commanded_speed`. `None` when either segment has fewer than 3 points.
#[must_use]
pub fn turn_result(track: &[TrackPoint], turn: usize, settle_s: f64, commanded_deg: f64, commanded_speed: f64) -> Option<TurnResult> {
    let before = track.get(..turn)?;
    let t_turn = track.get(turn)?.t;
    let after: Vec<TrackPoint> = track[turn..].iter().copied().filter(|p| p.t >= t_turn + settle_s).collect();
    if before.len() < 3 || after.len() < 3 {
        return None;
    }
    let change_deg = angle_diff(fit_direction(&after)?, fit_direction(before)?).to_degrees();
    let path: f64 = track.windows(2).map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y)).sum();
    let duration = track[track.len() - 1].t - track[0].t;
    let mean_speed = if duration > 0.0 { path / duration } else { 0.0 };
    Some(TurnResult {
        change_deg,
        direction_rel_error: (change_deg - commanded_deg).abs() / commanded_deg.abs().max(1e-9),
        mean_speed,
        speed_rel_error: (mean_speed - commanded_speed).abs() / commanded_speed.max(1e-9),
    })
}

/// Index of the first point inside the circle of `radius` around `centre` (the turn test's
/// trigger: 0.4 m around (1.5, 0)).
#[must_use]
pub fn first_inside(track: &[TrackPoint], centre: (f64, f64), radius: f64) -> Option<usize> {
    track.iter().position(|p| (p.x - centre.0).hypot(p.y - centre.1) < radius)
}

/// How a dribble-to-target trial ended (paper §IV-B).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TargetOutcome {
    /// The ball ended within the success radius; the time it first got there, s.
    Success {
        /// Seconds from the start until the ball first entered the success radius.
        time_s: f64,
    },
    /// The ball entered the approach circle, never reached the success radius, and left again.
    MissedAndLeft,
    /// The ball left the field.
    LeftField,
    /// The track ended with the ball outside the success radius (time-out).
    TimedOut,
}

/// The dribble-to-target rules: success when the final ball-to-target error is under
/// `success_m` (1 m); failure when the ball enters the `approach_m` circle (3 m), never reaches
/// the success zone and leaves the circle again, or when it leaves the field (|x|, |y| beyond
/// `field_half`).
#[must_use]
pub fn target_outcome(track: &[TrackPoint], target: (f64, f64), success_m: f64, approach_m: f64, field_half: (f64, f64)) -> TargetOutcome {
    let dist = |p: &TrackPoint| (p.x - target.0).hypot(p.y - target.1);
    let mut entered = false;
    let mut reached = None;
    for p in track {
        if p.x.abs() > field_half.0 || p.y.abs() > field_half.1 {
            return TargetOutcome::LeftField;
        }
        let d = dist(p);
        if d < success_m && reached.is_none() {
            reached = Some(p.t - track[0].t);
        }
        if d < approach_m {
            entered = true;
        } else if entered && reached.is_none() {
            return TargetOutcome::MissedAndLeft;
        }
    }
    match (track.last(), reached) {
        (Some(last), Some(time_s)) if dist(last) < success_m => TargetOutcome::Success { time_s },
        _ => TargetOutcome::TimedOut,
    }
}

/// DexDribbler's ball-velocity tracking error: the mean of ‖v_cmd − v_ball‖ over the samples
/// (m/s); `None` when empty.
#[must_use]
pub fn velocity_tracking_error(commanded: &[[f64; 2]], ball_velocity: &[[f64; 2]]) -> Option<f64> {
    let n = commanded.len().min(ball_velocity.len());
    (n > 0).then(|| commanded.iter().zip(ball_velocity).map(|(c, v)| (c[0] - v[0]).hypot(c[1] - v[1])).sum::<f64>() / n as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(from: (f64, f64), heading_deg: f64, speed: f64, t0: f64, seconds: f64, dt: f64) -> Vec<TrackPoint> {
        let h = heading_deg.to_radians();
        (0..=(seconds / dt).round() as usize)
            .map(|k| {
                let t = k as f64 * dt;
                TrackPoint { t: t0 + t, x: from.0 + speed * t * h.cos(), y: from.1 + speed * t * h.sin() }
            })
            .collect()
    }

    #[test]
    fn a_line_fit_gives_the_direction_of_travel_even_with_sideways_noise() {
        let mut pts = line((0.0, 0.0), 30.0, 1.0, 0.0, 2.0, 0.02);
        for (k, p) in pts.iter_mut().enumerate() {
            // ±2 cm zig-zag across the line.
            let s = if k % 2 == 0 { 0.02 } else { -0.02 };
            p.x -= s * 30f64.to_radians().sin();
            p.y += s * 30f64.to_radians().cos();
        }
        let d = fit_direction(&pts).expect("moves").to_degrees();
        assert!((d - 30.0).abs() < 0.5, "{d}");
        // Travelling the other way flips the direction.
        pts.reverse();
        let d = fit_direction(&pts).expect("moves").to_degrees();
        assert!((angle_diff(d.to_radians(), 210f64.to_radians())).abs() < 0.01, "{d}");
        assert!(fit_direction(&pts[..1]).is_none());
    }

    #[test]
    fn the_turn_test_arithmetic_on_a_constructed_turn() {
        // +x at 0.9 m/s to (1.5, 0), then 43.58° to the left (the paper's mean left-45° turn).
        let mut track = line((0.0, 0.0), 0.0, 0.9, 0.0, 1.5 / 0.9, 0.02);
        let t_turn = track.last().expect("points").t;
        track.extend(line((1.5, 0.0), 43.58, 0.9, t_turn, 3.0, 0.02).into_iter().skip(1));
        let turn = first_inside(&track, (1.5, 0.0), 0.4).expect("enters the circle");
        // The circle is entered 0.4 m before its centre; the direction still changes at the centre.
        assert!((track[turn].x - 1.1).abs() < 0.02, "{:?}", track[turn]);
        let centre = track.iter().position(|p| p.x >= 1.5 - 1e-9).expect("centre");
        let r = turn_result(&track, centre, 0.0, 45.0, 1.0).expect("both segments");
        assert!((r.change_deg - 43.58).abs() < 0.05, "{r:?}");
        assert!((r.direction_rel_error - 0.0316).abs() < 0.002, "{r:?}");
        // (the first leg's 0.02 s grid ends 7 ms short of the turn point: 0.1 % off 0.9 m/s)
        assert!((r.mean_speed - 0.9).abs() < 2e-3 && (r.speed_rel_error - 0.1).abs() < 2e-3, "{r:?}");
        // A right turn is negative; its error is against −90°.
        let mut right = line((0.0, 0.0), 0.0, 1.0, 0.0, 1.5, 0.02);
        right.extend(line((1.5, 0.0), -88.0, 1.0, 1.5, 2.0, 0.02).into_iter().skip(1));
        let c = right.iter().position(|p| p.t >= 1.5 - 1e-9).expect("turn");
        let r = turn_result(&right, c, 0.0, -90.0, 1.0).expect("segments");
        assert!((r.change_deg + 88.0).abs() < 0.05 && (r.direction_rel_error - 2.0 / 90.0).abs() < 1e-3, "{r:?}");
        assert!(turn_result(&right, 1, 0.0, -90.0, 1.0).is_none(), "too few points before the turn");
    }

    #[test]
    fn the_target_rules_on_constructed_tracks() {
        let field = (10.0, 7.0);
        // Straight onto the target (4, 0), stopping there.
        let mut hit = line((0.0, 0.0), 0.0, 1.0, 0.0, 4.0, 0.1);
        hit.extend((1..10).map(|k| TrackPoint { t: 4.0 + f64::from(k) * 0.1, x: 4.0, y: 0.0 }));
        match target_outcome(&hit, (4.0, 0.0), 1.0, 3.0, field) {
            TargetOutcome::Success { time_s } => assert!((time_s - 3.1).abs() < 0.11, "{time_s}"),
            other => panic!("{other:?}"),
        }
        // Passing 2 m beside it: enters the 3 m circle, never the 1 m one, leaves.
        let miss = line((0.0, 2.0), 0.0, 1.0, 0.0, 9.0, 0.1);
        assert_eq!(target_outcome(&miss, (4.0, 0.0), 1.0, 3.0, field), TargetOutcome::MissedAndLeft);
        // Through the target and out again: reached, but ends outside: a time-out, not success.
        let through = line((0.0, 0.0), 0.0, 1.0, 0.0, 8.0, 0.1);
        assert_eq!(target_outcome(&through, (4.0, 0.0), 1.0, 3.0, field), TargetOutcome::TimedOut);
        // Off the side of the field.
        let out = line((0.0, 0.0), 90.0, 1.0, 0.0, 8.0, 0.1);
        assert_eq!(target_outcome(&out, (4.0, 0.0), 1.0, 3.0, field), TargetOutcome::LeftField);
        // Never near: a time-out.
        let slow = line((0.0, 0.0), 0.0, 0.1, 0.0, 5.0, 0.1);
        assert_eq!(target_outcome(&slow, (4.0, 0.0), 1.0, 3.0, field), TargetOutcome::TimedOut);
    }

    #[test]
    fn velocity_tracking_error_is_the_mean_distance_of_velocities() {
        let e = velocity_tracking_error(&[[1.0, 0.0], [1.0, 0.0]], &[[1.0, 0.0], [0.0, 0.0]]).expect("samples");
        assert!((e - 0.5).abs() < 1e-12);
        assert!(velocity_tracking_error(&[], &[]).is_none());
    }
}
