//! The rapier env's tests: starts, commands, held turns and drills, terminations, training
//! aids, the head and the feedforward, on real scenes.

use super::*;
use crate::env::StepBuffers;
use dribble_task::dribble::held_turn::TURN_WINDOW_S;

fn t1() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml")
}

fn flat() -> DribbleConfig {
    let mut cfg = DribbleConfig::default();
    cfg.terrain.flat = 1.0;
    cfg.terrain.rough = 0.0;
    cfg.terrain.slope = 0.0;
    cfg
}

#[test]
fn at_the_start_the_ball_is_about_10_m_away_and_the_doubled_view_sees_it() {
    let cfg = flat();
    let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 4, 3, None, &cfg).expect("env");
    for i in 0..4 {
        let s = env.state(i);
        let d = ((s.ball_position[0] - s.base_position[0]).powi(2) + (s.ball_position[1] - s.base_position[1]).powi(2)).sqrt();
        assert!((9.0..=11.0).contains(&d), "ball {d} m away");
        assert!(env.runs[i].in_view_offset.is_some(), "a ball 10 m away within ±45° is in the doubled view");
    }
    let mut b = StepBuffers::new(&DRIBBLE.layout(1, 4));
    for _ in 0..25 {
        env.observe(&mut b.slices());
        env.step(&mut b.slices());
    }
    let s = env.state(0);
    let feet = env.scenes().scene(0).foot_positions();
    println!(
        "base z {:.3}, feet z {:.3} {:.3}, base over feet {:.3}, feet apart {:.3}",
        s.base_position[2],
        feet[0][2],
        feet[1][2],
        s.base_position[2] - feet[0][2].min(feet[1][2]),
        ((feet[0][0] - feet[1][0]).powi(2) + (feet[0][1] - feet[1][1]).powi(2)).sqrt()
    );
    assert!(b.reward.iter().all(|r| r.is_finite()));
    let sum: f32 = b.reward_terms[..N_TERMS].iter().sum();
    assert!((sum - b.reward[0]).abs() < 1e-4, "the terms add up to the reward");
    // After half a second the perceived ball is where the true one is (the noise aside).
    env.observe(&mut b.slices());
    let (o, c) = (&b.obs[..OBS_DIM], &b.critic_obs[..CRITIC_OBS_DIM]);
    assert_eq!(o[38], 1.0, "in view");
    assert!(
        (o[36] - c[OBS_DIM]).abs() < 0.05 && (o[37] - c[OBS_DIM + 1]).abs() < 0.05,
        "perceived {:?} true {:?}",
        &o[36..38],
        &c[OBS_DIM..OBS_DIM + 2]
    );
}

