//! The dribbling task's command process: the operator's ball-velocity command drawn at an
//! episode's start and every `command.resample_s` (a turn of the current one, a zero command, or
//! a moving one toward the ball or uniform in `vx` × `vy`), and the held turns of the turn-test
//! episodes and the turn drills. Each draw takes the env's seeded stream and the scene's robot
//! and ball positions; the env (`sim-worker/src/dribble/`) applies what it returns.

use dribble_core::rng::SplitMix;

use super::held_turn::{policy_steps, HeldTurn};
use super::{CommandConfig, DrillConfig};

/// A command drawn at a resample (`resample`) or an episode's start, and whether it is a turn
/// of the current command `now` (`command.turn_share`, resamples only).
pub fn sample_command(
    rng: &mut SplitMix,
    c: &CommandConfig,
    now: [f32; 2],
    resample: bool,
    base: [f32; 3],
    ball: [f32; 3],
) -> ([f32; 2], bool) {
    if resample && c.turn_share > 0.0 && now[0].hypot(now[1]) > 1e-3 && rng.uniform(0.0, 1.0) < c.turn_share {
        let side = if rng.uniform(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
        let angle = now[1].atan2(now[0]) + side * rng.uniform(c.turn_deg[0], c.turn_deg[1]).to_radians();
        let speed = rng.uniform(c.speed[0], c.speed[1]);
        ([speed * angle.cos(), speed * angle.sin()], true)
    } else if rng.uniform(0.0, 1.0) < c.zero_share {
        ([0.0; 2], false)
    } else {
        (moving_command(rng, c, base, ball), false)
    }
}

/// A command drawn without the zero share: around the robot → ball direction
/// (`toward_ball_deg`), else uniform in `vx` × `vy`.
pub fn moving_command(rng: &mut SplitMix, c: &CommandConfig, base: [f32; 3], ball: [f32; 3]) -> [f32; 2] {
    if c.toward_ball_deg > 0.0 {
        toward_ball(rng, base, ball, c.toward_ball_deg, c.speed)
    } else {
        [rng.uniform(c.vx[0], c.vx[1]), rng.uniform(c.vy[0], c.vy[1])]
    }
}

/// A command along the robot → ball direction turned by up to ±`spread_deg`, its speed uniform
/// in `speed`.
pub fn toward_ball(rng: &mut SplitMix, base: [f32; 3], ball: [f32; 3], spread_deg: f32, speed: [f32; 2]) -> [f32; 2] {
    let toward = (ball[1] - base[1]).atan2(ball[0] - base[0]);
    let angle = toward + rng.uniform(-spread_deg, spread_deg).to_radians();
    let speed = rng.uniform(speed[0], speed[1]);
    [speed * angle.cos(), speed * angle.sin()]
}

/// A turn drill's first command and turn (`env.dribble.drill`; the ball already placed).
pub fn draw_drill_turn(rng: &mut SplitMix, d: &DrillConfig, base: [f32; 3], ball: [f32; 3]) -> ([f32; 2], HeldTurn) {
    let command = toward_ball(rng, base, ball, d.toward_ball_deg, d.speed);
    (command, draw_turn(rng, d.turn_at_s, d.turn_deg))
}

/// A held turn at a time uniform in `at_s` (s) by an angle uniform in `deg`, left or right.
pub fn draw_turn(rng: &mut SplitMix, at_s: [f32; 2], deg: [f32; 2]) -> HeldTurn {
    let at = policy_steps(rng.uniform(at_s[0], at_s[1]));
    let side = if rng.uniform(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 };
    let angle = side * rng.uniform(deg[0], deg[1]).to_radians();
    HeldTurn::new(at, angle)
}

/// A turn-test episode's first command and turn (`command.held_turn_share`), or `None`.
pub fn draw_held_turn(rng: &mut SplitMix, c: &CommandConfig, base: [f32; 3], ball: [f32; 3]) -> Option<([f32; 2], HeldTurn)> {
    if c.held_turn_share <= 0.0 || rng.uniform(0.0, 1.0) >= c.held_turn_share {
        return None;
    }
    let command = moving_command(rng, c, base, ball);
    Some((command, draw_turn(rng, c.held_turn_at_s, c.held_turn_deg)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_toward_ball_command_points_through_the_ball_within_its_spread_at_its_speed() {
        let mut rng = SplitMix::new(7);
        for _ in 0..200 {
            let c = toward_ball(&mut rng, [1.0, 1.0, 0.7], [2.0, 2.0, 0.11], 20.0, [0.5, 1.0]);
            let (speed, angle) = (c[0].hypot(c[1]), c[1].atan2(c[0]).to_degrees());
            assert!((0.5..1.0).contains(&speed) && (angle - 45.0).abs() <= 20.0 + 1e-4, "{c:?}");
        }
    }

    #[test]
    fn a_resample_turns_the_current_command_by_the_configured_angle_or_draws_afresh() {
        let c = CommandConfig { turn_share: 1.0, turn_deg: [30.0, 30.0], speed: [1.0, 1.0], ..CommandConfig::default() };
        let mut rng = SplitMix::new(3);
        let (turned, is_turn) = sample_command(&mut rng, &c, [1.0, 0.0], true, [0.0; 3], [1.0, 0.0, 0.11]);
        assert!(is_turn && (turned[0].hypot(turned[1]) - 1.0).abs() < 1e-6);
        assert!((turned[1].atan2(turned[0]).to_degrees().abs() - 30.0).abs() < 1e-4, "{turned:?}");
        // At an episode's start (no resample) there is no turn, whatever the share.
        let (_, is_turn) = sample_command(&mut rng, &c, [1.0, 0.0], false, [0.0; 3], [1.0, 0.0, 0.11]);
        assert!(!is_turn);
        // A zero share of held turns draws none and takes nothing from the stream.
        let (mut a, b) = (SplitMix::new(5), SplitMix::new(5));
        assert!(draw_held_turn(&mut a, &CommandConfig { held_turn_share: 0.0, ..c }, [0.0; 3], [1.0, 0.0, 0.11]).is_none());
        assert_eq!(a.next_u64(), b.clone().next_u64());
    }
}
