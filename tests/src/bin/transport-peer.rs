//! One end of a transport test: a rollout publisher or subscriber, or a weights publisher or
//! subscriber, as its own process. The multi-process tests start several of these and read the
//! one-line `key=value` summaries they print.

use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use dribble_core::wire::{layout_hash, payload_checksum};
use dribble_core::{Backpressure, RolloutSpec, RunId, Transport, WeightsSpec, WIRE_VERSION};

/// Transport test peer.
#[derive(Parser, Debug)]
struct Args {
    /// Run id: the iceoryx2 isolation domain.
    #[arg(long)]
    run: String,
    #[command(subcommand)]
    role: Role,
}

#[derive(Subcommand, Debug)]
enum Role {
    /// Publish `chunks` rollout chunks with deterministic contents and checksums.
    Publish {
        #[arg(long)]
        worker: u32,
        /// Chunks to send; 0 = until killed.
        #[arg(long)]
        chunks: u64,
        #[arg(long, default_value_t = 4096)]
        chunk_len: usize,
        /// Wire version to put in the headers (tests of the refusal path).
        #[arg(long, default_value_t = WIRE_VERSION)]
        wire_version: u32,
        /// Pause between chunks in milliseconds.
        #[arg(long, default_value_t = 0)]
        pace_ms: u64,
    },
    /// Receive chunks from `publishers` workers, `chunks_each` each, verifying every float.
    Subscribe {
        #[arg(long)]
        publishers: u32,
        /// Chunks expected per publisher; 0 = until SIGINT/SIGTERM.
        #[arg(long)]
        chunks_each: u64,
        #[arg(long, default_value_t = 4096)]
        chunk_len: usize,
        /// Give up after this many seconds without a chunk.
        #[arg(long, default_value_t = 30)]
        idle_timeout_s: u64,
    },
    /// Publish weights of version `version`, then stay alive until SIGINT/SIGTERM or `hold_s`.
    WeightsPublish {
        #[arg(long)]
        version: u64,
        #[arg(long, default_value_t = 1024)]
        len: usize,
        #[arg(long, default_value_t = 30)]
        hold_s: u64,
    },
    /// Wait for weights and print the version received.
    WeightsSubscribe {
        #[arg(long, default_value_t = 1024)]
        len: usize,
        #[arg(long, default_value_t = 10)]
        timeout_s: u64,
        /// Keep receiving until this version arrives.
        #[arg(long, default_value_t = 0)]
        until_version: u64,
    },
}

/// The value of float `i` of chunk `seq` of worker `worker`: distinct per position and chunk.
fn expected_value(worker: u32, seq: u64, i: usize) -> f32 {
    let x = (u64::from(worker) * 1_000_003 + seq * 7919 + i as u64 * 31) % 16_777_216;
    x as f32
}

fn test_layout() -> u64 {
    layout_hash(&[("transport-peer", 1)])
}

