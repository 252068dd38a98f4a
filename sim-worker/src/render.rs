//! Pictures of a scene: a side view (x–z) and a top view (x–y) of every collider — boxes as
//! their projected corner hulls, capsules as thick segments, spheres as discs, the ground as its
//! profile — into PNG frames and an animated GIF (plotters' bitmap encoders, pure Rust).

use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use rapier3d::prelude::*;

/// Frame size in pixels (two square views side by side).
pub const FRAME: (u32, u32) = (960, 480);
/// Half the width of each view, m.
const VIEW_HALF: f32 = 1.2;

fn hull(points: &mut Vec<(i32, i32)>) -> Vec<(i32, i32)> {
    points.sort_unstable();
    points.dedup();
    if points.len() < 3 {
        return points.clone();
    }
    let cross = |o: (i32, i32), a: (i32, i32), b: (i32, i32)| {
        i64::from(a.0 - o.0) * i64::from(b.1 - o.1) - i64::from(a.1 - o.1) * i64::from(b.0 - o.0)
    };
    let mut lower: Vec<(i32, i32)> = Vec::new();
    for &p in points.iter() {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<(i32, i32)> = Vec::new();
    for &p in points.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// Draws one view of `world`, centred on `centre`; `axes` picks the two world axes shown.
fn draw_view(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    world: &PhysicsWorld,
    centre: Vector,
    axes: (usize, usize),
    title: &str,
) -> Result<()> {
    let (w, h) = area.dim_in_pixel();
    let scale = w as f32 / (2.0 * VIEW_HALF);
    let px = |p: Vector| -> (i32, i32) {
        let (a, b) = (p[axes.0] - centre[axes.0], p[axes.1] - centre[axes.1]);
        ((w as f32 / 2.0 + a * scale) as i32, (h as f32 / 2.0 - b * scale) as i32)
    };
    area.fill(&WHITE)?;
    let _ = area.draw(&Text::new(title.to_owned(), (8, 8), ("sans-serif", 18)));
    for (_, c) in world.colliders.iter() {
        let pose = c.position();
        let dynamic = c.parent().and_then(|p| world.bodies.get(p)).is_some_and(RigidBody::is_dynamic);
        let colour = if dynamic { RGBColor(70, 110, 190) } else { RGBColor(120, 160, 90) };
        let shape = c.shape();
        if let Some(cub) = shape.as_cuboid() {
            let e = cub.half_extents;
            let mut pts = Vec::with_capacity(8);
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        pts.push(px(pose * Vector::new(sx * e.x, sy * e.y, sz * e.z)));
                    }
                }
            }
            let poly = hull(&mut pts);
            if !dynamic && axes.1 != 2 {
                continue; // the floor seen from above would cover everything
            }
            area.draw(&Polygon::new(poly, colour.mix(if dynamic { 0.8 } else { 0.5 }).filled()))?;
        } else if let Some(cap) = shape.as_capsule() {
            let (a, b) = (px(pose * cap.segment.a), px(pose * cap.segment.b));
            let r = (cap.radius * scale) as i32;
            area.draw(&PathElement::new(vec![a, b], colour.stroke_width((2 * r).max(1) as u32)))?;
            area.draw(&Circle::new(a, r, colour.filled()))?;
            area.draw(&Circle::new(b, r, colour.filled()))?;
        } else if let Some(ball) = shape.as_ball() {
            // A sphere on the robot (the head) in the robot's colour; the free ball in orange.
            let on_robot = c.parent().is_some_and(|p| world.multibody_joints.rigid_body_link(p).is_some());
            let fill = if on_robot { colour } else { RGBColor(230, 120, 30) };
            area.draw(&Circle::new(px(pose.translation), (ball.radius * scale) as i32, fill.filled()))?;
        } else if let Some(mesh) = shape.as_trimesh() {
            if axes.1 == 2 {
                // The ground profile along the view's horizontal axis, through the centre.
                let mut profile: Vec<(f32, f32)> = mesh
                    .vertices()
                    .iter()
                    .map(|v| pose * *v)
                    .filter(|v| (v[1 - axes.0.min(1)] - centre[1 - axes.0.min(1)]).abs() < 0.13)
                    .map(|v| (v[axes.0], v.z))
                    .collect();
                profile.sort_by(|a, b| a.0.total_cmp(&b.0));
                let line: Vec<(i32, i32)> = profile
                    .iter()
                    .map(|&(a, z)| {
                        let mut p = centre;
                        p[axes.0] = a;
                        p[axes.1] = z;
                        px(p)
                    })
                    .collect();
                area.draw(&PathElement::new(line, colour.stroke_width(2)))?;
            }
        }
    }
    Ok(())
}

/// Draws the side and top views of `world` around `centre` onto `root`.
pub fn draw_frame(root: &DrawingArea<BitMapBackend<'_>, Shift>, world: &PhysicsWorld, centre: Vector, label: &str) -> Result<()> {
    let (left, right) = root.split_horizontally(FRAME.0 / 2);
    draw_view(&left, world, centre, (0, 2), &format!("side (x-z)  {label}"))?;
    draw_view(&right, world, centre, (0, 1), "top (x-y)")?;
    Ok(())
}

/// Writes one PNG of `world`.
pub fn write_png(path: &Path, world: &PhysicsWorld, centre: Vector, label: &str) -> Result<()> {
    let root = BitMapBackend::new(path, FRAME).into_drawing_area();
    draw_frame(&root, world, centre, label)?;
    root.present()?;
    Ok(())
}
