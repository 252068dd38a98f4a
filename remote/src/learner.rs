//! The learner host's gateway (`broker gateway-learner`, started by `broker train` when
//! `remote.listen` is set): takes hosts' joins, republishes their chunks on this host's rollout
//! service under each remote worker's id, grants credits, and forwards the learner's weights.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use dribble_core::heartbeat::Heartbeat;
use dribble_core::{Backpressure, RolloutPublisher, RunId, Transport, WeightsSpec, WIRE_VERSION};
use dribble_task::config::TrainConfig;
use zenoh::bytes::ZBytes;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::frame::{self, FrameError};
use crate::{key, worker_base, JoinReply, JoinRequest, MAX_HOSTS};

/// Where the learner gateway finds its run.
#[derive(Debug, Clone)]
pub struct LearnerGatewayArgs {
    /// The run directory (its `config.toml`, where `remote.json` is written).
    pub run_dir: PathBuf,
    /// The run id (iceoryx2 domain on this host and the Zenoh key prefix).
    pub run_id: String,
}

/// One joined host as the learner gateway sees it.
#[derive(Default, serde::Serialize)]
struct HostState {
    slot: usize,
    workers: u32,
    /// Joined and its liveliness token present.
    joined: bool,
    /// Cumulative chunks granted.
    granted: u64,
    /// Next expected sequence number.
    expected: u64,
    chunks: u64,
    bytes: u64,
    gaps: u64,
    refused: u64,
    undelivered: u64,
    joins: u64,
    drops: u64,
    #[serde(skip)]
    publishers: HashMap<u32, RolloutPublisher>,
}

/// Counters of the whole gateway, written to `<run>/remote.json` every second.
#[derive(Default, serde::Serialize)]
struct Status {
    hosts: std::collections::BTreeMap<String, HostState>,
    /// Frames from a host that had not joined (or was dropped): not delivered, no credit.
    unjoined_chunks: u64,
    /// Joins refused (wire version, unknown host, too many workers).
    refused_joins: u64,
    weights_published: u64,
    weights_version: u64,
    weights_queries: u64,
    /// Links refused (certificate, password) and messages the ACL denied, from Zenoh's log.
    #[serde(flatten)]
    links: crate::watch::Counts,
}

fn host_of(key_expr: &str) -> String {
    key_expr.rsplit('/').next().unwrap_or_default().to_owned()
}

