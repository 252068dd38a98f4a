//! Pictures of a scene: a side view (x–z) and a top view (x–y) of every collider — boxes as
//! their projected corner hulls, capsules as thick segments, spheres as discs, the ground as its
//! profile — into PNG frames and an animated GIF (plotters' bitmap encoders, pure Rust).

use std::path::Path;

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use rapier3d::prelude::*;

/// Registers the system font for the frames' and plots' text (call once before drawing).
pub fn register_font() -> Result<()> {
    let font = dribble_core::fonts::system_font().map_err(|e| anyhow::anyhow!(e))?;
    plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, font)
        .map_err(|_| anyhow::anyhow!("the system font does not load"))
}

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

/// Marks drawn over a view, in world coordinates: polylines and discs (radius in pixels; a
/// negative radius draws a ring).
#[derive(Debug, Clone, Default)]
pub struct Overlay {
    /// Polylines with their colours.
    pub lines: Vec<(Vec<Vector>, RGBColor)>,
    /// Discs (centre, colour, radius px).
    pub dots: Vec<(Vector, RGBColor, i32)>,
    /// Text lines at the view's bottom left.
    pub notes: Vec<String>,
}

/// Draws one view of `world`, centred on `centre`, `half` m to each side; `axes` picks the two
/// world axes shown; `overlay` goes on top.
fn draw_view(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    world: &PhysicsWorld,
    (centre, half): (Vector, f32),
    axes: (usize, usize),
    title: &str,
    overlay: &Overlay,
) -> Result<()> {
    let (w, h) = area.dim_in_pixel();
    let scale = w as f32 / (2.0 * half);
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
    for (points, colour) in &overlay.lines {
        area.draw(&PathElement::new(points.iter().map(|p| px(*p)).collect::<Vec<_>>(), colour.stroke_width(2)))?;
    }
    for (p, colour, r) in &overlay.dots {
        if *r < 0 {
            area.draw(&Circle::new(px(*p), -r, colour.stroke_width(2)))?;
        } else {
            area.draw(&Circle::new(px(*p), *r, colour.filled()))?;
        }
    }
    for (k, note) in overlay.notes.iter().enumerate() {
        let _ = area.draw(&Text::new(note.clone(), (8, h as i32 - 22 * (overlay.notes.len() - k) as i32), ("sans-serif", 16)));
    }
    Ok(())
}

/// Draws the side and top views of `world` around `centre` onto `root`.
pub fn draw_frame(root: &DrawingArea<BitMapBackend<'_>, Shift>, world: &PhysicsWorld, centre: Vector, label: &str) -> Result<()> {
    let (left, right) = root.split_horizontally(FRAME.0 / 2);
    let none = Overlay::default();
    draw_view(&left, world, (centre, VIEW_HALF), (0, 2), &format!("side (x-z)  {label}"), &none)?;
    draw_view(&right, world, (centre, VIEW_HALF), (0, 1), "top (x-y)", &none)?;
    Ok(())
}

/// A view's centre, half-width (m) and overlay.
#[derive(Debug, Clone)]
pub struct View {
    /// Centre, world frame.
    pub centre: Vector,
    /// Half the shown width, m.
    pub half: f32,
    /// What is drawn on top.
    pub overlay: Overlay,
}

/// Draws a side view and a top view of `world`, each with its own centre, scale and overlay.
pub fn draw_frame_views(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    world: &PhysicsWorld,
    side: &View,
    top: &View,
    label: &str,
) -> Result<()> {
    let (left, right) = root.split_horizontally(FRAME.0 / 2);
    draw_view(&left, world, (side.centre, side.half), (0, 2), &format!("side (x-z)  {label}"), &side.overlay)?;
    draw_view(&right, world, (top.centre, top.half), (0, 1), &format!("top (x-y), {:.0} m across", 2.0 * top.half), &top.overlay)?;
    Ok(())
}

/// Writes one PNG of `world`.
pub fn write_png(path: &Path, world: &PhysicsWorld, centre: Vector, label: &str) -> Result<()> {
    let root = BitMapBackend::new(path, FRAME).into_drawing_area();
    draw_frame(&root, world, centre, label)?;
    root.present()?;
    Ok(())
}

/// Writes one PNG of `world` with [`draw_frame_views`].
pub fn write_png_views(path: &Path, world: &PhysicsWorld, side: &View, top: &View, label: &str) -> Result<()> {
    let root = BitMapBackend::new(path, FRAME).into_drawing_area();
    draw_frame_views(&root, world, side, top, label)?;
    root.present()?;
    Ok(())
}
