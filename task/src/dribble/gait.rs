//! The gait clock (the periodic-reward phase of each leg) and the reference leg motion the
//! feedforward term adds to the action; the legs found in a robot's joint names.

/// The gait clock: one phase φ = t / period (mod 1), s = sin 2πφ. The left leg swings on the
/// negative half-wave, the right on the positive one (humanoid-gym's `compute_ref_state`); both
/// stand while |s| < 0.1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitClock {
    /// Period, s.
    pub period_s: f32,
    /// Hip-pitch swing at |s| = 1, rad.
    pub amplitude: f32,
}

/// |s| below this is double support (no reference swing, both feet in stance).
pub const DOUBLE_SUPPORT: f32 = 0.1;

impl GaitClock {
    /// sin 2πφ and cos 2πφ at time `t` s.
    #[must_use]
    pub fn sin_cos(&self, t: f32) -> (f32, f32) {
        let phase = (t / self.period_s).fract();
        (std::f32::consts::TAU * phase).sin_cos()
    }

    /// Swing magnitudes (left, right) in [0, 1] at time `t`.
    #[must_use]
    pub fn swing(&self, t: f32) -> (f32, f32) {
        let (s, _) = self.sin_cos(t);
        if s.abs() < DOUBLE_SUPPORT {
            (0.0, 0.0)
        } else {
            ((-s).max(0.0), s.max(0.0))
        }
    }

    /// Which feet should be on the ground (left, right) at time `t`.
    #[must_use]
    pub fn stance(&self, t: f32) -> (bool, bool) {
        let (s, _) = self.sin_cos(t);
        if s.abs() < DOUBLE_SUPPORT {
            (true, true)
        } else {
            (s >= 0.0, s < 0.0)
        }
    }

    /// Reference offsets from the default pose of (hip pitch, knee, ankle pitch) of a leg
    /// swinging with magnitude `m`: the T1's flexion signs (hip −, knee +, ankle −).
    #[must_use]
    pub fn leg_offsets(&self, m: f32) -> [f32; 3] {
        let a = self.amplitude * m;
        [-a, 2.0 * a, -a]
    }
}

/// The leg joints the gait reference moves, by name in the robot config: (hip pitch, knee,
/// ankle pitch) of the left and the right leg. Names are matched without case and with `_`
/// between the words: the T1's `Left_Hip_Pitch`, `Left_Knee_Pitch`, `Left_Ankle_Pitch` and the
/// G1's `left_hip_pitch_joint`, `left_knee_joint`, `left_ankle_pitch_joint` both match.
pub fn gait_legs(names: &[String]) -> Result<[[usize; 3]; 2], String> {
    let lower: Vec<String> = names.iter().map(|n| n.to_lowercase()).collect();
    let at = |side: &str, part: &str| {
        let prefix = format!("{side}_{part}");
        let found: Vec<usize> = lower.iter().enumerate().filter(|(_, n)| n.starts_with(&prefix)).map(|(k, _)| k).collect();
        match found.as_slice() {
            [k] => Ok(*k),
            [] => Err(format!("the dribble task needs a joint named {prefix}… (any case), among {names:?}")),
            _ => Err(format!("the dribble task needs one joint named {prefix}…, found {}", found.len())),
        }
    };
    let leg = |side: &str| -> Result<[usize; 3], String> { Ok([at(side, "hip_pitch")?, at(side, "knee")?, at(side, "ankle_pitch")?]) };
    Ok([leg("left")?, leg("right")?])
}

/// The clock's reference offsets from the default pose at time `t` into `out` (rad, one per
/// joint; 0 off the legs `legs`).
pub fn gait_reference(clock: &GaitClock, legs: &[[usize; 3]; 2], t: f32, out: &mut [f32]) {
    out.fill(0.0);
    let (sl, sr) = clock.swing(t);
    for (leg, m) in legs.iter().zip([sl, sr]) {
        for (k, off) in leg.iter().zip(clock.leg_offsets(m)) {
            out[*k] = off;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn the_clock_swings_the_legs_in_turn_and_stands_on_the_other_foot() {
        let clock = GaitClock { period_s: 0.8, amplitude: 0.17 };
        // A quarter period: s = 1, the right leg swings, the left stands.
        assert_eq!(clock.swing(0.2), (0.0, 1.0));
        assert_eq!(clock.stance(0.2), (true, false));
        // Three quarters: s = −1, the left swings.
        let (l, r) = clock.swing(0.6);
        assert!((l - 1.0).abs() < 1e-5 && r == 0.0);
        assert_eq!(clock.stance(0.6), (false, true));
        // Phase 0: double support.
        assert_eq!(clock.swing(0.0), (0.0, 0.0));
        assert_eq!(clock.stance(0.8), (true, true));
        assert_eq!(clock.leg_offsets(1.0), [-0.17, 0.34, -0.17]);
    }
    #[test]
    fn the_gait_legs_are_found_by_the_t1_s_and_the_g1_s_names() {
        let names = |v: &[&str]| v.iter().map(|s| (*s).to_owned()).collect::<Vec<_>>();
        let t1 = names(&[
            "AAHead_yaw",
            "Head_pitch",
            "Left_Hip_Pitch",
            "Left_Hip_Roll",
            "Left_Knee_Pitch",
            "Left_Ankle_Pitch",
            "Right_Hip_Pitch",
            "Right_Knee_Pitch",
            "Right_Ankle_Pitch",
        ]);
        assert_eq!(gait_legs(&t1), Ok([[2, 4, 5], [6, 7, 8]]));
        let g1 = names(&[
            "left_hip_pitch_joint",
            "left_hip_roll_joint",
            "left_knee_joint",
            "left_ankle_pitch_joint",
            "right_hip_pitch_joint",
            "right_knee_joint",
            "right_ankle_pitch_joint",
        ]);
        assert_eq!(gait_legs(&g1), Ok([[0, 2, 3], [4, 5, 6]]));
        let e = gait_legs(&g1[..4]).expect_err("no right leg");
        assert!(e.contains("right_hip_pitch"), "{e}");
    }
}
