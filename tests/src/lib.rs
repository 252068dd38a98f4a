//! Helpers shared by the multi-process tests: children that are killed on drop, read line by
//! line with deadlines, and the `key=value` summaries the peers print.

pub mod netns;

use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

/// A child process whose stdout lines arrive on a channel; killed (and reaped) on drop.
pub struct Proc {
    /// What was started, for failure messages.
    pub command: String,
    child: Option<Child>,
    lines: Receiver<String>,
    /// Every stdout line seen so far.
    pub seen: Vec<String>,
    stderr: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
    stderr_reader: Option<std::thread::JoinHandle<()>>,
}

impl Proc {
    /// Starts `cmd` with stdout and stderr captured.
    pub fn spawn(mut cmd: Command) -> Self {
        let command = format!("{cmd:?}");
        cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).stdin(Stdio::null());
        let mut child = cmd.spawn().unwrap_or_else(|e| panic!("cannot start {command}: {e}"));
        let (tx, rx) = channel();
        let out = child.stdout.take().expect("piped stdout");
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let stderr = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let err = child.stderr.take().expect("piped stderr");
        let sink = stderr.clone();
        let stderr_reader = std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                if let Ok(mut v) = sink.lock() {
                    v.push(line);
                }
            }
        });
        Self { command, child: Some(child), lines: rx, seen: Vec::new(), stderr, stderr_reader: Some(stderr_reader) }
    }

    /// The OS process id.
    pub fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Waits until a stdout line starts with `prefix` and returns it; panics with the
    /// process's output after `timeout`.
    pub fn wait_line(&mut self, prefix: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if line.starts_with(prefix) {
                        return line;
                    }
                }
                Err(RecvTimeoutError::Timeout) => {
                    panic!("no line starting with {prefix:?} within {timeout:?}\n{}", self.report())
                }
                Err(RecvTimeoutError::Disconnected) => {
                    std::thread::sleep(Duration::from_millis(50));
                    panic!("process ended before printing {prefix:?}\n{}", self.report())
                }
            }
        }
    }

    /// Sends `signal` (e.g. `libc::SIGINT`) to the process.
    pub fn signal(&self, signal: i32) {
        if let Some(c) = &self.child {
            // SAFETY: kill(2) on a pid we own and have not reaped yet.
            unsafe {
                libc::kill(c.id() as i32, signal);
            }
        }
    }

    /// Waits for the process to exit; panics with its output after `timeout`.
    pub fn wait_exit(&mut self, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            let child = self.child.as_mut().expect("not yet reaped");
            if let Some(status) = child.try_wait().expect("try_wait") {
                // Drain what is left of stdout.
                while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) {
                    self.seen.push(line);
                }
                // Stderr ends when every holder of the pipe has exited (grandchildren too).
                if let Some(h) = self.stderr_reader.take() {
                    let _ = h.join();
                }
                self.child = None;
                return status;
            }
            if Instant::now() > deadline {
                panic!("process did not exit within {timeout:?}\n{}", self.report());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Kills with SIGKILL and reaps the process (so its node counts as dead, not as a zombie).
    pub fn kill_and_reap(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// The command, its stdout so far and its stderr, for failure messages.
    pub fn report(&self) -> String {
        let err = self.stderr.lock().map(|v| v.join("\n")).unwrap_or_default();
        format!("command: {}\nstdout:\n{}\nstderr:\n{}", self.command, self.seen.join("\n"), err)
    }

    /// Stderr so far.
    pub fn stderr_text(&self) -> String {
        self.stderr.lock().map(|v| v.join("\n")).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill_and_reap();
    }
}

/// Parses the `key=value` words of a summary line.
pub fn fields(line: &str) -> HashMap<String, String> {
    line.split_whitespace().filter_map(|w| w.split_once('=')).map(|(k, v)| (k.to_owned(), v.to_owned())).collect()
}

/// The integer field `key` of a summary line; panics with the line when absent.
pub fn field_u64(line: &str, key: &str) -> u64 {
    fields(line).get(key).and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("no integer field {key:?} in {line:?}"))
}

/// The JSON in `path` (a gateway's `remote.json`), `Null` while it is missing or half written.
#[must_use]
pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    std::fs::read_to_string(path).ok().and_then(|t| serde_json::from_str(&t).ok()).unwrap_or(serde_json::Value::Null)
}
