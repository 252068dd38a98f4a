//! Sim-worker hosts over Zenoh.
//!
//! Same-host traffic stays on iceoryx2 shared memory; between hosts two gateways carry it, so
//! neither the learner nor the sim workers know where a chunk came from:
//!
//! ```text
//!  worker host                                        learner host
//!  sim-worker ─iceoryx2─▶ host gateway ══Zenoh/mTLS══▶ learner gateway ─iceoryx2─▶ learner
//!  sim-worker ◀─iceoryx2─ (weights)    ◀══════════════ (weights, credits) ◀─iceoryx2─ learner
//! ```
//!
//! - **Rollouts**: `dribble/<run>/rollouts/<host>`, `CongestionControl::Block`, one frame per
//!   chunk ([`frame`]) with a per-host sequence number; the learner gateway republishes each
//!   remote worker's chunks on the learner host's rollout service under that worker's id.
//! - **Credits**: the learner gateway grants each host `credits_per_worker × workers` chunks at
//!   its join and one more for every chunk delivered to the learner, as a cumulative total on
//!   `dribble/<run>/credits/<host>`, so a Block put never waits on a stalled learner and a lost
//!   grant is healed by the next one.
//! - **Weights**: `dribble/<run>/weights`, Block; the learner gateway also answers queries on
//!   that key with the newest weights, which a host fetches when it (re)joins.
//! - **Join**: a query on `dribble/<run>/join/<host>` returns the run's config, the host's
//!   worker ids and its first credits; a host whose wire version differs is refused.
//! - **Liveness**: liveliness tokens `dribble/<run>/alive/learner` and
//!   `dribble/<run>/alive/host/<host>`; a host whose token is gone (Zenoh's lease) is dropped,
//!   and rejoins when it is back.

pub mod certs;
pub mod frame;
pub mod host;
pub mod learner;
pub mod probe;
pub mod watch;
pub mod zconf;

use std::path::Path;

use anyhow::{Context, Result};

/// The learner refused this host (its wire version, its name, too many workers): not retried.
#[derive(Debug)]
pub struct Refused(pub String);

impl std::fmt::Display for Refused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Refused {}

/// The key of `rest` inside run `run`.
#[must_use]
pub fn key(run: &str, rest: &str) -> String {
    format!("dribble/{run}/{rest}")
}

/// Worker ids of host slot `slot`: 64 per host above the learner host's own (0 to 63).
#[must_use]
pub fn worker_base(slot: usize) -> u32 {
    64 * (slot as u32 + 1)
}

/// Most hosts one run takes (worker ids stay at or below `dribble_core::transport::MAX_EVENT_ID`).
pub const MAX_HOSTS: usize = 15;

/// Writes `text` to `path` atomically (a reader never sees half a file).
pub fn write_atomic(path: &Path, text: &str) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).with_context(|| format!("write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("rename to {}", path.display()))?;
    Ok(())
}

/// What a host sends with its join query.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JoinRequest {
    /// Host name (its certificate's CN and its Zenoh user).
    pub host: String,
    /// Worker processes it runs.
    pub workers: u32,
    /// Its `dribble_core::WIRE_VERSION`.
    pub wire_version: u32,
    /// Chunks it has sent so far (its next sequence number).
    pub sent: u64,
}

/// The learner gateway's answer to a join.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct JoinReply {
    /// Empty when accepted, else why not.
    pub error: String,
    /// The learner's wire version.
    pub wire_version: u32,
    /// The run's resolved config (TOML).
    pub config_toml: String,
    /// The host's first worker id.
    pub worker_base: u32,
    /// Cumulative chunks the host may have sent.
    pub granted: u64,
}
