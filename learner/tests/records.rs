//! What the learner writes to disk: checkpoints (keep-K, `best`, the newest, loadable by the
//! policy crate), metrics.csv cut back on resume, and TensorBoard event files read back by the
//! real `tensorboard` package of the project venv.

use std::path::Path;
use std::process::Command;

use dribble_learner::checkpoint::{self, Checkpoint, CheckpointMeta};
use dribble_learner::metrics::{MetricsSink, Row, Table};
use dribble_learner::model::ModelSpec;
use dribble_learner::ppo::Ppo;

fn spec() -> ModelSpec {
    ModelSpec { obs_dim: 3, critic_obs_dim: 4, act_dim: 2, actor_hidden: vec![8, 8], critic_hidden: vec![8], init_log_std: -0.5 }
}

fn meta(iteration: u64, mean_return: f64) -> CheckpointMeta {
    CheckpointMeta {
        iteration,
        policy_version: iteration,
        env_steps: iteration * 100,
        learning_rate: 1e-3,
        mean_return,
        best_return: mean_return,
        wall_time_s: iteration as f64,
        model: spec(),
        config_toml: String::new(),
        optimizer_state_saved: false,
        task_stage: Some(1),
    }
}

#[test]
fn checkpoints_keep_the_last_k_the_best_and_load_as_a_policy() {
    let dir = tempfile::tempdir().expect("tempdir");
    let ckpt_dir = dir.path().join("checkpoints");
    tch::manual_seed(1);
    let ppo = Ppo::new(&spec(), &Default::default()).expect("ppo");
    for (it, ret, best) in [(1, 1.0, true), (2, 5.0, true), (3, 2.0, false), (4, 4.0, false), (5, 3.0, false)] {
        let ckpt = Checkpoint::of(&ppo.vs, meta(it, ret)).expect("serialise");
        checkpoint::save(&ckpt_dir, &ckpt, 2, best).expect("save");
    }
    let mut kept = checkpoint::list(&ckpt_dir).expect("list");
    kept.sort_unstable();
    assert_eq!(kept, [4, 5], "keep-K: the newest two");
    let (latest_path, latest) = checkpoint::latest(&ckpt_dir).expect("read").expect("a checkpoint");
    assert_eq!(latest.iteration, 5);
    assert!(latest_path.ends_with("ckpt-00000005.safetensors"));
    let (_, best) = checkpoint::best(&ckpt_dir).expect("read").expect("best");
    assert_eq!((best.iteration, best.mean_return), (2, 5.0), "best is the one saved as best");
    let leftovers: Vec<String> = std::fs::read_dir(&ckpt_dir)
        .expect("dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // The weights file is what tch and the policy crate read: the same actor comes back.
    let loaded = dribble_policy::load_actor(&latest_path).expect("load");
    assert_eq!(loaded.spec.hidden, vec![8, 8]);
    let obs = tch::Tensor::randn([4, 3], (tch::Kind::Float, tch::Device::Cpu));
    let (a, b) = tch::no_grad(|| (ppo.actor.mean_action(&obs), loaded.actor.mean_action(&obs)));
    assert!(a.equal(&b));
    let mut fresh = Ppo::new(&spec(), &Default::default()).expect("ppo");
    fresh.vs.load(&latest_path).expect("tch loads the file too");
    // The curriculum stage, as deploy and the evaluations read it; absent in older metadata.
    assert_eq!(dribble_policy::checkpoint_stage(&latest_path), Some(1));
    let mut two = meta(6, 1.0);
    two.task_stage = Some(2);
    checkpoint::save(&ckpt_dir, &Checkpoint::of(&ppo.vs, two).expect("serialise"), 2, false).expect("save");
    assert_eq!(dribble_policy::checkpoint_stage(&ckpt_dir.join("ckpt-00000006.safetensors")), Some(2));
    let mut old = meta(7, 1.0);
    old.task_stage = None;
    checkpoint::save(&ckpt_dir, &Checkpoint::of(&ppo.vs, old).expect("serialise"), 2, false).expect("save");
    assert_eq!(dribble_policy::checkpoint_stage(&ckpt_dir.join("ckpt-00000007.safetensors")), None);
    let stage1 = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/dribble-stage1/checkpoints/best.safetensors");
    assert_eq!(dribble_policy::checkpoint_stage(&stage1), None, "checkpoints from before stages carry none");
}

fn row(iteration: u64) -> Row {
    vec![
        ("iteration".into(), iteration as f64),
        ("env_steps".into(), (iteration * 1000) as f64),
        ("wall_time_s".into(), iteration as f64 * 2.0),
        ("charts/episodic_return".into(), iteration as f64 / 10.0),
        ("losses/approx_kl".into(), 0.01 * iteration as f64),
    ]
}

/// The scalars of every event file in `dir`, as tensorboard reads them: `tag step value` lines.
fn read_with_tensorboard(dir: &Path) -> Vec<(String, i64, f64)> {
    let python = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    let script = r#"
import sys
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
acc = EventAccumulator(sys.argv[1], size_guidance={"scalars": 0})
acc.Reload()
for tag in sorted(acc.Tags()["scalars"]):
    for e in acc.Scalars(tag):
        print(tag, e.step, repr(e.value))
"#;
    let out = Command::new(&python)
        .args(["-c", script])
        .arg(dir)
        .output()
        .unwrap_or_else(|e| panic!("run {} (scripts/setup.sh installs tensorboard into the venv): {e}", python.display()));
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f[0].to_owned(), f[1].parse().expect("step"), f[2].parse().expect("value"))
        })
        .collect()
}

