//! PPO's arithmetic against hand computation, on constructed batches: no simulator, no IPC.

use dribble_learner::model::ModelSpec;
use dribble_learner::ppo::{
    adapt_learning_rate, clipped_surrogate, decoupled_surrogate, gae, kl_and_clipfrac, mirror_loss, value_loss, Batch, MirrorMap, Ppo,
    LR_MAX, LR_MIN,
};
use dribble_policy::Normalizer;
use dribble_task::config::ppo::{PpoConfig, Schedule};
use dribble_task::mirror::Mirror;
use tch::{nn, Device, Kind, Tensor};

/// A `[T, N]` tensor from rows over time.
fn tn(rows: &[[f32; 2]]) -> Tensor {
    let flat: Vec<f32> = rows.iter().flatten().copied().collect();
    Tensor::from_slice(&flat).view([rows.len() as i64, 2])
}

fn close(t: &Tensor, want: &[f64]) {
    let got = Vec::<f64>::try_from(t.to_kind(Kind::Double).view([-1])).expect("values");
    assert_eq!(got.len(), want.len(), "{got:?} vs {want:?}");
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-5, "got {got:?}, want {want:?}");
    }
}

// Env 0 runs through; env 1's episode ends at t = 1. γ = 0.9, λ = 0.8, so γλ = 0.72.
const G: f64 = 0.9;
const L: f64 = 0.8;

fn batch_values() -> (Tensor, Tensor, Tensor) {
    let rewards = tn(&[[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]]);
    let values = tn(&[[0.5, 1.0], [0.6, 1.0], [0.7, 1.0]]);
    // V(s'_t): for env 1 at t = 1 it is the state the episode ended in (5.0).
    let next_values = tn(&[[0.6, 2.0], [0.7, 5.0], [0.8, 3.0]]);
    (rewards, values, next_values)
}

#[test]
fn gae_on_a_three_step_two_env_batch_is_the_hand_arithmetic() {
    let (r, v, nv) = batch_values();
    let terminated = tn(&[[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]]);
    let truncated = tn(&[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]);
    let (adv, ret) = gae(&r, &v, &nv, &terminated, &truncated, G, L);
    // env 0: δ2 = 3 + 0.9·0.8 − 0.7 = 3.02; δ1 = 2 + 0.9·0.7 − 0.6 = 2.03; δ0 = 1 + 0.9·0.6 − 0.5 = 1.04
    let a0_2 = 3.02;
    let a0_1 = 2.03 + 0.72 * a0_2;
    let a0_0 = 1.04 + 0.72 * a0_1;
    // env 1, terminated at t = 1 — the termination cuts the bootstrap (V' = 5 is not used) and
    // the advantage flow: δ2 = 1 + 0.9·3 − 1 = 2.7; δ1 = 1 − 1 = 0; δ0 = 1 + 0.9·2 − 1 = 1.8.
    let (a1_2, a1_1, a1_0) = (2.7, 0.0, 1.8);
    close(&adv, &[a0_0, a1_0, a0_1, a1_1, a0_2, a1_2]);
    close(&ret, &[a0_0 + 0.5, a1_0 + 1.0, a0_1 + 0.6, a1_1 + 1.0, a0_2 + 0.7, a1_2 + 1.0]);
}

#[test]
fn a_time_out_bootstraps_from_the_state_it_reached() {
    let (r, v, nv) = batch_values();
    let terminated = tn(&[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]);
    let truncated = tn(&[[0.0, 0.0], [0.0, 1.0], [0.0, 0.0]]);
    let (adv, _) = gae(&r, &v, &nv, &terminated, &truncated, G, L);
    // env 1, truncated at t = 1: δ1 = 1 + 0.9·5 − 1 = 4.5, and no advantage flows back from the
    // next episode: A1 = 4.5; A0 = 1.8 + 0.72·4.5.
    let got = Vec::<f64>::try_from(adv.to_kind(Kind::Double).select(1, 1)).expect("env 1");
    close(&Tensor::from_slice(&got[..2]), &[1.8 + 0.72 * 4.5, 4.5]);
}

