//! Run identity and isolation: run ids, service names and the per-run iceoryx2 config.
//!
//! Every run (and every test) gets its own iceoryx2 `global.prefix`, so two runs on one machine
//! never see each other's services, nodes or shared-memory files, and the files of one run can
//! be found and removed by that prefix.

use std::fmt;
use std::path::{Path, PathBuf};

use iceoryx2::config::Config;
use iceoryx2::prelude::*;

/// Longest accepted run id, in bytes.
pub const MAX_RUN_ID_LEN: usize = 64;

/// A validated run id: 1 to [`MAX_RUN_ID_LEN`] characters from `[A-Za-z0-9_-]`.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

/// A run id that was refused, with the reason.
#[derive(Debug, thiserror::Error)]
#[error("run id {value:?} is not allowed: {reason} (allowed: 1 to {MAX_RUN_ID_LEN} characters from [A-Za-z0-9_-])")]
pub struct RunIdError {
    /// The refused value.
    pub value: String,
    /// What is wrong with it.
    pub reason: &'static str,
}

impl RunId {
    /// Validates `value` as a run id.
    pub fn new(value: &str) -> Result<Self, RunIdError> {
        let err = |reason| RunIdError { value: value.to_owned(), reason };
        if value.is_empty() {
            return Err(err("it is empty"));
        }
        if value.len() > MAX_RUN_ID_LEN {
            return Err(err("it is too long"));
        }
        if !value.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') {
            return Err(err("it contains a character outside the allowed set"));
        }
        Ok(Self(value.to_owned()))
    }

    /// A fresh run id that no other process on this machine uses: `<stem>-<pid>-<nanos>`.
    #[must_use]
    pub fn unique(stem: &str) -> Self {
        let nanos =
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() % 1_000_000_000_000).unwrap_or(0);
        let stem: String = stem.chars().filter(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-').take(24).collect();
        let stem = if stem.is_empty() { "run".to_owned() } else { stem };
        Self(format!("{stem}-{}-{nanos}", std::process::id()))
    }

    /// The id as a string.
    #[must_use]
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix of this run: `dr_<run-id>_`. Every file of the run starts with it.
    #[must_use]
    pub fn prefix(&self) -> String {
        format!("dr_{}_", self.0)
    }

    /// Name of one of the run's services: `dribble/<run-id>/<service>`.
    pub fn service_name(&self, service: &str) -> Result<ServiceName, crate::error::TransportError> {
        let name = format!("dribble/{}/{}", self.0, service);
        ServiceName::new(&name).map_err(|e| crate::error::TransportError::Name { name, reason: format!("{e:?}") })
    }

    /// The iceoryx2 configuration of this run: the global config with the run's prefix.
    pub fn iceoryx_config(&self) -> Result<Config, crate::error::TransportError> {
        quiet_iceoryx_logs();
        let mut cfg = Config::global_config().clone();
        let prefix = self.prefix();
        cfg.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|e| crate::error::TransportError::Name { name: prefix.clone(), reason: format!("{e:?}") })?;
        Ok(cfg)
    }

    /// Every file of this run left in `/dev/shm` or under the iceoryx2 root directory.
    #[must_use]
    pub fn leftover_files(&self) -> Vec<PathBuf> {
        let prefix = self.prefix();
        let mut found = Vec::new();
        collect_with_prefix(Path::new("/dev/shm"), &prefix, false, &mut found);
        collect_with_prefix(Path::new(ICEORYX2_ROOT), &prefix, true, &mut found);
        found
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// iceoryx2 logs warnings (e.g. "no config file was loaded") to stderr by default; keep only
/// errors unless `IOX2_LOG_LEVEL` says otherwise.
fn quiet_iceoryx_logs() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| set_log_level_from_env_or(LogLevel::Error));
}

/// The iceoryx2 root directory of the default platform configuration.
pub const ICEORYX2_ROOT: &str = "/tmp/iceoryx2";

