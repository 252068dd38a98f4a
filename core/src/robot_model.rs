//! What the controller on the robot needs to know of the robot, read from the same robot config
//! (`assets/<robot>/robot.toml`) and MJCF the simulator loads: the joint order, default pose,
//! gains, joint limits, and the head chain that places the camera in the trunk frame.
//!
//! The simulator builds its scene from the full MJCF (rapier3d-mjcf); the controller needs only
//! these few numbers, read here with a small attribute reader. `sim-worker`'s tests check that
//! both agree (limits, and the camera pose for many head angles).

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::camera::{optical_to_body, Intrinsics};

/// The robot as the controller sees it.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotModel {
    /// Controlled joints, policy order.
    pub joints: Vec<String>,
    /// Default pose, rad.
    pub default_pose: Vec<f32>,
    /// PD stiffness, N·m/rad.
    pub kp: Vec<f32>,
    /// PD damping, N·m·s/rad.
    pub kd: Vec<f32>,
    /// Torque limits, N·m.
    pub torque_limit: Vec<f32>,
    /// Position limits `[low, high]` from the MJCF `range`, rad.
    pub limits: Vec<[f32; 2]>,
    /// The chain from the trunk to the camera, when the robot has a head camera (not for a
    /// camera fixed to a body with `pitch_deg`, as on the G1's pelvis).
    pub head: Option<HeadChain>,
    /// The robot config file.
    pub path: PathBuf,
}

/// Trunk → head-yaw link → head-pitch link → camera, as the MJCF lays it out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadChain {
    /// Yaw link origin in the trunk frame, m (yaw about its z).
    pub yaw_origin: [f64; 3],
    /// Pitch link origin in the yaw link's frame, m (pitch about its y).
    pub pitch_origin: [f64; 3],
    /// Camera origin in the pitch link's frame, m (looking along its +x).
    pub camera_offset: [f64; 3],
    /// Index of the head yaw joint in the policy order.
    pub yaw_joint: usize,
    /// Index of the head pitch joint.
    pub pitch_joint: usize,
}

impl HeadChain {
    /// The camera body frame (x forward, y left, z up, the pitch link's axes) in the trunk frame.
    #[must_use]
    pub fn camera_in_trunk(&self, yaw: f64, pitch: f64) -> Isometry3<f64> {
        let t = |p: [f64; 3]| Isometry3::from_parts(Translation3::new(p[0], p[1], p[2]), UnitQuaternion::identity());
        let rot = |axis: Vector3<f64>, a: f64| Isometry3::from_parts(Translation3::identity(), UnitQuaternion::from_scaled_axis(axis * a));
        t(self.yaw_origin) * rot(Vector3::z(), yaw) * t(self.pitch_origin) * rot(Vector3::y(), pitch) * t(self.camera_offset)
    }
}

#[derive(Deserialize)]
struct File {
    model: PathBuf,
    joints: Vec<String>,
    default_pose: Vec<f32>,
    kp: Vec<f32>,
    kd: Vec<f32>,
    torque_limit: Vec<f32>,
    #[serde(default)]
    camera: Option<CameraEntry>,
}

#[derive(Deserialize)]
struct CameraEntry {
    body: String,
    offset: [f64; 3],
    /// A camera fixed to its body, tipped down this much (the G1's pelvis mount): no head chain.
    #[serde(default)]
    pitch_deg: Option<f64>,
}

