//! Frames: rotating by a quaternion, Euler angles, the heading frame (the base's yaw only) in
//! which the commands and the ball are observed.

/// `v` rotated by the unit quaternion `q` (xyzw): a body vector in the world frame.
#[must_use]
pub fn rotate(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    rotate_inv([-q[0], -q[1], -q[2], q[3]], v)
}

/// `v` rotated by the inverse of the unit quaternion `q` (xyzw): a world vector in the body frame.
pub fn rotate_inv(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let (x, y, z, w) = (-q[0], -q[1], -q[2], q[3]);
    // t = 2 · (q_vec × v); v' = v + w·t + q_vec × t
    let t = [2.0 * (y * v[2] - z * v[1]), 2.0 * (z * v[0] - x * v[2]), 2.0 * (x * v[1] - y * v[0])];
    [v[0] + w * t[0] + (y * t[2] - z * t[1]), v[1] + w * t[1] + (z * t[0] - x * t[2]), v[2] + w * t[2] + (x * t[1] - y * t[0])]
}

/// ZYX Euler angles (yaw, roll, pitch) of the unit quaternion `q` (xyzw), rad.
#[must_use]
pub fn yaw_roll_pitch(q: [f32; 4]) -> [f32; 3] {
    let [x, y, z, w] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [yaw, roll, pitch]
}

/// A world-frame (x, y) vector from `origin` into the heading frame of `yaw` (x forward along
/// the heading, y left).
#[must_use]
pub fn to_heading(origin: [f32; 3], yaw: f32, p: [f32; 3]) -> [f32; 2] {
    let (dx, dy) = (p[0] - origin[0], p[1] - origin[1]);
    let (s, c) = yaw.sin_cos();
    [c * dx + s * dy, -s * dx + c * dy]
}

/// A world-frame direction (no origin) into the heading frame of `yaw`.
#[must_use]
pub fn dir_to_heading(yaw: f32, v: [f32; 3]) -> [f32; 2] {
    to_heading([0.0; 3], yaw, v)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn euler_angles_and_the_heading_frame() {
        let h = std::f32::consts::FRAC_1_SQRT_2;
        // 90° yaw: the heading frame's x is world +y.
        let ypr = yaw_roll_pitch([0.0, 0.0, h, h]);
        assert!((ypr[0] - std::f32::consts::FRAC_PI_2).abs() < 1e-5 && ypr[1].abs() < 1e-5 && ypr[2].abs() < 1e-5, "{ypr:?}");
        let p = to_heading([1.0, 1.0, 0.7], ypr[0], [1.0, 3.0, 0.1]);
        assert!((p[0] - 2.0).abs() < 1e-5 && p[1].abs() < 1e-5, "{p:?}");
        // Pitch 30° about y.
        let (s, c) = (15f32.to_radians().sin(), 15f32.to_radians().cos());
        let ypr = yaw_roll_pitch([0.0, s, 0.0, c]);
        assert!((ypr[2] - 30f32.to_radians()).abs() < 1e-5, "{ypr:?}");
    }
}
