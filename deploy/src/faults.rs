//! The faults `robot-faults` injects into the robot's state and ball messages on their way to
//! deploy: one draw per message against the configured rates, seeded, at most one fault per
//! message. The transport faults (drop, delay, duplicate, reorder) act on when and whether a
//! message arrives; the value faults corrupt one field; the header faults break the layout
//! check. [`Injector`] decides and corrupts; the binary does the timing and the relaying.

use dribble_core::rng::SplitMix;
use dribble_core::robot_io::{BallDetection, RobotState, DETECTION_POSITION, ROBOT_INTERFACE_VERSION};

/// One kind of fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    /// Not forwarded.
    Drop,
    /// Forwarded later, by a uniform draw up to the delay bound (its stamp kept).
    Delay,
    /// Forwarded twice.
    Duplicate,
    /// Held back and forwarded after the next message of its kind.
    Reorder,
    /// One float field NaN.
    Nan,
    /// One float field ±infinity.
    Inf,
    /// One field finite but far out of its range (a joint 3 rad past its limit, 10⁴ rad/s, a
    /// zero quaternion; a ball behind the camera or 10⁶ m away, a confidence of 7).
    OutOfRange,
    /// Another interface version in the header.
    Version,
    /// A wrong size in the header.
    Size,
    /// Another joint count (states only).
    Joints,
    /// Stamped 10 s in the future.
    Stamp,
}

impl Fault {
    /// Every kind, in the order of the draw and of `summary.toml`.
    pub const ALL: [Self; 11] = [
        Self::Drop,
        Self::Delay,
        Self::Duplicate,
        Self::Reorder,
        Self::Nan,
        Self::Inf,
        Self::OutOfRange,
        Self::Version,
        Self::Size,
        Self::Joints,
        Self::Stamp,
    ];

    /// The name in `--rate` and `summary.toml`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Drop => "drop",
            Self::Delay => "delay",
            Self::Duplicate => "duplicate",
            Self::Reorder => "reorder",
            Self::Nan => "nan",
            Self::Inf => "inf",
            Self::OutOfRange => "out_of_range",
            Self::Version => "version",
            Self::Size => "size",
            Self::Joints => "joints",
            Self::Stamp => "stamp",
        }
    }

    /// The kind named `name`.
    pub fn from_name(name: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|f| f.name() == name)
            .ok_or_else(|| format!("unknown fault {name:?}: one of {}", Self::ALL.map(Self::name).join(", ")))
    }

    /// Its place in [`Fault::ALL`] (the index of its rate and count).
    fn index(self) -> usize {
        Self::ALL.iter().position(|g| *g == self).expect("every kind is in ALL")
    }

    /// Whether this kind applies to ball detections (all but `joints`).
    #[must_use]
    pub fn applies_to_ball(self) -> bool {
        self != Self::Joints
    }
}

/// Per-message probability of each kind, [`Fault::ALL`] order; their sum at most 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rates(pub [f64; 11]);

impl Rates {
    /// Every kind at `p`.
    #[must_use]
    pub fn all(p: f64) -> Self {
        Self([p; 11])
    }

    /// The rate of `f`, mutably.
    pub fn of_mut(&mut self, f: Fault) -> &mut f64 {
        &mut self.0[f.index()]
    }

    /// Refuses rates outside [0, 1] or summing over 1, naming them.
    pub fn validate(&self) -> Result<(), String> {
        for (f, p) in Fault::ALL.iter().zip(self.0) {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("rate of {} = {p} is not allowed: 0 to 1 per message", f.name()));
            }
        }
        let sum: f64 = self.0.iter().sum();
        if sum > 1.0 + 1e-9 {
            return Err(format!("the rates sum to {sum:.3}: at most 1 (one fault per message)"));
        }
        Ok(())
    }
}

/// Counts by kind, [`Fault::ALL`] order.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Counts(pub [u64; 11]);

impl Counts {
    /// Counts `f`.
    pub fn count(&mut self, f: Fault) {
        self.0[f.index()] += 1;
    }

    /// The count of `f`.
    #[must_use]
    pub fn of(&self, f: Fault) -> u64 {
        self.0[f.index()]
    }
}

