//! The virtual head camera and the ball perception built on it — one implementation for the
//! simulator and for the robot's deployment process (paper §III-C; choices and sources in
//! `../shared/reference/dribbling-peers.md` §1.6 and `robot-facts.md` §1.9).
//!
//! - [`Intrinsics`]: a pinhole camera. [`Intrinsics::T1_D455`] is the colour stream Booster's
//!   RoboCup demo runs on the T1's RealSense D455 (1280 × 720, fx 643.898, fy 643.216, cx 649.038,
//!   cy 357.21: HFOV 89.65°, VFOV 58.47°). [`Intrinsics::widened`] makes stage 1's "twice the
//!   field of view": both angles doubled, each capped at 170°, image size and principal point
//!   kept.
//! - [`Camera`]: intrinsics, a maximum range, and the optical frame (x right, y down, z forward)
//!   on the carrying body (the T1's head link H2: x forward, y left, z up), so the optical axis is
//!   the head's +x. A point is seen when it lies in front of the camera, within range, and
//!   projects inside the image.
//! - [`BallPerception`]: what the policy observes of the ball — frames captured at `rate_hz`, each
//!   delivered `latency_s` later with Gaussian position noise; out of view the observed position
//!   is held at the last delivered detection and the in-view flag is 0; plus a history of the
//!   observed position at every policy step.

use nalgebra::{Isometry3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A pinhole camera's image and focal lengths, pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Image width, px.
    pub width: f64,
    /// Image height, px.
    pub height: f64,
    /// Focal length along x, px.
    pub fx: f64,
    /// Focal length along y, px.
    pub fy: f64,
    /// Principal point x, px.
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

/// Largest field of view `widened` gives, degrees (a pinhole camera cannot see 180°).
pub const MAX_FOV_DEG: f64 = 170.0;

impl Intrinsics {
    /// The T1's D455 colour stream (robot-facts §1.9).
    pub const T1_D455: Intrinsics = Intrinsics { width: 1280.0, height: 720.0, fx: 643.898, fy: 643.216, cx: 649.038, cy: 357.21 };

    /// Horizontal field of view, degrees (about the principal point's column: 2·atan(w / 2fx)).
    #[must_use]
    pub fn hfov_deg(&self) -> f64 {
        2.0 * (self.width / (2.0 * self.fx)).atan().to_degrees()
    }

    /// Vertical field of view, degrees.
    #[must_use]
    pub fn vfov_deg(&self) -> f64 {
        2.0 * (self.height / (2.0 * self.fy)).atan().to_degrees()
    }

    /// The same image with each field-of-view angle multiplied by `factor` (capped at
    /// [`MAX_FOV_DEG`]): focal lengths shrink, size and principal point stay. Stage 1 uses 2.
    #[must_use]
    pub fn widened(&self, factor: f64) -> Intrinsics {
        let f = |size: f64, fov_deg: f64| size / (2.0 * ((fov_deg * factor).min(MAX_FOV_DEG).to_radians() / 2.0).tan());
        Intrinsics { fx: f(self.width, self.hfov_deg()), fy: f(self.height, self.vfov_deg()), ..*self }
    }

    /// The pixel a point in the optical frame (x right, y down, z forward, m) projects to, if it
    /// is in front of the camera and inside the image.
    #[must_use]
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        if p.z <= 1e-6 {
            return None;
        }
        let u = self.cx + self.fx * p.x / p.z;
        let v = self.cy + self.fy * p.y / p.z;
        ((0.0..=self.width).contains(&u) && (0.0..=self.height).contains(&v)).then(|| Point2::new(u, v))
    }

    /// The ray through pixel (u, v) at depth `z` (m) in the optical frame: the inverse of
    /// [`Self::project`], for a detection with a depth or a ground-plane intersection.
    #[must_use]
    pub fn unproject(&self, pixel: &Point2<f64>, z: f64) -> Point3<f64> {
        Point3::new((pixel.x - self.cx) / self.fx * z, (pixel.y - self.cy) / self.fy * z, z)
    }
}

/// A world pose from a position (m) and a unit quaternion (x, y, z, w), as the simulator's
/// state and the robot's IMU give them.
#[must_use]
pub fn isometry(position: [f32; 3], orientation_xyzw: [f32; 4]) -> Isometry3<f64> {
    let [x, y, z, w] = orientation_xyzw.map(f64::from);
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    Isometry3::from_parts(Translation3::new(f64::from(position[0]), f64::from(position[1]), f64::from(position[2])), q)
}

