//! The ball sensor (the virtual D455 of [`dribble_core::camera`] plus the perception pipeline:
//! field of view, detection rate, latency, noise, the held last detection and its history) and
//! the actor's observation builder — what the simulator and the deployment process must
//! compute the same way.

use nalgebra::{Point3, Vector3};

use dribble_core::camera::{isometry, BallPerception, Camera, PerceptionConfig};

use super::frames::{dir_to_heading, yaw_roll_pitch};
use super::gait::GaitClock;
use super::BallFrame;
use crate::spec::{dribble_for_joints, ObsWriter, DRIBBLE};

/// Where the camera sees the ball now: its pixel, or `None` when the ball is outside the view
/// (behind, beyond range or off the image).
#[must_use]
pub fn ball_pixel(camera: &Camera, camera_position: [f32; 3], camera_orientation: [f32; 4], ball: [f32; 3]) -> Option<(f64, f64)> {
    let pose = isometry(camera_position, camera_orientation);
    let [x, y, z] = ball.map(f64::from);
    camera.sees(&pose, &Point3::new(x, y, z)).map(|p| (p.x, p.y))
}

/// The ball's pixel offset from the image centre over the half-diagonal (0 at the centre, 1
/// at a corner).
#[must_use]
pub fn centre_offset(camera: &Camera, pixel: (f64, f64)) -> f32 {
    let k = &camera.intrinsics;
    let (du, dv) = (pixel.0 - k.width / 2.0, pixel.1 - k.height / 2.0);
    ((du * du + dv * dv).sqrt() / (0.5 * (k.width * k.width + k.height * k.height).sqrt())) as f32
}

/// The ball as the policy perceives it: detections from the camera at its rate, delivered
/// after the latency with noise, in the heading frame of the robot at capture; held out of
/// view; with the last 15 steps of history.
#[derive(Debug, Clone)]
pub struct BallSensor {
    /// The camera.
    pub camera: Camera,
    /// The perception pipeline.
    pub perception: BallPerception,
}

impl BallSensor {
    /// A sensor with nothing detected yet (held position 0, not in view).
    #[must_use]
    pub fn new(camera: Camera, cfg: PerceptionConfig) -> Self {
        Self { camera, perception: BallPerception::new(cfg, Vector3::zeros()) }
    }

    /// Advances to episode time `t` (s). `visible`: whether the camera sees the ball now
    /// (frames captured since the last call are taken of the present state); `ball_heading`:
    /// the true ball in the heading frame; `noise` draws standard normals.
    pub fn step(&mut self, t: f64, visible: bool, ball_heading: [f32; 2], noise: impl FnMut() -> f64) {
        let b = Vector3::new(f64::from(ball_heading[0]), f64::from(ball_heading[1]), 0.0);
        self.perception.step(t, |_| visible.then_some(b), noise);
    }
}

/// Everything the dribbling actor observes, raw (the builder applies the table's scales).
#[derive(Debug, Clone, Copy)]
pub struct ActorInputs<'a> {
    /// Target ball velocity, world frame, m/s.
    pub command: [f32; 2],
    /// Joint positions minus the default pose, rad.
    pub joint_pos_rel: &'a [f32],
    /// Joint velocities, rad/s.
    pub joint_vel: &'a [f32],
    /// Base orientation, quaternion xyzw.
    pub base_orientation: [f32; 4],
    /// Base angular velocity in the base frame, rad/s.
    pub base_angvel: [f32; 3],
    /// The ball as perceived.
    pub ball: &'a BallPerception,
    /// Episode time, s (drives the clock).
    pub t: f32,
    /// The clock.
    pub clock: GaitClock,
    /// The previous action.
    pub last_action: &'a [f32],
    /// The frame of the ball's position and history (`env.dribble.ball_frame`).
    pub ball_frame: BallFrame,
    /// `env.dribble.ball_shift_m`.
    pub ball_shift_m: f32,
}

