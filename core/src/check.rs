//! Config plumbing every process shares: the error that names the field, the value and what is
//! allowed; range checks for config sections and command-line flags; where the repository and a
//! robot file are. The training config itself (`dribble_task::config`) is built on these.

use std::path::{Path, PathBuf};

/// How many joints the robot config at `path` lists (its `joints`), if it can be read.
#[must_use]
pub fn robot_joint_count(path: &Path) -> Option<usize> {
    let text = std::fs::read_to_string(path).ok()?;
    let value: toml::Value = toml::from_str(&text).ok()?;
    Some(value.get("joints")?.as_array()?.len())
}

/// The repository a binary was built in (the nearest ancestor of the executable with a
/// `Cargo.toml` and an `assets/` directory), else the current directory: where relative robot
/// paths are looked up after the config file's directory.
#[must_use]
pub fn repo_root() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    exe.ancestors()
        .find(|d| d.join("Cargo.toml").is_file() && d.join("assets").is_dir())
        .map(Path::to_path_buf)
        .or_else(|| std::env::current_dir().ok())
}

/// A config value that is not allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value} is not allowed: {allowed}")]
pub struct ConfigError {
    /// Dotted field name, e.g. `run.workers`.
    pub field: String,
    /// The value given.
    pub value: String,
    /// What would be allowed.
    pub allowed: String,
}

/// A [`ConfigError`] for `field = value`, with what would be allowed.
pub fn err(field: &str, value: impl std::fmt::Display, allowed: &str) -> ConfigError {
    ConfigError { field: field.into(), value: value.to_string(), allowed: allowed.into() }
}

/// Pushes an error for `field` when `v` is not finite or outside `lo..=hi`.
pub fn check_range(out: &mut Vec<ConfigError>, field: &str, v: f64, lo: f64, hi: f64, allowed: &str) {
    if !(v.is_finite() && v >= lo && v <= hi) {
        out.push(err(field, v, allowed));
    }
}

/// Command-line flags against their ranges, `(flag, value, low, high)` each: the first one
/// outside (or not finite) as `--flag = value is not allowed: low to high` (the binaries'
/// `validate`s: deploy, robot-rapier, robot-faults).
pub fn check_flags(checks: &[(&str, f64, f64, f64)]) -> Result<(), ConfigError> {
    for &(flag, v, lo, hi) in checks {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            return Err(err(flag, v, &format!("{lo} to {hi}")));
        }
    }
    Ok(())
}