fn small_ppo(cfg: PpoConfig) -> Ppo {
    let spec = ModelSpec { obs_dim: 2, critic_obs_dim: 3, act_dim: 1, actor_hidden: vec![8], critic_hidden: vec![8], init_log_std: 0.0 };
    Ppo::new(&spec, &cfg).expect("ppo")
}

#[test]
fn the_learner_bootstraps_a_time_out_from_next_critic_obs() {
    tch::manual_seed(5);
    let ppo = small_ppo(PpoConfig { gamma: G, gae_lambda: L, ..PpoConfig::default() });
    let (t, n) = (2i64, 1i64);
    let critic_obs = Tensor::randn([t, n, 3], (Kind::Float, Device::Cpu));
    let next_critic_obs = Tensor::randn([t, n, 3], (Kind::Float, Device::Cpu));
    let b = Batch {
        obs: Tensor::zeros([t, n, 2], (Kind::Float, Device::Cpu)),
        critic_obs: critic_obs.shallow_clone(),
        next_critic_obs: next_critic_obs.shallow_clone(),
        actions: Tensor::zeros([t, n, 1], (Kind::Float, Device::Cpu)),
        log_probs: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
        rewards: Tensor::from_slice(&[0.5f32, 0.25]).view([t, n]),
        terminated: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
        truncated: Tensor::from_slice(&[0.0f32, 1.0]).view([t, n]),
    };
    let (adv, _, _) = ppo.compute_returns(&b);
    let v = |x: &Tensor| tch::no_grad(|| ppo.critic.value(&x.view([1, 3])).double_value(&[0]));
    // The last step timed out: r + γ·V(next_critic_obs[1]) − V(critic_obs[1]).
    let want = 0.25 + G * v(&next_critic_obs.get(1)) - v(&critic_obs.get(1));
    assert!((adv.double_value(&[1, 0]) - want).abs() < 1e-5, "{} vs {want}", adv.double_value(&[1, 0]));
}

#[test]
fn the_clipped_surrogate_takes_the_pessimistic_side() {
    let adv = Tensor::from_slice(&[1.0f32, -1.0, 1.0, -1.0]);
    let ratio = Tensor::from_slice(&[1.5f32, 1.5, 0.5, 0.5]);
    // max(−A·r, −A·clip(r, 0.8, 1.2)): −1.2, 1.5, −0.5, 0.8 → mean 0.15
    close(&clipped_surrogate(&adv, &ratio, 0.2), &[0.15]);
    // Inside the clip range it is the plain surrogate −mean(A·r).
    close(&clipped_surrogate(&adv, &Tensor::from_slice(&[1.1f32, 0.9, 1.0, 1.0]), 0.2), &[-(1.1 - 0.9 + 1.0 - 1.0) / 4.0]);
}

#[test]
fn the_decoupled_surrogate_weights_each_sample_and_is_plain_ppo_at_weight_one() {
    let adv = Tensor::from_slice(&[1.0f32, -1.0, 1.0, -1.0]);
    let ratio = Tensor::from_slice(&[1.5f32, 1.5, 0.5, 0.5]);
    // The per-sample terms of the clipped surrogate above (−1.2, 1.5, −0.5, 0.8), weighted.
    let w = Tensor::from_slice(&[2.0f32, 0.5, 1.0, 1.0]);
    close(&decoupled_surrogate(&adv, &ratio, &w, 0.2), &[(-1.2 * 2.0 + 1.5 * 0.5 - 0.5 + 0.8) / 4.0]);
    close(&decoupled_surrogate(&adv, &ratio, &Tensor::ones([4], (Kind::Float, Device::Cpu)), 0.2), &[0.15]);
}

