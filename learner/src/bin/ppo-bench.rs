//! PPO update throughput of the learner (samples × epochs per second) on a synthetic batch, for
//! comparison with `scripts/ppo_bench_torch.py`, which runs the same update in PyTorch.

use clap::Parser;
use dribble_learner::model::ModelSpec;
use dribble_learner::ppo::{Batch, Ppo};
use dribble_task::config::ppo::PpoConfig;
use tch::{Device, Kind, Tensor};

/// Times `Ppo::update` on random data with the paper's networks.
#[derive(Parser, Debug)]
struct Args {
    #[arg(long, default_value_t = 87)]
    obs: i64,
    #[arg(long, default_value_t = 121)]
    critic_obs: i64,
    #[arg(long, default_value_t = 14)]
    act: i64,
    /// Envs (N) in the batch.
    #[arg(long, default_value_t = 4096)]
    envs: i64,
    /// Steps (T) per env.
    #[arg(long, default_value_t = 24)]
    steps: i64,
    #[arg(long, default_value_t = 1)]
    epochs: usize,
    #[arg(long, default_value_t = 4)]
    minibatches: usize,
    /// Timed updates (after one warm-up update).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    #[arg(long, default_value_t = 2)]
    threads: i32,
    /// Instead of the update, time building the batch from one chunk of `envs` × `steps`:
    /// one copy from the sample (as the learner does) against to_vec + from_slice + copy.
    #[arg(long)]
    batch_copy: bool,
    /// Time the update with the left–right symmetry loss at this weight as well (the T1's
    /// dribbling mirror, so `--obs 86`), and print the ratio to the update without it.
    #[arg(long)]
    mirror_coef: Option<f64>,
    /// Where the update runs: `cpu` or `cuda` (the learner's `[learner] device`). The batch
    /// stays on the CPU and is copied over in each update, as in the learner.
    #[arg(long, default_value = "cpu", value_parser = ["cpu", "cuda"])]
    device: String,
}

fn batch_copy(a: &Args) {
    use dribble_core::rollout::{Field, RolloutLayout};
    use dribble_learner::train::BatchBuffers;
    let l = RolloutLayout {
        n_steps: a.steps as usize,
        n_envs: a.envs as usize,
        obs_dim: a.obs as usize,
        critic_obs_dim: a.critic_obs as usize,
        act_dim: a.act as usize,
        n_reward_terms: 0,
        n_episode_metrics: 0,
    };
    let payload: Vec<f32> = (0..l.len()).map(|i| (i % 997) as f32).collect();
    let buffers = BatchBuffers::new(&l, 1);
    let time = |f: &dyn Fn()| {
        f();
        let mut ts: Vec<f64> = (0..7)
            .map(|_| {
                let s = std::time::Instant::now();
                f();
                s.elapsed().as_secs_f64()
            })
            .collect();
        ts.sort_by(f64::total_cmp);
        ts[3]
    };
    let direct = time(&|| buffers.fill_slot(&l, 0, &payload));
    let naive = time(&|| {
        let owned = payload.to_vec();
        let t = Tensor::from_slice(&owned);
        for f in Field::ALL {
            let n = (l.n_steps * l.n_envs * l.width(f)) as i64;
            let src = t.narrow(0, l.offset(f) as i64, n).view([l.n_steps as i64, l.n_envs as i64, l.width(f) as i64]);
            buffers.get(f).narrow(1, 0, l.n_envs as i64).copy_(&src);
        }
    });
    let mb = l.len() as f64 * 4.0 / 1e6;
    dribble_core::say!("batch from one {mb:.1} MB chunk: direct (from_blob, 1 copy) {:.2} ms, naive (to_vec + from_slice + copy) {:.2} ms, saved {:.2} ms ({:.1}x)", direct * 1e3, naive * 1e3, (naive - direct) * 1e3, naive / direct);
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    tch::set_num_threads(a.threads);
    tch::manual_seed(0);
    if a.batch_copy {
        batch_copy(&a);
        return Ok(());
    }
    use dribble_task::config::run::LearnerDevice;
    let choice = if a.device == "cuda" { LearnerDevice::Cuda } else { LearnerDevice::Cpu };
    let device = dribble_learner::train::learner_device(choice).map_err(|e| anyhow::anyhow!("--device {}: {}", a.device, e.0))?;
    let spec = ModelSpec {
        obs_dim: a.obs,
        critic_obs_dim: a.critic_obs,
        act_dim: a.act,
        actor_hidden: vec![512, 256, 128],
        critic_hidden: vec![768, 256, 128],
        init_log_std: 0.0,
    };
    let opts = (Kind::Float, Device::Cpu);
    let (t, n) = (a.steps, a.envs);
    let batch = Batch {
        obs: Tensor::randn([t, n, a.obs], opts),
        critic_obs: Tensor::randn([t, n, a.critic_obs], opts),
        next_critic_obs: Tensor::randn([t, n, a.critic_obs], opts),
        actions: Tensor::randn([t, n, a.act], opts),
        log_probs: Tensor::randn([t, n], opts) - 20.0,
        rewards: Tensor::randn([t, n], opts),
        terminated: Tensor::zeros([t, n], opts),
        truncated: Tensor::zeros([t, n], opts),
    };
    let time_update = |mirror_coef: f64| -> anyhow::Result<f64> {
        let cfg = PpoConfig {
            epochs: a.epochs,
            minibatches: a.minibatches,
            schedule: dribble_task::config::ppo::Schedule::Fixed,
            mirror_coef,
            ..PpoConfig::default()
        };
        let mut ppo = Ppo::new_on(&spec, &cfg, device)?;
        if mirror_coef > 0.0 {
            let robot = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml");
            ppo.set_dribble_mirrors(&robot)
                .map_err(|e| anyhow::anyhow!("--mirror-coef needs the T1's dribbling observation (--obs 86): {e}"))?;
        }
        ppo.update(&batch, || {});
        let mut times = Vec::new();
        for _ in 0..a.repeats {
            let start = std::time::Instant::now();
            ppo.update(&batch, || {});
            times.push(start.elapsed().as_secs_f64());
        }
        times.sort_by(f64::total_cmp);
        Ok(times[times.len() / 2])
    };
    let median = time_update(0.0)?;
    let samples = (t * n) as f64 * a.epochs as f64;
    dribble_core::say!(
        "tch update ({}): {} samples x {} epochs, {} minibatches, median {median:.3} s -> {:.0} samples*epochs/s",
        a.device,
        t * n,
        a.epochs,
        a.minibatches,
        samples / median
    );
    if let Some(coef) = a.mirror_coef {
        let with = time_update(coef)?;
        dribble_core::say!(
            "with the mirror loss ({coef}): median {with:.3} s -> {:.0} samples*epochs/s, {:.2} x the update without it",
            samples / with,
            with / median
        );
    }
    Ok(())
}
