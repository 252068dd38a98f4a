//! Transport benchmark: rollout throughput over iceoryx2 against a Unix-socket + rmp-serde
//! baseline and single-threaded memcpy at the same sizes, and the weight-broadcast latency to
//! 4 subscriber processes. Every number is measured in this one run; the ratios are printed.
//!
//! Run: `target/release/transport-bench` (about a minute). Each peer is a separate process
//! (this binary re-executed with `role ...`).

use std::io::{BufRead, BufReader, BufWriter, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use dribble_core::wire::layout_hash;
use dribble_core::{Backpressure, RolloutSpec, RunId, Transport, WeightsSpec};
use serde::{Deserialize, Serialize};

/// Transport benchmark (iceoryx2 vs Unix socket + rmp-serde vs memcpy).
#[derive(Parser, Debug)]
struct Args {
    /// Chunk sizes in KiB.
    #[arg(long, value_delimiter = ',', default_values_t = [64usize, 256, 1024, 4096, 16384])]
    sizes_kib: Vec<usize>,
    /// Bytes each publisher sends per case, in MiB (the chunk count follows from the size).
    #[arg(long, default_value_t = 1024)]
    mib_per_case: usize,
    /// Publisher process counts to measure.
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 2])]
    publishers: Vec<usize>,
    /// Weight broadcasts to time.
    #[arg(long, default_value_t = 500)]
    broadcasts: u64,
    /// Skip the (slow) socket baseline.
    #[arg(long)]
    no_socket: bool,
    #[command(subcommand)]
    role: Option<Role>,
}

#[derive(Subcommand, Debug)]
enum Role {
    /// Internal: an iceoryx2 rollout publisher process.
    IcePub { run: String, worker: u32, floats: usize, chunks: u64 },
    /// Internal: a Unix-socket publisher process.
    UdsPub { socket: String, worker: u32, floats: usize, chunks: u64 },
    /// Internal: a weights subscriber process.
    WeightsSub { run: String, floats: usize, count: u64, subs: usize },
}

/// The message a straightforward socket implementation would send.
#[derive(Serialize, Deserialize)]
struct SocketChunk {
    worker: u32,
    seq: u64,
    data: Vec<f32>,
}

fn source_data(floats: usize) -> Vec<f32> {
    (0..floats).map(|i| (i % 1000) as f32 * 0.25).collect()
}

fn layout() -> u64 {
    layout_hash(&[("transport-bench", 1)])
}

fn spawn_role(args: &[String]) -> Result<Child> {
    let exe = std::env::current_exe()?;
    Ok(Command::new(exe).args(args).stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn()?)
}

fn chunks_for(bytes: usize, mib: usize) -> u64 {
    ((mib << 20) / bytes).clamp(50, 20_000) as u64
}

/// GB/s of single-threaded memcpy of `floats` f32.
fn memcpy_gbs(floats: usize) -> f64 {
    let src = source_data(floats);
    let mut dst = vec![0f32; floats];
    let bytes = floats * 4;
    let iters = ((2usize << 30) / bytes).clamp(20, 50_000);
    for _ in 0..3 {
        dst.copy_from_slice(&src);
    }
    let t = Instant::now();
    for _ in 0..iters {
        dst.copy_from_slice(std::hint::black_box(&src));
        std::hint::black_box(&mut dst);
    }
    (bytes * iters) as f64 / t.elapsed().as_secs_f64() / 1e9
}

/// Reads every float (the consumer's share of the work in every transport).
/// Sixteen independent accumulators so the compiler vectorises the pass (a single running sum
/// would be bound by the add latency, not by memory).
fn read_all(xs: &[f32]) -> f32 {
    let mut acc = [0f32; 16];
    let mut chunks = xs.chunks_exact(16);
    for c in &mut chunks {
        for (a, x) in acc.iter_mut().zip(c) {
            *a += *x;
        }
    }
    acc.iter().sum::<f32>() + chunks.remainder().iter().sum::<f32>()
}