impl RobotModel {
    /// Reads a robot config and the MJCF it names.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("read {}: {e}", path.display()))?;
        let f: File = toml::from_str(&text).map_err(|e| format!("parse {}: {e}", path.display()))?;
        let mjcf_path = path.parent().unwrap_or(Path::new(".")).join(&f.model);
        let xml = std::fs::read_to_string(&mjcf_path).map_err(|e| format!("read {}: {e}", mjcf_path.display()))?;
        let n = f.joints.len();
        for (field, len) in
            [("default_pose", f.default_pose.len()), ("kp", f.kp.len()), ("kd", f.kd.len()), ("torque_limit", f.torque_limit.len())]
        {
            if len != n {
                return Err(format!("{}: {field} has {len} entries, joints has {n}", path.display()));
            }
        }
        let limits = f
            .joints
            .iter()
            .map(|j| {
                let range =
                    element_attr(&xml, "joint", j, "range").ok_or_else(|| format!("{}: joint {j:?} has no range", mjcf_path.display()))?;
                let v =
                    floats(&range, 2).ok_or_else(|| format!("{}: joint {j:?} range {range:?} is not two numbers", mjcf_path.display()))?;
                Ok([v[0] as f32, v[1] as f32])
            })
            .collect::<Result<Vec<_>, String>>()?;
        let head = match &f.camera {
            None | Some(CameraEntry { pitch_deg: Some(_), .. }) => None,
            Some(c) => Some(head_chain(&xml, &f.joints, c).map_err(|e| format!("{}: {e}", mjcf_path.display()))?),
        };
        Ok(Self {
            joints: f.joints,
            default_pose: f.default_pose,
            kp: f.kp,
            kd: f.kd,
            torque_limit: f.torque_limit,
            limits,
            head,
            path: path.to_owned(),
        })
    }

    /// The ball's centre in the trunk frame from a detection in the optical frame.
    #[must_use]
    pub fn optical_to_trunk(&self, q: &[f32], p_optical: [f64; 3]) -> Option<Vector3<f64>> {
        let h = self.head?;
        let cam = h.camera_in_trunk(f64::from(q[h.yaw_joint]), f64::from(q[h.pitch_joint]));
        let body = optical_to_body() * Point3::from(p_optical);
        Some((cam * body).coords)
    }
}

/// The ball's centre in the optical frame from its pixel and pixel radius (depth from the
/// apparent size: z = fx · R / r).
#[must_use]
pub fn pixel_to_optical(k: &Intrinsics, u: f64, v: f64, radius_px: f64, ball_radius_m: f64) -> Option<[f64; 3]> {
    if !(radius_px > 0.0 && radius_px.is_finite()) {
        return None;
    }
    let z = k.fx * ball_radius_m / radius_px;
    let p = k.unproject(&nalgebra::Point2::new(u, v), z);
    Some([p.x, p.y, p.z])
}

fn head_chain(xml: &str, joints: &[String], cam: &CameraEntry) -> Result<HeadChain, String> {
    // The camera body is the pitch link; its parent carries the yaw joint.
    let pitch_body = &cam.body;
    let body_pos = |name: &str| -> Result<[f64; 3], String> {
        let p = element_attr(xml, "body", name, "pos").ok_or_else(|| format!("body {name:?} has no pos"))?;
        let v = floats(&p, 3).ok_or_else(|| format!("body {name:?} pos {p:?} is not three numbers"))?;
        Ok([v[0], v[1], v[2]])
    };
    let yaw_body = parent_body(xml, pitch_body).ok_or_else(|| format!("body {pitch_body:?} has no parent body"))?;
    let joint_in = |body: &str| -> Result<usize, String> {
        let j = first_joint_of(xml, body).ok_or_else(|| format!("body {body:?} has no joint"))?;
        joints.iter().position(|n| *n == j).ok_or_else(|| format!("head joint {j:?} is not among the robot config's joints"))
    };
    Ok(HeadChain {
        yaw_origin: body_pos(&yaw_body)?,
        pitch_origin: body_pos(pitch_body)?,
        camera_offset: cam.offset,
        yaw_joint: joint_in(&yaw_body)?,
        pitch_joint: joint_in(pitch_body)?,
    })
}

/// The value of `attr` on the `<tag name="name" …>` element.
fn element_attr(xml: &str, tag: &str, name: &str, attr: &str) -> Option<String> {
    let start = find_element(xml, tag, name)?;
    let end = start + xml[start..].find('>')?;
    attr_value(&xml[start..end], attr)
}

fn find_element(xml: &str, tag: &str, name: &str) -> Option<usize> {
    let open = format!("<{tag} ");
    let mut from = 0;
    while let Some(i) = xml[from..].find(&open) {
        let at = from + i;
        let end = at + xml[at..].find('>')?;
        if attr_value(&xml[at..end], "name").as_deref() == Some(name) {
            return Some(at);
        }
        from = end;
    }
    None
}