/// A random batch whose behaviour log-probs are the fresh policy's own minus `stale` (a lagged
/// behaviour policy that made these actions less likely).
fn lagged_batch(ppo: &Ppo, stale: f64) -> Batch {
    let (t, n) = (8i64, 4i64);
    let f = |shape: &[i64]| Tensor::randn(shape, (Kind::Float, Device::Cpu));
    let (obs, actions) = (f(&[t, n, 2]), f(&[t, n, 1]));
    let own = tch::no_grad(|| ppo.actor.evaluate(&obs.view([t * n, 2]), &actions.view([t * n, 1])).0).view([t, n]);
    Batch {
        obs,
        critic_obs: f(&[t, n, 3]),
        next_critic_obs: f(&[t, n, 3]),
        actions,
        log_probs: own - stale,
        rewards: f(&[t, n]),
        terminated: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
        truncated: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
    }
}

#[test]
fn the_decoupled_update_measures_its_own_step_where_plain_ppo_counts_the_lag() {
    // (Without lag the two are the same objective: w = 1, the surrogate test above. The tests
    // of this file run in parallel on tch's one global generator, so two updates here cannot
    // be made to draw the same minibatches; what follows holds for any draw.)
    let cfg = |decoupled| PpoConfig { epochs: 3, minibatches: 4, schedule: Schedule::Adaptive, decoupled, ..PpoConfig::default() };
    let run = |decoupled| {
        let mut ppo = small_ppo(cfg(decoupled));
        let b = lagged_batch(&ppo, 0.7);
        ppo.update(&b, || {})
    };
    // Behaviour 0.7 nats behind: the plain objective sees every ratio at e^0.7 ≈ 2 before it
    // moves — all clipped, a KL far above the target, the rate cut; the decoupled one clips
    // and measures only its own step.
    let (plain, dec) = (run(false), run(true));
    println!(
        "lagged 0.7: plain kl {} clipfrac {}, decoupled kl {} clipfrac {}",
        plain.approx_kl, plain.clipfrac, dec.approx_kl, dec.clipfrac
    );
    assert!(plain.clipfrac > 0.99 && plain.approx_kl > 2.0 * PpoConfig::default().desired_kl, "{plain:?}");
    assert!(dec.clipfrac < 0.5 && dec.approx_kl < plain.approx_kl / 10.0, "{dec:?}");
    // Both report the lag: e^0.7 − 1 − 0.7 for every sample.
    let lag_kl = 0.7f64.exp() - 1.7;
    for s in [&plain, &dec] {
        assert!((s.behaviour_kl - lag_kl).abs() < 1e-4, "behaviour KL {} against {lag_kl}", s.behaviour_kl);
    }
    assert!(dec.learning_rate >= PpoConfig::default().learning_rate, "the rate is not cut for the lag: {}", dec.learning_rate);
    assert!(plain.learning_rate < PpoConfig::default().learning_rate, "plain PPO cuts it: {}", plain.learning_rate);
}

#[test]
fn the_clipped_value_loss_takes_the_larger_error() {
    let v = Tensor::from_slice(&[1.0f32, 0.0]);
    let old = Tensor::from_slice(&[0.5f32, 0.5]);
    let ret = Tensor::from_slice(&[2.0f32, 0.0]);
    // i0: (1 − 2)² = 1 against (0.7 − 2)² = 1.69; i1: 0 against (0.3 − 0)² = 0.09.
    close(&value_loss(&v, &old, &ret, 0.2, true), &[0.5 * (1.69 + 0.09) / 2.0]);
    close(&value_loss(&v, &old, &ret, 0.2, false), &[0.5 * (1.0 + 0.0) / 2.0]);
}

#[test]
fn kl_and_clip_fraction_of_known_ratios() {
    let log_ratio = Tensor::from_slice(&[0.0f32, 0.5f32.ln(), 1.1f32.ln(), 2f32.ln()]);
    let (kl, cf) = kl_and_clipfrac(&log_ratio, 0.2);
    let want = [1.0f64, 0.5, 1.1, 2.0].iter().map(|r| (r - 1.0) - r.ln()).sum::<f64>() / 4.0;
    assert!((kl - want).abs() < 1e-6, "{kl} vs {want}");
    assert_eq!(cf, 0.5, "0.5 and 2.0 are outside [0.8, 1.2]");
}