/// Writes the dribbling actor's observation (`DRIBBLE.actor_terms`) into `out`.
pub fn write_actor_obs(inp: &ActorInputs<'_>, out: &mut [f32]) {
    let (s, c) = inp.clock.sin_cos(inp.t);
    let p = inp.ball.position();
    let euler = yaw_roll_pitch(inp.base_orientation);
    let spec = dribble_for_joints(inp.joint_pos_rel.len()).unwrap_or(DRIBBLE);
    let mut w = ObsWriter::new(out, spec.actor_terms);
    // The command is a world-frame ball velocity (the paper's); the actor sees it turned into
    // the heading frame, the frame of everything else it sees about the ball. Yaw stays
    // observed, so no information is lost: an MLP would otherwise have to learn the rotation
    // from a wrapped angle (our first 10.9M stage-2 steps never read the command).
    let command = dir_to_heading(euler[0], [inp.command[0], inp.command[1], 0.0]);
    w.put("command", command);
    w.put("joint_pos", inp.joint_pos_rel.iter().copied());
    w.put("joint_vel", inp.joint_vel.iter().copied());
    w.put("base_euler", euler);
    w.put("base_angvel", inp.base_angvel);
    // In the frame of now: turned by the yaw since capture (about z; the entries are planar).
    let now = f64::from(euler[0]);
    let speed = command[0].hypot(command[1]);
    let shift = if speed > 1e-3 { -inp.ball_shift_m * command[1] / speed } else { 0.0 };
    let frame = |p: Vector3<f64>, yaw: f64| match inp.ball_frame {
        BallFrame::Capture => [p.x as f32, p.y as f32 + shift],
        BallFrame::Current => {
            let (s, c) = (yaw - now).sin_cos();
            [(c * p.x - s * p.y) as f32, (s * p.x + c * p.y) as f32 + shift]
        }
    };
    w.put("ball_position", frame(p, inp.ball.position_yaw()));
    w.put("ball_in_view", [if inp.ball.in_view() { 1.0 } else { 0.0 }]);
    w.put("ball_history", inp.ball.history_with_yaw().flat_map(|(h, yaw)| frame(*h, yaw)));
    w.put("clock", [s, -s]);
    w.put("clock_cos", [c]);
    w.put("last_action", inp.last_action.iter().copied());
    w.finish();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dribble::DribbleConfig;
    use crate::spec::BALL_HISTORY;
    /// An upright robot facing +x under a +x command, with `q` as joint positions, velocities
    /// and last action.
    fn upright_inputs<'a>(q: &'a [f32], ball: &'a BallPerception, t: f32) -> ActorInputs<'a> {
        ActorInputs {
            command: [1.0, 0.0],
            joint_pos_rel: q,
            joint_vel: q,
            base_orientation: [0.0, 0.0, 0.0, 1.0],
            base_angvel: [0.0; 3],
            ball,
            t,
            clock: GaitClock { period_s: 0.8, amplitude: 0.17 },
            last_action: q,
            ball_frame: BallFrame::Capture,
            ball_shift_m: 0.0,
        }
    }
    #[test]
    fn in_the_current_frame_a_still_ball_stays_still_while_the_robot_turns() {
        // The robot turns on the spot at 2.5 rad/s (the gait's sway at its fastest); the ball
        // lies still 2 m along world +x.
        let cfg = DribbleConfig::default();
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        let yaw_at = |k: u32| 0.05 * f64::from(k);
        let seen_at = |yaw: f64| [(2.0 * yaw.cos()) as f32, (-2.0 * yaw.sin()) as f32];
        let steps = BALL_HISTORY as u32 + 10;
        for k in 0..steps {
            sensor.perception.set_frame_yaw(yaw_at(k));
            sensor.step(f64::from(k) * 0.02, true, seen_at(yaw_at(k)), || 0.0);
        }
        let now = yaw_at(steps - 1);
        let (s, c) = ((now / 2.0).sin() as f32, (now / 2.0).cos() as f32);
        let q = [0.0; 14];
        let obs = |frame: BallFrame| {
            let inp = ActorInputs { base_orientation: [0.0, 0.0, s, c], ball_frame: frame, ..upright_inputs(&q, &sensor.perception, 0.0) };
            let mut out = vec![0.0; DRIBBLE.obs];
            write_actor_obs(&inp, &mut out);
            // A term's raw values (the writer scales them).
            let raw = |name: &str| {
                let mut at = 0;
                for t in DRIBBLE.actor_terms {
                    if t.name == name {
                        return out[at..at + t.width].iter().map(|x| x / t.scale).collect::<Vec<f32>>();
                    }
                    at += t.width;
                }
                panic!("no term {name}")
            };
            (raw("ball_position"), raw("ball_history"))
        };
        let expect = seen_at(now);
        let (p, h) = obs(BallFrame::Current);
        assert!((p[0] - expect[0]).abs() < 1e-4 && (p[1] - expect[1]).abs() < 1e-4, "{p:?} against {expect:?}");
        for e in h.chunks(2) {
            assert!((e[0] - expect[0]).abs() < 1e-4 && (e[1] - expect[1]).abs() < 1e-4, "every entry where the ball is now: {h:?}");
        }
        // In the capture frame the same ball sweeps across the history: 0.05 rad a step over
        // its 0.3 s (the 30 Hz frames held at 50 Hz: within a frame of that).
        let (_, h) = obs(BallFrame::Capture);
        let angle = |e: &[f32]| e[1].atan2(e[0]);
        let sweep = angle(&h[..2]) - angle(&h[h.len() - 2..]);
        let span = 0.05 * BALL_HISTORY as f64;
        assert!((f64::from(sweep) - span).abs() < 0.05 * 2.0, "{sweep} against {span}");
    }
    #[test]
    fn a_twelve_joint_robot_writes_the_twelve_joint_table() {
        let cfg = DribbleConfig::default();
        let sensor = BallSensor::new(cfg.camera(), cfg.perception());
        let q = [0.1; 12];
        let inp = upright_inputs(&q, &sensor.perception, 0.0);
        let mut out = vec![0.0; crate::spec::DRIBBLE_12.obs];
        write_actor_obs(&inp, &mut out);
        assert_eq!(out.len(), 80);
        assert_eq!(&out[2..14], &[0.1; 12], "joint_pos right after the command");
        assert_eq!(&out[68..], &[0.1; 12], "last_action last");
    }
    #[test]
    fn the_actor_observation_follows_the_table() {
        let cfg = DribbleConfig::default();
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        for k in 0..5 {
            sensor.step(f64::from(k) * 0.02, true, [2.0, -1.0], || 0.0);
        }
        let q = [0.1; 14];
        let inp = upright_inputs(&q, &sensor.perception, 0.2);
        let mut out = vec![0.0; DRIBBLE.obs];
        write_actor_obs(&inp, &mut out);
        assert_eq!(DRIBBLE.obs, 86);
        assert_eq!(&out[..2], &[1.0, 0.0]);
        // Turned 90° left, a +x world command is to the robot's right: (0, −1) in the heading frame.
        let (s45, c45) = (45f32.to_radians().sin(), 45f32.to_radians().cos());
        write_actor_obs(&ActorInputs { base_orientation: [0.0, 0.0, s45, c45], ..inp }, &mut out);
        assert!(out[0].abs() < 1e-6 && (out[1] + 1.0).abs() < 1e-6, "{:?}", &out[..2]);
        // ball_position after command 2, joints 28, euler 3, angvel 3: offset 36, scale 0.2.
        assert!((out[36] - 0.4).abs() < 1e-6 && (out[37] + 0.2).abs() < 1e-6, "{:?}", &out[36..39]);
        assert_eq!(out[38], 1.0, "in view");
        // The clock at a quarter period: sin 1, −sin −1, cos 0.
        assert!((out[69] - 1.0).abs() < 1e-6 && (out[70] + 1.0).abs() < 1e-6 && out[71].abs() < 1e-6, "{:?}", &out[69..72]);
    }
    #[test]
    fn the_ball_shift_moves_the_seen_ball_against_the_command_s_side() {
        let cfg = DribbleConfig::default();
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        for k in 0..5 {
            sensor.step(f64::from(k) * 0.02, true, [0.3, 0.0], || 0.0);
        }
        let q = [0.1; 14];
        let base = upright_inputs(&q, &sensor.perception, 0.2);
        let obs = |command: [f32; 2], shift: f32| {
            let mut out = vec![0.0; DRIBBLE.obs];
            write_actor_obs(&ActorInputs { command, ball_shift_m: shift, ..base }, &mut out);
            out
        };
        // ball_position (offset 36) and the history (39..69, x and y in turn), scale 0.2: every
        // ball entry's y moved by the same shift, nothing else.
        let seen = |command: [f32; 2], shift: f32| {
            let (a, b) = (obs(command, 0.0), obs(command, shift));
            for (k, (x, y)) in a.iter().zip(&b).enumerate() {
                let ball_y = k == 37 || (39..69).contains(&k) && (k - 39) % 2 == 1;
                if !ball_y {
                    assert!((x - y).abs() < 1e-6, "entry {k}: {x} → {y}");
                }
            }
            let dy: Vec<f32> = (39..69).step_by(2).map(|k| (b[k + 1] - a[k + 1]) / 0.2).collect();
            assert!(dy.iter().all(|d| (d - dy[0]).abs() < 1e-5), "{dy:?}");
            [b[36] / 0.2, b[37] / 0.2, dy[0]]
        };
        let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
        // No shift, or a straight command: the ball where it is.
        assert!(close(seen([0.0, 1.0], 0.0), [0.3, 0.0, 0.0]), "{:?}", seen([0.0, 1.0], 0.0));
        assert!(close(seen([1.0, 0.0], 0.1), [0.3, 0.0, 0.0]), "{:?}", seen([1.0, 0.0], 0.1));
        // A command to the left: seen 0.1 m to the right; 45° right: 0.1·sin 45° to the left.
        assert!(close(seen([0.0, 0.5], 0.1), [0.3, -0.1, -0.1]), "{:?}", seen([0.0, 0.5], 0.1));
        let h = 0.1 * std::f32::consts::FRAC_1_SQRT_2;
        assert!(close(seen([0.7, -0.7], 0.1), [0.3, h, h]), "{:?}", seen([0.7, -0.7], 0.1));
        // A zero command: no side, no shift.
        assert!(close(seen([0.0, 0.0], 0.1), [0.3, 0.0, 0.0]), "{:?}", seen([0.0, 0.0], 0.1));
    }
    /// A head camera 0.96 m up at the origin, turned by `yaw` and tipped down by `pitch`
    /// (degrees): position and quaternion xyzw as the robot state reports them.
    fn head(yaw: f64, pitch: f64) -> ([f32; 3], [f32; 4]) {
        let q = nalgebra::UnitQuaternion::from_euler_angles(0.0, pitch.to_radians(), yaw.to_radians());
        ([0.0, 0.0, 0.96], [q.i as f32, q.j as f32, q.k as f32, q.w as f32])
    }
    #[test]
    fn balls_at_known_places_are_in_or_out_of_both_fields_of_view() {
        let real = DribbleConfig { fov_scale: 1.0, ..DribbleConfig::default() }.camera();
        let wide = DribbleConfig::default().camera();
        let sees = |cam: &Camera, (p, q): ([f32; 3], [f32; 4]), ball: [f32; 3]| ball_pixel(cam, p, q, ball).is_some();
        // Head level: 3 m ahead is in both; 1 m ahead (43° down) only in the doubled view
        // (vertical half-angles 29.2° and 58.5°).
        for (ball, in_real, in_wide) in [
            ([3.0, 0.0, 0.11], true, true),
            ([1.0, 0.0, 0.11], false, true),
            // 60° to the left at 4 m: outside the real 44.8° half-width, inside the 85°.
            ([2.0, 3.46, 0.11], false, true),
            // Behind: in neither.
            ([-3.0, 0.0, 0.11], false, false),
            // Beyond the 15 m range: in neither.
            ([16.0, 0.0, 0.11], false, false),
        ] {
            assert_eq!(sees(&real, head(0.0, 0.0), ball), in_real, "real D455, ball {ball:?}");
            assert_eq!(sees(&wide, head(0.0, 0.0), ball), in_wide, "doubled view, ball {ball:?}");
        }
        // Active sensing: the ball 1 m ahead enters the real view when the head pitches down
        // 40°; the ball 60° left when the head turns 50° left; turning away loses it.
        assert!(sees(&real, head(0.0, 40.0), [1.0, 0.0, 0.11]));
        assert!(sees(&real, head(50.0, 0.0), [2.0, 3.46, 0.11]));
        assert!(!sees(&wide, head(180.0, 0.0), [3.0, 0.0, 0.11]));
        // The image centre: a ball straight down the optical axis is at offset ~0.
        let px = ball_pixel(&real, [0.0, 0.0, 0.11], head(0.0, 0.0).1, [3.0, 0.0, 0.11]).expect("on the axis");
        assert!(centre_offset(&real, px) < 0.02, "{px:?}");
    }
    #[test]
    fn the_sensor_holds_the_last_detection_out_of_view_and_keeps_a_15_step_history() {
        let cfg = DribbleConfig { perception_noise_m: 0.0, ..DribbleConfig::default() };
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        assert_eq!(sensor.perception.history().count(), BALL_HISTORY);
        assert!(!sensor.perception.in_view(), "nothing detected before the first frame");
        // In view for 0.5 s with the ball moving away along x, then out of view.
        let x_at = |k: u32| 2.0 + 0.02 * k as f32;
        let mut last_seen = 0.0;
        for k in 0..50u32 {
            let t = f64::from(k) * 0.02;
            let visible = t < 0.5;
            sensor.step(t, visible, [x_at(k), 1.0], || 0.0);
            if sensor.perception.in_view() {
                // Frames captured in view keep arriving for one latency after the ball left.
                last_seen = sensor.perception.position().x;
            }
            if t > 0.6 {
                assert!(!sensor.perception.in_view(), "t {t}: the flag drops after the latency");
                assert_eq!(sensor.perception.position().x, last_seen, "t {t}: held at the last detection");
                // 0.3 s after the last delivery the whole history is the held value.
                let full = t > 0.52 + 0.3;
                assert!(!full || sensor.perception.history().all(|h| h.x == last_seen && h.y == 1.0), "t {t}: the history holds it too");
            }
        }
        assert!(last_seen > 2.0);
        // The history is oldest first: while the ball moves away, each entry is >= the one before.
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        for k in 0..30u32 {
            sensor.step(f64::from(k) * 0.02, true, [x_at(k), 0.0], || 0.0);
        }
        let h: Vec<f64> = sensor.perception.history().map(|p| p.x).collect();
        assert_eq!(h.len(), BALL_HISTORY);
        assert!(h.windows(2).all(|w| w[0] <= w[1]) && h[0] < h[BALL_HISTORY - 1], "{h:?}");
        assert_eq!(h[BALL_HISTORY - 1], sensor.perception.position().x, "the newest entry is the present observation");
    }
    #[test]
    fn detections_come_at_30_hz_with_the_latency() {
        let cfg = DribbleConfig { perception_noise_m: 0.0, perception_latency_s: 0.06, ..DribbleConfig::default() };
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        let mut changes = 0;
        let mut prev = f64::NAN;
        let mut first = None;
        for k in 0..150u32 {
            // 3 s of policy steps at 50 Hz, the ball's x the capture time.
            let t = f64::from(k) * 0.02;
            sensor.step(t, true, [t as f32, 0.0], || 0.0);
            let x = sensor.perception.position().x;
            if sensor.perception.in_view() {
                first.get_or_insert(t);
                // What is seen is at least the latency old, at most latency + one frame.
                let age = t - x;
                assert!((0.06 - 1e-6..=0.06 + 1.0 / 30.0 + 1e-6).contains(&age), "t {t}: age {age}");
                if x != prev {
                    changes += 1;
                }
                prev = x;
            }
        }
        assert!(first.is_some_and(|t| (0.06..0.08 + 1e-9).contains(&t)), "first detection at {first:?}");
        // ~2.9 s of deliveries at 30 Hz: 87 new values (one per frame).
        assert!((85..=89).contains(&changes), "{changes} updates");
        assert_eq!(sensor.perception.frames, 90, "frames captured in 3 s");
        // With noise: positions scatter around the truth with the configured σ.
        let cfg = DribbleConfig { perception_noise_m: 0.05, ..DribbleConfig::default() };
        let mut sensor = BallSensor::new(cfg.camera(), cfg.perception());
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut uniform = move || {
            // SplitMix64.
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut normal = move || (-2.0 * (1.0 - uniform()).ln()).sqrt() * (std::f64::consts::TAU * uniform()).cos();
        let mut dev = Vec::new();
        for k in 0..3000u32 {
            sensor.step(f64::from(k) * 0.02, true, [2.0, 0.0], &mut normal);
            if sensor.perception.in_view() {
                dev.push(sensor.perception.position().x - 2.0);
            }
        }
        let sd = (dev.iter().map(|d| d * d).sum::<f64>() / dev.len() as f64).sqrt();
        assert!((0.04..0.06).contains(&sd), "σ {sd}");
    }
}