fn ice_case(floats: usize, pubs: usize, chunks: u64) -> Result<(f64, f64)> {
    let run = RunId::unique("bench");
    let t = Transport::open(&run, "bench-sub")?;
    let spec = RolloutSpec::new(floats, layout());
    let mut sub = t.rollout_subscriber(&spec)?;
    let mut children = Vec::new();
    for w in 0..pubs {
        children.push(spawn_role(&["ice-pub".into(), run.as_str().into(), w.to_string(), floats.to_string(), chunks.to_string()])?);
    }
    let total = chunks * pubs as u64;
    let mut got = 0u64;
    let mut sink = 0f32;
    let mut start = None;
    // The first chunk of each publisher includes its first-touch page faults: skip a warm-up.
    let warm = (pubs as u64) * 4;
    while got < total {
        match sub.receive_timeout(Duration::from_secs(30))? {
            Some(s) => {
                sink += read_all(s.payload());
                got += 1;
                if got == warm {
                    start = Some(Instant::now());
                }
            }
            None => bail!("iceoryx2 case stalled at {got}/{total}"),
        }
    }
    let secs = start.context("too few chunks")?.elapsed().as_secs_f64();
    for mut c in children {
        c.wait()?;
    }
    std::hint::black_box(sink);
    let n = (total - warm) as f64;
    Ok(((n * floats as f64 * 4.0) / secs / 1e9, n / secs))
}