#[test]
fn the_adaptive_learning_rate_moves_by_one_and_a_half_with_the_kl() {
    let lr = 1e-3;
    assert!((adapt_learning_rate(lr, 0.03, 0.01) - lr / 1.5).abs() < 1e-15, "KL above twice the target: ÷1.5");
    assert!((adapt_learning_rate(lr, 0.004, 0.01) - lr * 1.5).abs() < 1e-15, "KL below half the target: ×1.5");
    assert_eq!(adapt_learning_rate(lr, 0.01, 0.01), lr, "near the target: unchanged");
    assert_eq!(adapt_learning_rate(lr, 0.0, 0.01), lr, "no KL measured: unchanged");
    assert_eq!(adapt_learning_rate(LR_MIN, 1.0, 0.01), LR_MIN);
    assert_eq!(adapt_learning_rate(LR_MAX, 1e-9, 0.01), LR_MAX);
}

#[test]
fn an_update_beats_between_every_minibatch_and_adapts_the_rate_once() {
    tch::manual_seed(9);
    let mut ppo = small_ppo(PpoConfig { epochs: 3, minibatches: 4, schedule: Schedule::Adaptive, ..PpoConfig::default() });
    let (t, n) = (8i64, 4i64);
    let f = |shape: &[i64]| Tensor::randn(shape, (Kind::Float, Device::Cpu));
    let b = Batch {
        obs: f(&[t, n, 2]),
        critic_obs: f(&[t, n, 3]),
        next_critic_obs: f(&[t, n, 3]),
        actions: f(&[t, n, 1]),
        log_probs: f(&[t, n]) - 1.0,
        rewards: f(&[t, n]),
        terminated: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
        truncated: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
    };
    let mut beats = 0;
    let s = ppo.update(&b, || beats += 1);
    assert_eq!(beats, 12, "epochs × minibatches");
    assert!(s.approx_kl.is_finite() && s.policy_loss.is_finite() && s.value_loss.is_finite());
    // Random behaviour log-probs are far from the policy's: the update's KL is above twice the
    // target, so the rate is divided by 1.5 — once, for the whole update.
    assert!(s.approx_kl > 2.0 * PpoConfig::default().desired_kl, "{}", s.approx_kl);
    assert!((s.learning_rate - PpoConfig::default().learning_rate / 1.5).abs() < 1e-15, "{}", s.learning_rate);
}

#[test]
fn target_kl_ends_an_update_at_the_first_minibatch_past_it_and_says_how_much_ran() {
    let (t, n) = (8i64, 4i64);
    let batch = |seed| {
        tch::manual_seed(seed);
        let f = |shape: &[i64]| Tensor::randn(shape, (Kind::Float, Device::Cpu));
        Batch {
            obs: f(&[t, n, 2]),
            critic_obs: f(&[t, n, 3]),
            next_critic_obs: f(&[t, n, 3]),
            actions: f(&[t, n, 1]),
            // The behaviour policy's log-probs: the learner's own, so the first minibatch starts
            // at KL 0 and the update's steps are what move it.
            log_probs: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
            rewards: f(&[t, n]) * 10.0,
            terminated: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
            truncated: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
        }
    };
    let run = |target_kl: f64| {
        tch::manual_seed(4);
        let cfg =
            PpoConfig { epochs: 10, minibatches: 4, schedule: Schedule::Fixed, learning_rate: 1e-2, target_kl, ..PpoConfig::default() };
        let mut ppo = small_ppo(cfg);
        let mut b = batch(11);
        b.log_probs = ppo.actor.evaluate(&b.obs.view([t * n, 2]), &b.actions.view([t * n, 1])).0.detach().view([t, n]);
        let mut beats = 0;
        let s = ppo.update(&b, || beats += 1);
        (s, beats)
    };
    let (full, beats) = run(0.0);
    assert_eq!((full.update_fraction, beats), (1.0, 40), "off: every minibatch");
    let target = full.approx_kl / 20.0;
    let (early, beats) = run(target);
    assert!(early.update_fraction < 1.0 && beats < 40, "stopped early: {} of 40", beats);
    assert!((early.update_fraction - f64::from(beats) / 40.0).abs() < 1e-12, "{} vs {beats}", early.update_fraction);
    assert!(early.approx_kl < full.approx_kl, "the early stop held the KL: {} vs {}", early.approx_kl, full.approx_kl);
}

