//! The PNGs of a deploy run, from its `cycles.csv`: joint targets against measured positions,
//! the perceived ball and the command over time, and the in-view flag.

use std::path::Path;

use anyhow::{bail, Context, Result};
use plotters::prelude::*;

/// A read `cycles.csv`: column names and rows of numbers (the mode column as 0/1/2).
#[derive(Debug, Default)]
pub struct CycleTable {
    /// Column names.
    pub names: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<f64>>,
}

impl CycleTable {
    /// Reads `cycles.csv`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
        let mut lines = text.lines();
        let names: Vec<String> = lines.next().context("empty cycles.csv")?.split(',').map(str::to_owned).collect();
        let rows = lines
            .filter(|l| !l.is_empty())
            .map(|l| {
                l.split(',')
                    .map(|f| match f {
                        "damping" => 0.0,
                        "ramp" => 1.0,
                        "policy" => 2.0,
                        _ => f.parse().unwrap_or(f64::NAN),
                    })
                    .collect()
            })
            .collect();
        Ok(Self { names, rows })
    }

    /// The values of column `name`.
    pub fn col(&self, name: &str) -> Result<Vec<f64>> {
        let k = self.names.iter().position(|n| n == name).with_context(|| format!("cycles.csv has no column {name:?}"))?;
        Ok(self.rows.iter().map(|r| r.get(k).copied().unwrap_or(f64::NAN)).collect())
    }
}

fn register_font() -> Result<()> {
    let font = dribble_core::fonts::system_font().map_err(anyhow::Error::msg)?;
    plotters::style::register_font("sans-serif", FontStyle::Normal, font).map_err(|_| anyhow::anyhow!("the system font does not load"))
}

type Series<'a> = (&'a str, Vec<f64>, RGBColor);

fn panel(area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>, title: &str, t: &[f64], series: &[Series<'_>]) -> Result<()> {
    let finite = series.iter().flat_map(|s| s.1.iter().copied()).filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (lo, hi) = if lo.is_finite() { (lo - 0.05 * (hi - lo + 1e-3), hi + 0.05 * (hi - lo + 1e-3)) } else { (0.0, 1.0) };
    let t_min = t.first().copied().unwrap_or(0.0);
    let t_max = t.last().copied().unwrap_or(1.0).max(t_min + 1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(48)
        .build_cartesian_2d(t_min..t_max, lo..hi)?;
    chart.configure_mesh().x_desc("s").label_style(("sans-serif", 11)).draw()?;
    for (name, ys, colour) in series {
        let pts: Vec<(f64, f64)> = t.iter().zip(ys).filter(|(_, y)| y.is_finite()).map(|(x, y)| (*x, *y)).collect();
        let c = *colour;
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], c));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).label_font(("sans-serif", 11)).draw()?;
    Ok(())
}

/// Draws `targets.png` (five leg joints and the head yaw, target vs measured, over three seconds
/// of policy from one second after it took over), `ball.png` (the
/// perceived ball in the heading frame and the command) and `in_view.png` into `dir`.
pub fn draw(dir: &Path) -> Result<()> {
    let table = CycleTable::read(&dir.join("cycles.csv"))?;
    if table.rows.is_empty() {
        bail!("{}: no cycles to plot", dir.display());
    }
    register_font()?;
    let t = table.col("t_s")?;
    let path = dir.join("targets.png");
    let root = BitMapBackend::new(&path, (1200, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let joints =
        [(0, "head yaw"), (2, "left hip pitch"), (5, "left knee"), (6, "left ankle pitch"), (8, "right hip pitch"), (11, "right knee")];
    // Three seconds of policy, from one second after it took over: single steps stay visible.
    let mode = table.col("mode")?;
    let start = t.iter().zip(&mode).find(|(_, m)| **m == 2.0).map_or(0.0, |(t, _)| *t) + 1.0;
    let keep: Vec<usize> = (0..t.len()).filter(|&i| t[i] >= start && t[i] < start + 3.0).collect();
    let window = |xs: &[f64]| -> Vec<f64> { keep.iter().map(|&i| xs[i]).collect() };
    let tw: Vec<f64> = window(&t).iter().map(|x| x - start).collect();
    for (area, (k, name)) in root.split_evenly((2, 3)).iter().zip(joints) {
        let (Ok(q), Ok(target)) = (table.col(&format!("q{k}")), table.col(&format!("target{k}"))) else { continue };
        let title = format!("{name} (joint {k}), rad");
        panel(area, &title, &tw, &[("target", window(&target), RED), ("measured", window(&q), BLUE)])?;
    }
    root.present()?;
    let path = dir.join("ball.png");
    let root = BitMapBackend::new(&path, (1000, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((2, 1));
    panel(&areas[0], "perceived ball, heading frame, m", &t, &[("x", table.col("ball_x")?, BLUE), ("y", table.col("ball_y")?, GREEN)])?;
    panel(
        &areas[1],
        "command (ball velocity, world frame), m/s",
        &t,
        &[("vx", table.col("cmd_vx")?, RED), ("vy", table.col("cmd_vy")?, MAGENTA)],
    )?;
    root.present()?;
    let path = dir.join("in_view.png");
    let root = BitMapBackend::new(&path, (1000, 320)).into_drawing_area();
    root.fill(&WHITE)?;
    let mode = table.col("mode")?.iter().map(|m| m / 2.0).collect();
    panel(
        &root,
        "ball in view (1) and mode (0 damping, 0.5 ramp, 1 policy)",
        &t,
        &[("in view", table.col("ball_in_view")?, BLUE), ("mode", mode, BLACK)],
    )?;
    root.present()?;
    let robot = dir.join("../robot/robot.csv");
    if robot.is_file() {
        track(&CycleTable::read(&robot)?, &dir.join("track.png"))?;
    }
    Ok(())
}

/// The robot side's truth seen from above: base and ball paths (world frame), start and end.
fn track(t: &CycleTable, path: &Path) -> Result<()> {
    let (bx, by, lx, ly) = (t.col("base_x")?, t.col("base_y")?, t.col("ball_x")?, t.col("ball_y")?);
    let all_x = bx.iter().chain(&lx).copied().filter(|v| v.is_finite() && v.abs() < 50.0);
    let all_y = by.iter().chain(&ly).copied().filter(|v| v.is_finite() && v.abs() < 50.0);
    let (x0, x1) = all_x.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    let (y0, y1) = all_y.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if !x0.is_finite() || !y0.is_finite() {
        bail!("robot.csv: no finite positions");
    }
    let half = ((x1 - x0).max(y1 - y0) / 2.0 + 0.5).max(1.0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let root = BitMapBackend::new(path, (720, 720)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("robot side, seen from above (world frame, m)", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(40)
        .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)?;
    chart.configure_mesh().label_style(("sans-serif", 11)).draw()?;
    for (name, xs, ys, colour) in [("base", &bx, &by, BLUE), ("ball", &lx, &ly, RED)] {
        let pts: Vec<(f64, f64)> =
            xs.iter().zip(ys.iter()).filter(|(x, y)| x.is_finite() && y.is_finite() && x.abs() < 50.0).map(|(x, y)| (*x, *y)).collect();
        if let (Some(a), Some(b)) = (pts.first().copied(), pts.last().copied()) {
            chart.draw_series([Circle::new(a, 5, colour.stroke_width(2)), Circle::new(b, 5, colour.filled())])?;
        }
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour));
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).label_font(("sans-serif", 11)).draw()?;
    root.present()?;
    Ok(())
}
