//! Metrics under fixed names (CleanRL's where they exist): one row per iteration, built by the
//! runner as one list of `(name, value)` pairs, from which the CSV header, the CSV row and the
//! TensorBoard tags all come — inserting a metric cannot mislabel the others.
//!
//! Every row starts with `iteration`, `env_steps` and `wall_time_s` (the CSV's index columns;
//! TensorBoard's step is `env_steps`). On resume the CSV is cut back to the checkpoint's
//! iteration and the TensorBoard file rebuilt from the rows kept, so every iteration appears
//! once after a crash.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use crate::tensorboard::EventWriter;

/// One metrics row: `(name, value)` in column order.
pub type Row = Vec<(String, f64)>;

/// The columns every row starts with; the rest are TensorBoard scalars.
pub const INDEX_COLUMNS: [&str; 3] = ["iteration", "env_steps", "wall_time_s"];

/// Seconds to go for `remaining` env steps at the rate of `done` env steps in `elapsed_s`
/// seconds (the progress line's and `time/eta_s`'s ETA); NaN before any rate is known.
#[must_use]
pub fn eta_s(remaining: u64, done: u64, elapsed_s: f64) -> f64 {
    if done == 0 || elapsed_s <= 0.0 {
        return f64::NAN;
    }
    remaining as f64 * elapsed_s / done as f64
}

/// `1h05m`, `12m`, `45s`; `--` for NaN (a run without an end, or no rate yet).
#[must_use]
pub fn hours_minutes(s: f64) -> String {
    if !s.is_finite() {
        return "--".to_owned();
    }
    let s = s.round() as u64;
    match (s / 3600, (s % 3600) / 60) {
        (0, 0) => format!("{s}s"),
        (0, m) => format!("{m}m"),
        (h, m) => format!("{h}h{m:02}m"),
    }
}

/// A task's reward-term column: `rewards/<term>`, the term's mean per env step over the batch.
#[must_use]
pub fn reward_column(term: &str) -> String {
    format!("rewards/{term}")
}

pub use dribble_core::metrics_csv::Table;

/// Reads `path`, naming the file and its filesystem on failure.
fn read_table(path: &Path) -> Result<Table> {
    Table::read(path).with_context(|| crate::checkpoint::io_context("read", path))
}

fn csv_line(values: impl Iterator<Item = String>) -> String {
    values.collect::<Vec<_>>().join(",")
}