/// Decides each message's fault and applies the value and header faults.
#[derive(Debug, Clone)]
pub struct Injector {
    rates: Rates,
    rng: SplitMix,
}

impl Injector {
    /// An injector at `rates` from `seed`.
    #[must_use]
    pub fn new(rates: Rates, seed: u64) -> Self {
        Self { rates, rng: SplitMix::new(seed) }
    }

    /// Uniform in [lo, hi) from the injector's stream (delays, outages).
    pub fn uniform(&mut self, lo: f32, hi: f32) -> f32 {
        self.rng.uniform(lo, hi)
    }

    /// The fault of the next message (`None`: forwarded as it is); `ball`: a detection, for
    /// which `joints` never fires (its share is forwarded as it is).
    pub fn draw(&mut self, ball: bool) -> Option<Fault> {
        let u = f64::from(self.rng.uniform(0.0, 1.0));
        let mut acc = 0.0;
        for (f, p) in Fault::ALL.iter().zip(self.rates.0) {
            acc += p;
            if u < acc {
                return (!ball || f.applies_to_ball()).then_some(*f);
            }
        }
        None
    }

    fn bad_float(&mut self, f: Fault) -> f32 {
        match f {
            Fault::Nan => f32::NAN,
            _ if self.rng.below(2) == 0 => f32::INFINITY,
            _ => f32::NEG_INFINITY,
        }
    }

    /// Applies a value or header fault to a state of `n` joints whose upper limits are
    /// `limits_hi` (the transport faults leave it as it is).
    pub fn corrupt_state(&mut self, s: &mut RobotState, f: Fault, limits_hi: &[f32]) {
        let n = limits_hi.len().max(1);
        match f {
            Fault::Nan | Fault::Inf => {
                let x = self.bad_float(f);
                match self.rng.below(6) {
                    0 => s.q[self.rng.below(n)] = x,
                    1 => s.dq[self.rng.below(n)] = x,
                    2 => s.tau[self.rng.below(n)] = x,
                    3 => s.imu_quat_xyzw[self.rng.below(4)] = x,
                    4 => s.imu_gyro[self.rng.below(3)] = x,
                    _ => s.imu_acc[self.rng.below(3)] = x,
                }
            }
            Fault::OutOfRange => match self.rng.below(4) {
                0 => {
                    let k = self.rng.below(n);
                    s.q[k] = limits_hi.get(k).copied().unwrap_or(0.0) + 3.0;
                }
                1 => s.dq[self.rng.below(n)] = 1e4,
                2 => s.imu_gyro[self.rng.below(3)] = -1e30,
                _ => s.imu_quat_xyzw = [0.0; 4],
            },
            Fault::Version => s.header.version = ROBOT_INTERFACE_VERSION + 98,
            Fault::Size => s.header.size += 8,
            Fault::Joints => s.n_joints = if s.n_joints == 12 { 14 } else { 12 },
            Fault::Stamp => s.header.stamp_ns += 10_000_000_000,
            Fault::Drop | Fault::Delay | Fault::Duplicate | Fault::Reorder => {}
        }
    }

