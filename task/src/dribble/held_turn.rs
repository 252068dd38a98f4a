//! A held turn: the turn-test episodes' command that turns once and is held
//! (`command.held_turn_share`), and the training-time turn metric over the turn test's window
//! (`episode/turn_completed`, `turn_error`, `turn_sign`).

use crate::config::POLICY_PERIOD_S;

/// The turn-test episodes' window (`command.held_turn_share`), s: the ball's direction before
/// the turn over this long before it, ...
pub const TURN_BEFORE_S: f32 = 1.5;
/// ... and after it from this long after the turn (the turn test's settle time) ...
pub const TURN_SETTLE_S: f32 = 1.0;
/// ... to this long after it (the turn test's paper-style window).
pub const TURN_WINDOW_S: f32 = crate::protocols::turn::TURN_HOLD_S as f32;
/// Policy steps in `s` seconds, rounded.
#[must_use]
pub fn policy_steps(s: f32) -> u32 {
    (s / POLICY_PERIOD_S as f32).round() as u32
}
/// A turn-test episode's turn and what the ball did around it: the training-time turn metric
/// (`episode/turn_completed`, `turn_error`, `turn_sign`), the direction of the ball's
/// displacement over [turn − 1.5 s, turn] against that over [turn + 1 s, turn + 4 s] — the
/// chords of `crate::evaluation::turn_result`'s two line fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldTurn {
    /// The policy step after which the command turns (steps taken).
    pub at_step: u32,
    /// The turn, rad, left positive.
    pub angle: f32,
    before: [f32; 2],
    after: [f32; 2],
}
impl HeldTurn {
    /// A turn after `at_step` policy steps by `angle` rad.
    #[must_use]
    pub fn new(at_step: u32, angle: f32) -> Self {
        Self { at_step, angle, before: [0.0; 2], after: [0.0; 2] }
    }

    /// Takes the ball's velocity after `steps` policy steps.
    pub fn observe(&mut self, steps: u32, ball_velocity: [f32; 2]) {
        let (t, b, s, w) = (steps, self.at_step, policy_steps(TURN_SETTLE_S), policy_steps(TURN_WINDOW_S));
        let sum = if t + policy_steps(TURN_BEFORE_S) > b && t <= b {
            &mut self.before
        } else if t > b + s && t <= b + w {
            &mut self.after
        } else {
            return;
        };
        sum[0] += ball_velocity[0];
        sum[1] += ball_velocity[1];
    }

    /// Whether the step that makes `steps` lies in the turn's window: after the command turned,
    /// at most `TURN_WINDOW_S` after it (`turn_window`'s gate).
    #[must_use]
    pub fn in_window(&self, steps: u32) -> bool {
        steps > self.at_step && steps <= self.at_step + policy_steps(TURN_WINDOW_S)
    }

    /// The ball's direction change, rad (left positive), once `steps` cover the window.
    #[must_use]
    pub fn change(&self, steps: u32) -> Option<f32> {
        if steps < self.at_step + policy_steps(TURN_WINDOW_S) {
            return None;
        }
        let (after, before) = (self.after[1].atan2(self.after[0]), self.before[1].atan2(self.before[0]));
        Some(crate::evaluation::angle_diff(f64::from(after), f64::from(before)) as f32)
    }

    /// (completed, relative direction error, sign agreement) after `steps`; the last two NaN
    /// when the episode ended before the window did.
    #[must_use]
    pub fn metrics(&self, steps: u32) -> [f32; 3] {
        match self.change(steps) {
            Some(c) => [1.0, (c - self.angle).abs() / self.angle.abs(), if c * self.angle > 0.0 { 1.0 } else { 0.0 }],
            None => [0.0, f32::NAN, f32::NAN],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn a_held_turn_measures_the_ball_s_turn_over_the_turn_test_s_window() {
        let at = 250; // 5 s
        let steps = |s: f32| policy_steps(s);
        // The ball rolls +x, and from 1 s after the turn on at 60° (the turn asked 90°).
        let run = |angle: f32, after_deg: f32, until: u32| {
            let mut h = HeldTurn::new(at, angle);
            let a = after_deg.to_radians();
            for t in 1..=until {
                let v = if t <= at + steps(0.5) {
                    [0.8, 0.0]
                } else if t <= at + steps(TURN_SETTLE_S) {
                    [0.0, -3.0]
                } else {
                    [0.8 * a.cos(), 0.8 * a.sin()]
                };
                h.observe(t, v);
            }
            h
        };
        let h = run(90f32.to_radians(), 60.0, at + steps(TURN_WINDOW_S));
        let c = h.change(at + steps(TURN_WINDOW_S)).expect("the window is over");
        assert!((c.to_degrees() - 60.0).abs() < 1e-3, "the settle time is not counted: {}", c.to_degrees());
        let [done, err, sign] = h.metrics(at + steps(TURN_WINDOW_S));
        assert_eq!(done, 1.0);
        assert!((err - 1.0 / 3.0).abs() < 1e-4 && sign == 1.0, "{err} {sign}");
        // The wrong way: error above 1, sign 0; right 45° asked, right 45° done: 0.
        let [_, err, sign] = run(90f32.to_radians(), -20.0, 2000).metrics(2000);
        assert!((err - 110.0 / 90.0).abs() < 1e-4 && sign == 0.0, "{err} {sign}");
        let [_, err, sign] = run(-45f32.to_radians(), -45.0, 2000).metrics(2000);
        assert!(err < 1e-4 && sign == 1.0, "{err} {sign}");
        // Before the window ends: not completed, no error.
        let m = run(1.0, 60.0, at + steps(TURN_WINDOW_S) - 1).metrics(at + steps(TURN_WINDOW_S) - 1);
        assert!(m[0] == 0.0 && m[1].is_nan() && m[2].is_nan(), "{m:?}");
        // Only 1.5 s before the turn count: a ball going −y long before does not.
        let mut h = HeldTurn::new(at, 0.5);
        for t in 1..=at + steps(TURN_WINDOW_S) {
            let v = if t + steps(TURN_BEFORE_S) <= at {
                [0.0, -1.0]
            } else if t <= at {
                [1.0, 0.0]
            } else {
                [0.5f32.cos(), 0.5f32.sin()]
            };
            h.observe(t, v);
        }
        assert!((h.change(at + steps(TURN_WINDOW_S)).expect("over") - 0.5).abs() < 1e-4);
    }
}
