//! Bad input, fuzzed (issue 47): random edits of every shipped config (`configs/*.toml`, and
//! every committed model's `config.toml`) —
//! truncated, a line deleted or doubled, a value swapped for a hostile one, a byte changed, an
//! unknown key — parsed and validated as `broker train` does. No edit may panic; every refusal
//! names a field (or the line) and what is allowed. The seed is fixed and printed; the case
//! count per config comes from `DRIBBLE_FUZZ_CASES` (default 200: CI's bounded run;
//! `scripts/fuzz.sh` runs a long campaign).
//!
//! A seeded mutation loop (`dribble_core::rng::SplitMix`), not proptest: as `tests/Cargo.toml` notes, a dev-dependency's
//! features (proptest's `bitflags/std`) make `cargo test` rebuild the Zenoh chain that the
//! release build has just built.

use dribble_core::rng::SplitMix;
use dribble_task::config::TrainConfig;

/// Values a hostile or careless edit puts where a config value was.
const VALUES: &[&str] = &[
    "-1",
    "0",
    "1e309",
    "-1e309",
    "nan",
    "inf",
    "18446744073709551616",
    "-0.0",
    "1e-320",
    "\"\"",
    "\"x\"",
    "[]",
    "[1.0]",
    "[1.0, 2.0, 3.0]",
    "[-5.0, 5.0]",
    "[2.0, 1.0]",
    "true",
    "{}",
    "{ a = 1 }",
    "99999999",
    "0.5",
    "\"../../etc/passwd\"",
];

fn cases() -> usize {
    std::env::var("DRIBBLE_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(200)
}

fn mutate(text: &str, rng: &mut SplitMix) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let pick = rng.below(lines.len());
    match rng.below(6) {
        // Truncated at a character boundary (a file cut short by a full disk).
        0 => {
            let mut at = rng.below(text.len() + 1);
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            text[..at].to_owned()
        }
        // A line deleted.
        1 => lines.iter().enumerate().filter(|(i, _)| *i != pick).map(|(_, l)| *l).collect::<Vec<_>>().join("\n"),
        // A line doubled (a repeated key or table).
        2 => {
            let mut out: Vec<&str> = lines.clone();
            out.insert(pick, lines.get(pick).copied().unwrap_or(""));
            out.join("\n")
        }
        // A value swapped for a hostile one.
        3 => {
            let with_value: Vec<usize> = lines.iter().enumerate().filter(|(_, l)| l.contains(" = ")).map(|(i, _)| i).collect();
            let Some(&i) = with_value.get(rng.below(with_value.len())) else { return text.to_owned() };
            let key = lines[i].split(" = ").next().unwrap_or("");
            let value = VALUES[rng.below(VALUES.len())];
            lines
                .iter()
                .enumerate()
                .map(|(j, l)| if j == i { format!("{key} = {value}") } else { (*l).to_owned() })
                .collect::<Vec<_>>()
                .join("\n")
        }
        // One byte changed to another printable one.
        4 => {
            let mut bytes = text.as_bytes().to_vec();
            if !bytes.is_empty() {
                let at = rng.below(bytes.len());
                bytes[at] = b' ' + rng.below(95) as u8;
            }
            String::from_utf8_lossy(&bytes).into_owned()
        }
        // An unknown key in a random table.
        _ => {
            let mut out: Vec<String> = lines.iter().map(|l| (*l).to_owned()).collect();
            out.insert(pick, format!("not_a_key_{} = 1", rng.below(100)));
            out.join("\n")
        }
    }
}

#[test]
fn random_edits_of_the_shipped_configs_never_panic_and_every_refusal_names_its_field() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // The shipped configs, and the committed models' resolved ones (`--config models/<m>/config.toml`,
    // `models/experiments/<m>/config.toml`).
    let mut configs: Vec<_> = std::fs::read_dir(root.join("configs"))
        .expect("configs/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    for dir in ["models", "models/experiments"] {
        configs.extend(
            std::fs::read_dir(root.join(dir))
                .expect("models/")
                .map(|e| e.expect("entry").path().join("config.toml"))
                .filter(|p| p.is_file()),
        );
    }
    configs.sort();
    assert!(configs.len() >= 20, "{configs:?}");
    let n = cases();
    let seed = 0x00c0_ffee_u64;
    println!("fuzz configs: seed {seed:#x}, {n} cases per config, {} configs", configs.len());
    let (mut parsed, mut refused, mut invalid) = (0usize, 0usize, 0usize);
    for (k, path) in configs.iter().enumerate() {
        let text = std::fs::read_to_string(path).expect("config");
        assert!(TrainConfig::from_toml(&text).is_ok(), "{} parses as shipped", path.display());
        let mut rng = SplitMix::new(seed ^ (k as u64).wrapping_mul(0x1000_0000_01b3));
        for case in 0..n {
            let edited = mutate(&text, &mut rng);
            let outcome = std::panic::catch_unwind(|| match TrainConfig::from_toml(&edited) {
                Ok(cfg) => Ok(cfg.validate()),
                Err(e) => Err(e),
            });
            let what = format!("{} case {case} (seed {seed:#x}):\n{edited}", path.display());
            match outcome {
                Err(_) => panic!("a panic on {what}"),
                Ok(Err(e)) => {
                    refused += 1;
                    assert!(!e.allowed.is_empty() && !e.to_string().is_empty(), "a refusal that says nothing: {e:?} on {what}");
                }
                Ok(Ok(errors)) if errors.is_empty() => parsed += 1,
                Ok(Ok(errors)) => {
                    invalid += 1;
                    for e in &errors {
                        assert!(!e.field.is_empty() && !e.allowed.is_empty(), "an error without its field: {e:?} on {what}");
                    }
                }
            }
        }
    }
    println!(
        "fuzz configs: {} cases, 0 panics: {refused} refused by the parser, {invalid} refused by validation, {parsed} accepted",
        n * configs.len()
    );
    assert!(refused > 0 && invalid > 0, "the edits reach both the parser's refusals and validation's");
}
