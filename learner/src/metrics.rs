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

/// Appends rows to `metrics.csv` (writing the header when the file is new).
#[derive(Debug)]
pub struct MetricsWriter {
    file: File,
}

impl MetricsWriter {
    /// Opens (or creates) `path` for appending.
    pub fn open(path: &Path) -> Result<Self> {
        let fresh = !path.exists() || std::fs::metadata(path)?.len() == 0;
        let mut file = OpenOptions::new().create(true).append(true).open(path)?;
        if fresh {
            writeln!(file, "{}", COLUMNS.join(","))?;
        }
        Ok(Self { file })
    }

    /// Writes one row; `values` follow [`COLUMNS`].
    pub fn row(&mut self, values: &[f64]) -> Result<()> {
        assert_eq!(values.len(), COLUMNS.len(), "one value per column");
        let cells: Vec<String> = values.iter().map(|v| format!("{v}")).collect();
        writeln!(self.file, "{}", cells.join(","))?;
        self.file.flush()?;
        Ok(())
    }
}