/// Runs the gateway until SIGINT/SIGTERM.
pub fn run(args: &LearnerGatewayArgs) -> Result<()> {
    let text = std::fs::read_to_string(args.run_dir.join("config.toml")).context("read the run's config.toml")?;
    let cfg = TrainConfig::from_toml(&text).map_err(|e| anyhow::anyhow!("{e}"))?;
    let run = RunId::new(&args.run_id).map_err(|e| anyhow::anyhow!("{e}"))?;
    let r = &cfg.remote;
    let certs = crate::certs::resolve_dir(&cfg.remote.certs_dir)?;
    let link = crate::zconf::Link { block_timeout_s: r.block_timeout_s, lease_s: r.lease_s };
    let zcfg = crate::zconf::learner(&r.listen, &certs, run.as_str(), link)?;
    let session = zenoh::open(zcfg).wait().map_err(|e| anyhow::anyhow!("open the Zenoh session on {}: {e}", r.listen))?;
    let rid = run.as_str().to_owned();
    dribble_core::note!("gateway: listening on {} for run {rid}", r.listen);
    dribble_core::say!("event=gateway_listening endpoint={} run_id={rid}", r.listen);

    let _token = session.liveliness().declare_token(key(&rid, "alive/learner")).wait().map_err(z)?;
    let (tx, rx) = crossbeam::channel::unbounded::<(String, ZBytes)>();
    // The callback never blocks: credits bound what can queue here.
    let _rollouts = session
        .declare_subscriber(key(&rid, "rollouts/*"))
        .callback(move |s| {
            let _ = tx.send((host_of(s.key_expr().as_str()), s.payload().clone()));
        })
        .wait()
        .map_err(z)?;
    let joins = session.declare_queryable(key(&rid, "join/*")).wait().map_err(z)?;
    let weight_queries = session.declare_queryable(key(&rid, "weights")).wait().map_err(z)?;
    let alive = session.liveliness().declare_subscriber(key(&rid, "alive/host/*")).history(true).wait().map_err(z)?;

    // Weights: a thread of their own, so a put blocked on a dead link never holds up rollouts.
    let latest: Arc<Mutex<Option<ZBytes>>> = Arc::default();
    let stop = Arc::new(AtomicBool::new(false));
    let (published, version) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
    let weights_thread = {
        let (session, latest, stop, run, cfg) = (session.clone(), latest.clone(), stop.clone(), run.clone(), cfg.clone());
        let (published, version, rid) = (published.clone(), version.clone(), rid.clone());
        std::thread::spawn(move || -> Result<()> {
            let transport = Transport::open(&run, "gateway-weights")?;
            let mut sub =
                transport.weights_subscriber(&WeightsSpec { len: 1, layout_hash: 0, max_subscribers: cfg.weights_subscribers() })?;
            sub.accept_any_layout();
            let publisher =
                session.declare_publisher(key(&rid, "weights")).congestion_control(CongestionControl::Block).wait().map_err(z)?;
            while !stop.load(Ordering::SeqCst) && !dribble_core::signals::termination_requested() {
                let Some(w) = sub.wait_latest(Duration::from_millis(100))? else { continue };
                let h = *w.header();
                let bytes = ZBytes::from(frame::encode_weights(&h, w.payload()));
                drop(w);
                *latest.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = Some(bytes.clone());
                publisher.put(bytes).wait().map_err(z)?;
                published.fetch_add(1, Ordering::SeqCst);
                version.store(h.policy_version, Ordering::SeqCst);
            }
            Ok(())
        })
    };

    let transport = Transport::open(&run, "gateway")?;
    let spec = cfg.rollout_spec();
    let mut heartbeat = Heartbeat::new(&run, "gateway");
    let mut status = Status::default();
    let mut slots: Vec<String> = Vec::new();
    let mut last_status = Instant::now();
    let mut refusal_logged: HashMap<String, Instant> = HashMap::new();
    let status_path = status_path(&args.run_dir);
    // The counters, with the weights thread's, to `remote.json`.
    let write_status = |s: &mut Status| {
        s.weights_published = published.load(Ordering::SeqCst);
        s.weights_version = version.load(Ordering::SeqCst);
        s.links = crate::watch::counts();
        let _ = crate::write_atomic(&status_path, &serde_json::to_string_pretty(s).unwrap_or_default());
    };
    let credit = |host: &str, granted: u64| {
        // Cumulative totals: a lost grant is healed by the next one, so Drop is safe here and a
        // dead link never blocks the loop.
        let _ = session
            .put(key(&rid, &format!("credits/{host}")), granted.to_le_bytes().to_vec())
            .congestion_control(CongestionControl::Drop)
            .wait();
    };

    while !dribble_core::signals::termination_requested() {
        heartbeat.beat();
        if weights_thread.is_finished() {
            break;
        }
        while let Ok(Some(s)) = alive.try_recv() {
            let host = host_of(s.key_expr().as_str());
            match s.kind() {
                SampleKind::Put => {
                    dribble_core::note!("gateway: host {host} is alive");
                    dribble_core::say!("event=host_alive host={host}");
                }
                SampleKind::Delete => {
                    if let Some(h) = status.hosts.get_mut(&host) {
                        if h.joined {
                            h.joined = false;
                            h.drops += 1;
                            h.publishers.clear();
                        }
                    }
                    dribble_core::note!("gateway: host {host} is gone (liveliness token removed); dropped from the run");
                    dribble_core::say!("event=host_dropped host={host}");
                }
            }
        }
        for r in crate::watch::take_learner_refusals() {
            dribble_core::note!("gateway: refused a host's link ({}): {}; {}", r.cause, r.reason, r.who);
            dribble_core::say!("event=link_refused cause={}", r.cause);
        }
        while let Ok(Some(q)) = joins.try_recv() {
            let host = host_of(q.key_expr().as_str());
            let req: Option<JoinRequest> = q.payload().and_then(|p| serde_json::from_slice(&p.to_bytes()).ok());
            let reply = answer_join(&mut status, &mut slots, &cfg, &text, &host, req);
            if reply.error.is_empty() {
                dribble_core::note!("gateway: host {host} joined (worker ids from {})", reply.worker_base);
                dribble_core::say!("event=host_joined host={host} worker_base={}", reply.worker_base);
            } else {
                dribble_core::note!("gateway: refused the join of {host}: {}", reply.error);
                dribble_core::say!("event=join_refused host={host}");
            }
            let body = serde_json::to_vec(&reply).unwrap_or_default();
            if let Err(e) = q.reply(q.key_expr().clone(), body).wait() {
                tracing::warn!("reply to the join of {host}: {e}");
            }
        }
        while let Ok(Some(q)) = weight_queries.try_recv() {
            status.weights_queries += 1;
            let w = latest.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone();
            if let Some(w) = w {
                let _ = q.reply(q.key_expr().clone(), w).wait();
            }
        }
        if let Ok((host, bytes)) = rx.recv_timeout(Duration::from_millis(20)) {
            let Some(h) = status.hosts.get_mut(&host).filter(|h| h.joined) else {
                status.unjoined_chunks += 1;
                continue;
            };
            let mut reader = bytes.reader();
            let (seq, header) = match frame::read_rollout_head(&mut reader, bytes.len()) {
                Ok(f) => f,
                Err(e) => {
                    // A refused chunk used a credit: grant it back, or the host would starve.
                    h.refused += 1;
                    h.granted += 1;
                    credit(&host, h.granted);
                    if refusal_logged.get(&host).is_none_or(|t| t.elapsed() > Duration::from_secs(10)) {
                        dribble_core::note!("gateway: refused a chunk of {host}: {e}");
                        dribble_core::say!("event=chunk_refused host={host} reason={}", reason(&e));
                        refusal_logged.insert(host.clone(), Instant::now());
                    }
                    continue;
                }
            };
            if seq > h.expected {
                h.gaps += seq - h.expected;
            }
            h.expected = h.expected.max(seq + 1);
            let base = worker_base(h.slot);
            let wid = header.worker_id;
            if !(base..base + h.workers).contains(&wid) || header.payload_len as usize != spec.chunk_len {
                h.refused += 1;
                h.granted += 1;
                credit(&host, h.granted);
                continue;
            }
            let publisher = match h.publishers.entry(wid) {
                std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::hash_map::Entry::Vacant(e) => e.insert(transport.rollout_publisher(&spec, wid, Backpressure::Block)?),
            };
            let mut loan = publisher.loan()?;
            *loan.header_mut() = header;
            // The one copy on this side: from Zenoh's receive buffers into shared memory.
            frame::read_payload(&mut reader, loan.payload_mut()).context("read a chunk's payload")?;
            // Blocks while the learner's queue is full (its PPO update): credits stop with it.
            match loan.send() {
                Ok(true) => {}
                Ok(false) => h.undelivered += 1,
                Err(e) => {
                    tracing::warn!("deliver a chunk of {host}: {e}");
                    h.undelivered += 1;
                }
            }
            h.chunks += 1;
            h.bytes += bytes.len() as u64;
            h.granted += 1;
            let g = h.granted;
            credit(&host, g);
        }
        if last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            write_status(&mut status);
        }
    }
    stop.store(true, Ordering::SeqCst);
    // Tell the hosts the run is over, so they stop instead of waiting for the learner. At the
    // highest priority and blocking (up to the link's block timeout): on a slow host's link the
    // weights' queue is full, and a dropped `done` left that host waiting for the learner for
    // ever (seen in the multi-host test with host b at 2 Mbit/s).
    let _ =
        session.put(key(&rid, "done"), b"done".to_vec()).congestion_control(CongestionControl::Block).priority(Priority::RealTime).wait();
    write_status(&mut status);
    match weights_thread.join() {
        Ok(r) => r?,
        Err(_) => anyhow::bail!("the weights thread panicked"),
    }
    let _ = session.close().wait();
    Ok(())
}