/// A camera mounted on a body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Image model.
    pub intrinsics: Intrinsics,
    /// Farther than this the ball is not detected, m.
    pub max_range: f64,
    /// The optical frame in the carrying body's frame.
    pub mount: Isometry3<f64>,
}

/// The rotation from the optical frame (x right, y down, z forward) to a body frame with x
/// forward, y left, z up (the optical axis is the body's +x).
#[must_use]
pub fn optical_to_body() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0))
}

impl Camera {
    /// The camera at `offset` (m, body frame) looking along the body's +x.
    #[must_use]
    pub fn forward_looking(intrinsics: Intrinsics, offset: [f64; 3], max_range: f64) -> Self {
        let mount = Isometry3::from_parts(
            Translation3::new(offset[0], offset[1], offset[2]),
            UnitQuaternion::from_rotation_matrix(&optical_to_body()),
        );
        Self { intrinsics, max_range, mount }
    }

    /// Where a world point is in the optical frame, given the carrying body's world pose.
    #[must_use]
    pub fn to_optical(&self, body_in_world: &Isometry3<f64>, p_world: &Point3<f64>) -> Point3<f64> {
        (body_in_world * self.mount).inverse_transform_point(p_world)
    }

    /// The pixel of a world point when the camera sees it (in front, within range, inside the
    /// image).
    #[must_use]
    pub fn sees(&self, body_in_world: &Isometry3<f64>, p_world: &Point3<f64>) -> Option<Point2<f64>> {
        let p = self.to_optical(body_in_world, p_world);
        if p.coords.norm() > self.max_range {
            return None;
        }
        self.intrinsics.project(&p)
    }
}

/// Settings of the ball perception.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerceptionConfig {
    /// Camera frames per second (the paper's detector: 30).
    pub rate_hz: f64,
    /// From capture to delivery, s.
    pub latency_s: f64,
    /// Standard deviation of the Gaussian noise on each coordinate of a detection, m.
    pub noise_std: f64,
    /// Policy steps of observed positions in the history (0.3 s at 50 Hz: 15).
    pub history: usize,
}

impl Default for PerceptionConfig {
    /// 30 Hz (the paper's detector), 40 ms latency and 2 cm noise (ours: the paper gives no
    /// figures; a 30 Hz frame plus transfer, and a ball-sized detection error at 1–3 m), a 0.3 s
    /// history at 50 Hz.
    fn default() -> Self {
        Self { rate_hz: 30.0, latency_s: 0.04, noise_std: 0.02, history: 15 }
    }
}

/// One env's perceived ball: detections in flight, the held observation and its history.
#[derive(Debug, Clone)]
pub struct BallPerception {
    cfg: PerceptionConfig,
    /// Captured and not yet delivered: (delivery time, position) — `None` for a frame without
    /// the ball in view.
    /// With the yaw of the heading frame it was captured in.
    in_flight: std::collections::VecDeque<(f64, Option<Vector3<f64>>, f64)>,
    held: Vector3<f64>,
    /// The yaw of the heading frame `held` is in, rad.
    held_yaw: f64,
    /// The yaw of the caller's heading frame now ([`Self::set_frame_yaw`]), rad.
    frame_yaw: f64,
    in_view: bool,
    /// Entries with the yaw of their heading frame.
    history: std::collections::VecDeque<(Vector3<f64>, f64)>,
    /// Frames captured with the ball in view.
    pub frames_seen: u64,
    /// Frames captured.
    pub frames: u64,
}

impl BallPerception {
    /// A perception that starts out knowing `initial` (robot frame) as its held position, not in
    /// view, the history filled with it.
    #[must_use]
    pub fn new(cfg: PerceptionConfig, initial: Vector3<f64>) -> Self {
        let history = std::iter::repeat_n((initial, 0.0), cfg.history).collect();
        Self {
            cfg,
            in_flight: Default::default(),
            held: initial,
            held_yaw: 0.0,
            frame_yaw: 0.0,
            in_view: false,
            history,
            frames_seen: 0,
            frames: 0,
        }
    }

    /// The yaw (rad, world) of the heading frame the positions given from now on are in: the
    /// robot's heading at capture in simulation, the IMU's at delivery on the robot. Only the
    /// `current` ball frame reads it (`env.dribble.ball_frame`).
    pub fn set_frame_yaw(&mut self, yaw: f64) {
        self.frame_yaw = yaw;
    }