#[test]
fn turn_drills_start_at_the_feet_toward_the_ball_turn_once_and_end_early() {
    let mut cfg = flat();
    cfg.command.zero_share = 1.0; // the other episodes' commands are zero: told apart
    cfg.ball_distance = [3.0, 4.0];
    cfg.drill.share = 0.5;
    cfg.drill.turn_at_s = [1.5, 1.6];
    cfg.drill.turn_deg = [60.0, 70.0];
    cfg.drill.episode_s = 6.0;
    let n = 8;
    let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), n, 7, None, &cfg).expect("env");
    for i in 0..n {
        env.scenes_mut().scene_mut(i).override_kp("Ankle", 400.0);
    }
    let drills: Vec<bool> = (0..n).map(|i| env.runs[i].held.is_some()).collect();
    assert!(drills.iter().any(|d| *d) && drills.iter().any(|d| !*d), "{drills:?}");
    assert_eq!(env.counters.drills, drills.iter().filter(|d| **d).count() as u64);
    for (i, drill) in drills.iter().enumerate() {
        let s = env.state(i);
        let to = [s.ball_position[0] - s.base_position[0], s.ball_position[1] - s.base_position[1]];
        let (d, c) = (to[0].hypot(to[1]), env.command(i));
        if *drill {
            assert!((0.39..=0.71).contains(&d), "the ball at the feet: {d} m");
            let yaw = yaw_roll_pitch(s.base_orientation)[0];
            let bearing = dribble_task::evaluation::angle_diff(f64::from(to[1].atan2(to[0])), f64::from(yaw)).to_degrees();
            assert!(bearing.abs() <= 15.5, "bearing {bearing}°");
            assert!((0.8..=1.2).contains(&c[0].hypot(c[1])), "the test's speed: {c:?}");
            let off = dribble_task::evaluation::angle_diff(f64::from(c[1].atan2(c[0])), f64::from(to[1].atan2(to[0])));
            assert!(off.to_degrees().abs() <= 10.5, "toward the ball: {}°", off.to_degrees());
            let h = env.runs[i].held.expect("a held turn");
            assert!((75..=80).contains(&h.at_step) && (60.0..=70.0).contains(&h.angle.to_degrees().abs()), "{h:?}");
        } else {
            assert!((2.99..=4.01).contains(&d) && c == [0.0, 0.0], "as without drills: {d} m, {c:?}");
        }
    }
    // A drill ends as a time-out at its 6 s (unless it falls first); the others run on to 20 s.
    let mut b = StepBuffers::new(&DRIBBLE.layout(1, n));
    let mut ended = vec![None; n];
    for k in 1..=policy_steps(6.0) + 5 {
        env.step(&mut b.slices());
        for (i, e) in ended.iter_mut().enumerate() {
            if e.is_none() && b.terminated[i] + b.truncated[i] > 0.0 {
                *e = Some((k, b.truncated[i] == 1.0));
            }
        }
    }
    for i in 0..n {
        match (drills[i], ended[i]) {
            (true, Some((k, true))) => assert_eq!(k, policy_steps(6.0), "env {i}"),
            (true, Some((_, false))) | (false, None) => {}
            (d, e) => panic!("env {i}: drill {d}, ended {e:?}"),
        }
    }
    assert!(drills.iter().zip(&ended).any(|(d, e)| *d && matches!(e, Some((_, true)))), "{ended:?}");
}

#[test]
fn held_turn_episodes_turn_their_command_once_and_report_the_turn_metrics() {
    let mut cfg = flat();
    cfg.command.zero_share = 1.0; // the other episodes' commands are zero: told apart
    cfg.command.toward_ball_deg = 20.0;
    cfg.command.held_turn_share = 0.5;
    cfg.command.held_turn_at_s = [1.5, 1.6];
    cfg.command.held_turn_deg = [60.0, 70.0];
    cfg.episode_s = 6.0;
    let n = 8;
    let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), n, 5, None, &cfg).expect("env");
    // Stiff ankles: the T1 stands under a zero action past its turn (it falls in ~1.5 s
    // with the nominal ankle gains).
    for i in 0..n {
        env.scenes_mut().scene_mut(i).override_kp("Ankle", 400.0);
    }
    let held: Vec<bool> = (0..n).map(|i| env.runs[i].held.is_some()).collect();
    assert!(held.iter().any(|h| *h) && held.iter().any(|h| !*h), "{held:?}");
    let first: Vec<[f32; 2]> = (0..n).map(|i| env.command(i)).collect();
    for i in 0..n {
        assert_eq!(held[i], first[i] != [0.0, 0.0], "held-turn episodes start with a moving command");
    }
    let mut b = StepBuffers::new(&DRIBBLE.layout(1, n));
    let metric = |name: &str| DRIBBLE.episode_metrics.iter().position(|m| *m == name).expect("metric");
    let mut reported = vec![None; n];
    let mut turned_at: Vec<Option<u32>> = vec![None; n];
    let zero = vec![0.0; ACT_DIM];
    for _ in 0..policy_steps(6.0) {
        let before: Vec<[f32; 2]> = (0..n).map(|i| env.command(i)).collect();
        // `turn_window`'s gate on the step just taken: from the step after the turn, for the window.
        let window: Vec<bool> = (0..n)
            .map(|i| turned_at[i].is_some_and(|t| env.runs[i].steps >= t && env.runs[i].steps < t + policy_steps(TURN_WINDOW_S)))
            .collect();
        env.step(&mut b.slices());
        for i in 0..n {
            let ended = b.terminated[i] + b.truncated[i] > 0.0;
            if ended {
                if reported[i].is_none() {
                    let m = &b.episode_metrics[i * N_METRICS..(i + 1) * N_METRICS];
                    reported[i] = Some([m[metric("turn_completed")], m[metric("turn_error")], m[metric("turn_sign")]]);
                }
                continue;
            }
            if reported[i].is_some() {
                continue;
            }
            assert_eq!(env.reward_inputs(i, &zero).in_turn_window, window[i], "env {i} at step {}", env.runs[i].steps);
            let c = env.command(i);
            if c != before[i] {
                assert!(held[i], "only held-turn episodes change their command");
                let turn = dribble_task::evaluation::angle_diff(f64::from(c[1].atan2(c[0])), f64::from(before[i][1].atan2(before[i][0])));
                assert!((60.0 - 1e-3..=70.0 + 1e-3).contains(&turn.to_degrees().abs()), "turned {}°", turn.to_degrees());
                assert!((c[0].hypot(c[1]) - before[i][0].hypot(before[i][1])).abs() < 1e-5, "the speed is kept");
                let steps = env.runs[i].steps;
                assert!((75..=80).contains(&steps), "at 1.5–1.6 s: step {steps}");
                turned_at[i] = Some(steps);
            }
        }
    }
    assert_eq!(env.counters.turns, held.iter().filter(|h| **h).count() as u64, "one turn each");
    for i in 0..n {
        let m = reported[i].expect("every episode ended");
        if held[i] {
            // Falls with a zero action may come before the window ends; then not completed.
            assert!(m[0] == 0.0 || m[0] == 1.0, "{m:?}");
            assert_eq!(m[1].is_finite(), m[0] == 1.0, "{m:?}");
        } else {
            assert!(m.iter().all(|x| x.is_nan()), "episodes without a held turn: NaN, {m:?}");
        }
    }
}