/// The answer to host `host`'s join request; an accepted host's state is reset (its slot, and so
/// its worker ids, kept from its first join; credits from what it says it has sent).
fn answer_join(
    status: &mut Status,
    slots: &mut Vec<String>,
    cfg: &TrainConfig,
    config_toml: &str,
    host: &str,
    req: Option<JoinRequest>,
) -> JoinReply {
    let mut reply = JoinReply { error: String::new(), wire_version: WIRE_VERSION, config_toml: String::new(), worker_base: 0, granted: 0 };
    let req = match req {
        None => {
            reply.error = "the join carries no valid request".into();
            None
        }
        Some(req) if req.host != host => {
            reply.error = format!("host {:?} asked to join as {host:?}", req.host);
            None
        }
        Some(req) if req.wire_version != WIRE_VERSION => {
            reply.error = format!(
                "wire version {} refused: the learner speaks {WIRE_VERSION}; rebuild the host from the same commit",
                req.wire_version
            );
            None
        }
        Some(req) => Some(req),
    };
    if let Some(req) = req {
        let slot = slots.iter().position(|s| s == host).unwrap_or(slots.len());
        let others: u32 = status.hosts.iter().filter(|(n, h)| h.joined && n.as_str() != host).map(|(_, h)| h.workers).sum();
        let max = cfg.remote.max_remote_workers;
        if slot >= MAX_HOSTS {
            reply.error = format!("this run takes at most {MAX_HOSTS} hosts");
        } else if !(1..=64).contains(&req.workers) || (others + req.workers) as usize > max {
            reply.error = format!(
                "{} workers refused: 1 to 64 per host and at most remote.max_remote_workers = {max} in all ({others} already joined)",
                req.workers
            );
        } else {
            if slot == slots.len() {
                slots.push(host.to_owned());
            }
            let h = status.hosts.entry(host.to_owned()).or_default();
            h.slot = slot;
            h.workers = req.workers;
            h.joined = true;
            h.joins += 1;
            h.expected = req.sent;
            h.granted = req.sent + u64::from(cfg.remote.credits_per_worker) * u64::from(req.workers);
            h.publishers.clear();
            reply.config_toml = config_toml.to_owned();
            reply.worker_base = worker_base(slot);
            reply.granted = h.granted;
        }
    }
    if !reply.error.is_empty() {
        status.refused_joins += 1;
    }
    reply
}

