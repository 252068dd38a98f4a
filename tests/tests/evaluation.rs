//! The evaluation commands on a committed policy: `dribble-eval --protocol all` runs every
//! protocol and writes its tables, CSVs and plots; `scripts/judge_turns.sh` judges a run by
//! iteration; `render-episode --commands` scripts the command; bad flags are refused by name.

use std::path::PathBuf;
use std::process::Command;

fn bin(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_transport-peer")).with_file_name(name)
}

fn stage1() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/dribble-stage1")
}

#[test]
fn every_protocol_runs_on_a_committed_policy_and_writes_its_tables_and_plots() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("eval");
    let r = Command::new(bin("dribble-eval"))
        .arg("--checkpoint")
        .arg(stage1())
        .args(["--protocol", "all", "--trials", "1", "--out"])
        .arg(&out)
        .output()
        .expect("dribble-eval");
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{text}{}", String::from_utf8_lossy(&r.stderr));
    let md = std::fs::read_to_string(out.join("protocols.md")).expect("protocols.md");
    for section in ["## Turn test", "## Dribble to target", "## Obstacle avoidance", "## Ball-velocity tracking error"] {
        assert!(md.contains(section), "{section} missing:\n{md}");
    }
    for turn in ["left 45°", "left 90°", "right 45°", "right 90°"] {
        assert!(md.contains(&format!("| {turn} | ")), "{md}");
    }
    // One data row per trial.
    for (csv, rows) in [("turn.csv", 4), ("target.csv", 3), ("obstacle.csv", 1), ("ate.csv", 2)] {
        let text = std::fs::read_to_string(out.join(csv)).expect(csv);
        assert_eq!(text.lines().count(), rows + 1, "{csv}:\n{text}");
    }
    for png in ["turn-tracks.png", "target-tracks.png", "obstacle-tracks.png"] {
        assert!(out.join(png).metadata().expect(png).len() > 5000, "{png}");
    }
    // Every ATE value is a speed error of a trial that ran (the stage-1 policy stands or walks).
    let ate = std::fs::read_to_string(out.join("ate.csv")).expect("ate");
    for line in ate.lines().skip(1) {
        let v: f64 = line.split(',').nth(2).expect("ate column").parse().expect("a number");
        assert!((0.0..3.0).contains(&v), "{line}");
    }
}

/// `dribble-eval --checkpoint <the shipped policy> <args> --out <out>`, which must succeed; its
/// `protocols.md`.
fn eval_shipped(args: &[&str], out: &std::path::Path) -> String {
    let r = Command::new(bin("dribble-eval"))
        .arg("--checkpoint")
        .arg(shipped())
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .expect("dribble-eval");
    assert!(r.status.success(), "{}{}", String::from_utf8_lossy(&r.stdout), String::from_utf8_lossy(&r.stderr));
    std::fs::read_to_string(out.join("protocols.md")).expect("protocols.md")
}

/// `--symmetric` plays the policy averaged with its mirror image (`Actor::symmetrize`): the
/// report says so, and the trials differ from the plain policy's.
#[test]
fn the_symmetrized_policy_plays_the_protocols_and_the_report_says_so() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = |extra: &[&str], out: &std::path::Path| {
        let md = eval_shipped(&[&["--protocol", "obstacle", "--trials", "2"], extra].concat(), out);
        (md, std::fs::read_to_string(out.join("obstacle.csv")).expect("obstacle.csv"))
    };
    let (plain_md, plain) = run(&[], &dir.path().join("plain"));
    let (sym_md, sym) = run(&["--symmetric"], &dir.path().join("sym"));
    assert!(sym_md.contains("symmetrized (`--symmetric`)") && !plain_md.contains("symmetrized"), "{sym_md}");
    assert_eq!(sym.lines().count(), 3, "{sym}");
    assert_ne!(plain, sym, "the symmetrized policy played the same trials as the plain one");
}

/// `--turn-start-wait-s`: each turn-test roll-out waits its own random time at zero command
/// before its first command (within the bound), turn.csv records it, the report says so; without
/// it every roll-out starts at once. (Out of range: `bad_evaluation_flags_are_refused_by_name`.)
#[test]
fn the_turn_test_s_start_wait_spreads_the_roll_outs_and_turn_csv_records_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let run = |extra: &[&str], out: &std::path::Path| {
        let md = eval_shipped(&[&["--protocol", "turn", "--trials", "1"], extra].concat(), out);
        let csv = std::fs::read_to_string(out.join("turn.csv")).expect("turn.csv");
        let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
        let col = header.iter().position(|h| *h == "start_wait_s").expect("a start_wait_s column");
        let waits: Vec<f64> = csv.lines().skip(1).map(|l| l.split(',').nth(col).expect("a wait").parse().expect("a number")).collect();
        (md, waits)
    };
    let (md, waits) = run(&["--turn-start-wait-s", "0.8"], &dir.path().join("wait"));
    assert!(md.contains("commands zero for a random 0–0.8 s"), "{md}");
    assert_eq!(waits.len(), 4, "{waits:?}");
    assert!(waits.iter().all(|w| (0.0..0.8).contains(w)), "{waits:?}");
    assert!(waits.iter().any(|w| (w - waits[0]).abs() > 0.01), "every roll-out waited alike: {waits:?}");
    let (md, waits) = run(&[], &dir.path().join("at-once"));
    assert!(!md.contains("commands zero"), "{md}");
    assert_eq!(waits, vec![0.0; 4]);
}