#[test]
fn the_stage_2_config_moves_the_ball_close_narrows_the_view_and_changes_the_rewards() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/dribble-stage2.toml");
    let mut cfg = dribble_task::config::TrainConfig::from_toml(&std::fs::read_to_string(path).expect("stage-2 config")).expect("parse");
    let stage2 = cfg.env.dribble.clone();
    cfg.env.dribble = DribbleConfig { terrain: stage2.terrain.clone(), ..DribbleConfig::default() };
    cfg.curriculum.stage2 = Some(stage2.clone());
    let n = 6;
    let mut env = Dribble::new(&t1(), PolicyStep::of(&cfg.env), n, 3, None, &cfg.env.dribble).expect("env");
    let far = (0..n).map(|i| env.runs[i].start_distance).fold(f32::INFINITY, f32::min);
    assert!(far >= 9.0, "stage 1 spawns ~10 m away: {far}");
    let wide = env.camera().intrinsics.hfov_deg();
    env.switch_stage(2, &cfg).expect("switch");
    for i in 0..n {
        let d = env.runs[i].start_distance;
        assert!((0.49..=2.01).contains(&d), "stage 2 spawns within 2 m: {d}");
        assert_eq!(env.episodes.steps(i), 0, "every episode starts afresh");
    }
    let fov = env.camera().intrinsics.hfov_deg();
    assert!((fov - dribble_core::camera::Intrinsics::T1_D455.hfov_deg()).abs() < 1e-9 && wide > fov + 40.0, "{wide} → {fov}");
    assert_eq!(env.weights, stage2.rewards.as_array());
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    assert_eq!(env.weights[k("ref_joint_pos")], 0.0, "the reference-motion reward is removed");
    assert!(env.weights[k("ball_velocity_projected")] > 0.0);
    assert_eq!(env.counters.restarted, n as u64);
    assert_eq!(env.config().ball_lost_distance, 2.5);
    assert_eq!(env.weights[k("ball_close")], 4.0, "the ball at the feet");
    // And back (stage 1 is `env.dribble`); a terrain change is refused by name.
    env.switch_stage(1, &cfg).expect("switch back");
    assert!(env.runs[0].start_distance >= 9.0);
    let mut other = stage2;
    other.terrain.flat = 0.9;
    let e = env.apply_task(&other).expect_err("terrain");
    assert!(e.to_string().contains("env.dribble.terrain"), "{e}");
    // Tasks without stages refuse one.
    let mut p = crate::pendulum::Pendulum::new(1, 1);
    assert!(VecEnv::switch_stage(&mut p, 2, &cfg).expect_err("pendulum").to_string().contains("no curriculum stages"));
}

