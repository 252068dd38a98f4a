//! Bad input, fuzzed (issue 47): the checks on every rollout chunk and weights sample a learner
//! or worker reads from another process's shared memory (`transport::check_rollout`,
//! `check_weights`), on headers whose fields are drawn from healthy and hostile values and on
//! payloads of the right, a wrong and no length. No case may panic; every refusal is a named
//! `TransportError`; every acceptance is a sample of this wire version, layout and length, as
//! its header says. The seed is fixed; the case count per target comes from `DRIBBLE_FUZZ_CASES`
//! (default 200; `scripts/fuzz.sh` runs a long campaign).

use dribble_core::rng::SplitMix;
use dribble_core::transport::{check_rollout, check_weights};
use dribble_core::wire::payload_checksum;
use dribble_core::{RolloutHeader, RolloutSpec, TransportError, WeightsHeader, WeightsSpec, WIRE_VERSION};

fn cases() -> usize {
    std::env::var("DRIBBLE_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

const LEN: usize = 64;
const HASH: u64 = 0x1234_5678_9abc_def0;

/// A u64 field's value: the healthy one (4 times in 5), else a neighbour or a hostile one.
fn pick(rng: &mut SplitMix, healthy: u64) -> u64 {
    if rng.below(5) != 0 {
        return healthy;
    }
    match rng.below(4) {
        0 => healthy.wrapping_add(1),
        1 => healthy.wrapping_sub(1),
        2 => [0, u64::MAX, u64::from(u32::MAX), 1 << 62][rng.below(4)],
        _ => rng.next_u64(),
    }
}

fn payload(rng: &mut SplitMix) -> Vec<f32> {
    let n = match rng.below(4) {
        0 => 0,
        1 => LEN + 1 - 2 * rng.below(2),
        _ => LEN,
    };
    (0..n).map(|_| f32::from_bits(rng.next_u64() as u32)).collect()
}

fn named(e: &TransportError) -> bool {
    let t = e.to_string();
    t.starts_with("refused a ")
        && matches!(
            e,
            TransportError::WireVersion { .. }
                | TransportError::LayoutHash { .. }
                | TransportError::Length { .. }
                | TransportError::Checksum { .. }
                | TransportError::Stage { .. }
        )
}

#[test]
fn rollout_headers_and_payloads_fuzzed_never_panic_and_pass_only_when_whole() {
    let spec = RolloutSpec::new(LEN, HASH);
    let mut rng = SplitMix::new(0x5eed_0047);
    let (mut accepted, mut refused) = (0usize, std::collections::BTreeMap::<String, usize>::new());
    for _ in 0..cases() {
        let p = payload(&mut rng);
        let stage = 1 + rng.below(2) as u64;
        let mut h = RolloutHeader {
            wire_version: pick(&mut rng, u64::from(WIRE_VERSION)) as u32,
            layout_hash: pick(&mut rng, HASH),
            payload_len: pick(&mut rng, LEN as u64),
            task_stage: pick(&mut rng, stage) as u32,
            worker_id: rng.next_u64() as u32,
            seq: rng.next_u64(),
            policy_version: pick(&mut rng, 3),
            ..RolloutHeader::default()
        };
        h.checksum = match rng.below(3) {
            0 => 0,
            1 => payload_checksum(&p),
            _ => rng.next_u64(),
        };
        match check_rollout(&h, &p, &spec) {
            Ok(()) => {
                accepted += 1;
                assert_eq!((h.wire_version, h.layout_hash, h.payload_len, p.len()), (WIRE_VERSION, HASH, LEN as u64, LEN), "{h:?}");
                assert!(h.checksum == 0 || h.checksum == payload_checksum(&p), "{h:?}");
                assert!(h.task_stage <= 2, "{h:?}");
            }
            Err(e) => {
                assert!(named(&e), "{e}");
                *refused.entry(format!("{e:?}").split_whitespace().next().unwrap_or("").to_owned()).or_default() += 1;
            }
        }
    }
    println!("fuzz rollout headers: {} cases (seed 0x5eed0047), {accepted} accepted, refused by kind {refused:?}, 0 panics", cases());
    assert!(accepted > 0 && refused.len() >= 4, "the draws must reach both sides: {accepted} accepted, {refused:?}");
}

#[test]
fn weights_headers_and_payloads_fuzzed_never_panic_and_pass_only_when_whole() {
    let spec = WeightsSpec::new(LEN, HASH);
    let mut rng = SplitMix::new(0x5eed_0048);
    let (mut accepted, mut refused) = (0usize, 0usize);
    for _ in 0..cases() {
        let p = payload(&mut rng);
        let any = rng.below(4) == 0;
        let h = WeightsHeader {
            wire_version: pick(&mut rng, u64::from(WIRE_VERSION)) as u32,
            layout_hash: pick(&mut rng, HASH),
            payload_len: pick(&mut rng, LEN as u64),
            task_stage: pick(&mut rng, 1) as u32,
            policy_version: rng.next_u64(),
            ..WeightsHeader::default()
        };
        match check_weights(&h, &p, &spec, any) {
            Ok(()) => {
                accepted += 1;
                assert_eq!((h.wire_version, h.payload_len), (WIRE_VERSION, p.len() as u64), "{h:?}");
                assert!(any || (h.layout_hash, p.len()) == (HASH, LEN), "{h:?}");
                assert!(h.task_stage <= 2, "{h:?}");
            }
            Err(e) => {
                assert!(named(&e), "{e}");
                refused += 1;
            }
        }
    }
    println!("fuzz weights headers: {} cases (seed 0x5eed0048), {accepted} accepted, {refused} refused, 0 panics", cases());
    assert!(accepted > 0 && refused > 0);
}