/// The walking stage's policy (`configs/t1-walk.toml`, `models/t1-walk`): `--protocol walk`
/// writes its table, CSV and plot, and the walker goes the commanded way sideways, which the
/// stage-1 policy it started from does not (it walks toward the ball whatever it is told);
/// `--walker-script` plays the turn test through the scripted dribbler.
#[test]
fn the_walk_test_judges_the_walker_and_the_walker_script_drives_it_through_the_turn_test() {
    let walker = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/t1-walk");
    let dir = tempfile::tempdir().expect("tempdir");
    let walk = |checkpoint: &PathBuf, out: &std::path::Path| {
        let r = Command::new(bin("dribble-eval"))
            .arg("--checkpoint")
            .arg(checkpoint)
            .args(["--protocol", "walk", "--trials", "1", "--out"])
            .arg(out)
            .output()
            .expect("dribble-eval");
        assert!(r.status.success(), "{}{}", String::from_utf8_lossy(&r.stdout), String::from_utf8_lossy(&r.stderr));
        let csv = std::fs::read_to_string(out.join("walk.csv")).expect("walk.csv");
        assert_eq!(csv.lines().count(), 9, "a trial per direction:\n{csv}");
        assert!(out.join("walk-tracks.png").metadata().expect("png").len() > 5000);
        let md = std::fs::read_to_string(out.join("protocols.md")).expect("protocols.md");
        assert!(md.contains("## Walk test") && md.contains("| left 90° at 0.5 m/s | 1 |") && md.contains("| all | 8 |"), "{md}");
        // (direction, vy) of the ±90° trials (vy NaN for a fall).
        csv.lines()
            .skip(1)
            .filter_map(|l| {
                let v: Vec<&str> = l.split(',').collect();
                let d: f64 = v[1].parse().ok()?;
                (d.abs() == 90.0).then(|| (d, v[3].parse::<f64>().unwrap_or(f64::NAN)))
            })
            .collect::<Vec<_>>()
    };
    for (d, vy) in walk(&walker, &dir.path().join("walker")) {
        assert!(vy * d.signum() > 0.08, "the walker goes {d}° sideways: vy {vy} m/s");
    }
    for (d, vy) in walk(&stage1(), &dir.path().join("stage1")) {
        assert!(vy * d.signum() < 0.08, "stage 1 does not: {d}°, vy {vy} m/s");
    }
    let out = dir.path().join("scripted");
    let r = Command::new(bin("dribble-eval"))
        .arg("--checkpoint")
        .arg(&walker)
        .args(["--protocol", "turn", "--trials", "1", "--walker-script", "--out"])
        .arg(&out)
        .output()
        .expect("dribble-eval");
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{text}{}", String::from_utf8_lossy(&r.stderr));
    assert!(text.contains("scripted dribbler (`--walker-script`)"), "{text}");
    let csv = std::fs::read_to_string(out.join("turn.csv")).expect("turn.csv");
    assert_eq!(csv.lines().count(), 5, "{csv}");
}

/// The policy the README ships (`README.md` and `docs/RESULTS.md` name it).
fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/dribble-stage2-pitch-long")
}

