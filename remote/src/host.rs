//! A worker host's gateway (`broker gateway-host`, started by `broker join`): joins the run,
//! stands in for the learner on this host's iceoryx2 domain (takes the local workers' chunks,
//! publishes the learner's weights to them) and carries both over Zenoh within its credits.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use dribble_core::heartbeat::Heartbeat;
use dribble_core::{RunId, Transport, WeightsPublisher, WeightsSpec};
use dribble_task::config::TrainConfig;
use zenoh::bytes::ZBytes;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::learner::z;
use crate::{frame, key, JoinReply, JoinRequest};

/// What `broker join` hands its gateway.
#[derive(Debug, Clone)]
pub struct HostGatewayArgs {
    /// The learner's endpoint, `tls/<address>:<port>`.
    pub endpoint: String,
    /// The run id (the Zenoh key prefix), printed by `broker train`.
    pub run: String,
    /// This host's name (its certificate's CN).
    pub host: String,
    /// Worker processes on this host.
    pub workers: u32,
    /// The host's certificates (`ca.pem`, `<host>.pem`, `<host>.key`, `<host>.password`).
    pub certs_dir: PathBuf,
    /// This host's run directory: `config.toml` and `join.json` appear here once joined,
    /// `remote.json` holds the counters.
    pub dir: PathBuf,
    /// The iceoryx2 domain of this host's processes.
    pub local_run: String,
    /// Link settings.
    pub block_timeout_s: f64,
    /// Link lease, s.
    pub lease_s: f64,
    /// Wire version written into frames and the join (tests of the refusal path only).
    pub wire_version: u32,
    /// Give up (exit 2) after this many links the learner refused (its certificate or password
    /// check); 0 retries forever. An unreachable learner is always retried.
    pub max_refusals: u32,
}

/// Counters of the host gateway, written to `<dir>/remote.json` every second.
#[derive(Debug, Default, serde::Serialize)]
struct Status {
    connected: bool,
    joins: u64,
    worker_base: u32,
    chunks_sent: u64,
    bytes_sent: u64,
    granted: u64,
    /// Chunks dropped here while the learner was unreachable.
    dropped_disconnected: u64,
    credit_waits: u64,
    #[serde(flatten)]
    weights: WeightsStatus,
}

/// What the weights thread counts.
#[derive(Debug, Default, Clone, serde::Serialize)]
struct WeightsStatus {
    /// Broadcasts received (and timed).
    weights_received: u64,
    /// Weights fetched by query at a (re)join.
    weights_fetched: u64,
    weights_version: u64,
    /// Seconds from the learner's publication to the republish here (clocks of one machine or
    /// synchronised hosts), the last one and the largest.
    weights_latency_s: f64,
    weights_latency_max_s: f64,
    /// Sum over the broadcasts (the mean is the sum over `weights_received`).
    weights_latency_sum_s: f64,
    /// Weights frames refused (wire version, length).
    weights_refused: u64,
}

fn join(session: &zenoh::Session, args: &HostGatewayArgs, sent: u64) -> Result<Option<JoinReply>> {
    let req = JoinRequest { host: args.host.clone(), workers: args.workers, wire_version: args.wire_version, sent };
    let replies = session
        .get(key(&args.run, &format!("join/{}", args.host)))
        .payload(serde_json::to_vec(&req)?)
        .timeout(Duration::from_secs(5))
        .wait()
        .map_err(z)?;
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            let r: JoinReply = serde_json::from_slice(&sample.payload().to_bytes()).context("the learner's join reply")?;
            if !r.error.is_empty() {
                return Err(crate::Refused(format!("the learner refused this host: {}", r.error)).into());
            }
            return Ok(Some(r));
        }
    }
    Ok(None)
}

/// The link failures a host saw before its first join: each new cause is told at once, and
/// after `max` refusals in a row the host gives up.
#[derive(Debug, Default)]
struct Refusals {
    in_a_row: u32,
    told: Option<&'static str>,
}