#[test]
fn toward_ball_commands_point_from_the_robot_through_the_ball_within_their_angle() {
    let mut cfg = flat();
    cfg.ball_distance = [1.0, 2.0];
    cfg.command.zero_share = 0.0;
    cfg.command.toward_ball_deg = 30.0;
    cfg.command.speed = [0.4, 0.8];
    let n = 16;
    let env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), n, 9, None, &cfg).expect("env");
    let mut widest = 0.0f32;
    for i in 0..n {
        let (s, c) = (env.state(i), env.command(i));
        let toward = (s.ball_position[1] - s.base_position[1]).atan2(s.ball_position[0] - s.base_position[0]);
        let off = dribble_task::evaluation::angle_diff(f64::from(c[1].atan2(c[0])), f64::from(toward)).abs().to_degrees() as f32;
        let speed = c[0].hypot(c[1]);
        assert!(off <= 30.01 && (0.4..=0.8).contains(&speed), "command {c:?}: {off}° off the ball's direction, {speed} m/s");
        widest = widest.max(off);
    }
    assert!(widest > 10.0, "the angle is drawn, not fixed: widest {widest}°");
}

#[test]
fn the_turn_curriculum_turns_the_command_left_and_right_within_its_angles() {
    let mut cfg = flat();
    cfg.command.zero_share = 0.0;
    cfg.command.toward_ball_deg = 30.0;
    cfg.command.speed = [0.5, 0.9];
    cfg.command.turn_share = 1.0;
    cfg.command.turn_deg = [45.0, 90.0];
    // A resample every other policy step (4 envs × 16 steps: 32 turns).
    cfg.command.resample_s = 0.04;
    let n = 4;
    let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), n, 3, None, &cfg).expect("env");
    let mut b = StepBuffers::new(&DRIBBLE.layout(1, n));
    let (mut left, mut right) = (0, 0);
    for _ in 0..16 {
        let before: Vec<[f32; 2]> = (0..n).map(|i| env.command(i)).collect();
        env.step(&mut b.slices());
        for (i, c0) in before.iter().enumerate() {
            if b.terminated[i] + b.truncated[i] > 0.0 {
                continue;
            }
            let c1 = env.command(i);
            if c1 == *c0 {
                continue;
            }
            let turn = dribble_task::evaluation::angle_diff(f64::from(c1[1].atan2(c1[0])), f64::from(c0[1].atan2(c0[0]))).to_degrees();
            assert!((45.0 - 1e-3..=90.0 + 1e-3).contains(&turn.abs()), "command {c0:?} → {c1:?}: turned {turn}°");
            assert!((0.5..=0.9).contains(&c1[0].hypot(c1[1])), "speed of {c1:?}");
            if turn > 0.0 {
                left += 1;
            } else {
                right += 1;
            }
        }
    }
    assert!(left > 5 && right > 5, "both ways: {left} left, {right} right");
    assert_eq!(env.counters.turns, (left + right) as u64);
}

#[test]
fn a_ball_farther_than_the_lost_distance_ends_the_episode_as_lost() {
    let mut cfg = flat();
    cfg.ball_distance = [3.0, 3.0];
    cfg.ball_lost_distance = 2.5;
    let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 1, 5, None, &cfg).expect("env");
    assert!((env.runs[0].start_distance - 3.0).abs() < 0.01);
    let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
    env.step(&mut b.slices());
    assert_eq!(b.terminated[0], 1.0, "3 m > 2.5 m: lost at once");
    let m = &b.episode_metrics;
    assert_eq!((m[3], m[7]), (0.0, 1.0), "not a fall, lost");
    assert!((m[6] - 3.0).abs() < 0.01, "start distance {}", m[6]);
    assert_eq!((env.counters.lost, env.counters.falls), (1, 0));
    // Off (0) in stage 1: the same start runs on.
    cfg.ball_lost_distance = 0.0;
    let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 1, 5, None, &cfg).expect("env");
    env.step(&mut b.slices());
    assert_eq!(b.terminated[0], 0.0);
}