#[test]
fn the_shipped_policy_turns_the_ball_by_the_commanded_angle_in_every_turn_test_roll_out_within_a_long_hold() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("turn");
    let r = Command::new(bin("dribble-eval"))
        .arg("--checkpoint")
        .arg(shipped())
        .args(["--protocol", "turn", "--trials", "2", "--turn-hold-s", "6", "--out"])
        .arg(&out)
        .output()
        .expect("dribble-eval");
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{text}{}", String::from_utf8_lossy(&r.stderr));
    assert!(text.contains("The long window"), "a hold over 4 s adds the long window's table:\n{text}");
    let csv = std::fs::read_to_string(out.join("turn.csv")).expect("turn.csv");
    let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).expect(n);
    // The long window (the second half of the hold): every roll-out's ball has turned the
    // commanded way by the commanded angle within 25 %. On the regulation ball this policy's
    // eight here (2026-12-25) are 6–10 % off: 47.9°, 41.2°, 82.8°, 96.1°, −44.0°, −43.2°,
    // −94.3°, −81.3° (`models/dribble-stage2-close`, the default before, turned one of eight
    // the wrong way and the rest by 41–86°). The evaluation is deterministic: same seed, same
    // roll-outs.
    let mut off = Vec::new();
    let mut cases = std::collections::BTreeSet::new();
    for line in csv.lines().skip(1) {
        let v: Vec<&str> = line.split(',').collect();
        assert_eq!(v[col("completed")], "1", "every roll-out reaches the turn: {line}");
        assert_eq!(v[col("fell")], "0", "{line}");
        let turn = v[col("turn")];
        cases.insert(turn.to_string());
        let angle: f64 = turn.trim_start_matches("left ").trim_start_matches("right ").trim_end_matches('°').parse().expect("the angle");
        let sign = if turn.starts_with("left") { 1.0 } else { -1.0 };
        let change: f64 = v[col("long_change_deg")].parse().expect("long_change_deg");
        if (sign * change - angle).abs() > 0.25 * angle {
            off.push(line.to_string());
        }
        let paper: f64 = v[col("change_deg")].parse().expect("change_deg");
        assert!(paper.abs() < 120.0, "{line}");
    }
    assert_eq!(cases.len(), 4, "{csv}");
    assert!(off.is_empty(), "roll-outs whose ball did not turn the commanded angle within 25 % in the long window: {off:?}");
    let heading = std::fs::read_to_string(out.join("turn-heading.csv")).expect("turn-heading.csv");
    assert!(heading.lines().count() > 8 * 100, "the heading of every roll-out through its 6 s hold");
    assert!(out.join("turn-heading.png").metadata().expect("png").len() > 5000);
}

/// `scripts/judge_turns.sh`: one checkpoint of a run by its iteration at the 2 ms step, and a
/// summary line whose mean error is the mean of dribble-eval's own table (from the fixed start,
/// `--start-wait 0`, where every roll-out reaches the turn); by default the roll-outs start
/// after random waits, and the evaluation says so.
#[test]
fn judge_turns_plays_a_checkpoint_by_iteration_at_2_ms_and_its_summary_agrees_with_the_table() {
    let dir = tempfile::tempdir().expect("tempdir");
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let iteration = "1247"; // models/dribble-stage2-close/checkpoints/ckpt-00001247
    let close = repo.join("models/dribble-stage2-close");
    let judge = |extra: &[&str]| {
        let r = Command::new("bash")
            .arg(repo.join("scripts/judge_turns.sh"))
            .arg("--run")
            .arg(&close)
            .args(["--trials", "1", "--out"])
            .arg(dir.path())
            .args(extra)
            .arg(iteration)
            .output()
            .expect("judge_turns.sh");
        let text = String::from_utf8_lossy(&r.stdout).into_owned();
        assert!(r.status.success(), "{text}{}", String::from_utf8_lossy(&r.stderr));
        text
    };
    judge(&[]);
    let md = std::fs::read_to_string(dir.path().join("it-00001247-seed2000-dt0.002-wait0.8/protocols.md")).expect("protocols.md");
    assert!(md.contains("commands zero for a random 0–0.8 s"), "the default judge starts after random waits: {md}");
    // An earlier call's judgement with the same flags (here a copy under another iteration):
    // the summary file keeps its line before this call's.
    let earlier = dir.path().join("it-00000001-seed2000-dt0.002");
    std::fs::create_dir(&earlier).expect("mkdir");
    for f in std::fs::read_dir(dir.path().join("it-00001247-seed2000-dt0.002-wait0.8")).expect("the eval dir") {
        let f = f.expect("entry").path();
        std::fs::copy(&f, earlier.join(f.file_name().expect("a name"))).expect("copy");
    }
    let text = judge(&["--start-wait", "0"]);
    let eval = dir.path().join("it-00001247-seed2000-dt0.002");
    let md = std::fs::read_to_string(eval.join("protocols.md")).expect("protocols.md");
    assert!(md.contains("ckpt-00001247.safetensors") && md.contains("rapier, dt 0.002 s × 10"), "{md}");
    // The paper-style table's four relative errors, as dribble-eval wrote them.
    let errors: Vec<f64> = md
        .lines()
        .filter(|l| l.starts_with("| left") || l.starts_with("| right"))
        .take(4)
        .map(|l| l.split('|').nth(4).expect("error column").trim().trim_end_matches(" %").parse().expect("a percentage"))
        .collect();
    assert_eq!(errors.len(), 4, "{md}");
    let mean = errors.iter().sum::<f64>() / 4.0;
    let line = text.lines().find(|l| l.starts_with("it-00001247-seed2000-dt0.002: window ")).expect("a summary line");
    let got: f64 = line["it-00001247-seed2000-dt0.002: window ".len()..].split(' ').next().expect("mean").parse().expect("a number");
    assert!((got - mean).abs() <= 0.5, "summary {got} against the table's mean {mean}: {line}");
    assert!(line.contains("of 4 completed"), "{line}");
    let summary = std::fs::read_to_string(dir.path().join("summary-seed2000-dt0.002.txt")).expect("summary file");
    let lines: Vec<&str> = summary.lines().collect();
    assert_eq!(lines.len(), 2, "the earlier judgement and this one: {summary}");
    assert!(lines[0].starts_with("it-00000001-seed2000-dt0.002: window "), "{summary}");
    assert_eq!(lines[1].trim(), line.trim());
    // The same judgements as a metrics table against the run's env steps, which `broker plot`
    // draws: iteration 1247 is 5,107,712 steps (past metrics.csv's last row, 1245 at 5,099,520,
    // at its 4,096 per iteration), its window error the summary line's.
    let curves = dir.path().join("curves-seed2000-dt0.002");
    let table = std::fs::read_to_string(curves.join("metrics.csv")).expect("curves metrics.csv");
    let rows: Vec<Vec<&str>> = table.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3, "a header and the two judged checkpoints: {table}");
    let col = |name: &str| rows[0].iter().position(|c| *c == name).unwrap_or_else(|| panic!("{name} missing: {table}"));
    assert_eq!((rows[1][col("iteration")], rows[1][col("env_steps")]), ("1", "4096"), "{table}");
    assert_eq!((rows[2][col("iteration")], rows[2][col("env_steps")]), ("1247", "5107712"), "{table}");
    let window: f64 = rows[2][col("judge/window_error_pct")].parse().expect("a number");
    assert!((window - got).abs() <= 0.5, "the table's {window} against the summary's {got}: {table}");
    let completed: f64 = line.split(" of 4 completed").next().and_then(|h| h.rsplit('(').next()).expect("n of 4").parse().expect("n");
    assert_eq!(rows[2][col("judge/into_circle_pct")], format!("{}", 25.0 * completed), "{table}");
    let png = dir.path().join("curves.png");
    let r = Command::new(bin("broker"))
        .arg("plot")
        .arg(&curves)
        .args(["--columns", "judge/window_error_pct,judge/into_circle_pct", "--legend", "lower-left", "--out"])
        .arg(&png)
        .output()
        .expect("broker plot");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(png.metadata().expect("curves.png").len() > 5000);
    // An iteration the run does not have: a named error that lists the ones it has.
    let r = Command::new(bin("dribble-eval"))
        .arg("--checkpoint")
        .arg(shipped())
        .args(["--iteration", "3", "--protocol", "turn"])
        .output()
        .expect("dribble-eval");
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success() && err.contains("--iteration 3") && err.contains("it has 306"), "{err}");
}

