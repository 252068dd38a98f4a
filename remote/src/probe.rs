//! Zenoh sessions with the gateways' exact configs (mutual TLS, user/password, the learner's
//! ACL) but none of their logic: the peer row of the remote benchmark (Zenoh's own throughput
//! over the same link) and the impostor of the ACL test.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use crate::key;
use crate::learner::z;
use crate::zconf::{self, Link};

const LINK: Link = Link { block_timeout_s: 5.0, lease_s: 10.0 };

/// Receives `messages` puts on the rollout keys as the learner would; returns the bytes and
/// the seconds from the first to the last message.
pub fn raw_sink(listen: &str, certs: &Path, run: &str, messages: u64, timeout: Duration) -> Result<(u64, f64)> {
    let session = zenoh::open(zconf::learner(listen, certs, run, LINK)?).wait().map_err(z)?;
    let sub = session.declare_subscriber(key(run, "rollouts/*")).wait().map_err(z)?;
    dribble_core::say!("sink_ready=1");
    let (mut n, mut bytes, mut first) = (0u64, 0u64, None::<Instant>);
    let deadline = Instant::now() + timeout;
    while n < messages {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            bail!("received {n} of {messages} messages before the timeout");
        }
        if let Some(s) = sub.recv_timeout(left).map_err(z)? {
            first.get_or_insert_with(Instant::now);
            bytes += s.payload().len() as u64;
            n += 1;
        }
    }
    let secs = first.map_or(0.0, |t| t.elapsed().as_secs_f64());
    let _ = session.close().wait();
    Ok((bytes, secs))
}

/// Sends `messages` puts of `size` bytes with `CongestionControl::Block` as host `host`.
pub fn raw_source(endpoint: &str, certs: &Path, host: &str, run: &str, messages: u64, size: usize) -> Result<()> {
    let session = zenoh::open(zconf::host(endpoint, certs, host, LINK)?).wait().map_err(z)?;
    let publisher =
        session.declare_publisher(key(run, &format!("rollouts/{host}"))).congestion_control(CongestionControl::Block).wait().map_err(z)?;
    // Wait until the sink's subscription has reached this session.
    let start = Instant::now();
    while !publisher.matching_status().wait().map_err(z)?.matching() {
        if start.elapsed() > Duration::from_secs(60) {
            bail!("no subscriber on the rollout key after 60 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let payload = vec![7u8; size];
    for _ in 0..messages {
        publisher.put(payload.clone()).wait().map_err(z)?;
    }
    // Let the last messages leave before the session closes.
    std::thread::sleep(Duration::from_secs(1));
    let _ = session.close().wait();
    Ok(())
}

/// As host `host` (valid credentials), puts what only others may put: rollout frames under
/// `victim`'s key and weights. The learner's ACL must drop both.
pub fn forge(endpoint: &str, certs: &Path, host: &str, victim: &str, run: &str, seconds: f64) -> Result<()> {
    let session = zenoh::open(zconf::host(endpoint, certs, host, LINK)?).wait().map_err(z)?;
    let deadline = Instant::now() + Duration::from_secs_f64(seconds);
    let mut n = 0u64;
    while Instant::now() < deadline {
        session.put(key(run, &format!("rollouts/{victim}")), b"forged rollout".to_vec()).wait().map_err(z)?;
        session.put(key(run, "weights"), b"forged weights".to_vec()).wait().map_err(z)?;
        n += 1;
        std::thread::sleep(Duration::from_millis(50));
    }
    dribble_core::say!("forged={n}");
    let _ = session.close().wait();
    Ok(())
}