fn collect_with_prefix(dir: &Path, prefix: &str, recurse: bool, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if name.to_string_lossy().starts_with(prefix) {
            out.push(path.clone());
        }
        if recurse && is_dir {
            collect_with_prefix(&path, prefix, true, out);
        }
    }
}

/// What a clean-up of a run's stale resources did.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct CleanupReport {
    /// Nodes found alive (their resources were left alone).
    pub alive_nodes: usize,
    /// Dead nodes whose resources were removed.
    pub dead_nodes_removed: usize,
    /// Dead nodes whose resources could not be removed.
    pub dead_nodes_failed: usize,
}

/// Counts the run's nodes: `(alive, dead)`. Dead nodes are crashed processes whose resources
/// nobody has removed yet.
pub fn node_census(run: &RunId) -> Result<(usize, usize), crate::error::TransportError> {
    let cfg = run.iceoryx_config()?;
    let (mut alive, mut dead) = (0, 0);
    Node::<ipc::Service>::list(&cfg, |state| {
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(_) => dead += 1,
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| crate::error::TransportError::Iceoryx { op: "list nodes", detail: format!("{e:?}") })?;
    Ok((alive, dead))
}

/// Removes the resources of every dead node of the run (a crashed earlier run with the same id,
/// a killed worker). Alive nodes are counted and left alone.
pub fn cleanup_dead_nodes(run: &RunId) -> Result<CleanupReport, crate::error::TransportError> {
    let cfg = run.iceoryx_config()?;
    let mut report = CleanupReport::default();
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(&cfg, |state| {
        match state {
            NodeState::Alive(_) => report.alive_nodes += 1,
            NodeState::Dead(view) => dead.push(view),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| crate::error::TransportError::Iceoryx { op: "list nodes", detail: format!("{e:?}") })?;
    for view in dead {
        match view.try_remove_stale_resources() {
            Ok(()) => report.dead_nodes_removed += 1,
            Err(_) => report.dead_nodes_failed += 1,
        }
    }
    Ok(report)
}

/// The run id in a file name of a run made by [`RunId::unique`]: `dr_<id>_…` (iceoryx2's) or
/// `dribble-heartbeat_<id>_<label>`, the id being `<stem>-<pid>-<nanos>`; with its pid.
fn run_in_file_name(name: &str) -> Option<(RunId, u32)> {
    let rest = name.strip_prefix("dr_").or_else(|| name.strip_prefix("dribble-heartbeat_"))?;
    // The id ends at the first `_` after `-<digits>-<digits>`.
    for (end, _) in rest.match_indices('_') {
        let id = &rest[..end];
        let mut parts = id.rsplitn(3, '-');
        let (Some(nanos), Some(pid), Some(stem)) = (parts.next(), parts.next(), parts.next()) else { continue };
        let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
        if digits(nanos) && digits(pid) && !stem.is_empty() {
            return Some((RunId::new(id).ok()?, pid.parse().ok()?));
        }
    }
    None
}

/// When process `pid` started, as seconds since the epoch (`None`: no such process).
fn process_start_s(pid: u32) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Field 22 (starttime, clock ticks after boot), counted after the command's closing ')'.
    let after = stat.rsplit_once(')')?.1;
    let ticks: f64 = after.split_whitespace().nth(19)?.parse().ok()?;
    let boot: f64 = std::fs::read_to_string("/proc/stat").ok()?.lines().find_map(|l| l.strip_prefix("btime "))?.trim().parse().ok()?;
    // SAFETY: sysconf has no memory effects.
    let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    (hz > 0).then(|| boot + ticks / hz as f64)
}

fn modified_s(p: &Path) -> Option<f64> {
    let m = std::fs::symlink_metadata(p).and_then(|m| m.modified()).ok()?;
    m.duration_since(std::time::UNIX_EPOCH).ok().map(|d| d.as_secs_f64())
}

/// The runs (ids from [`RunId::unique`]) whose files are on this machine though no process of
/// theirs is: no live iceoryx2 node, and the pid in the id gone or reused (a process that
/// started after the run's oldest file), each with its files (`/dev/shm`, the iceoryx2 root,
/// heartbeats). Runs of other id forms (tests' fixed ids) are never listed.
#[must_use]
pub fn dead_runs() -> Vec<(RunId, Vec<PathBuf>)> {
    let mut files: std::collections::BTreeMap<String, (RunId, u32, Vec<PathBuf>)> = std::collections::BTreeMap::new();
    let mut visit = |dir: &Path, recurse: bool| {
        let mut found = Vec::new();
        collect_with_prefix(dir, "d", recurse, &mut found);
        for p in found {
            let Some(name) = p.file_name().map(|n| n.to_string_lossy().into_owned()) else { continue };
            if let Some((id, pid)) = run_in_file_name(&name) {
                files.entry(id.0.clone()).or_insert_with(|| (id, pid, Vec::new())).2.push(p);
            }
        }
    };
    visit(Path::new("/dev/shm"), false);
    visit(Path::new(ICEORYX2_ROOT), true);
    files
        .into_values()
        .filter(|(id, pid, paths)| {
            if node_census(id).is_ok_and(|(alive, _)| alive > 0) {
                return false;
            }
            let oldest = paths.iter().filter_map(|p| modified_s(p)).fold(f64::INFINITY, f64::min);
            // Alive and started before the run's files: the run's own process.
            !process_start_s(*pid).is_some_and(|start| start <= oldest + 2.0)
        })
        .map(|(id, _, paths)| (id, paths))
        .collect()
}

/// Removes the files of every run [`dead_runs`] lists (files first, then directories); returns
/// the runs and how many of their paths were removed.
#[must_use]
pub fn remove_dead_runs() -> Vec<(RunId, usize)> {
    dead_runs()
        .into_iter()
        .map(|(id, mut paths)| {
            paths.sort_by_key(|p| std::cmp::Reverse(p.components().count()));
            let removed = paths
                .iter()
                .filter(|p| if p.is_dir() { std::fs::remove_dir_all(p).is_ok() } else { std::fs::remove_file(p).is_ok() })
                .count();
            (id, removed)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_outside_the_allowed_set_are_refused_with_the_value() {
        for bad in ["", "a/b", "a b", "ä", &"x".repeat(65)] {
            let err = RunId::new(bad).expect_err(bad);
            assert!(err.to_string().contains(&format!("{bad:?}")), "{err}");
        }
        assert!(RunId::new("exp_1-a").is_ok());
    }

    #[test]
    fn service_names_are_namespaced_by_the_run() {
        let run = RunId::new("r1").expect("valid");
        let name = run.service_name("rollouts").expect("valid name");
        assert_eq!(name.as_str(), "dribble/r1/rollouts");
    }

    #[test]
    fn the_run_id_and_its_pid_are_read_back_from_its_file_names() {
        let id = RunId::unique("dribble-s2_x");
        let pid = std::process::id();
        for name in [format!("{}abc_def", id.prefix()), format!("dribble-heartbeat_{id}_worker-0")] {
            assert_eq!(run_in_file_name(&name), Some((id.clone(), pid)), "{name}");
        }
        for other in ["dr_fixed_rollouts", "dribble-heartbeat_t1_learner", "iox2_x", "dr_a-1_b"] {
            assert_eq!(run_in_file_name(other), None, "{other}");
        }
        // This process started before now: a run with its pid and a file from now is alive.
        let start = process_start_s(pid).expect("our own start");
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).expect("clock").as_secs_f64();
        assert!(start <= now + 1.0 && start > now - 86_400.0 * 30.0, "{start} {now}");
    }

    #[test]
    fn unique_run_ids_differ_and_are_valid() {
        let a = RunId::unique("t");
        let b = RunId::unique("t");
        assert_ne!(a, b);
        assert!(RunId::new(a.as_str()).is_ok());
    }
}
