//! `[remote]`: worker hosts over Zenoh (`docs/HOSTS.md`): the learner host's endpoint and
//! certificates, the credits and leases of remote workers.

use serde::{Deserialize, Serialize};

use dribble_core::check::{check_range, err, ConfigError};

/// Other hosts' sim workers (`dribble-remote`): the learner host listens on `listen`, hosts join
/// with `broker join`. Nothing listens anywhere unless `listen` is set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RemoteConfig {
    /// Zenoh endpoint the learner host's gateway listens on, e.g. `tls/10.77.0.1:7447`; empty =
    /// no remote hosts (the default). Only `tls/` endpoints are accepted.
    pub listen: String,
    /// Directory made by `broker certs` (CA, the learner's key pair, `users.txt`, `hosts.txt`).
    pub certs_dir: String,
    /// Of the `run.workers` chunks in a batch, how many the run expects from joined hosts: the
    /// broker starts `run.workers − remote_workers` workers here. Default 0.
    pub remote_workers: usize,
    /// Chunks a remote worker may have in flight before the learner grants more. Default 2.
    pub credits_per_worker: u32,
    /// Most remote worker processes at once (all hosts). Default 32.
    pub max_remote_workers: usize,
    /// A blocked put waits this long before Zenoh closes the session (its
    /// `block.wait_before_close`), s. Default 5.
    pub block_timeout_s: f64,
    /// A host whose liveliness token has been gone this long is dropped, s (Zenoh's lease).
    /// Default 10.
    pub lease_s: f64,
}

impl Default for RemoteConfig {
    fn default() -> Self {
        Self {
            listen: String::new(),
            certs_dir: String::new(),
            remote_workers: 0,
            credits_per_worker: 2,
            max_remote_workers: 32,
            block_timeout_s: 5.0,
            lease_s: 10.0,
        }
    }
}

impl RemoteConfig {
    /// Whether the run takes workers from other hosts.
    #[must_use]
    pub fn enabled(&self) -> bool {
        !self.listen.is_empty()
    }

    pub(crate) fn validate(&self, workers: usize, out: &mut Vec<ConfigError>) {
        if self.enabled() && !self.listen.starts_with("tls/") {
            out.push(err("remote.listen", format!("{:?}", self.listen), "a tls/<address>:<port> endpoint (mutual TLS only), or empty"));
        }
        if self.enabled() && self.certs_dir.is_empty() {
            out.push(err("remote.certs_dir", "\"\"", "the directory `broker certs` made (needed with remote.listen)"));
        }
        if self.remote_workers > workers {
            out.push(err("remote.remote_workers", self.remote_workers, "0 to run.workers"));
        }
        if self.remote_workers > 0 && !self.enabled() {
            out.push(err("remote.remote_workers", self.remote_workers, "0 unless remote.listen is set"));
        }
        if !(1..=64).contains(&self.credits_per_worker) {
            out.push(err("remote.credits_per_worker", self.credits_per_worker, "1 to 64"));
        }
        if !(1..=512).contains(&self.max_remote_workers) {
            out.push(err("remote.max_remote_workers", self.max_remote_workers, "1 to 512"));
        }
        check_range(out, "remote.block_timeout_s", self.block_timeout_s, 0.5, 600.0, "0.5 to 600 s");
        check_range(out, "remote.lease_s", self.lease_s, 1.0, 600.0, "1 to 600 s");
    }
}