    /// Applies a value or header fault to a detection (a "no ball" frame hit by a value fault
    /// becomes a found one with the bad value, so that the fault reaches a field deploy reads).
    pub fn corrupt_detection(&mut self, d: &mut BallDetection, f: Fault) {
        let found = |d: &mut BallDetection| {
            if d.kind != DETECTION_POSITION {
                (d.kind, d.confidence, d.position) = (DETECTION_POSITION, 0.9, [0.0, 0.3, 2.0]);
            }
        };
        match f {
            Fault::Nan | Fault::Inf => {
                found(d);
                let x = self.bad_float(f);
                match self.rng.below(4) {
                    3 => d.confidence = x,
                    k => d.position[k] = x,
                }
            }
            Fault::OutOfRange => {
                found(d);
                match self.rng.below(3) {
                    0 => d.position[2] = -1.0,
                    1 => d.position = [0.0, 0.0, 1e6],
                    _ => d.confidence = 7.0,
                }
            }
            Fault::Version => d.header.version = ROBOT_INTERFACE_VERSION + 98,
            Fault::Size => d.header.size += 8,
            Fault::Stamp => d.capture_ns += 10_000_000_000,
            Fault::Joints | Fault::Drop | Fault::Delay | Fault::Duplicate | Fault::Reorder => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checks::{check_detection, check_state, Refusal};
    use dribble_core::robot_io::RobotMessage;
    use dribble_core::robot_model::RobotModel;

    #[test]
    fn the_draw_follows_the_rates_and_one_seed_replays() {
        let mut rates = Rates::all(0.0);
        *rates.of_mut(Fault::Drop) = 0.25;
        *rates.of_mut(Fault::Joints) = 0.25;
        let mut a = Injector::new(rates, 3);
        let mut counts = Counts::default();
        let n = 40_000;
        for _ in 0..n {
            if let Some(f) = a.draw(false) {
                counts.count(f);
            }
        }
        for f in [Fault::Drop, Fault::Joints] {
            let share = counts.of(f) as f64 / f64::from(n);
            assert!((share - 0.25).abs() < 0.01, "{f:?}: {share}");
        }
        assert_eq!(counts.0.iter().sum::<u64>(), counts.of(Fault::Drop) + counts.of(Fault::Joints));
        // Detections never get the joint fault.
        assert!((0..1000).all(|_| a.draw(true) != Some(Fault::Joints)));
        let replay = |seed| (0..100).map(|_| Injector::new(rates, seed).draw(false)).collect::<Vec<_>>();
        assert_eq!(replay(9), replay(9));
    }

    #[test]
    fn bad_rates_are_refused_by_name() {
        let mut r = Rates::all(0.1);
        assert!(r.validate().expect_err("over 1").contains("sum to 1.100"));
        r = Rates::all(0.0);
        *r.of_mut(Fault::Delay) = 1.5;
        assert!(r.validate().expect_err("1.5").contains("delay = 1.5"));
        assert!(Fault::from_name("wobble").expect_err("unknown").contains("out_of_range"));
        assert_eq!(Fault::from_name("out_of_range"), Ok(Fault::OutOfRange));
    }

    /// Every value and header fault, applied to a healthy message, is one deploy refuses —
    /// by the kind the fault stands for (the header ones by the transport's version check).
    #[test]
    fn every_corruption_is_one_deploy_refuses_by_its_kind() {
        let m = RobotModel::load(&std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml")).expect("robot");
        let hi: Vec<f32> = m.limits.iter().map(|l| l[1]).collect();
        let mut ok = RobotState::zeroed();
        ok.n_joints = 14;
        ok.q[..14].copy_from_slice(&m.default_pose);
        ok.imu_quat_xyzw = [0.0, 0.0, 0.0, 1.0];
        let mut d_ok = BallDetection::zeroed();
        let now = 1_000_000_000;
        let mut inj = Injector::new(Rates::all(0.0), 1);
        for _ in 0..200 {
            for (f, want) in [
                (Fault::Nan, Refusal::NonFinite),
                (Fault::Inf, Refusal::NonFinite),
                (Fault::OutOfRange, Refusal::OutOfRange),
                (Fault::Joints, Refusal::Joints),
                (Fault::Stamp, Refusal::Stamp),
            ] {
                let mut s = ok;
                inj.corrupt_state(&mut s, f, &hi);
                assert_eq!(check_state(&m, &s, now), Err(want), "{f:?}: {s:?}");
                if f.applies_to_ball() {
                    let mut d = d_ok;
                    inj.corrupt_detection(&mut d, f);
                    assert_eq!(check_detection(&d, now), Err(want), "{f:?}: {d:?}");
                }
            }
            for f in [Fault::Version, Fault::Size] {
                let mut s = ok;
                inj.corrupt_state(&mut s, f, &hi);
                let mut d = d_ok;
                inj.corrupt_detection(&mut d, f);
                assert!(s.header != ok.header && d.header != d_ok.header, "{f:?}");
            }
            d_ok.kind = if d_ok.kind == 0 { DETECTION_POSITION } else { 0 };
            (d_ok.confidence, d_ok.position) = (0.9, [0.2, 0.1, 3.0]);
        }
    }
}