#[test]
fn the_ball_assist_turns_a_ball_at_the_feet_toward_the_command_in_training_only_and_fades() {
    assert_eq!(turned_toward([1.0, 0.0], [0.0, 2.0], 0.1), [0.1f32.cos(), 0.1f32.sin()]);
    let r = turned_toward([0.0, -0.5], [3.0, -3.0], 1.0);
    assert!((r[0] - 0.5 * std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6 && (r[0] + r[1]).abs() < 1e-6, "45° right of it, reached: {r:?}");
    let mut cfg = flat();
    cfg.ball_distance = [0.5, 0.5];
    cfg.ball_bearing_deg = [0.0, 0.0];
    assert_eq!(assist_strength(&cfg, 0), 0.0, "off by default");
    cfg.ball_assist_rad_s = 10.0;
    cfg.ball_assist_fade_env_steps = 1000;
    assert_eq!([assist_strength(&cfg, 0), assist_strength(&cfg, 250), assist_strength(&cfg, 2000)], [1.0, 0.75, 0.0]);
    // The ball 0.2 m before the right foot rolling +x at 1 m/s under a +y command: one policy
    // step turns it toward +y by up to 10 rad/s × 20 ms = 0.2 rad (more than the physics'
    // own turn of a step, which the twin shows).
    let heading_after = |progress: Option<u64>| {
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 1, 5, None, &cfg).expect("env");
        let f = env.scenes().scene(0).foot_positions()[1];
        let z = env.state(0).ball_position[2];
        env.place_ball(0, [f[0] + 0.2, f[1], z]);
        env.scenes_mut().set_ball_linvel(0, [1.0, 0.0, 0.0]);
        env.scenes.state_into(0, &mut env.states[0]);
        env.set_command(0, [0.0, 0.8]);
        if let Some(n) = progress {
            env.set_training_progress(n);
        }
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
        env.step(&mut b.slices());
        let v = env.state(0).ball_linvel;
        (v[1].atan2(v[0]), env.counters.assists)
    };
    let (outside, n0) = heading_after(None);
    let (faded, n1) = heading_after(Some(1000));
    let (full, n2) = heading_after(Some(0));
    let (half, n3) = heading_after(Some(500));
    assert_eq!((n0, n1, n2, n3), (0, 0, 1, 1), "assisted steps counted, none outside training or faded");
    assert!((outside - faded).abs() < 1e-6, "never told and faded out run alike: {outside} {faded}");
    assert!((full - outside - 0.2).abs() < 0.02, "turned 0.2 rad more: {full} against {outside}");
    assert!((half - outside - 0.1).abs() < 0.02, "half-way faded, half the turn: {half} against {outside}");
}

#[test]
fn ball_kicks_change_the_ball_s_velocity_in_training_only_and_are_counted() {
    let mut cfg = flat();
    cfg.ball_distance = [1.0, 1.0];
    cfg.ball_bearing_deg = [0.0, 0.0];
    cfg.ball_kick_probability = 1.0;
    cfg.ball_kick_m_s = 0.3;
    // Ten policy steps with the robot's actions zero: the ball's velocity and the kicks.
    let run = |training: bool, kicks: f32| {
        let mut cfg = cfg.clone();
        cfg.ball_kick_probability = kicks;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 2, 5, None, &cfg).expect("env");
        if training {
            env.set_training_progress(0);
        }
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, 2));
        let mut speeds = Vec::new();
        for _ in 0..10 {
            env.step(&mut b.slices());
            let v = env.state(0).ball_linvel;
            speeds.push(v[0].hypot(v[1]));
        }
        (speeds, env.counters.kicks, env.counts().get(dribble_core::env_counts::EnvCount::BallKicks))
    };
    let (quiet, n_quiet, _) = run(true, 0.0);
    let (eval, n_eval, _) = run(false, 1.0);
    let (kicked, n, counted) = run(true, 1.0);
    assert_eq!((n_quiet, n_eval), (0, 0), "none when off or outside training");
    assert_eq!(quiet, eval, "outside training a kick probability changes nothing");
    assert_eq!((n, counted), (20, 20), "probability 1: every env every step, counted");
    assert!(quiet.iter().all(|s| *s < 0.05), "the ball 1 m ahead stays put: {quiet:?}");
    let moved = kicked.iter().copied().fold(0.0f32, f32::max);
    assert!(moved > 0.05 && moved < 10.0 * 0.3 * 2f32.sqrt(), "kicked ball speeds {kicked:?}");
}