impl Refusals {
    /// Sees one failure; returns the message to exit with once `max` (≥ 1) refusals came in a row.
    fn see(&mut self, f: &crate::watch::LinkFailure, host: &str, max: u32) -> Option<String> {
        if self.told != Some(f.cause()) {
            self.told = Some(f.cause());
            dribble_core::note!("gateway: {}", f.explain(host));
            dribble_core::say!("event=link_failed host={host} cause={}", f.cause());
        }
        if !f.is_refusal() {
            self.in_a_row = 0;
            return None;
        }
        self.in_a_row += 1;
        (max > 0 && self.in_a_row >= max).then(|| format!("gave up after {} refused links: {}", self.in_a_row, f.explain(host)))
    }
}

/// Republishes a weights frame from the learner to this host's workers (the publisher is made
/// at the first frame: its length and layout come from the learner).
fn publish(
    bytes: &ZBytes,
    broadcast: bool,
    weights: &mut Option<WeightsPublisher>,
    transport: &Transport,
    subscribers: usize,
    status: &mut WeightsStatus,
) -> Result<()> {
    let data = bytes.to_bytes();
    let f = match frame::decode_weights(&data) {
        Ok(f) => f,
        Err(e) => {
            status.weights_refused += 1;
            tracing::warn!("refused weights from the learner: {e}");
            return Ok(());
        }
    };
    if weights.is_none() {
        let spec = WeightsSpec { len: f.header.payload_len as usize, layout_hash: f.header.layout_hash, max_subscribers: subscribers };
        *weights = Some(transport.weights_publisher(&spec)?);
    }
    if let Some(w) = weights.as_mut() {
        w.publish_forwarded(&f.header, |dst| frame::copy_payload(f.payload, dst))?;
    }
    status.weights_version = f.header.policy_version;
    if broadcast {
        let lat = dribble_core::transport::unix_ns().saturating_sub(f.header.published_unix_ns) as f64 * 1e-9;
        status.weights_received += 1;
        status.weights_latency_s = lat;
        status.weights_latency_max_s = status.weights_latency_max_s.max(lat);
        status.weights_latency_sum_s += lat;
    } else {
        status.weights_fetched += 1;
    }
    Ok(())
}