    /// Advances to time `t` (s): captures every frame due up to `t` with `observe(capture time)`
    /// — the ball's position (robot frame) when the camera sees it then, else `None` — adds
    /// `noise()`-scaled noise (a standard normal draw per coordinate), delivers every frame whose
    /// latency has passed, and pushes the observed position onto the history (once per call:
    /// call it once per policy step).
    pub fn step(&mut self, t: f64, mut observe: impl FnMut(f64) -> Option<Vector3<f64>>, mut noise: impl FnMut() -> f64) {
        // Frame k is captured at k / rate_hz (computed, not summed: no drift).
        while self.frames as f64 / self.cfg.rate_hz <= t + 1e-9 {
            let at = self.frames as f64 / self.cfg.rate_hz;
            let seen = observe(at).map(|p| p + Vector3::new(noise(), noise(), noise()) * self.cfg.noise_std);
            self.frames += 1;
            self.frames_seen += u64::from(seen.is_some());
            self.in_flight.push_back((at + self.cfg.latency_s, seen, self.frame_yaw));
        }
        while self.in_flight.front().is_some_and(|(due, _, _)| *due <= t + 1e-9) {
            let (_, seen, yaw) = self.in_flight.pop_front().expect("front exists");
            match seen {
                Some(p) => {
                    self.held = p;
                    self.held_yaw = yaw;
                    self.in_view = true;
                }
                None => self.in_view = false,
            }
        }
        self.end_step();
    }

    /// On the robot: takes one delivered camera frame — the ball's position when the frame saw
    /// it, `None` when it did not (the in-view flag drops, the position is held). Call
    /// [`Self::end_step`] once per policy step after the frames of that step.
    pub fn deliver(&mut self, seen: Option<Vector3<f64>>) {
        self.frames += 1;
        self.frames_seen += u64::from(seen.is_some());
        match seen {
            Some(p) => {
                self.held = p;
                self.held_yaw = self.frame_yaw;
                self.in_view = true;
            }
            None => self.in_view = false,
        }
    }

    /// On the robot: no frame for too long (the camera stopped): not in view, position held.
    pub fn lose_sight(&mut self) {
        self.in_view = false;
    }

    /// On the robot: ends a policy step, pushing the held position onto the history (what
    /// [`Self::step`] does at its end in simulation).
    pub fn end_step(&mut self) {
        if self.cfg.history > 0 {
            self.history.pop_front();
            self.history.push_back((self.held, self.held_yaw));
        }
    }

    /// The observed ball position (robot frame; held while out of view).
    #[must_use]
    pub fn position(&self) -> Vector3<f64> {
        self.held
    }

    /// True when the newest delivered frame saw the ball.
    #[must_use]
    pub fn in_view(&self) -> bool {
        self.in_view
    }

    /// The yaw of the heading frame [`Self::position`] is in, rad.
    #[must_use]
    pub fn position_yaw(&self) -> f64 {
        self.held_yaw
    }

    /// Observed positions of the last `history` policy steps, oldest first.
    pub fn history(&self) -> impl Iterator<Item = &Vector3<f64>> {
        self.history.iter().map(|(p, _)| p)
    }