/// Observations (x, y) mirrored to (x, −y); actions (a, b) to (−a, b).
fn toy_mirrors() -> (MirrorMap, MirrorMap) {
    let obs = Mirror { source: vec![0, 1], sign: vec![1.0, -1.0] };
    let act = Mirror { source: vec![0, 1], sign: vec![-1.0, 1.0] };
    (MirrorMap::new(&obs), MirrorMap::new(&act))
}

fn mirror_ppo(coef: f64) -> Ppo {
    let spec = ModelSpec { obs_dim: 2, critic_obs_dim: 3, act_dim: 2, actor_hidden: vec![16], critic_hidden: vec![8], init_log_std: 0.0 };
    let mut ppo = Ppo::new(&spec, &PpoConfig { mirror_coef: coef, schedule: Schedule::Fixed, ..PpoConfig::default() }).expect("ppo");
    ppo.mirror = Some(toy_mirrors());
    ppo
}

#[test]
fn the_mirror_loss_is_the_squared_gap_to_the_mirrored_action_in_the_mirrored_state() {
    tch::manual_seed(3);
    let ppo = mirror_ppo(1.0);
    let (mo, ma) = toy_mirrors();
    let obs = Tensor::from_slice(&[0.5f32, 0.25, -1.0, 2.0]).view([2, 2]);
    let got = tch::no_grad(|| mirror_loss(&ppo.actor, &obs, &ppo.actor.mean_action(&obs), &mo, &ma)).double_value(&[]);
    // By hand: μ at each observation and at its mirror image, the second's action mirrored.
    let mu = |o: [f32; 2]| {
        Vec::<f64>::try_from(tch::no_grad(|| ppo.actor.mean_action(&Tensor::from_slice(&o).view([1, 2]))).to_kind(Kind::Double).view([-1]))
            .expect("mu")
    };
    let want = [[0.5f32, 0.25], [-1.0, 2.0]]
        .iter()
        .map(|&[x, y]| {
            let (a, m) = (mu([x, y]), mu([x, -y]));
            (a[0] + m[0]).powi(2) + (a[1] - m[1]).powi(2)
        })
        .sum::<f64>()
        / 2.0;
    assert!((got - want).abs() < 1e-6, "{got} vs {want}");
    assert!(got > 1e-6, "a fresh network is not symmetric: {got}");
}

#[test]
fn updates_with_the_mirror_loss_make_the_policy_symmetric() {
    tch::manual_seed(4);
    let (t, n) = (8i64, 8i64);
    let f = |shape: &[i64]| Tensor::randn(shape, (Kind::Float, Device::Cpu));
    let batch = || Batch {
        obs: f(&[t, n, 2]),
        critic_obs: f(&[t, n, 3]),
        next_critic_obs: f(&[t, n, 3]),
        actions: f(&[t, n, 2]),
        log_probs: f(&[t, n]) - 2.0,
        rewards: f(&[t, n]),
        terminated: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
        truncated: Tensor::zeros([t, n], (Kind::Float, Device::Cpu)),
    };
    let probe = f(&[256, 2]);
    let (mo, ma) = toy_mirrors();
    let gap = |ppo: &Ppo| tch::no_grad(|| mirror_loss(&ppo.actor, &probe, &ppo.actor.mean_action(&probe), &mo, &ma)).double_value(&[]);
    let run = |coef: f64| {
        tch::manual_seed(4);
        let mut ppo = mirror_ppo(coef);
        let before = gap(&ppo);
        let mut logged = 0.0;
        for _ in 0..40 {
            logged = ppo.update(&batch(), || {}).mirror_loss;
        }
        (before, gap(&ppo), logged)
    };
    let (before, with, logged) = run(10.0);
    let (_, without, unlogged) = run(0.0);
    println!("gap before {before}, after 40 updates with the loss {with}, without {without}");
    // The output layer starts near 0 (gain 0.01), so a fresh policy is almost symmetric; PPO's
    // updates on random advantages break the symmetry unless the loss holds it.
    assert!(without > 10.0 * with, "the loss holds the symmetry: {with} with it, {without} without");
    assert!(logged > 0.0 && unlogged == 0.0, "logged {logged}, off {unlogged}");
}

