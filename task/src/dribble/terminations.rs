//! How a dribbling episode ends early: a fall (the base too low over the ground beneath it, or
//! the trunk tilted too far) and, in stage 2, the ball lost (`ball_lost_distance`). The time-out
//! (`episode_s`) is the env's episode bookkeeping.

use super::frames::rotate_inv;
use super::DribbleConfig;

/// The robot has fallen: its base `height_m` over the ground beneath it is under `fall_height`,
/// or its trunk (orientation `q`, xyzw) tilts more than `fall_tilt_deg`.
#[must_use]
pub fn fell(cfg: &DribbleConfig, height_m: f32, q: [f32; 4]) -> bool {
    let g = rotate_inv(q, [0.0, 0.0, -1.0]);
    height_m < cfg.fall_height || -g[2] < cfg.fall_tilt_deg.to_radians().cos()
}

/// The ball is lost: farther than `ball_lost_distance` (m, when set) from the robot.
#[must_use]
pub fn ball_lost(cfg: &DribbleConfig, distance_m: f32) -> bool {
    cfg.ball_lost_distance > 0.0 && distance_m > cfg.ball_lost_distance
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_low_or_tilted_base_has_fallen_and_a_far_ball_is_lost_only_when_the_rule_is_set() {
        let cfg = DribbleConfig::default();
        let upright = [0.0, 0.0, 0.0, 1.0];
        assert!(!fell(&cfg, cfg.fall_height + 0.01, upright));
        assert!(fell(&cfg, cfg.fall_height - 0.01, upright));
        // Pitched just past the tilt limit about y.
        let a = (cfg.fall_tilt_deg + 1.0).to_radians() / 2.0;
        assert!(fell(&cfg, 0.7, [0.0, a.sin(), 0.0, a.cos()]));
        let a = (cfg.fall_tilt_deg - 1.0).to_radians() / 2.0;
        assert!(!fell(&cfg, 0.7, [0.0, a.sin(), 0.0, a.cos()]));
        let off = DribbleConfig { ball_lost_distance: 0.0, ..DribbleConfig::default() };
        let on = DribbleConfig { ball_lost_distance: 2.5, ..DribbleConfig::default() };
        assert!(!ball_lost(&off, 100.0) && !ball_lost(&on, 2.4) && ball_lost(&on, 2.6));
    }
}