/// Runs the host gateway until the run ends (the learner says `done`) or SIGINT/SIGTERM.
pub fn run(args: &HostGatewayArgs) -> Result<()> {
    crate::certs::check_host_name(&args.host)?;
    let link = crate::zconf::Link { block_timeout_s: args.block_timeout_s, lease_s: args.lease_s };
    let zcfg = crate::zconf::host(&args.endpoint, &args.certs_dir, &args.host, link)?;
    let session = zenoh::open(zcfg).wait().map_err(|e| anyhow::anyhow!("open the Zenoh session to {}: {e}", args.endpoint))?;
    let local_run = RunId::new(&args.local_run).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut heartbeat = Heartbeat::new(&local_run, "gateway");
    let run = args.run.as_str();
    let _token = session.liveliness().declare_token(key(run, &format!("alive/host/{}", args.host))).wait().map_err(z)?;
    let learner_alive = session.liveliness().declare_subscriber(key(run, "alive/learner")).history(true).wait().map_err(z)?;
    let granted = Arc::new(AtomicU64::new(0));
    let _credits = {
        let granted = granted.clone();
        session
            .declare_subscriber(key(run, &format!("credits/{}", args.host)))
            .callback(move |s| {
                let b = s.payload().to_bytes();
                if let Ok(x) = <[u8; 8]>::try_from(&b[..]) {
                    granted.fetch_max(u64::from_le_bytes(x), Ordering::SeqCst);
                }
            })
            .wait()
            .map_err(z)?
    };
    let done = Arc::new(AtomicBool::new(false));
    let _done = {
        let done = done.clone();
        session.declare_subscriber(key(run, "done")).callback(move |_| done.store(true, Ordering::SeqCst)).wait().map_err(z)?
    };
    // (frame, broadcast): a fetched frame (a join's query) is old news, not timed.
    let (wtx, wrx) = crossbeam::channel::unbounded::<(ZBytes, bool)>();
    let wtx_fetch = wtx.clone();
    let _weights = session.declare_subscriber(key(run, "weights")).callback(move |s| {
        let _ = wtx.send((s.payload().clone(), true));
    });
    let _weights = _weights.wait().map_err(z)?;
    let rollouts = session
        .declare_publisher(key(run, &format!("rollouts/{}", args.host)))
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(z)?;

    let mut status = Status::default();
    let status_path = args.dir.join("remote.json");
    // The first join: wait for an unreachable learner as long as it takes (Zenoh retries the
    // link), but not for one that refuses this host.
    let mut waiting = dribble_core::every::Every::after(Duration::from_secs(10));
    let mut refusals = Refusals::default();
    let reply = loop {
        heartbeat.beat();
        if dribble_core::signals::termination_requested() {
            dribble_core::note!("gateway: stopped by {} before joining", dribble_core::signals::last().unwrap_or("a signal"));
            return Ok(());
        }
        if let Some(r) = join(&session, args, 0)? {
            break r;
        }
        for f in crate::watch::take_link_failures() {
            if let Some(give_up) = refusals.see(&f, &args.host, args.max_refusals) {
                return Err(crate::Refused(give_up).into());
            }
        }
        if waiting.due() {
            dribble_core::note!("gateway: waiting for the learner at {}", args.endpoint);
        }
        std::thread::sleep(Duration::from_millis(500));
    };
    let cfg = TrainConfig::from_toml(&reply.config_toml).map_err(|e| anyhow::anyhow!("the run's config: {e}"))?;
    granted.fetch_max(reply.granted, Ordering::SeqCst);
    status.connected = true;
    status.joins = 1;
    status.worker_base = reply.worker_base;
    crate::write_atomic(&args.dir.join("config.toml"), &reply.config_toml)?;
    crate::write_atomic(&args.dir.join("join.json"), &serde_json::to_string(&serde_json::json!({ "worker_base": reply.worker_base }))?)?;
    dribble_core::note!("gateway: joined run {run} as {} (worker ids from {})", args.host, reply.worker_base);
    dribble_core::say!("event=joined host={} worker_base={}", args.host, reply.worker_base);

    let transport = Transport::open(&local_run, "gateway")?;
    let mut local = transport.rollout_subscriber(&cfg.rollout_spec())?;
    // Weights: a thread of their own, republishing the moment a frame arrives (the main loop
    // waits on local chunks and credits).
    let weights_status: Arc<std::sync::Mutex<WeightsStatus>> = Arc::default();
    let stop = Arc::new(AtomicBool::new(false));
    let weights_thread = {
        let (local_run, stop, status, subscribers) = (local_run.clone(), stop.clone(), weights_status.clone(), cfg.weights_subscribers());
        std::thread::spawn(move || -> Result<()> {
            let transport = Transport::open(&local_run, "gateway-weights")?;
            let mut weights: Option<WeightsPublisher> = None;
            while !stop.load(Ordering::SeqCst) && !dribble_core::signals::termination_requested() {
                let mut newest = wrx.recv_timeout(Duration::from_millis(100)).ok();
                while let Ok(w) = wrx.try_recv() {
                    newest = Some(w);
                }
                if let Some((w, broadcast)) = newest {
                    let mut s = status.lock().map(|s| s.clone()).unwrap_or_default();
                    publish(&w, broadcast, &mut weights, &transport, subscribers, &mut s)?;
                    if let Ok(mut g) = status.lock() {
                        *g = s;
                    }
                }
                if let Some(w) = weights.as_mut() {
                    // Hands the newest weights to workers that started after it was published
                    // (iceoryx2 serves history only here or at the next publication).
                    w.update_connections()?;
                }
            }
            Ok(())
        })
    };
    let fetch_weights = |session: &zenoh::Session| -> Result<Option<ZBytes>> {
        let replies = session.get(key(run, "weights")).timeout(Duration::from_secs(5)).wait().map_err(z)?;
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                return Ok(Some(s.payload().clone()));
            }
        }
        Ok(None)
    };
    if let Some(w) = fetch_weights(&session)? {
        let _ = wtx_fetch.send((w, false));
    }

    // The counters, with the credits and the weights thread's, to `remote.json`.
    let write_status = |s: &mut Status| {
        s.granted = granted.load(Ordering::SeqCst);
        s.weights = weights_status.lock().map(|w| w.clone()).unwrap_or_default();
        let _ = crate::write_atomic(&status_path, &serde_json::to_string_pretty(s).unwrap_or_default());
    };
    let (mut last_status, mut starved_since) = (Instant::now(), None::<Instant>);
    let mut rejoin = false;
    while !dribble_core::signals::termination_requested() && !done.load(Ordering::SeqCst) {
        heartbeat.beat();
        while let Ok(Some(s)) = learner_alive.try_recv() {
            match s.kind() {
                SampleKind::Delete => {
                    status.connected = false;
                    dribble_core::note!("gateway: lost the learner (liveliness token removed)");
                    dribble_core::say!("event=learner_lost host={}", args.host);
                }
                SampleKind::Put => rejoin |= !status.connected,
            }
        }
        if rejoin {
            if let Some(r) = join(&session, args, status.chunks_sent)? {
                granted.store(r.granted, Ordering::SeqCst);
                status.connected = true;
                status.joins += 1;
                rejoin = false;
                starved_since = None;
                dribble_core::note!("gateway: rejoined the run");
                dribble_core::say!("event=rejoined host={}", args.host);
                if let Some(w) = fetch_weights(&session)? {
                    let _ = wtx_fetch.send((w, false));
                }
            }
        }
        if weights_thread.is_finished() {
            break;
        }
        let may_send = status.connected && status.chunks_sent < granted.load(Ordering::SeqCst);
        if may_send || !status.connected {
            starved_since = None;
            if let Some(chunk) = local.receive_timeout(Duration::from_millis(20))? {
                if status.connected {
                    let bytes = frame::encode_rollout_as(status.chunks_sent, chunk.header(), chunk.payload(), args.wire_version);
                    drop(chunk);
                    status.bytes_sent += bytes.len() as u64;
                    rollouts.put(bytes).wait().map_err(z)?;
                    status.chunks_sent += 1;
                } else {
                    // Keep the local workers running (their sends would block otherwise); the
                    // chunks would be stale by the time the learner is back.
                    status.dropped_disconnected += 1;
                }
            }
        } else {
            let since = *starved_since.get_or_insert_with(|| {
                status.credit_waits += 1;
                Instant::now()
            });
            // Every grant lost, or a learner gateway restarted behind an unbroken link: join
            // again, which resets the credits from what this host has sent.
            if since.elapsed() > Duration::from_secs(10) {
                dribble_core::note!("gateway: no credit for {:?}; joining again", since.elapsed());
                rejoin = true;
                starved_since = None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        if last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            write_status(&mut status);
        }
    }
    stop.store(true, Ordering::SeqCst);
    let thread_result = weights_thread.join();
    write_status(&mut status);
    if done.load(Ordering::SeqCst) {
        dribble_core::note!("gateway: the run is over");
        dribble_core::say!("event=run_over host={}", args.host);
    } else if let Some(sig) = dribble_core::signals::last() {
        dribble_core::note!("gateway: stopped by {sig} (chunks sent {})", status.chunks_sent);
    }
    drop(local);
    let _ = session.close().wait();
    match thread_result {
        Ok(r) => r,
        Err(_) => anyhow::bail!("the weights thread panicked"),
    }
}

#[cfg(test)]
mod tests {
    use super::Refusals;
    use crate::watch::LinkFailure;

    #[test]
    fn a_host_gives_up_after_max_refusals_in_a_row_and_never_on_an_unreachable_learner() {
        let (pw, down) = (
            LinkFailure::classify("Received a close message (reason GENERIC) in response to an OpenSyn"),
            LinkFailure::classify("Connection refused"),
        );
        let mut r = Refusals::default();
        for _ in 0..100 {
            assert_eq!(r.see(&down, "h", 3), None);
        }
        assert_eq!(r.see(&pw, "h", 3), None);
        assert_eq!(r.see(&pw, "h", 3), None);
        assert_eq!(r.see(&down, "h", 3), None, "an unreachable learner resets the count");
        assert_eq!(r.see(&pw, "h", 3), None);
        assert_eq!(r.see(&pw, "h", 3), None);
        let msg = r.see(&pw, "h", 3).expect("the third refusal in a row");
        assert!(msg.contains("gave up after 3 refused links") && msg.contains("h.password"), "{msg}");
        let mut forever = Refusals::default();
        assert!((0..50).all(|_| forever.see(&pw, "h", 0).is_none()), "0 retries forever");
    }
}