fn reason(e: &FrameError) -> &'static str {
    match e {
        FrameError::Malformed { .. } => "malformed",
        FrameError::WireVersion { .. } => "wire_version",
        FrameError::Length { .. } => "length",
    }
}

/// Zenoh's errors as anyhow's.
pub(crate) fn z(e: zenoh::Error) -> anyhow::Error {
    anyhow::anyhow!("zenoh: {e}")
}

/// The status file of a run directory.
#[must_use]
pub fn status_path(run_dir: &Path) -> PathBuf {
    run_dir.join("remote.json")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn req(host: &str, workers: u32, sent: u64) -> Option<JoinRequest> {
        Some(JoinRequest { host: host.into(), workers, wire_version: WIRE_VERSION, sent })
    }

    #[test]
    fn a_join_gets_worker_ids_by_first_arrival_kept_across_rejoins_and_credits_from_what_was_sent() {
        let (mut st, mut slots, cfg) = (Status::default(), Vec::new(), TrainConfig::default());
        let a = answer_join(&mut st, &mut slots, &cfg, "cfg", "a", req("a", 2, 0));
        let b = answer_join(&mut st, &mut slots, &cfg, "cfg", "b", req("b", 1, 0));
        assert_eq!((a.error.as_str(), a.worker_base, a.granted, a.config_toml.as_str()), ("", 64, 4, "cfg"));
        assert_eq!((b.worker_base, b.granted), (128, 2));
        // a comes back after sending 10 chunks: same ids, credits counted on from 10.
        st.hosts.get_mut("a").expect("a").joined = false;
        let again = answer_join(&mut st, &mut slots, &cfg, "cfg", "a", req("a", 2, 10));
        assert_eq!((again.worker_base, again.granted, st.hosts["a"].joins, st.hosts["a"].expected), (64, 14, 2, 10));
        assert_eq!(st.refused_joins, 0);
    }

    #[test]
    fn a_join_of_another_wire_version_a_false_name_or_too_many_workers_is_refused_and_counted() {
        let (mut st, mut slots) = (Status::default(), Vec::new());
        let mut cfg = TrainConfig::default();
        cfg.remote.max_remote_workers = 3;
        let old = Some(JoinRequest { host: "a".into(), workers: 1, wire_version: WIRE_VERSION - 1, sent: 0 });
        let r = answer_join(&mut st, &mut slots, &cfg, "cfg", "a", old);
        assert!(r.error.contains(&format!("wire version {} refused", WIRE_VERSION - 1)) && r.config_toml.is_empty(), "{}", r.error);
        assert!(answer_join(&mut st, &mut slots, &cfg, "cfg", "a", req("b", 1, 0)).error.contains("asked to join as"));
        assert!(answer_join(&mut st, &mut slots, &cfg, "cfg", "a", None).error.contains("no valid request"));
        assert!(answer_join(&mut st, &mut slots, &cfg, "cfg", "a", req("a", 2, 0)).error.is_empty());
        let r = answer_join(&mut st, &mut slots, &cfg, "cfg", "b", req("b", 2, 0));
        assert!(r.error.contains("remote.max_remote_workers = 3") && r.error.contains("2 already joined"), "{}", r.error);
        assert_eq!(st.refused_joins, 4);
        assert!(!st.hosts.contains_key("b"), "a refused host gets no state");
    }
}
