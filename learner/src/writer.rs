//! The learner's disk writer: one thread that owns every file the learner writes during
//! training (`metrics.csv`, the TensorBoard events, checkpoints), fed through a bounded
//! channel. The main loop only hands over rows and serialised checkpoints, so a disk that is
//! slow to write or to fsync (another process flooding it) never stalls training or its
//! heartbeat; while the queue is full the main loop waits *and beats*, and says so.
//!
//! A failure stops the thread; the main loop gets its error (naming the file and the
//! filesystem) at the next hand-over or at [`DiskWriter::finish`]. On a clean stop every queued
//! job is written before the process exits.

use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{anyhow, Result};
use crossbeam::channel::{bounded, SendTimeoutError, Sender};
use dribble_core::every::Every;
use dribble_core::heartbeat::Heartbeat;

use crate::checkpoint::{self, Checkpoint};
use crate::metrics::{MetricsSink, Row};

/// Jobs queued at most before the main loop waits.
const QUEUE: usize = 16;

enum Job {
    Metrics(Row),
    Checkpoint { ckpt: Box<Checkpoint>, keep: usize, is_best: bool },
}

/// The writer thread's handle.
#[derive(Debug)]
pub struct DiskWriter {
    tx: Option<Sender<Job>>,
    handle: Option<JoinHandle<Result<()>>>,
}

impl DiskWriter {
    /// Starts the thread for `run_dir`; it first cuts the metrics back to `resume_iteration`
    /// (see [`MetricsSink::open`]).
    pub fn start(run_dir: &Path, resume_iteration: u64) -> Result<Self> {
        let (tx, rx) = bounded::<Job>(QUEUE);
        let run_dir: PathBuf = run_dir.to_path_buf();
        let handle = std::thread::Builder::new()
            .name("disk-writer".into())
            .spawn(move || -> Result<()> {
                let ckpt_dir = run_dir.join("checkpoints");
                checkpoint::remove_temp_files(&ckpt_dir);
                let mut sink = MetricsSink::open(&run_dir, resume_iteration)?;
                for job in rx {
                    match job {
                        Job::Metrics(row) => sink.record(&row)?,
                        Job::Checkpoint { ckpt, keep, is_best } => {
                            let path = checkpoint::save(&ckpt_dir, &ckpt, keep, is_best)?;
                            dribble_core::say!("checkpoint iteration={} path={}", ckpt.meta.iteration, path.display());
                        }
                    }
                }
                Ok(())
            })
            .map_err(|e| anyhow!("spawn the disk writer thread: {e}"))?;
        Ok(Self { tx: Some(tx), handle: Some(handle) })
    }

    /// Queues a metrics row.
    pub fn metrics(&mut self, row: Row, heartbeat: &mut Heartbeat) -> Result<()> {
        self.submit(Job::Metrics(row), heartbeat)
    }

    /// Queues a checkpoint.
    pub fn checkpoint(&mut self, ckpt: Checkpoint, keep: usize, is_best: bool, heartbeat: &mut Heartbeat) -> Result<()> {
        self.submit(Job::Checkpoint { ckpt: Box::new(ckpt), keep, is_best }, heartbeat)
    }

    fn submit(&mut self, mut job: Job, heartbeat: &mut Heartbeat) -> Result<()> {
        let tx = self.tx.as_ref().ok_or_else(|| anyhow!("the disk writer is closed"))?;
        let mut report = Every::after(Duration::from_secs(10));
        loop {
            heartbeat.beat();
            match tx.send_timeout(job, Duration::from_millis(100)) {
                Ok(()) => return Ok(()),
                Err(SendTimeoutError::Timeout(j)) => {
                    job = j;
                    if report.due() {
                        tracing::warn!("the disk writer is {QUEUE} jobs behind; waiting for the disk");
                    }
                }
                // The thread ended: it failed.
                Err(SendTimeoutError::Disconnected(_)) => {
                    self.join(heartbeat)?;
                    return Err(anyhow!("the disk writer stopped early"));
                }
            }
        }
    }

    /// Writes everything queued, then stops the thread; its error if it failed.
    pub fn finish(mut self, heartbeat: &mut Heartbeat) -> Result<()> {
        self.tx = None;
        self.join(heartbeat)
    }

    /// Waits (beating) for the thread to end; its error if it failed.
    fn join(&mut self, heartbeat: &mut Heartbeat) -> Result<()> {
        let Some(handle) = self.handle.take() else { return Ok(()) };
        while !handle.is_finished() {
            heartbeat.beat();
            std::thread::sleep(Duration::from_millis(20));
        }
        match handle.join() {
            Ok(result) => result,
            Err(_) => Err(anyhow!("the disk writer thread panicked")),
        }
    }
}
