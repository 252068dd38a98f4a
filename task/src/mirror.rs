//! The left–right mirror of the dribbling task: the maps that take an actor observation and an
//! action of the robot to those of its mirror image in the world's x–z plane (y → −y). The
//! learner's symmetry loss (`ppo.mirror_coef`) asks the policy to act mirrored in the mirrored
//! state, so what it learns turning left it knows turning right.
//!
//! The rules follow from the frames (`docs/OBSERVATIONS.md`): a planar vector in the heading
//! frame keeps x and negates y; yaw and roll change sign, pitch does not; an angular velocity
//! (a pseudo-vector) negates x and z; the left and right joints of a pair trade places, and a
//! roll or yaw joint changes sign (the T1's and the G1's axes are the same on both sides, their
//! roll ranges mirror images — checked against the MJCF in the tests); the gait clock moves on
//! half a period, where the other leg swings (every clock value changes sign).

use std::path::Path;

use crate::spec::ObsTerm;

/// A signed permutation: `y[i] = sign[i] · x[source[i]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mirror {
    /// Which input each output takes.
    pub source: Vec<usize>,
    /// ±1 per output.
    pub sign: Vec<f32>,
}

/// Why a mirror could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MirrorError {
    /// A joint named left (or right) whose counterpart is not in the list.
    #[error("joint {0:?} has no mirror joint in the robot's list (its name with left and right swapped)")]
    Unpaired(String),
    /// An observation term without a mirror rule.
    #[error("observation term {0:?} has no mirror rule (task/src/mirror.rs)")]
    UnknownTerm(String),
    /// A term whose width does not fit its rule.
    #[error("observation term {name:?} of width {width} does not fit its mirror rule ({expected})")]
    Width {
        /// The term.
        name: String,
        /// Its width.
        width: usize,
        /// What the rule needs.
        expected: String,
    },
}

impl Mirror {
    /// The identity of `n` values.
    #[must_use]
    pub fn identity(n: usize) -> Self {
        Self { source: (0..n).collect(), sign: vec![1.0; n] }
    }

    /// How many values it maps.
    #[must_use]
    pub fn len(&self) -> usize {
        self.source.len()
    }

    /// True for the mirror of nothing.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.source.is_empty()
    }

    /// The mirror image of `x`.
    #[must_use]
    pub fn apply(&self, x: &[f32]) -> Vec<f32> {
        assert_eq!(x.len(), self.len(), "mirror of {} values applied to {}", self.len(), x.len());
        self.source.iter().zip(&self.sign).map(|(&j, &s)| s * x[j]).collect()
    }

    /// The joints' mirror for a robot's joint list: a name with "left" in it (any case) trades
    /// places with the same name saying "right"; names with neither map to themselves (the
    /// head); roll and yaw joints change sign.
    pub fn joints(names: &[String]) -> Result<Self, MirrorError> {
        let lower: Vec<String> = names.iter().map(|n| n.to_lowercase()).collect();
        let mut source = Vec::with_capacity(names.len());
        let mut sign = Vec::with_capacity(names.len());
        for (i, n) in lower.iter().enumerate() {
            let partner = if n.contains("left") {
                Some(n.replace("left", "right"))
            } else if n.contains("right") {
                Some(n.replace("right", "left"))
            } else {
                None
            };
            let j = match partner {
                Some(p) => lower.iter().position(|m| *m == p).ok_or_else(|| MirrorError::Unpaired(names[i].clone()))?,
                None => i,
            };
            source.push(j);
            sign.push(if n.contains("roll") || n.contains("yaw") { -1.0 } else { 1.0 });
        }
        Ok(Self { source, sign })
    }

    /// The mirror of an observation laid out as `terms` (the dribbling actor's,
    /// `task::dribble_for_joints`), with `joints` for the per-joint terms.
    pub fn observation(terms: &[ObsTerm], joints: &Mirror) -> Result<Self, MirrorError> {
        let mut out = Self { source: Vec::new(), sign: Vec::new() };
        for t in terms {
            let at = out.len();
            let wrong = |expected: String| MirrorError::Width { name: t.name.to_owned(), width: t.width, expected };
            let fixed = |signs: &[f32]| -> Result<Vec<(usize, f32)>, MirrorError> {
                if t.width == signs.len() {
                    Ok(signs.iter().copied().enumerate().collect())
                } else {
                    Err(wrong(format!("{} values", signs.len())))
                }
            };
            let map: Vec<(usize, f32)> = match t.name {
                // Planar (x, y) vectors in the heading frame, one or several.
                "command" | "ball_position" | "ball_history" => {
                    if t.width % 2 != 0 {
                        return Err(wrong("(x, y) pairs".to_owned()));
                    }
                    (0..t.width).map(|k| (k, if k % 2 == 1 { -1.0 } else { 1.0 })).collect()
                }
                "joint_pos" | "joint_vel" | "last_action" => {
                    if t.width != joints.len() {
                        return Err(wrong(format!("{} joints", joints.len())));
                    }
                    joints.source.iter().copied().zip(joints.sign.iter().copied()).collect()
                }
                "base_euler" => fixed(&[-1.0, -1.0, 1.0])?,
                "base_angvel" => fixed(&[-1.0, 1.0, -1.0])?,
                "ball_in_view" => fixed(&[1.0])?,
                "clock" => fixed(&[-1.0, -1.0])?,
                "clock_cos" => fixed(&[-1.0])?,
                other => return Err(MirrorError::UnknownTerm(other.to_owned())),
            };
            for (k, s) in map {
                out.source.push(at + k);
                out.sign.push(s);
            }
        }
        Ok(out)
    }
}