fn uds_case(floats: usize, pubs: usize, chunks: u64) -> Result<(f64, f64)> {
    let dir = std::env::temp_dir().join(format!("dribble-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join(format!("s{floats}-{pubs}.sock"));
    let _ = std::fs::remove_file(&path);
    let listener = UnixListener::bind(&path)?;
    let mut children = Vec::new();
    for w in 0..pubs {
        children.push(spawn_role(&[
            "uds-pub".into(),
            path.to_string_lossy().into_owned(),
            w.to_string(),
            floats.to_string(),
            chunks.to_string(),
        ])?);
    }
    let warm = 4u64;
    let mut readers = Vec::new();
    for _ in 0..pubs {
        let (stream, _) = listener.accept()?;
        readers.push(std::thread::spawn(move || -> Result<(Instant, Instant, u64)> {
            let mut r = BufReader::with_capacity(1 << 20, stream);
            let mut t0 = Instant::now();
            let mut sink = 0f32;
            for i in 0..chunks {
                let msg: SocketChunk = rmp_serde::from_read(&mut r)?;
                sink += read_all(&msg.data);
                if i + 1 == warm {
                    t0 = Instant::now();
                }
            }
            std::hint::black_box(sink);
            Ok((t0, Instant::now(), chunks - warm))
        }));
    }
    let mut first = None::<Instant>;
    let mut last = None::<Instant>;
    let mut n = 0u64;
    for r in readers {
        let (a, b, k) = r.join().map_err(|_| anyhow::anyhow!("reader panicked"))??;
        first = Some(first.map_or(a, |f| f.min(a)));
        last = Some(last.map_or(b, |l| l.max(b)));
        n += k;
    }
    for mut c in children {
        c.wait()?;
    }
    let _ = std::fs::remove_file(&path);
    let secs = (last.context("no reader")? - first.context("no reader")?).as_secs_f64();
    Ok(((n as f64 * floats as f64 * 4.0) / secs / 1e9, n as f64 / secs))
}

fn weights_case(floats: usize, subs: usize, count: u64) -> Result<(f64, f64, f64)> {
    let run = RunId::unique("bench-w");
    let t = Transport::open(&run, "bench-wpub")?;
    let mut spec = WeightsSpec::new(floats, layout());
    spec.max_subscribers = subs;
    let mut publisher = t.weights_publisher(&spec)?;
    let mut children = Vec::new();
    let mut outs = Vec::new();
    for _ in 0..subs {
        let mut c = spawn_role(&["weights-sub".into(), run.as_str().into(), floats.to_string(), count.to_string(), subs.to_string()])?;
        let out = BufReader::new(c.stdout.take().context("stdout")?);
        outs.push(out.lines());
        children.push(c);
    }
    for o in &mut outs {
        let line = o.next().context("subscriber ended")??;
        if line != "ready" {
            bail!("unexpected {line}");
        }
    }
    publisher.update_connections()?;
    std::thread::sleep(Duration::from_millis(100));
    let src = source_data(floats);
    let mut worst = Vec::with_capacity(count as usize);
    for v in 1..=count {
        publisher.publish(v, |w| w.copy_from_slice(&src))?;
        let mut max_ns = 0u64;
        for o in &mut outs {
            let line = o.next().context("subscriber ended")??;
            let (ver, ns) = line.split_once(' ').context("bad line")?;
            if ver.parse::<u64>()? != v {
                bail!("subscriber saw version {ver}, expected {v}");
            }
            max_ns = max_ns.max(ns.parse()?);
        }
        worst.push(max_ns);
        std::thread::sleep(Duration::from_millis(2));
    }
    for mut c in children {
        c.wait()?;
    }
    worst.sort_unstable();
    let q = |p: f64| worst[((worst.len() - 1) as f64 * p).round() as usize] as f64 / 1e3;
    Ok((q(0.5), q(0.99), q(1.0)))
}

fn run_role(role: Role) -> Result<()> {
    match role {
        Role::IcePub { run, worker, floats, chunks } => {
            let run = RunId::new(&run)?;
            let t = Transport::open(&run, &format!("bench-pub-{worker}"))?;
            let spec = RolloutSpec::new(floats, layout());
            let mut p = t.rollout_publisher(&spec, worker, Backpressure::Block)?;
            let src = source_data(floats);
            for _ in 0..chunks {
                let mut loan = p.loan()?;
                loan.payload_mut().copy_from_slice(&src);
                loan.header_mut().env_count = 1;
                loan.send()?;
            }
        }
        Role::UdsPub { socket, worker, floats, chunks } => {
            let stream = UnixStream::connect(&socket)?;
            let mut w = BufWriter::with_capacity(1 << 20, stream);
            let src = source_data(floats);
            for seq in 0..chunks {
                let msg = SocketChunk { worker, seq, data: src.clone() };
                rmp_serde::encode::write(&mut w, &msg)?;
            }
            w.flush()?;
        }
        Role::WeightsSub { run, floats, count, subs } => {
            let run = RunId::new(&run)?;
            let t = Transport::open(&run, "bench-wsub")?;
            let mut spec = WeightsSpec::new(floats, layout());
            spec.max_subscribers = subs;
            let mut sub = t.weights_subscriber(&spec)?;
            let mut out = std::io::stdout().lock();
            writeln!(out, "ready")?;
            out.flush()?;
            let mut seen = 0;
            while seen < count {
                if let Some(s) = sub.wait_latest(Duration::from_secs(10))? {
                    let now = dribble_core::transport::unix_ns();
                    let lat = now.saturating_sub(s.header().published_unix_ns);
                    writeln!(out, "{} {lat}", s.header().policy_version)?;
                    out.flush()?;
                    seen += 1;
                } else {
                    bail!("no weights for 10 s");
                }
            }
        }
    }
    Ok(())
}

fn main() -> Result<()> {
    let args = Args::parse();
    if let Some(role) = args.role {
        return run_role(role);
    }
    dribble_core::say!(
        "# transport-bench: rollout throughput (consumer reads every float), {} MiB per publisher per case",
        args.mib_per_case
    );
    dribble_core::say!();
    dribble_core::say!(
        "| chunk | publishers | memcpy GB/s | iceoryx2 GB/s | iceoryx2 chunks/s | socket+rmp GB/s | iceoryx2/memcpy | iceoryx2/socket |"
    );
    dribble_core::say!("|---|---|---|---|---|---|---|---|");
    for &kib in &args.sizes_kib {
        let floats = kib * 1024 / 4;
        let m = memcpy_gbs(floats);
        for &pubs in &args.publishers {
            let chunks = chunks_for(kib * 1024, args.mib_per_case);
            let (ig, ic) = ice_case(floats, pubs, chunks)?;
            let (sg, ratio_s) = if args.no_socket {
                (f64::NAN, f64::NAN)
            } else {
                // The socket baseline is ~10x slower: send a tenth of the bytes.
                let (sg, _) = uds_case(floats, pubs, (chunks / 10).max(20))?;
                (sg, ig / sg)
            };
            dribble_core::say!("| {kib} KiB | {pubs} | {m:.2} | {ig:.2} | {ic:.0} | {sg:.3} | {:.2} | {ratio_s:.1} |", ig / m);
        }
    }
    dribble_core::say!();
    let floats = 262_144; // 1 MiB of f32
    let (p50, p99, max) = weights_case(floats, 4, args.broadcasts)?;
    dribble_core::say!("| weights broadcast, 1 MiB, publish → received by all 4 subscriber processes | p50 {p50:.1} µs | p99 {p99:.1} µs | max {max:.1} µs | {} broadcasts |", args.broadcasts);
    Ok(())
}