#[test]
fn the_learner_takes_the_t1_s_mirrors_only_for_an_actor_of_its_size() {
    let t1 = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml");
    let spec = ModelSpec { obs_dim: 86, critic_obs_dim: 3, act_dim: 14, actor_hidden: vec![8], critic_hidden: vec![8], init_log_std: 0.0 };
    let mut ppo = Ppo::new(&spec, &PpoConfig { mirror_coef: 0.5, ..PpoConfig::default() }).expect("ppo");
    ppo.set_dribble_mirrors(&t1).expect("the T1's dribbling actor");
    assert!(ppo.mirror.is_some());
    let mut small = mirror_ppo(0.5);
    let e = small.set_dribble_mirrors(&t1).expect_err("2 observations");
    assert!(e.contains("86") && e.contains("takes 2"), "{e}");
}

#[test]
fn the_normaliser_matches_a_two_pass_mean_and_variance() {
    tch::manual_seed(4);
    let vs = nn::VarStore::new(Device::Cpu);
    let mut norm = Normalizer::new(vs.root() / "n", 3);
    let batches: Vec<Tensor> = [5i64, 17, 1, 40].iter().map(|&k| Tensor::randn([k, 3], (Kind::Float, Device::Cpu)) * 3.0 + 2.0).collect();
    for b in &batches {
        norm.update(b);
    }
    let rows: Vec<Vec<f64>> = batches.iter().flat_map(|b| Vec::<Vec<f64>>::try_from(b.to_kind(Kind::Double)).expect("rows")).collect();
    let n = rows.len() as f64;
    for d in 0..3 {
        let mean = rows.iter().map(|r| r[d]).sum::<f64>() / n;
        let var = rows.iter().map(|r| (r[d] - mean).powi(2)).sum::<f64>() / n;
        assert!((norm.mean.double_value(&[d as i64]) - mean).abs() < 1e-4, "mean[{d}]");
        assert!((norm.var.double_value(&[d as i64]) - var).abs() < 1e-3 * var.max(1.0), "var[{d}]");
    }
    assert_eq!(norm.count.double_value(&[0]), n);
    // Applying it: (x − mean)/σ, clipped to ±5.
    let x = Tensor::from_slice(&[1e6f32, 2.0, 2.0]).view([1, 3]);
    assert_eq!(norm.apply(&x).double_value(&[0, 0]), 5.0);
}

#[test]
fn the_learner_device_follows_what_libtorch_sees_and_cuda_without_a_gpu_is_refused_by_name() {
    use dribble_learner::train::learner_device;
    use dribble_task::config::run::LearnerDevice;
    let gpus = tch::Cuda::device_count();
    assert_eq!(learner_device(LearnerDevice::Cpu).expect("cpu"), tch::Device::Cpu);
    let auto = learner_device(LearnerDevice::Auto).expect("auto is never refused");
    assert_eq!(auto, if gpus > 0 { tch::Device::Cuda(0) } else { tch::Device::Cpu });
    match learner_device(LearnerDevice::Cuda) {
        Ok(d) => assert!(gpus > 0 && d == tch::Device::Cuda(0), "{d:?} with {gpus} GPUs"),
        Err(e) => {
            assert_eq!(gpus, 0, "refused with a GPU: {}", e.0);
            assert!(e.0.contains("learner.device = \"cuda\"") && e.0.contains("\"cpu\""), "{}", e.0);
        }
    }
}