/// The dribbling actor's observation and action mirrors for the robot config at `robot` (its
/// joint list picks the task table, `task::dribble_for_joints`).
pub fn dribble_mirrors(robot: &Path) -> Result<(Mirror, Mirror), String> {
    let model = dribble_core::robot_model::RobotModel::load(robot)?;
    let spec = crate::spec::dribble_for_joints(model.joints.len()).ok_or_else(|| {
        format!("{}: {} joints; the dribbling task has tables for {}", robot.display(), model.joints.len(), crate::spec::DRIBBLE_ROBOTS)
    })?;
    let joints = Mirror::joints(&model.joints).map_err(|e| format!("{}: {e}", robot.display()))?;
    let obs = Mirror::observation(spec.actor_terms, &joints).map_err(|e| e.to_string())?;
    Ok((obs, joints))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{dribble_for_joints, width_of};

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn joints_trade_sides_and_roll_and_yaw_change_sign() {
        let m =
            Mirror::joints(&names(&["AAHead_yaw", "Head_pitch", "Left_Hip_Roll", "Left_Knee_Pitch", "Right_Hip_Roll", "Right_Knee_Pitch"]))
                .expect("mirror");
        assert_eq!(m.source, vec![0, 1, 4, 5, 2, 3]);
        assert_eq!(m.sign, vec![-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]);
        assert_eq!(m.apply(&[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]), vec![-0.1, 0.2, -0.5, 0.6, -0.3, 0.4]);
        let err = Mirror::joints(&names(&["left_knee_joint", "right_ankle_joint"])).expect_err("unpaired");
        assert!(err.to_string().contains("left_knee_joint"), "{err}");
    }

    #[test]
    fn the_dribble_observation_mirror_is_an_involution_over_every_value() {
        for joints in [14, 12] {
            let spec = dribble_for_joints(joints).expect("table");
            let mut list: Vec<String> = Vec::new();
            if joints == 14 {
                list.extend(names(&["AAHead_yaw", "Head_pitch"]));
            }
            for side in ["Left", "Right"] {
                for j in ["Hip_Pitch", "Hip_Roll", "Hip_Yaw", "Knee_Pitch", "Ankle_Pitch", "Ankle_Roll"] {
                    list.push(format!("{side}_{j}"));
                }
            }
            let jm = Mirror::joints(&list).expect("joints");
            let m = Mirror::observation(spec.actor_terms, &jm).expect("observation");
            assert_eq!(m.len(), width_of(spec.actor_terms));
            // Every value is taken exactly once, and mirroring twice gives the observation back.
            let mut seen = m.source.clone();
            seen.sort_unstable();
            assert_eq!(seen, (0..m.len()).collect::<Vec<_>>());
            let x: Vec<f32> = (0..m.len()).map(|k| k as f32 + 1.0).collect();
            assert_eq!(m.apply(&m.apply(&x)), x);
            // The command's y and the yaw change sign; its x does not.
            let y = m.apply(&x);
            assert_eq!((y[0], y[1]), (1.0, -2.0));
        }
        let bad = [crate::spec::ObsTerm { name: "mystery", width: 1, scale: 1.0, meaning: "" }];
        assert!(matches!(Mirror::observation(&bad, &Mirror::identity(0)), Err(MirrorError::UnknownTerm(_))));
    }

    #[test]
    fn the_t1_and_the_g1_are_their_own_mirror_images() {
        // The joint mirror checked against the models themselves: a mirrored joint has its
        // partner's limits (signs applied), gains and torque limit, and the default pose is
        // its own mirror image.
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
        for robot in ["t1", "g1"] {
            let path = root.join(robot).join("robot.toml");
            let m = dribble_core::robot_model::RobotModel::load(&path).expect("robot");
            let (obs, joints) = dribble_mirrors(&path).expect("mirrors");
            assert_eq!(obs.len(), crate::spec::dribble_for_joints(m.joints.len()).expect("table").obs);
            for (i, (&j, &s)) in joints.source.iter().zip(&joints.sign).enumerate() {
                let [lo, hi] = m.limits[j];
                let mirrored = if s < 0.0 { [-hi, -lo] } else { [lo, hi] };
                let what = format!("{robot}: {} ↔ {}", m.joints[i], m.joints[j]);
                assert!(
                    (mirrored[0] - m.limits[i][0]).abs() < 1e-4 && (mirrored[1] - m.limits[i][1]).abs() < 1e-4,
                    "{what}: limits {:?} vs {:?}",
                    m.limits[i],
                    mirrored
                );
                assert_eq!((m.kp[i], m.kd[i], m.torque_limit[i]), (m.kp[j], m.kd[j], m.torque_limit[j]), "{what}: gains");
            }
            let pose = joints.apply(&m.default_pose);
            assert!(
                pose.iter().zip(&m.default_pose).all(|(a, b)| (a - b).abs() < 1e-6),
                "{robot}: default pose {:?} mirrored {pose:?}",
                m.default_pose
            );
        }
    }
}
