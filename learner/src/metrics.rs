//! Metrics under fixed names (CleanRL's where they exist), one CSV row per iteration, and the
//! one-line progress report.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;

use anyhow::Result;

/// Column names of `metrics.csv`, in order. Stable: tools and tests read them by name.
pub const COLUMNS: &[&str] = &[
    "iteration",
    "env_steps",
    "wall_time_s",
    "charts/SPS",
    "charts/episodic_return",
    "charts/episodic_length",
    "charts/episodes",
    "charts/learning_rate",
    "charts/policy_version",
    "charts/policy_lag",
    "charts/stale_chunks_dropped",
    "charts/refused_chunks",
    "losses/policy_loss",
    "losses/value_loss",
    "losses/entropy",
    "losses/approx_kl",
    "losses/clipfrac",
    "losses/explained_variance",
    "time/collect_s",
    "time/learn_s",
];

/// The task's columns after [`COLUMNS`]: `rewards/<term>`, each term's mean per env step over
/// the iteration's batch (the terms sum to the mean reward).
#[must_use]
pub fn reward_columns(terms: &[&str]) -> Vec<String> {
    terms.iter().map(|t| format!("rewards/{t}")).collect()
}

/// Appends rows to `metrics.csv` (writing the header when the file is new).
#[derive(Debug)]
pub struct MetricsWriter {
    file: File,
    width: usize,
}

impl MetricsWriter {
    /// Opens (or creates) `path` for appending; the header is [`COLUMNS`] then `extra`.
    pub fn open(path: &Path, extra: &[String]) -> Result<Self> {
        let fresh = !path.exists() || std::fs::metadata(path)?.len() == 0;
        let mut file = OpenOptions::new().create(true).append(true).open(path)?;
        let header: Vec<&str> = COLUMNS.iter().copied().chain(extra.iter().map(String::as_str)).collect();
        if fresh {
            writeln!(file, "{}", header.join(","))?;
        }
        Ok(Self { file, width: header.len() })
    }

    /// Writes one row; `values` follow the header.
    pub fn row(&mut self, values: &[f64]) -> Result<()> {
        assert_eq!(values.len(), self.width, "one value per column");
        let cells: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
        writeln!(self.file, "{}", cells.join(","))?;
        self.file.flush()?;
        Ok(())
    }
}
