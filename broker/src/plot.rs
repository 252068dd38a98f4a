//! `broker plot`: renders a run's `metrics.csv` to a PNG of learning curves (return, length,
//! losses, KL, SPS against env steps).

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use plotters::prelude::*;
use plotters::style::FontStyle;

const PANELS: &[(&str, &str)] = &[
    ("charts/episodic_return", "mean episodic return (last 20)"),
    ("charts/episodic_length", "episode length"),
    ("charts/SPS", "env steps / s"),
    ("losses/value_loss", "value loss"),
    ("losses/approx_kl", "approx KL"),
    ("losses/entropy", "entropy"),
];

const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

fn register_font() -> Result<()> {
    for p in FONT_PATHS {
        if let Ok(bytes) = std::fs::read(p) {
            let leaked: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if plotters::style::register_font("sans-serif", FontStyle::Normal, leaked).is_ok() {
                return Ok(());
            }
        }
    }
    bail!("no TrueType font found (looked in {FONT_PATHS:?}); install fonts-dejavu-core")
}

/// Reads `metrics.csv` as columns.
pub fn read_metrics(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text = std::fs::read_to_string(path).with_context(|| format!("read {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().context("empty metrics file")?.split(',').map(str::to_owned).collect();
    let mut cols = vec![Vec::new(); header.len()];
    for line in lines {
        for (i, cell) in line.split(',').enumerate().take(header.len()) {
            cols[i].push(cell.parse::<f64>().unwrap_or(f64::NAN));
        }
    }
    Ok((header, cols))
}

/// Plots the run in `run_dir` into `out` (default `<run_dir>/curves.png`); returns the path.
pub fn plot(run_dir: &Path, out: Option<PathBuf>) -> Result<PathBuf> {
    let (header, cols) = read_metrics(&run_dir.join("metrics.csv"))?;
    let col = |name: &str| header.iter().position(|h| h == name).map(|i| &cols[i]);
    let steps = col("env_steps").context("metrics.csv has no env_steps column")?;
    if steps.is_empty() {
        bail!("metrics.csv of {} has no rows yet", run_dir.display());
    }
    register_font()?;
    let out = out.unwrap_or_else(|| run_dir.join("curves.png"));
    draw(&out, steps, &col)?;
    Ok(out)
}

fn draw<'a>(out: &Path, steps: &[f64], col: &dyn Fn(&str) -> Option<&'a Vec<f64>>) -> Result<()> {
    let root = BitMapBackend::new(out, (1500, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((2, 3));
    for ((name, title), area) in PANELS.iter().zip(areas.iter()) {
        let Some(ys) = col(name) else { continue };
        let pts: Vec<(f64, f64)> = steps.iter().zip(ys).filter(|(_, y)| y.is_finite()).map(|(x, y)| (*x, *y)).collect();
        if pts.is_empty() {
            continue;
        }
        let (x0, x1) = (pts[0].0.min(0.0), pts.iter().map(|p| p.0).fold(f64::MIN, f64::max).max(1.0));
        let (mut y0, mut y1) = pts.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
        if (y1 - y0).abs() < 1e-12 {
            y0 -= 1.0;
            y1 += 1.0;
        }
        let pad = (y1 - y0) * 0.05;
        let mut chart = ChartBuilder::on(area)
            .caption(*title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))?;
        chart.configure_mesh().x_desc("env steps").label_style(("sans-serif", 12)).draw()?;
        chart.draw_series(LineSeries::new(pts, &BLUE))?;
    }
    root.present()?;
    Ok(())
}
