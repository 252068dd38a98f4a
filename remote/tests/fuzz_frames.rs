//! Bad input, fuzzed (issue 47): the frames another host sends over Zenoh — rollout chunks and
//! weights broadcasts (`remote/src/frame.rs`) — as random bytes, valid frames cut short or
//! lengthened, with bits flipped, and with hostile header lengths (one that would wrap a byte
//! count round to the frame's own). No case may panic; every refusal is a named `FrameError`;
//! every acceptance carries exactly the payload its header announces, and the streaming reader
//! (the learner gateway's) agrees with the slice decoder. Seeded; `DRIBBLE_FUZZ_CASES` cases per
//! target (default 200; `scripts/fuzz.sh` runs a long campaign).

use dribble_core::rng::SplitMix;
use dribble_core::{RolloutHeader, WeightsHeader};
use dribble_remote::frame::{decode_rollout, decode_weights, encode_rollout, encode_weights, read_rollout_head, PREFIX};

fn cases() -> usize {
    std::env::var("DRIBBLE_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

/// A frame mangled one way or another.
fn mangle(valid: &[u8], rng: &mut SplitMix) -> Vec<u8> {
    let mut b = valid.to_vec();
    match rng.below(5) {
        0 => b.truncate(rng.below(valid.len() + 1)),
        1 => b.extend((0..1 + rng.below(16)).map(|_| rng.next_u64() as u8)),
        2 => {
            for _ in 0..1 + rng.below(4) {
                let k = rng.below(b.len());
                b[k] ^= 1 << rng.below(8);
            }
        }
        3 => b = (0..rng.below(2 * valid.len())).map(|_| rng.next_u64() as u8).collect(),
        _ => {}
    }
    b
}

#[test]
fn rollout_frames_fuzzed_never_panic_and_decode_only_whole() {
    let mut rng = SplitMix::new(0x5eed_0049);
    let (mut accepted, mut refused) = (0usize, std::collections::BTreeMap::<&str, usize>::new());
    let payload: Vec<f32> = (0..24).map(|i| i as f32).collect();
    for _ in 0..cases() {
        let mut h = RolloutHeader { worker_id: 3, seq: 5, policy_version: 2, payload_len: 24, task_stage: 1, ..RolloutHeader::default() };
        // A header whose length a byte count cannot hold, or that wraps to the frame's own.
        if rng.below(4) == 0 {
            h.payload_len = [u64::MAX, (1 << 62) + 24, 1 << 63, u64::from(u32::MAX) + 1][rng.below(4)];
        }
        let bytes = mangle(&encode_rollout(rng.next_u64(), &h, &payload), &mut rng);
        let sliced = decode_rollout(&bytes);
        let mut r: &[u8] = &bytes;
        let streamed = read_rollout_head(&mut r, bytes.len());
        match (&sliced, &streamed) {
            (Ok(f), Ok((seq, head))) => {
                accepted += 1;
                assert_eq!(Some(f.payload.len() as u64), f.header.payload_len.checked_mul(4), "{:?}", f.header);
                assert_eq!((f.seq, f.header), (*seq, *head));
                assert_eq!(r.len(), f.payload.len(), "the stream's rest is the payload");
            }
            (Err(a), Err(b)) => {
                assert_eq!(a, b, "the two readers refuse alike");
                assert!(a.to_string().contains("rollout frame"), "{a}");
                *refused
                    .entry(a.to_string().split_whitespace().nth(2).map_or("?", |w| {
                        if w == "dribble" {
                            "malformed"
                        } else {
                            "version-or-length"
                        }
                    }))
                    .or_default() += 1;
            }
            _ => panic!("the readers disagree: {sliced:?} / {streamed:?}"),
        }
    }
    println!("fuzz rollout frames: {} cases (seed 0x5eed0049), {accepted} accepted, refused {refused:?}, 0 panics", cases());
    assert!(accepted > 0 && !refused.is_empty());
}

#[test]
fn weights_frames_fuzzed_never_panic_and_decode_only_whole() {
    let mut rng = SplitMix::new(0x5eed_004a);
    let (mut accepted, mut refused) = (0usize, 0usize);
    let payload = [1.0f32, 2.0, 3.0, 4.0];
    for _ in 0..cases() {
        let mut h = WeightsHeader { policy_version: 9, task_stage: 2, payload_len: 4, ..WeightsHeader::default() };
        if rng.below(4) == 0 {
            h.payload_len = [u64::MAX, (1 << 62) + 4, 1 << 63][rng.below(3)];
        }
        let bytes = mangle(&encode_weights(&h, &payload), &mut rng);
        match decode_weights(&bytes) {
            Ok(f) => {
                accepted += 1;
                assert_eq!(Some(f.payload.len() as u64), f.header.payload_len.checked_mul(4), "{:?}", f.header);
                assert!(bytes.len() >= PREFIX);
            }
            Err(e) => {
                assert!(e.to_string().contains("weights frame"), "{e}");
                refused += 1;
            }
        }
    }
    println!("fuzz weights frames: {} cases (seed 0x5eed004a), {accepted} accepted, {refused} refused, 0 panics", cases());
    assert!(accepted > 0 && refused > 0);
}
