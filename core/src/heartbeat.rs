//! Liveness: every supervised process beats from its main loop (never from a thread of its own,
//! so a stuck loop stops the beat) by touching its heartbeat file; the broker reads the file's
//! age and kills and restarts a child whose beat is older than `run.hang_timeout_s`. A dead
//! process is caught by `waitpid`; this catches a hung one.
//!
//! The files live in `/dev/shm` (tmpfs; the system temp dir where there is none), not in the
//! run directory: a beat must never wait for a busy disk, or disk load (a checkpoint's fsync, a
//! writer filling the page cache) would read as a hang. For the same reason the learner's main
//! loop does no disk I/O of its own (`learner/src/writer.rs`) and beats between minibatches.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use crate::RunId;

/// How often a beat is written at most.
const MIN_INTERVAL: Duration = Duration::from_millis(250);

fn dir() -> PathBuf {
    let shm = Path::new("/dev/shm");
    if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    }
}

/// The heartbeat file of `label` in run `run`.
#[must_use]
pub fn path(run: &RunId, label: &str) -> PathBuf {
    dir().join(format!("dribble-heartbeat_{run}_{label}"))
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
    /// The beat of `label` in run `run` (nothing is written until the first `beat`).
    #[must_use]
    pub fn new(run: &RunId, label: &str) -> Self {
        Self { file: path(run, label), last: None }
    }

    /// Records that the main loop is making progress (at most every 0.25 s; cheap otherwise).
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
        let run = RunId::unique("hb-test");
        let mut h = Heartbeat::new(&run, "worker-0");
        let f = path(&run, "worker-0");
        assert_eq!(age(&f), None, "no beat yet");
        h.beat();
        let a = age(&f).expect("written");
        assert!(a < Duration::from_secs(5), "{a:?}");
        std::fs::remove_file(&f).expect("rm");
        h.beat();
        assert_eq!(age(&f), None, "a second beat within the interval writes nothing");
    }
}