#[test]
fn metrics_are_read_back_by_tensorboard_and_cut_back_on_resume() {
    let dir = tempfile::tempdir().expect("tempdir");
    {
        let mut sink = MetricsSink::open(dir.path(), 0).expect("open");
        for it in 1..=4 {
            sink.record(&row(it)).expect("record");
        }
    }
    let scalars = read_with_tensorboard(&dir.path().join("tensorboard"));
    let kl: Vec<(i64, f64)> = scalars.iter().filter(|s| s.0 == "losses/approx_kl").map(|s| (s.1, s.2)).collect();
    assert_eq!(kl.len(), 4, "{scalars:?}");
    for (k, (step, v)) in kl.iter().enumerate() {
        assert_eq!(*step, (k as i64 + 1) * 1000, "step is env_steps");
        assert!((v - 0.01 * (k as f64 + 1.0)).abs() < 1e-6);
    }
    assert!(scalars.iter().all(|s| s.0 != "iteration" && s.0 != "wall_time_s"), "index columns are not scalars");

    // A crash after iteration 4 with the last checkpoint at 2: the resumed learner writes 3, 4, 5
    // again, and each iteration appears once, in the CSV and in TensorBoard.
    {
        let mut sink = MetricsSink::open(dir.path(), 2).expect("reopen");
        let mut r = row(3);
        r.push(("rewards/new_term".into(), 0.5));
        sink.record(&r).expect("a new column is allowed on resume");
        for it in 4..=5 {
            let mut r = row(it);
            r.push(("rewards/new_term".into(), 0.5));
            sink.record(&r).expect("record");
        }
    }
    let table = Table::read(&dir.path().join("metrics.csv")).expect("csv");
    assert_eq!(table.column("iteration").expect("iteration"), [1.0, 2.0, 3.0, 4.0, 5.0]);
    let new = table.column("rewards/new_term").expect("new column");
    assert!(new[0].is_nan() && new[1].is_nan() && new[2] == 0.5, "{new:?}");
    let files = std::fs::read_dir(dir.path().join("tensorboard")).expect("tb").count();
    assert_eq!(files, 1, "one event file after the resume");
    let steps: Vec<i64> =
        read_with_tensorboard(&dir.path().join("tensorboard")).into_iter().filter(|s| s.0 == "losses/approx_kl").map(|s| s.1).collect();
    assert_eq!(steps, [1000, 2000, 3000, 4000, 5000]);
}

#[test]
fn a_row_cut_short_by_a_crash_is_dropped_on_resume() {
    let dir = tempfile::tempdir().expect("tempdir");
    {
        let mut sink = MetricsSink::open(dir.path(), 0).expect("open");
        for it in 1..=2 {
            sink.record(&row(it)).expect("record");
        }
    }
    let csv = dir.path().join("metrics.csv");
    let mut text = std::fs::read_to_string(&csv).expect("csv");
    text.push_str("3,3000,6");
    std::fs::write(&csv, text).expect("write a torn row");
    let mut sink = MetricsSink::open(dir.path(), 2).expect("reopen");
    sink.record(&row(3)).expect("record");
    let table = Table::read(&csv).expect("csv");
    assert_eq!((table.column("iteration").expect("iteration"), table.malformed), (vec![1.0, 2.0, 3.0], 0));
}

#[test]
fn a_row_whose_columns_change_within_a_run_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut sink = MetricsSink::open(dir.path(), 0).expect("open");
    sink.record(&row(1)).expect("record");
    let mut r = row(2);
    r.swap(3, 4);
    let e = sink.record(&r).expect_err("mislabelled columns");
    assert!(e.to_string().contains("changed"), "{e}");
}