#[test]
fn bad_evaluation_flags_are_refused_by_name() {
    // Each bad flag: a failed run whose error names the flag and what is allowed.
    for (args, names) in [
        (&["--protocol", "penalty"][..], &["--protocol", "turn"][..]),
        (&["--protocol", "turn", "--trials", "0"], &["--trials"]),
        (&["--protocol", "turn", "--turn-hold-s", "2"], &["--turn-hold-s", "4 to 60 s"]),
        (&["--protocol", "turn", "--turn-speed", "3"], &["--turn-speed", "0.3 to 1.5 m/s"]),
        (&["--protocol", "turn", "--turn-start-wait-s", "9"], &["--turn-start-wait-s", "0 to 5 s"]),
        (&["--protocol", "walk", "--walker-script"], &["--walker-script", "turn, target, obstacle, ate, all", "not --protocol walk"]),
    ] {
        let r = Command::new(bin("dribble-eval")).arg("--checkpoint").arg(stage1()).args(args).output().expect("run");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success() && names.iter().all(|n| err.contains(n)), "{args:?}: {err}");
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let r = Command::new(bin("render-episode"))
        .arg("--checkpoint")
        .arg(stage1())
        .args(["--commands", "0:0.8,0 3:0.5"])
        .arg("--out")
        .arg(dir.path())
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success() && err.contains("--commands") && err.contains("\"3:0.5\""), "{err}");
}

#[test]
fn a_scripted_command_plays_a_dribble_policy_into_a_gif() {
    let dir = tempfile::tempdir().expect("tempdir");
    let r = Command::new(bin("render-episode"))
        .arg("--checkpoint")
        .arg(stage1())
        .args(["--seconds", "0.6", "--fps", "25", "--commands", "0:0.8,0 0.3:0,0.8", "--out"])
        .arg(dir.path())
        .output()
        .expect("render-episode");
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(r.status.success(), "{text}{}", String::from_utf8_lossy(&r.stderr));
    assert!(dir.path().join("episode.gif").metadata().expect("gif").len() > 1000);
}
