//! The reward terms' exact values on constructed states, and the comparisons between states
//! each term is there to make.

use super::*;
use crate::spec::DRIBBLE;

fn upright_at(x: f32, y: f32) -> RewardInputs {
    RewardInputs {
        base_position: [x, y, 0.68],
        base_orientation: [0.0, 0.0, 0.0, 1.0],
        ref_error: vec![0.0; 12],
        contacts: [true, true],
        stance: [true, true],
        foot_z: 0.06,
        feet_xy: [[0.0, 0.125], [0.0, -0.125]],
        ball_position: [5.0, 0.0, 0.11],
        ..RewardInputs::default()
    }
}
#[test]
fn a_closer_ball_scores_higher_and_so_does_walking_toward_it() {
    let cfg = DribbleConfig::default();
    let far = raw_terms(&upright_at(0.0, 0.0), &cfg);
    let near = raw_terms(&upright_at(4.0, 0.0), &cfg);
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    assert!(near[k("ball_distance")] > far[k("ball_distance")]);
    let mut walking = upright_at(0.0, 0.0);
    walking.base_linvel = [0.7, 0.0, 0.0];
    let mut away = upright_at(0.0, 0.0);
    away.base_linvel = [-0.7, 0.0, 0.0];
    let (w, a, still) = (raw_terms(&walking, &cfg), raw_terms(&away, &cfg), far);
    assert!(w[k("approach_velocity")] > still[k("approach_velocity")] && still[k("approach_velocity")] > a[k("approach_velocity")]);
    // Facing away from the ball scores lower on heading.
    let mut turned = upright_at(0.0, 0.0);
    turned.base_orientation = [0.0, 0.0, 1.0, 0.0];
    assert!(raw_terms(&turned, &cfg)[k("ball_heading")] < far[k("ball_heading")]);
}
#[test]
fn in_view_scores_higher_than_out_of_view_and_centred_higher_than_at_the_edge() {
    let cfg = DribbleConfig::default();
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    let mut r = upright_at(0.0, 0.0);
    let out = raw_terms(&r, &cfg);
    r.in_view_offset = Some(0.9);
    let edge = raw_terms(&r, &cfg);
    r.in_view_offset = Some(0.0);
    let centre = raw_terms(&r, &cfg);
    assert!(edge[k("ball_in_view")] > out[k("ball_in_view")]);
    assert!(centre[k("ball_centered")] > edge[k("ball_centered")] && edge[k("ball_centered")] > out[k("ball_centered")]);
}
#[test]
fn a_gait_in_phase_with_the_clock_scores_higher_than_against_it() {
    let cfg = DribbleConfig::default();
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    let mut with = upright_at(0.0, 0.0);
    // Left swinging (stance right): the left foot is up, the right one down.
    with.stance = [false, true];
    with.contacts = [false, true];
    let mut against = with.clone();
    against.contacts = [true, false];
    assert!(raw_terms(&with, &cfg)[k("contact_pattern")] > raw_terms(&against, &cfg)[k("contact_pattern")]);
    // Tracking the reference beats missing it by 0.3 rad per joint.
    let mut off = with.clone();
    off.ref_error = vec![0.3; 12];
    assert!(raw_terms(&with, &cfg)[k("ref_joint_pos")] > raw_terms(&off, &cfg)[k("ref_joint_pos")]);
}
#[test]
fn tilt_height_and_feet_terms_prefer_the_upright_stance() {
    let cfg = DribbleConfig::default();
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    let up = raw_terms(&upright_at(0.0, 0.0), &cfg);
    let mut tilted = upright_at(0.0, 0.0);
    let a = 20f32.to_radians() / 2.0;
    tilted.base_orientation = [a.sin(), 0.0, 0.0, a.cos()];
    assert!(raw_terms(&tilted, &cfg)[k("orientation")] < up[k("orientation")]);
    let mut low = upright_at(0.0, 0.0);
    low.base_position[2] = 0.5;
    assert!(raw_terms(&low, &cfg)[k("base_height")] < up[k("base_height")]);
    let mut crossed = upright_at(0.0, 0.0);
    crossed.feet_xy = [[0.0, 0.025], [0.0, -0.025]];
    assert!(raw_terms(&crossed, &cfg)[k("feet_distance")] < up[k("feet_distance")]);
    // Penalties are raw magnitudes the (negative) weights turn into costs.
    let w = cfg.rewards.as_array();
    assert!(w[k("action_rate")] < 0.0 && w[k("torques")] < 0.0 && w[k("joint_limits")] < 0.0);
    let mut command = upright_at(0.0, 0.0);
    command.command = [1.0, 0.0];
    command.ball_linvel = [1.0, 0.0, 0.0];
    assert!(raw_terms(&command, &cfg)[k("ball_velocity")] > up[k("ball_velocity")] - 1.0 + 0.5, "tracking the command scores");
}
#[test]
fn the_projected_ball_velocity_scores_the_ball_moving_along_the_command_at_its_speed() {
    let cfg = DribbleConfig::default();
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    let p = k("ball_velocity_projected");
    let with = |cmd: [f32; 2], v: [f32; 2]| {
        let mut r = upright_at(0.0, 0.0);
        r.command = cmd;
        r.ball_linvel = [v[0], v[1], 0.0];
        raw_terms(&r, &cfg)
    };
    // Along the command at its speed: 1; the formula exp(−(v·ĉ − ‖c‖)²/0.25) elsewhere.
    assert!((with([1.0, 0.0], [1.0, 0.0])[p] - 1.0).abs() < 1e-6);
    assert!((with([0.0, 1.0], [0.3, 1.0])[p] - 1.0).abs() < 1e-6, "a sideways part does not count in the projection");
    let half = with([1.0, 0.0], [0.5, 0.0])[p];
    assert!((half - (-0.25f32 / 0.25).exp()).abs() < 1e-6, "{half}");
    // The kernel's width is the config's (`velocity_width_m2_s2`), in every tracking term.
    let strict = DribbleConfig { velocity_width_m2_s2: 0.1, ..DribbleConfig::default() };
    let mut r = upright_at(0.0, 0.0);
    (r.command, r.ball_linvel, r.base_linvel) = ([1.0, 0.0], [0.7, 0.0, 0.0], [0.6, 0.0, 0.0]);
    let t = raw_terms(&r, &strict);
    let e = |err: f32| (-err * err / 0.1).exp();
    for (term, want) in [("ball_velocity", e(0.3)), ("ball_velocity_projected", e(0.3)), ("base_velocity", e(0.4))] {
        assert!((t[k(term)] - want).abs() < 1e-6, "{term}: {} against {want}", t[k(term)]);
    }
    assert!(t[k("ball_velocity")] < raw_terms(&r, &cfg)[k("ball_velocity")], "stricter pays a slow ball less");
    assert!(with([1.0, 0.0], [-1.0, 0.0])[p] < 1e-6, "against the command");
    // The command's direction is what counts, not its frame: a diagonal command.
    let s = std::f32::consts::FRAC_1_SQRT_2;
    assert!((with([s, s], [s, s])[p] - 1.0).abs() < 1e-6);
    // A zero command asks the ball to rest.
    assert!((with([0.0, 0.0], [0.0, 0.0])[p] - 1.0).abs() < 1e-6 && with([0.0, 0.0], [0.5, 0.0])[p] < 0.4);
    // The robot's own velocity along the command, behind the ball (at (5, 0) from the
    // robot at the origin): full for a command +x, nothing for one +y, beside the ball.
    let mut walking = upright_at(0.0, 0.0);
    walking.command = [0.8, 0.0];
    walking.base_linvel = [0.8, 0.2, 0.0];
    let rv = k("robot_velocity");
    assert!((raw_terms(&walking, &cfg)[rv] - 1.0).abs() < 1e-6);
    walking.base_linvel = [0.0, 0.0, 0.0];
    assert!(raw_terms(&walking, &cfg)[rv] < 0.1, "standing still under a 0.8 m/s command");
    walking.command = [0.0, 0.8];
    walking.base_linvel = [0.2, 0.8, 0.0];
    assert!(raw_terms(&walking, &cfg)[rv].abs() < 1e-6, "walking off the ball the command's way");
    walking.command = [0.4, 0.4];
    walking.base_linvel = [0.4, 0.4, 0.0];
    let diagonal = raw_terms(&walking, &cfg)[rv];
    assert!((diagonal - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-5, "45° off behind the ball: cos 45°, {diagonal}");
    // Ball speed: the norm against the command's.
    assert!((with([0.0, 1.0], [1.0, 0.0])[k("ball_speed")] - 1.0).abs() < 1e-6);
    assert!(with([1.0, 0.0], [0.0, 0.0])[k("ball_speed")] < 0.2);
    // Progress: linear along the command, capped at its speed, negative against it.
    let g = k("ball_progress");
    assert!((with([0.0, 1.0], [1.0, 0.0])[g]).abs() < 1e-6, "the old way after a 90° turn: 0");
    assert!((with([0.0, 1.0], [1.0, 0.25])[g] - 0.25).abs() < 1e-6, "starting the new way: at once");
    assert!((with([0.0, 0.5], [0.0, 2.0])[g] - 1.0).abs() < 1e-6, "capped at 1");
    assert!((with([1.0, 0.0], [-0.5, 0.0])[g] + 0.5).abs() < 1e-6, "against the command");
    assert!((with([0.0, 0.0], [0.3, 0.4])[g] + 0.5).abs() < 1e-6, "a zero command: the ball's speed, negated");
}
#[test]
fn ball_touch_pays_the_step_that_brings_the_ball_nearer_the_command() {
    let cfg = DribbleConfig::default();
    let k = DRIBBLE.reward_terms.iter().position(|t| *t == "ball_touch").expect("term");
    let touch = |cmd: [f32; 2], before: [f32; 2], after: [f32; 2]| {
        let mut r = upright_at(0.0, 0.0);
        r.command = cmd;
        r.ball_linvel_prev = [before[0], before[1], 0.0];
        r.ball_linvel = [after[0], after[1], 0.0];
        raw_terms(&r, &cfg)[k]
    };
    let at = |speed: f32, deg: f32| [speed * deg.to_radians().cos(), speed * deg.to_radians().sin()];
    let err = |v: [f32; 2]| (v[0] - 1.0).hypot(v[1]);
    // A touch turning a 0.7 m/s ball from 45° to 30° off a 1 m/s command: +0.18.
    let turned = touch([1.0, 0.0], at(0.7, 45.0), at(0.7, 30.0));
    assert!((turned - (err(at(0.7, 45.0)) - err(at(0.7, 30.0)))).abs() < 1e-6 && (turned - 0.18).abs() < 0.005, "{turned}");
    // The same touch the other way costs as much; a ball left alone earns nothing.
    assert!((touch([1.0, 0.0], at(0.7, 30.0), at(0.7, 45.0)) + turned).abs() < 1e-6);
    assert_eq!(touch([1.0, 0.0], at(0.7, 30.0), at(0.7, 30.0)), 0.0);
    // Exact: a ball stopped under a command along x from 1 m/s the wrong way: 2 − 1.
    assert!((touch([1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]) - 1.0).abs() < 1e-6);
    // A zero command: the ball slowed from 0.5 to 0.3 m/s pays 0.2.
    assert!((touch([0.0, 0.0], [0.3, 0.4], [0.18, 0.24]) - 0.2).abs() < 1e-6);
    // Over an episode it telescopes: kicks and rolls sum to the first error minus the last.
    let path = [at(0.2, 80.0), at(1.4, 60.0), at(1.3, 58.0), at(0.9, 20.0), at(0.85, 19.0), at(1.0, 2.0)];
    let sum: f32 = path.windows(2).map(|w| touch([1.0, 0.0], w[0], w[1])).sum();
    assert!((sum - (err(path[0]) - err(path[5]))).abs() < 1e-5, "{sum}");
    // Rolling friction on a ball along the command: small per step (−0.01 m/s per 20 ms).
    assert!(touch([1.0, 0.0], [0.8, 0.0], [0.79, 0.0]).abs() <= 0.0100001);
}
#[test]
fn ball_front_pays_the_ball_at_one_point_before_the_feet_in_the_heading_frame() {
    let cfg = DribbleConfig::default();
    let k = DRIBBLE.reward_terms.iter().position(|t| *t == "ball_front").expect("term");
    // The robot at (1, 2) facing `yaw`; the ball `ahead` m in front of it and `left` m to its left.
    let front = |yaw: f32, ahead: f32, left: f32| {
        let mut r = upright_at(1.0, 2.0);
        r.base_orientation = [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()];
        let (c, s) = (yaw.cos(), yaw.sin());
        r.ball_position = [1.0 + ahead * c - left * s, 2.0 + ahead * s + left * c, 0.11];
        raw_terms(&r, &cfg)[k]
    };
    for yaw in [0.0f32, 1.2, -2.5] {
        assert!((front(yaw, 0.3, 0.0) - 1.0).abs() < 1e-5, "at the point, facing {yaw}");
        // 15 cm off, ahead, behind or beside: 1/e; 30 cm: e^−4.
        for (a, l) in [(0.45, 0.0), (0.15, 0.0), (0.3, 0.15), (0.3, -0.15)] {
            assert!((front(yaw, a, l) - (-1.0f32).exp()).abs() < 1e-4, "{a}, {l} facing {yaw}: {}", front(yaw, a, l));
        }
        assert!((front(yaw, 0.3, 0.3) - (-4.0f32).exp()).abs() < 1e-4);
    }
    // The ball 0.3 m away but beside the robot: `ball_close` pays it in full, this term not.
    assert!(front(0.0, 0.0, 0.3) < 0.02);
    // The point and width are the config's.
    let wide = DribbleConfig { ball_front_m: [0.4, 0.1], ball_front_width_m: 0.3, ..DribbleConfig::default() };
    let mut r = upright_at(0.0, 0.0);
    r.ball_position = [0.7, 0.1, 0.11];
    assert!((raw_terms(&r, &wide)[k] - (-1.0f32).exp()).abs() < 1e-4);
}
#[test]
fn foot_push_pays_a_foot_at_the_push_point_behind_the_ball_along_the_command() {
    let cfg = DribbleConfig::default();
    let k = DRIBBLE.reward_terms.iter().position(|t| *t == "foot_push").expect("term");
    let w = cfg.foot_push_width_m;
    let expect = |d: f32| 0.5 * ((-(d / w).powi(2)).exp() + (-(d / (3.0 * w)).powi(2)).exp());
    // The ball at (0.5, 0); the left foot at `left`, the right one at `right`, the command `cmd`.
    let push = |cmd: [f32; 2], left: [f32; 2], right: [f32; 2]| {
        let mut r = upright_at(0.0, 0.0);
        r.ball_position = [0.5, 0.0, 0.11];
        r.command = cmd;
        r.feet_xy = [left, right];
        raw_terms(&r, &cfg)[k]
    };
    // A straight command: the point is 0.2 m behind the ball, (0.3, 0); speed does not matter.
    assert!((push([1.0, 0.0], [0.3, 0.0], [0.0, -0.2]) - 1.0).abs() < 1e-6);
    assert!((push([0.3, 0.0], [0.0, 0.1], [0.3, -0.1]) - expect(0.1)).abs() < 1e-6);
    // A left 90° command: the point is at the ball's right, (0.5, −0.2). The right foot there
    // pays in full; the same feet straight behind the ball earn only their 0.28 m.
    assert!((push([0.0, 1.0], [0.1, 0.1], [0.5, -0.2]) - 1.0).abs() < 1e-6);
    let behind = push([0.0, 1.0], [0.3, 0.1], [0.3, -0.1]);
    assert!((behind - expect(0.2f32.hypot(0.1))).abs() < 1e-6, "{behind}");
    // ... and a foot at the ball's left (the wrong side for a left push) is farther still.
    assert!(push([0.0, 1.0], [0.5, 0.2], [0.0, -0.5]) < push([0.0, 1.0], [0.3, 0.0], [0.0, -0.5]));
    // Mirror: a right 90° command and mirrored feet pay the same.
    let (l, rr) = ([0.35, 0.12], [0.2, -0.15]);
    let mirrored = push([0.0, -1.0], [rr[0], -rr[1]], [l[0], -l[1]]);
    assert!((push([0.0, 1.0], l, rr) - mirrored).abs() < 1e-6);
    // A zero command has no push point.
    assert_eq!(push([0.0, 0.0], [0.3, 0.0], [0.3, 0.0]), 0.0);
    // The offset and width are the config's.
    let near = DribbleConfig { foot_push_offset_m: 0.1, foot_push_width_m: 0.3, ..DribbleConfig::default() };
    let mut r = upright_at(0.0, 0.0);
    r.ball_position = [0.5, 0.0, 0.11];
    r.command = [1.0, 0.0];
    r.feet_xy = [[0.4, 0.3], [5.0, 5.0]];
    let v = raw_terms(&r, &near)[k];
    assert!((v - 0.5 * ((-1.0f32).exp() + (-1.0f32 / 9.0).exp())).abs() < 1e-6, "{v}");
}
#[test]
fn base_velocity_pays_the_base_walking_at_the_command_every_way_it_points() {
    let cfg = DribbleConfig::default();
    let k = DRIBBLE.reward_terms.iter().position(|t| *t == "base_velocity").expect("term");
    // The robot faces +x at (0, 0), the ball 10 m ahead; `v` its base velocity.
    let walk = |cmd: [f32; 2], v: [f32; 2]| {
        let mut r = upright_at(0.0, 0.0);
        r.ball_position = [10.0, 0.0, 0.11];
        r.command = cmd;
        r.base_linvel = [v[0], v[1], 0.05];
        raw_terms(&r, &cfg)[k]
    };
    // On the command: 1, whichever way it points from the heading (sideways and backward too).
    for c in [[0.5, 0.0], [0.0, 0.5], [-0.4, 0.0], [0.3, -0.4], [0.0, 0.0]] {
        assert!((walk(c, c) - 1.0).abs() < 1e-6, "{c:?}");
    }
    // 0.5 m/s off (any way): e^−1; standing still under a sideways 0.5 m/s command: e^−1 too.
    assert!((walk([0.0, 0.5], [0.5, 0.5]) - (-1.0f32).exp()).abs() < 1e-6);
    assert!((walk([0.0, 0.5], [0.0, 0.0]) - (-1.0f32).exp()).abs() < 1e-6);
    // Walking forward at 0.5 under a sideways command earns e^−2, less than standing: unlike
    // `robot_velocity`'s projection, the wrong way is not the same as no way.
    assert!((walk([0.0, 0.5], [0.5, 0.0]) - (-2.0f32).exp()).abs() < 1e-6);
    // A zero command pays standing still.
    assert!((walk([0.0, 0.0], [0.0, 0.5]) - (-1.0f32).exp()).abs() < 1e-6);
}
#[test]
fn script_velocity_pays_the_base_walking_where_the_scripted_dribbler_would() {
    let cfg = DribbleConfig::default();
    let k = DRIBBLE.reward_terms.iter().position(|t| *t == "script_velocity").expect("term");
    // The robot faces +x at (0, 0), the ball at rest 0.3 m ahead; `v` its base velocity.
    let at = |cfg: &DribbleConfig, cmd: [f32; 2], v: [f32; 2]| {
        let mut r = upright_at(0.0, 0.0);
        r.ball_position = [0.3, 0.0, 0.11];
        r.command = cmd;
        r.base_linvel = [v[0], v[1], 0.05];
        raw_terms(&r, cfg)[k]
    };
    // Straight on: the base stands at the push point (0.3 m behind the ball), so the script
    // walks through the ball at the command's speed: 1 there, e^−4 standing.
    assert!((at(&cfg, [1.0, 0.0], [1.0, 0.0]) - 1.0).abs() < 1e-6);
    assert!((at(&cfg, [1.0, 0.0], [0.0, 0.0]) - (-4.0f32).exp()).abs() < 1e-6);
    // ... at most `script_max_speed_m_s`: capped at 0.6, the same walk is 0.4 m/s too fast.
    let slow = DribbleConfig { script_max_speed_m_s: 0.6, ..DribbleConfig::default() };
    assert!((at(&slow, [1.0, 0.0], [1.0, 0.0]) - (-0.64f32).exp()).abs() < 1e-6);
    // A left 90° command: the push point is at the ball's right, and the base, beside the
    // ball's wrong side, is sent back and right round it (the script's own arithmetic).
    let s = WalkerScript { max_speed: 1.2, ..WalkerScript::default() };
    let v_s = s.base_command([0.0, 0.0], [0.3, 0.0], [0.0, 0.0], [0.0, 1.0]);
    assert!(v_s[0] < 0.0 && v_s[1] < 0.0, "{v_s:?}");
    assert!((at(&cfg, [0.0, 1.0], v_s) - 1.0).abs() < 1e-6);
    // Walking on through the ball, or straight the new way, pays less than going round.
    assert!(at(&cfg, [0.0, 1.0], [1.0, 0.0]) < 0.05);
    assert!(at(&cfg, [0.0, 1.0], [0.0, 1.0]) < 0.05);
}
#[test]
fn ball_lateral_costs_the_ball_s_motion_across_the_command_in_proportion_to_its_speed() {
    let cfg = DribbleConfig::default();
    let k = DRIBBLE.reward_terms.iter().position(|t| *t == "ball_lateral").expect("term");
    let with = |cmd: [f32; 2], v: [f32; 2]| {
        let mut r = upright_at(0.0, 0.0);
        r.command = cmd;
        r.ball_linvel = [v[0], v[1], 0.0];
        raw_terms(&r, &cfg)[k]
    };
    let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
    // On the command's line, either way along it: nothing.
    assert!(close(with([1.0, 0.0], [0.8, 0.0]), 0.0) && close(with([1.0, 0.0], [-0.5, 0.0]), 0.0));
    // A left 90° command with the ball still rolling +x at 0.75 m/s: −0.75; slowed to 0.3: −0.3
    // (the trap pays before the ball moves the new way); the same to the right.
    assert!(close(with([0.0, 1.0], [0.75, 0.0]), -0.75));
    assert!(close(with([0.0, 1.0], [0.3, 0.0]), -0.3));
    assert!(close(with([0.0, -1.0], [0.75, 0.0]), -0.75));
    // As a share of the command's speed, at most 1; 45° off a 0.5 m/s command at 0.5 m/s.
    assert!(close(with([0.0, 0.5], [0.75, 0.0]), -1.0));
    let h = std::f32::consts::FRAC_1_SQRT_2;
    assert!(close(with([0.5 * h, 0.5 * h], [0.5, 0.0]), -h), "{}", with([0.5 * h, 0.5 * h], [0.5, 0.0]));
    // A zero command: nothing (`ball_progress` asks a zero command's ball to stop).
    assert!(close(with([0.0, 0.0], [0.75, 0.4]), 0.0));
}
#[test]
fn turn_window_pays_ball_direction_only_inside_a_held_turn_s_window() {
    let cfg = DribbleConfig::default();
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    let with = |inside: bool, v: [f32; 2]| {
        let mut r = upright_at(0.0, 0.0);
        r.command = [0.0, 1.0];
        r.ball_linvel = [v[0], v[1], 0.0];
        r.in_turn_window = inside;
        raw_terms(&r, &cfg)
    };
    for v in [[0.0, 0.8], [0.5, 0.5], [0.75, 0.0], [0.0, 0.1]] {
        let (inside, outside) = (with(true, v), with(false, v));
        assert!((inside[k("turn_window")] - inside[k("ball_direction")]).abs() < 1e-7, "{v:?}");
        assert_eq!(outside[k("turn_window")], 0.0, "{v:?}");
        // The gate changes no other term.
        for j in (0..N_TERMS).filter(|j| *j != k("turn_window")) {
            assert_eq!(inside[j], outside[j], "term {j}");
        }
    }
    // Inside: 1 for the ball rolling the new way at ≥ 0.3 m/s, 0.5·(e^{−(π/4)²/0.05} + e^{−(π/4)²/0.5})
    // at 45° off it, and a third of that at 0.1 m/s along it.
    assert!((with(true, [0.0, 0.8])[k("turn_window")] - 1.0).abs() < 1e-6);
    let q = std::f32::consts::FRAC_PI_4.powi(2);
    let at45 = 0.5 * ((-q / 0.05).exp() + (-q / 0.5).exp());
    assert!((with(true, [0.5, 0.5])[k("turn_window")] - at45).abs() < 1e-5);
    assert!((with(true, [0.0, 0.1])[k("turn_window")] - 1.0 / 3.0).abs() < 1e-6);
}
#[test]
fn ball_velocity_direction_and_the_penalties_have_their_exact_values() {
    let cfg = DribbleConfig::default();
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    let with = |cmd: [f32; 2], v: [f32; 2]| {
        let mut r = upright_at(0.0, 0.0);
        r.command = cmd;
        r.ball_linvel = [v[0], v[1], 0.0];
        raw_terms(&r, &cfg)
    };
    let close = |a: f32, b: f32| (a - b).abs() < 1e-5;
    // ball_velocity: exp(−‖v_cmd − v_ball‖² / 0.25).
    let bv = k("ball_velocity");
    assert!(close(with([1.0, 0.0], [1.0, 0.0])[bv], 1.0));
    assert!(close(with([1.0, 0.0], [0.5, 0.0])[bv], (-1.0f32).exp()), "0.5 m/s short: e^−1");
    assert!(close(with([0.0, 1.0], [1.0, 0.0])[bv], (-8.0f32).exp()), "a 90° turn ignored: e^−8");
    assert!(close(with([0.0, 0.0], [0.3, 0.4])[bv], (-1.0f32).exp()), "a zero command: the ball's speed");
    // ball_direction: s·½[exp(−θ²/0.05) + exp(−θ²/0.5)], s = min(1, ‖v‖/0.3).
    let dir = k("ball_direction");
    let expect = |deg: f32| {
        let t = deg.to_radians();
        0.5 * ((-t * t / 0.05).exp() + (-t * t / 0.5).exp())
    };
    for (deg, value) in [(0.0, 1.0), (10.0, 0.7423), (20.0, 0.4356), (45.0, 0.1456), (90.0, 0.0036)] {
        assert!((expect(deg) - value).abs() < 1e-4, "{deg}°: {}", expect(deg));
        for side in [1.0f32, -1.0] {
            let a = (side * deg).to_radians();
            let got = with([0.8, 0.0], [1.1 * a.cos(), 1.1 * a.sin()])[dir];
            assert!((got - value).abs() < 1e-4, "{}°: {got}", side * deg);
        }
    }
    assert!(close(with([0.0, 0.5], [0.0, 0.15])[dir], 0.5), "a slow ball on the line: its speed over 0.3 m/s");
    assert_eq!(with([0.0, 0.0], [1.0, 0.0])[dir], 0.0, "a zero command has no direction");
    assert_eq!(with([1.0, 0.0], [0.0, 0.0])[dir], 0.0, "a ball at rest has none");
    // Wider (ball_direction_widths_rad2 [0.05, 2]): a ball still rolling the old way after
    // a 90° turn scores ½e^−(π/2)²/2 = 0.146 where the default pays 0.004, so the first
    // deflection pays.
    let wide = DribbleConfig { ball_direction_widths_rad2: [0.05, 2.0], ..DribbleConfig::default() };
    let mut r = upright_at(0.0, 0.0);
    (r.command, r.ball_linvel) = ([0.0, 1.0], [1.0, 0.0, 0.0]);
    let t = std::f32::consts::FRAC_PI_2;
    assert!(close(raw_terms(&r, &wide)[dir], 0.5 * ((-t * t / 0.05).exp() + (-t * t / 2.0).exp())));
    assert!((raw_terms(&r, &wide)[dir] - 0.1456).abs() < 1e-3, "{}", raw_terms(&r, &wide)[dir]);
    // The penalties are the raw quantities (their weights are negative).
    let mut r = upright_at(0.0, 0.0);
    r.action_rate = 0.37;
    r.torque_sq = 1234.5;
    r.joints_at_limit = 3.0;
    r.base_angvel_body = [0.5, -2.0, 7.0];
    let t = raw_terms(&r, &cfg);
    assert_eq!([t[k("action_rate")], t[k("torques")], t[k("joint_limits")]], [0.37, 1234.5, 3.0]);
    // ang_vel_xy: the roll and pitch rates squared, the yaw rate (the turn itself) free.
    assert_eq!(t[k("ang_vel_xy")], 0.25 + 4.0);
    // ball_step: Σ_feet exp(−(d/0.08)²) — the feet at (0, ±0.125), the ball at (5, 0): 0;
    // a foot on the ball 1, one 8 cm from it e^−1, one beside it pushing (0.16 m) e^−4.
    assert_eq!(t[k("ball_step")], 0.0);
    for (left, right, expect) in
        [([5.0, 0.0], [4.5, 0.0], 1.0), ([5.08, 0.0], [9.0, 9.0], (-1.0f32).exp()), ([5.0, 0.16], [5.0, -0.16], 2.0 * (-4.0f32).exp())]
    {
        r.feet_xy = [left, right];
        let got = raw_terms(&r, &cfg)[k("ball_step")];
        assert!((got - expect).abs() < 1e-5, "feet {left:?} {right:?}: {got}, not {expect}");
    }
}
/// The command terms of the stage-2 reward (weighted, summed) with the robot 0.3 m behind
/// the ball, both moving at `speed` m/s the way `moving_deg` points, under a 1 m/s command
/// turned by `command_deg` from +x.
fn command_reward(weights: &[f32; N_TERMS], command_deg: f32, moving_deg: f32, speed: f32) -> f32 {
    let (c, m) = (command_deg.to_radians(), moving_deg.to_radians());
    let mut r = upright_at(0.0, 0.0);
    let half = 0.5 * m;
    r.base_orientation = [0.0, 0.0, half.sin(), half.cos()];
    r.ball_position = [0.3 * m.cos(), 0.3 * m.sin(), 0.11];
    r.base_linvel = [speed * m.cos(), speed * m.sin(), 0.0];
    r.ball_linvel = r.base_linvel;
    r.command = [c.cos(), c.sin()];
    let cfg = DribbleConfig::default();
    let raw = raw_terms(&r, &cfg);
    let command_terms =
        ["ball_velocity", "ball_velocity_projected", "ball_speed", "behind_ball", "robot_velocity", "ball_progress", "ball_direction"];
    command_terms.iter().map(|n| DRIBBLE.reward_terms.iter().position(|t| t == n).expect("term")).map(|k| weights[k] * raw[k]).sum()
}
#[test]
fn the_stage_2_reward_pays_a_correct_turn_clearly_more_than_ignoring_it() {
    // The weights of models/dribble-stage2-close (no direction term) against the stage-2
    // config's: the share of a correct turn's command reward that ignoring the turn keeps
    // (dribbling on straight at the same speed), and dribbling on straight 30 % faster.
    let shipped = {
        let mut w = DribbleConfig::default().rewards;
        (w.ball_velocity, w.ball_velocity_projected, w.ball_speed, w.behind_ball) = (2.0, 3.0, 0.5, 1.5);
        (w.robot_velocity, w.ball_progress, w.ball_close, w.ball_direction) = (3.0, 3.0, 4.0, 0.0);
        w.as_array()
    };
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/dribble-stage2.toml");
    let cfg = crate::config::TrainConfig::from_toml(&std::fs::read_to_string(path).expect("stage-2 config")).expect("parse");
    let now = cfg.env.dribble.rewards.as_array();
    let kept = |w: &[f32; N_TERMS], deg: f32, speed: f32| command_reward(w, deg, 0.0, speed) / command_reward(w, deg, deg, 1.0);
    // The table (hypothesis 1 of the turn issue), both ways round.
    let table: Vec<[f32; 4]> = [10.0f32, 20.0, 40.0, 90.0]
        .iter()
        .map(|&deg| [kept(&shipped, deg, 1.0), kept(&now, deg, 1.0), kept(&shipped, deg, 1.3), kept(&now, deg, 1.3)])
        .collect();
    for (row, side) in table.iter().zip([10.0f32, 20.0, 40.0, 90.0]) {
        let mirrored = [kept(&shipped, -side, 1.0), kept(&now, -side, 1.0), kept(&shipped, -side, 1.3), kept(&now, -side, 1.3)];
        for (a, b) in row.iter().zip(mirrored) {
            assert!((a - b).abs() < 1e-5, "left and right alike: {row:?} {mirrored:?}");
        }
    }
    let [s10, s20, s40, s90] = [table[0][0], table[1][0], table[2][0], table[3][0]];
    let [n10, n20, n40, n90] = [table[0][1], table[1][1], table[2][1], table[3][1]];
    // The shipped reward barely sees a small turn: straight on keeps 97 % at 10°, 89 % at 20°.
    assert!(s10 > 0.95 && s20 > 0.85 && (0.55..0.7).contains(&s40) && s90 < 0.1, "{table:?}");
    // The stage-2 config's pays a correct turn clearly more at every angle.
    assert!(now[DRIBBLE.reward_terms.iter().position(|t| *t == "ball_direction").expect("term")] > 0.0);
    // (92 % at 10°, 79 % at 20°, 55 % at 40°: better, not yet sharp.)
    assert!(n10 < 0.93 && n20 < 0.8 && n40 < 0.56 && n90 < 0.1, "{table:?}");
    assert!(n10 < s10 - 0.04 && n20 < s20 - 0.08 && n40 < s40 - 0.08, "{table:?}");
    // Dribbling on straight and faster is no way out: still well under a correct turn.
    for row in &table[..3] {
        assert!(row[2] < 0.85 && row[3] < 0.8 && row[3] < row[2], "{table:?}");
    }
    assert!(table[3][2] < 0.1 && table[3][3] < 0.1, "{table:?}");
}
#[test]
fn the_ball_at_the_feet_scores_one_and_a_ball_kicked_ahead_little() {
    let cfg = DribbleConfig::default();
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    let (c, far) = (k("ball_close"), k("ball_distance"));
    // The robot at the origin, the ball d m ahead (upright_at puts the ball at (5, 0)).
    let at = |d: f32| {
        let mut r = upright_at(0.0, 0.0);
        r.ball_position = [d, 0.0, 0.11];
        raw_terms(&r, &cfg)
    };
    assert!((at(0.3)[c] - 1.0).abs() < 1e-6, "at the toes");
    assert!((at(0.55)[c] - (-1.0f32).exp()).abs() < 1e-5, "0.2 m beyond the feet: 1/e");
    assert!(at(1.0)[c] < 0.05, "a metre ahead");
    assert!(at(1.0)[far] > 0.6, "ball_distance barely tells 1 m from the feet");
    // A tighter shape (ball_close_radius_m, ball_close_falloff_m): 1 within 0.3 m, 1/e
    // 0.07 m beyond it.
    let tight = DribbleConfig { ball_close_radius_m: 0.3, ball_close_falloff_m: 0.07, ..DribbleConfig::default() };
    let at = |d: f32| {
        let mut r = upright_at(0.0, 0.0);
        r.ball_position = [d, 0.0, 0.11];
        raw_terms(&r, &tight)[c]
    };
    assert!((at(0.29) - 1.0).abs() < 1e-6 && (at(0.37) - (-1.0f32).exp()).abs() < 1e-5, "{}", at(0.37));
    assert!(at(0.5) < 0.06, "0.5 m, where the default pays 0.47: {}", at(0.5));
}
#[test]
fn behind_the_ball_facing_the_command_scores_highest() {
    let cfg = DribbleConfig::default();
    let b = DRIBBLE.reward_terms.iter().position(|t| *t == "behind_ball").expect("term");
    // The ball at (5, 0); the robot at the origin facing +x.
    let at = |x: f32, y: f32, yaw: f32, cmd: [f32; 2]| {
        let mut r = upright_at(x, y);
        r.base_orientation = [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()];
        r.command = cmd;
        raw_terms(&r, &cfg)[b]
    };
    assert!((at(0.0, 0.0, 0.0, [1.0, 0.0]) - 1.0).abs() < 1e-5, "behind, facing +x, command +x");
    assert!(at(0.0, 0.0, 0.0, [-1.0, 0.0]) < 0.05, "on the wrong side for a −x command");
    assert!(at(0.0, 0.0, std::f32::consts::PI, [1.0, 0.0]) < 0.05, "behind but facing away");
    assert!(at(5.0, -5.0, std::f32::consts::FRAC_PI_2, [0.0, 1.0]) > 0.99, "behind for +y");
    assert!((at(0.0, 0.0, 0.0, [0.0, 0.0]) - 1.0).abs() < 1e-5, "zero command: facing the ball");
}

#[test]
fn the_term_table_names_every_reward_term_in_the_task_s_order() {
    let names: Vec<&str> = TERMS.iter().map(|(name, _)| *name).collect();
    assert_eq!(names, DRIBBLE.reward_terms);
    // Each raw value is its function's: the table binds every name to its own term.
    let mut r = upright_at(0.3, -0.2);
    (r.command, r.ball_linvel, r.base_linvel, r.in_turn_window) = ([0.8, 0.3], [0.5, 0.4, 0.0], [0.4, 0.1, 0.0], true);
    r.ball_position = [0.7, 0.1, 0.11];
    let cfg = DribbleConfig::default();
    let raw = raw_terms(&r, &cfg);
    assert_eq!(raw[19], ball_close(&r, &Shared::of(&r, &cfg), &cfg));
    assert_eq!(raw[27], raw[20], "turn_window is ball_direction inside the window");
}