    /// [`Self::history`] with the yaw of each entry's heading frame.
    pub fn history_with_yaw(&self) -> impl Iterator<Item = (&Vector3<f64>, f64)> {
        self.history.iter().map(|(p, yaw)| (p, *yaw))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_t1_d455_stream_has_the_documented_field_of_view_and_twice_it_is_capped() {
        let k = Intrinsics::T1_D455;
        assert!((k.hfov_deg() - 89.65).abs() < 0.02 && (k.vfov_deg() - 58.47).abs() < 0.02, "{} × {}", k.hfov_deg(), k.vfov_deg());
        let w = k.widened(2.0);
        assert!((w.hfov_deg() - MAX_FOV_DEG).abs() < 1e-9, "179.3° capped: {}", w.hfov_deg());
        assert!((w.vfov_deg() - 2.0 * k.vfov_deg()).abs() < 1e-9, "{}", w.vfov_deg());
        assert_eq!((w.width, w.cx), (k.width, k.cx));
    }

    #[test]
    fn a_point_projects_where_the_pinhole_puts_it_and_back() {
        let k = Intrinsics::T1_D455;
        assert_eq!(k.project(&Point3::new(0.0, 0.0, 2.0)), Some(Point2::new(k.cx, k.cy)));
        assert_eq!(k.project(&Point3::new(0.0, 0.0, -2.0)), None, "behind the camera");
        let p = Point3::new(0.3, -0.2, 1.5);
        let px = k.project(&p).expect("in view");
        let back = k.unproject(&px, 1.5);
        assert!((back - p).norm() < 1e-12);
        // Just outside the horizontal field of view: tan(hfov/2)·z to the right, a bit more.
        let edge = (k.width - k.cx) / k.fx;
        assert!(k.project(&Point3::new(edge * 1.01, 0.0, 1.0)).is_none());
        assert!(k.project(&Point3::new(edge * 0.99, 0.0, 1.0)).is_some());
    }

    #[test]
    fn a_head_camera_sees_the_ball_ahead_not_behind_and_not_beyond_range() {
        let cam = Camera::forward_looking(Intrinsics::T1_D455, [0.0422, 0.0141, -0.0154], 8.0);
        // Head 0.96 m up, pitched down 30° (a positive pitch about +y tips +x down).
        let head =
            Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.96), UnitQuaternion::from_euler_angles(0.0, 30f64.to_radians(), 0.0));
        let ahead = Point3::new(1.0, 0.0, 0.11);
        let px = cam.sees(&head, &ahead).expect("a ball 1 m ahead is in view");
        assert!(px.y > Intrinsics::T1_D455.cy, "40° down from the camera, 10° below the axis: below the image centre: {px:?}");
        assert!(cam.sees(&head, &Point3::new(-1.5, 0.0, 0.11)).is_none(), "behind");
        assert!(cam.sees(&head, &Point3::new(0.2, 0.0, 0.11)).is_none(), "at the feet: below the 0.57 m near edge at 30°");
        assert!(cam.sees(&head, &Point3::new(9.0, 0.0, 0.11)).is_none(), "beyond range");
        assert!(cam.sees(&head, &Point3::new(1.5, 3.0, 0.11)).is_none(), "far to the left");
        // The same ball in the optical frame: in front (z > 0), left of the axis means x < 0.
        let p = cam.to_optical(&head, &Point3::new(1.5, 0.5, 0.11));
        assert!(p.z > 0.0 && p.x < 0.0, "{p:?}");
    }

    #[test]
    fn detections_arrive_at_30_hz_after_the_latency_and_are_held_out_of_view() {
        let cfg = PerceptionConfig { rate_hz: 30.0, latency_s: 0.05, noise_std: 0.0, history: 15 };
        let mut per = BallPerception::new(cfg, Vector3::zeros());
        let ball = |t: f64| Vector3::new(1.0 + t, 0.0, 0.0);
        let mut first_in_view = None;
        for k in 0..50u32 {
            let t = k as f64 * 0.02;
            // In view for the first 0.5 s of captures, then gone.
            per.step(t, |at| (at < 0.5).then(|| ball(at)), || 0.0);
            if per.in_view() && first_in_view.is_none() {
                first_in_view = Some(k);
            }
            if (0.1..0.5).contains(&t) {
                assert!(per.in_view(), "t {t}");
                // What is delivered is at most latency + one frame old.
                let age = (1.0 + t) - per.position().x;
                assert!((0.05 - 1e-9..=0.05 + 1.0 / 30.0 + 1e-9).contains(&age), "t {t}: age {age}");
            }
        }
        assert_eq!(first_in_view, Some(3), "the t = 0 frame arrives 50 ms later, at the policy step of t = 0.06 s");
        assert!(!per.in_view(), "out of view at the end");
        let held = per.position();
        assert!((held.x - ball(14.0 / 30.0).x).abs() < 1e-9, "held at the last frame that saw it (t = 14/30 s): {held:?}");
        assert_eq!(per.frames, 30, "30 frames in 1 s (t = 0 … 0.98)");
        assert_eq!(per.frames_seen, 15);
        let h: Vec<_> = per.history().collect();
        assert_eq!(h.len(), 15);
        assert!(h.iter().all(|p| **p == held), "0.3 s after the last sighting the history is all the held value");
    }

    #[test]
    fn detections_carry_the_configured_noise() {
        let cfg = PerceptionConfig { noise_std: 0.1, latency_s: 0.0, ..PerceptionConfig::default() };
        let mut per = BallPerception::new(cfg, Vector3::zeros());
        let mut draws = [1.0, -2.0, 0.5].into_iter().cycle();
        per.step(0.0, |_| Some(Vector3::new(2.0, 0.0, 0.0)), || draws.next().expect("cycle"));
        assert!((per.position() - Vector3::new(2.1, -0.2, 0.05)).norm() < 1e-12, "{:?}", per.position());
    }
}