fn main() -> Result<()> {
    let args = Args::parse();
    let run = RunId::new(&args.run)?;
    match args.role {
        Role::Publish { worker, chunks, chunk_len, wire_version, pace_ms } => {
            let t = Transport::open(&run, &format!("peer-pub-{worker}"))?;
            let spec = RolloutSpec::new(chunk_len, test_layout());
            let mut publisher = t.rollout_publisher(&spec, worker, Backpressure::Block)?;
            dribble_core::say!("ready worker={worker}");
            let mut sent = 0u64;
            while chunks == 0 || sent < chunks {
                if t.termination_requested() {
                    break;
                }
                let seq = publisher.next_seq();
                let mut loan = publisher.loan()?;
                for (i, x) in loan.payload_mut().iter_mut().enumerate() {
                    *x = expected_value(worker, seq, i);
                }
                loan.header_mut().env_count = 1;
                loan.header_mut().n_steps = 1;
                loan.seal_checksum();
                match loan.send_as_wire_version(wire_version) {
                    Ok(_) => sent += 1,
                    Err(dribble_core::TransportError::Terminated) => break,
                    Err(e) => return Err(e.into()),
                }
                if pace_ms > 0 {
                    std::thread::sleep(Duration::from_millis(pace_ms));
                }
            }
            dribble_core::say!("published worker={worker} sent={sent} dropped={}", publisher.dropped());
        }
        Role::Subscribe { publishers, chunks_each, chunk_len, idle_timeout_s } => {
            let t = Transport::open(&run, "peer-sub")?;
            let spec = RolloutSpec::new(chunk_len, test_layout());
            let mut sub = t.rollout_subscriber(&spec)?;
            dribble_core::say!("ready subscriber");
            let mut received = vec![0u64; publishers as usize];
            let mut next_seq = vec![0u64; publishers as usize];
            let (mut corrupted, mut out_of_order, mut errors) = (0u64, 0u64, 0u64);
            let mut last_chunk = Instant::now();
            let total = u64::from(publishers) * chunks_each;
            while chunks_each == 0 || received.iter().sum::<u64>() < total {
                if t.termination_requested() {
                    break;
                }
                let sample = match sub.receive_timeout(Duration::from_millis(100)) {
                    Ok(Some(s)) => s,
                    Ok(None) => {
                        if last_chunk.elapsed() > Duration::from_secs(idle_timeout_s) {
                            break;
                        }
                        continue;
                    }
                    Err(e) => {
                        dribble_core::note!("refused: {e}");
                        errors += 1;
                        last_chunk = Instant::now();
                        continue;
                    }
                };
                last_chunk = Instant::now();
                let h = *sample.header();
                let w = h.worker_id as usize;
                if w >= received.len() {
                    bail!("unexpected worker id {w}");
                }
                let xs = sample.payload();
                let intact =
                    payload_checksum(xs) == h.checksum && xs.iter().enumerate().all(|(i, &x)| x == expected_value(h.worker_id, h.seq, i));
                if !intact {
                    corrupted += 1;
                }
                if h.seq != next_seq[w] {
                    out_of_order += 1;
                }
                next_seq[w] = h.seq + 1;
                received[w] += 1;
            }
            let per: Vec<String> = received.iter().map(u64::to_string).collect();
            dribble_core::say!(
                "subscribed received={} per_publisher={} corrupted={corrupted} out_of_order={out_of_order} refused={} errors={errors} gaps={}",
                received.iter().sum::<u64>(),
                per.join(","),
                sub.refused(),
                sub.gaps()
            );
        }
        Role::WeightsPublish { version, len, hold_s } => {
            let t = Transport::open(&run, "peer-weights-pub")?;
            let mut publisher = t.weights_publisher(&WeightsSpec::new(len, test_layout()))?;
            publisher.publish(version, |w| {
                for (i, x) in w.iter_mut().enumerate() {
                    *x = (version as f32) + i as f32 * 1e-3;
                }
            })?;
            dribble_core::say!("published version={version}");
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(hold_s) && t.node().wait(Duration::from_millis(5)).is_ok() {
                publisher.update_connections()?;
            }
        }
        Role::WeightsSubscribe { len, timeout_s, until_version } => {
            let t = Transport::open(&run, "peer-weights-sub")?;
            let mut sub = t.weights_subscriber(&WeightsSpec::new(len, test_layout()))?;
            let started = Instant::now();
            let got = loop {
                let got = sub.wait_latest(Duration::from_secs(timeout_s))?.context("no weights arrived before the timeout")?;
                dribble_core::say!("got version={}", got.header().policy_version);
                if got.header().policy_version >= until_version {
                    break got;
                }
            };
            let v = got.header().policy_version;
            let ok = got.payload().iter().enumerate().all(|(i, &x)| x == (v as f32) + i as f32 * 1e-3);
            dribble_core::say!("weights version={v} intact={ok} waited_ms={}", started.elapsed().as_millis());
        }
    }
    Ok(())
}