/// Writes `table` to `path` atomically (temp file, fsync, rename).
fn write_table(path: &Path, table: &Table) -> Result<()> {
    let tmp = path.with_extension("csv.tmp");
    let mut text = csv_line(table.header.iter().cloned()) + "\n";
    for r in &table.rows {
        text.push_str(&csv_line(r.iter().map(|v| format!("{v}"))));
        text.push('\n');
    }
    let result = (|| -> Result<()> {
        let mut f = File::create(&tmp).with_context(|| crate::checkpoint::io_context("create", &tmp))?;
        f.write_all(text.as_bytes()).with_context(|| crate::checkpoint::io_context("write", &tmp))?;
        f.sync_all().with_context(|| crate::checkpoint::io_context("fsync", &tmp))?;
        fs::rename(&tmp, path).with_context(|| crate::checkpoint::io_context("rename onto", path))
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// `metrics.csv` and the TensorBoard event file of a run.
#[derive(Debug)]
pub struct MetricsSink {
    csv_path: PathBuf,
    /// Open for appending once this process wrote its first row.
    csv: Option<File>,
    /// The header of the file as it stands (empty for a new file).
    header: Vec<String>,
    events: EventWriter,
}

impl MetricsSink {
    /// Opens the run's metrics, keeping only the rows of iterations up to `resume_iteration`
    /// (the checkpoint training goes on from; 0 for a fresh start): later rows are dropped from
    /// `metrics.csv`, and the TensorBoard event files are replaced by one rebuilt from the kept
    /// rows.
    pub fn open(run_dir: &Path, resume_iteration: u64) -> Result<Self> {
        let csv_path = run_dir.join("metrics.csv");
        let tb_dir = run_dir.join("tensorboard");
        let mut table = read_table(&csv_path)?;
        let before = table.rows.len();
        if let Some(i) = table.header.iter().position(|h| h == INDEX_COLUMNS[0]) {
            table.rows.retain(|r| r[i] <= resume_iteration as f64);
        }
        if table.rows.len() != before || table.malformed > 0 {
            tracing::info!(
                dropped = before - table.rows.len(),
                malformed = table.malformed,
                resume_iteration,
                "metrics.csv cut back to the checkpoint"
            );
            table.malformed = 0;
            write_table(&csv_path, &table)?;
        }
        if let Ok(entries) = fs::read_dir(&tb_dir) {
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with("events.out.tfevents.") {
                    fs::remove_file(e.path()).with_context(|| format!("remove {}", e.path().display()))?;
                }
            }
        }
        let mut events = EventWriter::create(&tb_dir)?;
        replay(&mut events, &table)?;
        Ok(Self { csv_path, csv: None, header: table.header, events })
    }

    /// Appends one row; its names must be the header's (the first row of this process fixes
    /// the header, rewriting an older file under it, matching columns by name).
    pub fn record(&mut self, row: &[(String, f64)]) -> Result<()> {
        let names: Vec<String> = row.iter().map(|(n, _)| n.clone()).collect();
        if names.len() < INDEX_COLUMNS.len() || names[..3] != INDEX_COLUMNS {
            bail!("a metrics row must start with {INDEX_COLUMNS:?}; got {:?}", &names[..names.len().min(3)]);
        }
        match self.csv {
            Some(_) if self.header != names => bail!("metrics row columns changed: {names:?} after {:?}", self.header),
            Some(_) => {}
            None => self.start_csv(&names)?,
        }
        let file = self.csv.as_mut().context("csv open")?;
        writeln!(file, "{}", csv_line(row.iter().map(|(_, v)| format!("{v}"))))
            .with_context(|| crate::checkpoint::io_context("write", &self.csv_path))?;
        file.flush()?;
        let step = row[1].1 as i64;
        let unix = dribble_core::transport::unix_ns() as f64 / 1e9;
        let tags: Vec<(&str, f64)> = row[3..].iter().map(|(n, v)| (n.as_str(), *v)).collect();
        self.events.scalars(step, unix, &tags)
    }

    fn start_csv(&mut self, names: &[String]) -> Result<()> {
        if self.header != names {
            let old = read_table(&self.csv_path)?;
            // Keep the old rows under the new header: matched by name, NaN where a column is new.
            let rows = old
                .rows
                .iter()
                .map(|r| names.iter().map(|n| old.header.iter().position(|h| h == n).map_or(f64::NAN, |i| r[i])).collect())
                .collect();
            write_table(&self.csv_path, &Table { header: names.to_vec(), rows, malformed: 0 })?;
        }
        let file = OpenOptions::new()
            .append(true)
            .create(true)
            .open(&self.csv_path)
            .with_context(|| crate::checkpoint::io_context("open", &self.csv_path))?;
        self.csv = Some(file);
        self.header = names.to_vec();
        Ok(())
    }
}

/// Writes the rows of `table` as TensorBoard scalars (step `env_steps`; wall times placed
/// before now by the rows' `wall_time_s`).
fn replay(events: &mut EventWriter, table: &Table) -> Result<()> {
    let (Some(steps), Some(walls)) = (table.column(INDEX_COLUMNS[1]), table.column(INDEX_COLUMNS[2])) else { return Ok(()) };
    let now = dribble_core::transport::unix_ns() as f64 / 1e9;
    let last_wall = walls.last().copied().unwrap_or(0.0);
    for (k, r) in table.rows.iter().enumerate() {
        let tags: Vec<(&str, f64)> =
            table.header.iter().zip(r).filter(|(n, _)| !INDEX_COLUMNS.contains(&n.as_str())).map(|(n, v)| (n.as_str(), *v)).collect();
        events.scalars(steps[k] as i64, now - (last_wall - walls[k]), &tags)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_eta_is_the_steps_to_go_at_the_rate_so_far() {
        assert_eq!(eta_s(3_000, 1_000, 10.0), 30.0);
        assert!(eta_s(3_000, 0, 10.0).is_nan() && eta_s(3_000, 10, 0.0).is_nan());
        let shown: Vec<String> = [f64::NAN, 45.0, 59.6, 720.0, 3_900.0, 36_000.0].iter().map(|s| hours_minutes(*s)).collect();
        assert_eq!(shown, ["--", "45s", "1m", "12m", "1h05m", "10h00m"]);
    }
}