#[test]
fn an_update_on_the_learners_device_moves_the_batch_there_and_publishes_from_the_cpu() {
    // On a machine without a GPU this is the CPU path; with one, the CUDA path.
    let device = dribble_learner::train::learner_device(dribble_task::config::run::LearnerDevice::Auto).expect("auto");
    let spec = ModelSpec { obs_dim: 3, critic_obs_dim: 4, act_dim: 2, actor_hidden: vec![8], critic_hidden: vec![8], init_log_std: 0.0 };
    let cfg = PpoConfig { epochs: 2, minibatches: 2, ..PpoConfig::default() };
    let mut ppo = Ppo::new_on(&spec, &cfg, device).expect("ppo");
    let (t, n) = (8, 4);
    let cpu = (Kind::Float, tch::Device::Cpu);
    let batch = Batch {
        obs: Tensor::randn([t, n, 3], cpu),
        critic_obs: Tensor::randn([t, n, 4], cpu),
        next_critic_obs: Tensor::randn([t, n, 4], cpu),
        actions: Tensor::randn([t, n, 2], cpu),
        log_probs: Tensor::randn([t, n], cpu) - 3.0,
        rewards: Tensor::randn([t, n], cpu),
        terminated: Tensor::zeros([t, n], cpu),
        truncated: Tensor::zeros([t, n], cpu),
    };
    let stats = ppo.update(&batch, || {});
    assert!(stats.policy_loss.is_finite() && stats.value_loss.is_finite(), "{stats:?}");
    assert!(ppo.vs.variables().values().all(|v| v.device() == device));
    let vars = dribble_policy::actor_variables(&ppo.vs, "actor.");
    let mut flat = vec![f32::NAN; dribble_policy::flat_len(&vars)];
    dribble_policy::flatten_into(&vars, &mut flat);
    assert!(flat.iter().all(|v| v.is_finite()));
}

/// A checkpoint whose critic saw fewer privileged inputs (a task that appended terms since)
/// loads with the new inputs at zero weight: the critic's values are the checkpoint's whatever
/// the new inputs hold, the actor is the checkpoint's, and any other mismatch is refused by name.
#[test]
fn a_checkpoint_with_fewer_critic_inputs_loads_with_the_new_ones_at_zero_weight() {
    tch::manual_seed(11);
    let old = ModelSpec { obs_dim: 2, critic_obs_dim: 3, act_dim: 1, actor_hidden: vec![8], critic_hidden: vec![8], init_log_std: 0.0 };
    let mut before = Ppo::new(&old, &PpoConfig::default()).expect("ppo");
    tch::no_grad(|| {
        before.critic.obs_norm.mean.copy_(&Tensor::from_slice(&[0.5f32, -1.0, 2.0]));
        before.critic.obs_norm.var.copy_(&Tensor::from_slice(&[4.0f32, 0.25, 1.0]));
    });
    let dir = tempfile::tempdir().expect("tempdir");
    let weights = dir.path().join("old.safetensors");
    before.vs.save(&weights).expect("save");

    let wide = ModelSpec { critic_obs_dim: 5, ..old.clone() };
    let after = Ppo::new(&wide, &PpoConfig::default()).expect("ppo");
    dribble_learner::train::load_widening_critic(&after.vs, &weights, 3).expect("widened load");
    let x = Tensor::from_slice(&[0.3f32, -0.7, 1.9, 0.1, 2.0, -1.2]).view([2, 3]);
    let extra = Tensor::from_slice(&[5.0f32, -3.0, -8.0, 0.4]).view([2, 2]);
    let want = before.critic.value(&x);
    let got = after.critic.value(&Tensor::cat(&[&x, &extra], 1));
    assert!(want.allclose(&got, 1e-6, 1e-6, false), "values {want:?} → {got:?}");
    let obs = Tensor::from_slice(&[0.2f32, -0.4]).view([1, 2]);
    assert!(before.actor.mean_action(&obs).allclose(&after.actor.mean_action(&obs), 1e-6, 1e-6, false), "the actor is the checkpoint's");
    assert_eq!(Vec::<f32>::try_from(&after.critic.obs_norm.var).expect("var"), [4.0, 0.25, 1.0, 1.0, 1.0]);

    // A wider actor is not a widened critic: refused with the variable's name.
    let other = Ppo::new(&ModelSpec { obs_dim: 4, ..wide }, &PpoConfig::default()).expect("ppo");
    let err = format!("{:#}", dribble_learner::train::load_widening_critic(&other.vs, &weights, 3).expect_err("refused"));
    assert!(err.contains("actor"), "{err}");
}
