//! Bad input, fuzzed (issue 47): a committed checkpoint (`models/t1-stand`'s `best`: the
//! safetensors weights and the msgpack metadata) truncated and bit-flipped, then read the way
//! `--init`, `--resume`, `dribble-eval` and `deploy` read them (`checkpoint::read_meta`,
//! `dribble_policy::load_actor`). No case may panic; a refused file is an error naming it.
//! The seed is fixed and printed; the case count from `DRIBBLE_FUZZ_CASES` (default 200 per
//! file; `scripts/fuzz.sh` runs a long campaign). A seeded mutation loop rather than proptest:
//! see `task/tests/fuzz_config.rs`.

use std::path::Path;

use dribble_core::rng::SplitMix;

fn cases() -> usize {
    std::env::var("DRIBBLE_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

/// A damaged copy of `bytes`: cut short, or 1–8 bits flipped, half the time within the first
/// `head` bytes (the safetensors header's length and JSON, the msgpack map's keys).
fn damage(bytes: &[u8], head: usize, rng: &mut SplitMix) -> Vec<u8> {
    let mut out = bytes.to_vec();
    if rng.below(3) == 0 {
        out.truncate(rng.below(bytes.len()));
        return out;
    }
    for _ in 0..=rng.below(8) {
        let span = if rng.below(2) == 0 { head.min(out.len()) } else { out.len() };
        let at = rng.below(span);
        out[at] ^= 1 << rng.below(8);
    }
    out
}

/// Runs `read` on `n` damaged copies of `original`; returns (accepted, refused).
fn campaign(original: &Path, head: usize, seed: u64, read: impl Fn(&Path) -> anyhow::Result<()>) -> (usize, usize) {
    let bytes = std::fs::read(original).expect("the committed checkpoint");
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join(original.file_name().expect("name"));
    let mut rng = SplitMix::new(seed);
    let (mut ok, mut refused) = (0, 0);
    for case in 0..cases() {
        std::fs::write(&file, damage(&bytes, head, &mut rng)).expect("write");
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&file))) {
            Err(_) => panic!("a panic reading {} damaged, case {case} (seed {seed:#x})", original.display()),
            Ok(Ok(())) => ok += 1,
            Ok(Err(e)) => {
                refused += 1;
                assert!(format!("{e:#}").contains(&*file.to_string_lossy()), "the error names the file: {e:#}");
            }
        }
    }
    (ok, refused)
}

#[test]
fn damaged_checkpoints_are_refused_with_the_file_s_name_and_never_panic() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/t1-stand/checkpoints");
    let seed = 0x0dec_0de5_u64;
    let n = cases();
    let (ok, refused) = campaign(&root.join("best.msgpack"), 256, seed, |p| dribble_learner::checkpoint::read_meta(p).map(|_| ()));
    println!("fuzz checkpoint metadata: seed {seed:#x}, {n} cases, 0 panics: {refused} refused, {ok} read");
    assert!(refused > 0, "the damage reaches the decoder");
    let (ok, refused) = campaign(&root.join("best.safetensors"), 1024, seed, |p| dribble_policy::load_actor(p).map(|_| ()));
    println!("fuzz checkpoint weights: seed {seed:#x}, {n} cases, 0 panics: {refused} refused, {ok} loaded");
    assert!(refused > 0, "the damage reaches the decoder");
}
