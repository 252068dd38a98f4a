//! Liveness: every supervised process beats from its main loop (not from a thread of its own,
//! so a stuck loop stops the beat) by rewriting `<run dir>/logs/<label>.heartbeat`; the broker
//! reads the file's age and kills and restarts a child whose beat is older than
//! `run.hang_timeout_s`. A dead process is caught by `waitpid`; this catches a hung one.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

/// How often a beat is written at most.
const MIN_INTERVAL: Duration = Duration::from_millis(500);

/// The heartbeat file of `label` in the run directory `run_dir`.
#[must_use]
pub fn path(run_dir: &Path, label: &str) -> PathBuf {
    run_dir.join("logs").join(format!("{label}.heartbeat"))
}

/// Age of the last beat in `file` (`None`: no beat yet, or unreadable).
#[must_use]
pub fn age(file: &Path) -> Option<Duration> {
    let modified = std::fs::metadata(file).and_then(|m| m.modified()).ok()?;
    Some(SystemTime::now().duration_since(modified).unwrap_or(Duration::ZERO))
}

/// One process's beat.
#[derive(Debug)]
pub struct Heartbeat {
    file: PathBuf,
    last: Option<Instant>,
}

impl Heartbeat {
    /// The beat of `label` in `run_dir` (nothing is written until the first `beat`).
    #[must_use]
    pub fn new(run_dir: &Path, label: &str) -> Self {
        Self { file: path(run_dir, label), last: None }
    }

    /// Records that the main loop is making progress (at most every 0.5 s; cheap otherwise).
    pub fn beat(&mut self) {
        if self.last.is_some_and(|t| t.elapsed() < MIN_INTERVAL) {
            return;
        }
        self.last = Some(Instant::now());
        // A failed write only risks a false "hung": the broker then restarts this process.
        let _ = std::fs::write(&self.file, b"alive\n");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_beat_makes_the_file_young_and_beats_are_rate_limited() {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::create_dir_all(dir.path().join("logs")).expect("logs");
        let mut h = Heartbeat::new(dir.path(), "worker-0");
        let f = path(dir.path(), "worker-0");
        assert_eq!(age(&f), None, "no beat yet");
        h.beat();
        let a = age(&f).expect("written");
        assert!(a < Duration::from_secs(5), "{a:?}");
        std::fs::remove_file(&f).expect("rm");
        h.beat();
        assert_eq!(age(&f), None, "a second beat within 0.5 s writes nothing");
    }
}