#[test]
fn without_active_sensing_the_head_stays_at_its_default_and_the_camera_terms_are_off() {
    let mut cfg = flat();
    cfg.active_sensing = false;
    let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 1, 3, None, &cfg).expect("env");
    let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
    b.action.fill(0.0);
    b.action[0] = 1.0;
    b.action[1] = 1.0;
    for _ in 0..20 {
        env.step(&mut b.slices());
    }
    let s = env.state(0);
    assert!(s.q[0].abs() < 0.02 && s.q[1].abs() < 0.02, "head at {:?}", &s.q[..2]);
    let k = |n: &str| DRIBBLE.reward_terms.iter().position(|t| *t == n).expect("term");
    assert_eq!((b.reward_terms[k("ball_in_view")], b.reward_terms[k("ball_centered")]), (0.0, 0.0));
    assert_eq!(b.action[0], 1.0, "the rollout keeps the policy's action");
}

#[test]
fn the_head_moves_by_its_own_action_scale() {
    // A full pitch action holds the head at head_action_scale rad down (the legs keep 0.4).
    let pitch_for = |scale: f32| {
        let mut cfg = flat();
        cfg.head_action_scale = scale;
        let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 1, 3, None, &cfg).expect("env");
        let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
        b.action.fill(0.0);
        b.action[1] = 1.0;
        for _ in 0..25 {
            env.step(&mut b.slices());
        }
        env.state(0).q[1]
    };
    let (low, high) = (pitch_for(0.4), pitch_for(1.0));
    assert!((low - 0.4).abs() < 0.05, "head pitch {low} rad at scale 0.4");
    assert!((high - 1.0).abs() < 0.08, "head pitch {high} rad at scale 1.0");
}

#[test]
fn a_fall_terminates_and_reports_the_episode() {
    let cfg = flat();
    let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 1, 5, None, &cfg).expect("env");
    let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
    let ended = (1..=400).find(|_| {
        env.step(&mut b.slices());
        b.terminated[0] == 1.0 || b.truncated[0] == 1.0
    });
    let k = ended.expect("zero action falls");
    assert_eq!(b.terminated[0], 1.0, "a fall, not a time-out, after {k} steps");
    let m = &b.episode_metrics;
    assert!(m[0] > 8.0, "still far from the ball: {}", m[0]);
    assert_eq!((m[1], m[3]), (0.0, 1.0), "not reached, fell");
    assert!((m[5] - k as f32 * 0.02).abs() < 1e-4, "seconds {}", m[5]);
    assert_eq!(env.counters.falls, 1);
}

#[test]
fn with_feedforward_the_targets_follow_the_clock_s_reference_under_a_zero_action() {
    let mut cfg = flat();
    cfg.gait_feedforward = 1.0;
    let mut env = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 1, 3, None, &cfg).expect("env");
    let mut b = StepBuffers::new(&DRIBBLE.layout(1, 1));
    // 10 steps: t = 0.2 s, a quarter of the 0.8 s period, s = 1: the right leg swings fully.
    for _ in 0..10 {
        env.step(&mut b.slices());
    }
    let (s, d) = (env.state(0), &env.scenes().scene(0).nominal().default_pose);
    let [rh, rk, ra] = env.joints.legs[1];
    let [lh, ..] = env.joints.legs[0];
    assert!((s.targets[rh] - (d[rh] - 0.17)).abs() < 1e-5, "right hip target {} vs default {}", s.targets[rh], d[rh]);
    assert!((s.targets[rk] - (d[rk] + 0.34)).abs() < 1e-5 && (s.targets[ra] - (d[ra] - 0.17)).abs() < 1e-5);
    assert!((s.targets[lh] - d[lh]).abs() < 1e-5, "the left leg stands");
    // Without feedforward (the paper's), a zero action keeps the default pose.
    let mut plain = Dribble::new(&t1(), PolicyStep::of(&dribble_task::config::EnvConfig::default()), 1, 3, None, &flat()).expect("env");
    for _ in 0..10 {
        plain.step(&mut b.slices());
    }
    assert!((plain.state(0).targets[rh] - d[rh]).abs() < 1e-5);
}