fn attr_value(element: &str, attr: &str) -> Option<String> {
    let key = format!(" {attr}=\"");
    let i = element.find(&key)? + key.len();
    let j = element[i..].find('"')?;
    Some(element[i..i + j].to_owned())
}

fn floats(s: &str, n: usize) -> Option<Vec<f64>> {
    let v: Vec<f64> = s.split_whitespace().map(str::parse).collect::<Result<_, _>>().ok()?;
    (v.len() == n).then_some(v)
}

/// The name of the body whose element encloses body `name`'s.
fn parent_body(xml: &str, name: &str) -> Option<String> {
    let at = find_element(xml, "body", name)?;
    // Walk back over the bodies opened and closed before it.
    let mut depth = 0i32;
    let before = &xml[..at];
    let mut idx = before.len();
    while idx > 0 {
        let open = before[..idx].rfind("<body ");
        let close = before[..idx].rfind("</body>");
        match (open, close) {
            (Some(o), Some(c)) if c > o => {
                depth += 1;
                idx = c;
            }
            (Some(o), _) => {
                if depth == 0 {
                    let end = o + before[o..].find('>')?;
                    return attr_value(&before[o..end], "name");
                }
                depth -= 1;
                idx = o;
            }
            (None, _) => return None,
        }
    }
    None
}

/// The first `<joint>` directly inside body `name` (before any child body).
fn first_joint_of(xml: &str, name: &str) -> Option<String> {
    let at = find_element(xml, "body", name)?;
    let body_start = at + xml[at..].find('>')? + 1;
    let rest = &xml[body_start..];
    let next_body = rest.find("<body ").unwrap_or(rest.len());
    let j = rest[..next_body].find("<joint ")?;
    let end = j + rest[j..].find('>')?;
    attr_value(&rest[j..end], "name")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t1() -> RobotModel {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml");
        RobotModel::load(&path).expect("load the T1")
    }

    #[test]
    fn the_t1_model_reads_its_limits_and_head_chain() {
        let m = t1();
        assert_eq!(m.joints.len(), 14);
        assert_eq!(m.limits[0], [-1.57, 1.57]);
        assert_eq!(m.limits[1], [-0.35, 1.22]);
        let h = m.head.expect("a head camera");
        assert_eq!((h.yaw_joint, h.pitch_joint), (0, 1));
        assert_eq!(h.yaw_origin, [0.0625, 0.0, 0.243]);
        assert_eq!(h.pitch_origin, [0.0, 0.0, 0.06185]);
    }

    #[test]
    fn a_ball_straight_ahead_of_the_camera_is_ahead_of_the_trunk() {
        let m = t1();
        let q = vec![0.0; 14];
        // 2 m along the optical axis, head straight: 2 m ahead of the camera, at its height.
        let p = m.optical_to_trunk(&q, [0.0, 0.0, 2.0]).expect("camera");
        let h = m.head.expect("head");
        let cam = h.camera_in_trunk(0.0, 0.0).translation.vector;
        assert!((p - cam - Vector3::new(2.0, 0.0, 0.0)).norm() < 1e-9, "{p:?}");
        // Head turned 90° left: the ball is to the trunk's left.
        let mut q = q;
        q[0] = std::f32::consts::FRAC_PI_2;
        let p = m.optical_to_trunk(&q, [0.0, 0.0, 2.0]).expect("camera");
        assert!(p.y > 1.9 && p.x.abs() < 0.2, "{p:?}");
    }

    #[test]
    fn depth_from_the_pixel_radius_inverts_the_projection() {
        let k = Intrinsics::T1_D455;
        let ball = Point3::new(0.3, -0.2, 2.5);
        let px = k.project(&ball).expect("in view");
        let r = k.fx * 0.11 / ball.z;
        let back = pixel_to_optical(&k, px.x, px.y, r, 0.11).expect("radius > 0");
        assert!((Point3::from(back) - ball).norm() < 1e-9, "{back:?}");
        assert!(pixel_to_optical(&k, 1.0, 1.0, 0.0, 0.11).is_none());
    }
}
