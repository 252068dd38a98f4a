//! `broker plot`: renders runs' `metrics.csv` to a PNG of learning curves against env steps
//! (return, length, SPS, losses, KL, clip fraction, entropy, learning rate, or the columns
//! asked for), several runs overlaid for comparison.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use dribble_core::metrics_csv::Table;
use plotters::prelude::*;
use plotters::style::FontStyle;

fn register_font() -> Result<()> {
    let font = dribble_core::fonts::system_font().map_err(|e| anyhow::anyhow!(e))?;
    plotters::style::register_font("sans-serif", FontStyle::Normal, font).map_err(|_| anyhow::anyhow!("the system font does not load"))
}

/// One run's curves to draw.
struct Series {
    label: String,
    table: Table,
}

/// What `broker plot` draws.
#[derive(Debug, Clone, Default)]
pub struct PlotArgs {
    /// Run directories; several are overlaid, one colour each.
    pub runs: Vec<PathBuf>,
    /// Output file (default `<first run>/curves.png`).
    pub out: Option<PathBuf>,
    /// Metric columns to draw, one panel each (default: return, length, SPS, value loss, KL,
    /// clip fraction, entropy, learning rate, and the task's `episode/*` metrics).
    pub columns: Vec<String>,
    /// Legend labels, one per run (default: the run directories' names).
    pub labels: Vec<String>,
    /// Which corner of each panel the legend goes in (where it hides no curve).
    pub legend: Corner,
}

/// A corner of a panel, for its legend.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Corner {
    #[default]
    UpperLeft,
    UpperRight,
    LowerLeft,
    LowerRight,
}

impl Corner {
    fn position(self) -> SeriesLabelPosition {
        match self {
            Self::UpperLeft => SeriesLabelPosition::UpperLeft,
            Self::UpperRight => SeriesLabelPosition::UpperRight,
            Self::LowerLeft => SeriesLabelPosition::LowerLeft,
            Self::LowerRight => SeriesLabelPosition::LowerRight,
        }
    }
}

const DEFAULT_PANELS: &[&str] = &[
    "charts/episodic_return",
    "charts/episodic_length",
    "charts/SPS",
    "losses/value_loss",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/entropy",
    "charts/learning_rate",
];

/// Plots the runs' learning curves against env steps; returns the PNG's path.
pub fn plot(args: &PlotArgs) -> Result<PathBuf> {
    let first = args.runs.first().context("no run directory given")?;
    if !args.labels.is_empty() && args.labels.len() != args.runs.len() {
        bail!("--label is given {} times for {} runs; give one per run or none", args.labels.len(), args.runs.len());
    }
    let mut series = Vec::new();
    for (k, run) in args.runs.iter().enumerate() {
        let path = run.join("metrics.csv");
        let table = Table::read(&path).with_context(|| format!("read {}", path.display()))?;
        let s = Series {
            label: args
                .labels
                .get(k)
                .cloned()
                .unwrap_or_else(|| run.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()),
            table,
        };
        if s.table.column("env_steps").is_none_or(|c| c.is_empty()) {
            bail!("metrics.csv of {} has no env_steps rows yet", run.display());
        }
        series.push(s);
    }
    let columns: Vec<String> = if args.columns.is_empty() {
        // The defaults, then the task's episode metrics (`episode/<name>`) where it has any.
        let task = series[0].table.header.iter().filter(|c| c.starts_with("episode/")).cloned();
        DEFAULT_PANELS.iter().map(|c| (*c).to_owned()).chain(task).collect()
    } else {
        args.columns.clone()
    };
    for c in &columns {
        if series.iter().all(|s| !s.table.header.contains(c)) {
            bail!("--columns: no run has a column {c:?} (see the header of metrics.csv)");
        }
    }
    register_font()?;
    let out = args.out.clone().unwrap_or_else(|| first.join("curves.png"));
    draw(&out, &series, &columns, args.legend)?;
    Ok(out)
}

/// `1200000` → `1.2M`, `50000` → `50k`: axis labels that fit.
fn si(x: f64) -> String {
    let a = x.abs();
    if a >= 1e6 {
        format!("{}M", trim(x / 1e6))
    } else if a >= 1e3 {
        format!("{}k", trim(x / 1e3))
    } else {
        trim(x)
    }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.1}");
    s.strip_suffix(".0").map_or(s.clone(), str::to_owned)
}

const COLOURS: [RGBColor; 10] = [
    BLUE,
    RED,
    RGBColor(0, 140, 0),
    MAGENTA,
    RGBColor(230, 140, 0),
    CYAN,
    BLACK,
    RGBColor(140, 90, 40),
    RGBColor(128, 128, 128),
    RGBColor(120, 120, 0),
];

fn draw(out: &Path, series: &[Series], columns: &[String], legend: Corner) -> Result<()> {
    let ncols = columns.len().clamp(1, 4);
    let nrows = columns.len().div_ceil(ncols);
    let root = BitMapBackend::new(out, (400 * ncols as u32 + 100, 320 * nrows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((nrows, ncols));
    for (name, area) in columns.iter().zip(areas.iter()) {
        let curves: Vec<(usize, Vec<(f64, f64)>)> = series
            .iter()
            .enumerate()
            .filter_map(|(k, s)| {
                let (xs, ys) = (s.table.column("env_steps")?, s.table.column(name)?);
                Some((k, xs.into_iter().zip(ys).filter(|(_, y)| y.is_finite()).collect::<Vec<_>>()))
            })
            .filter(|(_, pts)| !pts.is_empty())
            .collect();
        let all = || curves.iter().flat_map(|(_, p)| p.iter());
        let Some(x1) = all().map(|p| p.0).reduce(f64::max) else { continue };
        let (mut y0, mut y1) = all().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
        if (y1 - y0).abs() < 1e-12 {
            y0 -= 1.0;
            y1 += 1.0;
        }
        let pad = (y1 - y0) * 0.05;
        let mut chart = ChartBuilder::on(area)
            .caption(name.as_str(), ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..x1.max(1.0), (y0 - pad)..(y1 + pad))?;
        chart.configure_mesh().x_desc("env steps").x_labels(6).x_label_formatter(&|x| si(*x)).label_style(("sans-serif", 12)).draw()?;
        for (k, pts) in curves {
            let colour = COLOURS[k % COLOURS.len()];
            let line = chart.draw_series(LineSeries::new(pts, colour.stroke_width(2)))?;
            if series.len() > 1 {
                line.label(series[k].label.clone()).legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2)));
            }
        }
        if series.len() > 1 {
            chart
                .configure_series_labels()
                .position(legend.position())
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}
