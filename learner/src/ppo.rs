//! PPO with an asymmetric actor-critic, in one file with the paper's names: GAE(λ) that
//! bootstraps on time-outs, the clipped surrogate, the clipped value loss, the entropy bonus,
//! grad-norm clipping, minibatches × epochs and the adaptive-KL learning-rate rule. Each piece
//! of arithmetic is a free function, checked by hand in `learner/tests/ppo.rs`.

use dribble_policy::Actor;
use dribble_task::config::ppo::{PpoConfig, Schedule};
use tch::{nn, nn::OptimizerConfig, Kind, Tensor};

use crate::model::{Critic, ModelSpec};

/// One PPO batch, `[T, N]` over time and envs (all workers' envs side by side).
#[derive(Debug)]
pub struct Batch {
    /// `[T, N, obs_dim]`.
    pub obs: Tensor,
    /// `[T, N, critic_obs_dim]`.
    pub critic_obs: Tensor,
    /// `[T, N, critic_obs_dim]`: the state reached by each step, before any reset.
    pub next_critic_obs: Tensor,
    /// `[T, N, act_dim]`.
    pub actions: Tensor,
    /// `[T, N]` behaviour log-probabilities.
    pub log_probs: Tensor,
    /// `[T, N]`.
    pub rewards: Tensor,
    /// `[T, N]` 1 = terminated.
    pub terminated: Tensor,
    /// `[T, N]` 1 = truncated (time-out).
    pub truncated: Tensor,
}

impl Batch {
    /// The batch on `device` (the same tensors when they are there already).
    #[must_use]
    pub fn to_device(&self, device: tch::Device) -> Self {
        let to = |t: &Tensor| t.to_device(device);
        Self {
            obs: to(&self.obs),
            critic_obs: to(&self.critic_obs),
            next_critic_obs: to(&self.next_critic_obs),
            actions: to(&self.actions),
            log_probs: to(&self.log_probs),
            rewards: to(&self.rewards),
            terminated: to(&self.terminated),
            truncated: to(&self.truncated),
        }
    }
}

/// Losses and diagnostics of one update, averaged over every minibatch of every epoch.
#[derive(Debug, Default, Clone, Copy)]
pub struct UpdateStats {
    /// Clipped surrogate loss.
    pub policy_loss: f64,
    /// Value loss.
    pub value_loss: f64,
    /// Mean policy entropy.
    pub entropy: f64,
    /// Approximate KL(behaviour‖new) over the last epoch, the `(r − 1) − log r` estimator: how
    /// far the whole update moved the policy (what the adaptive schedule holds at its target).
    /// With `decoupled`, KL(proximal‖new): the learner's policy before the update against after.
    pub approx_kl: f64,
    /// Fraction of samples whose ratio (to the behaviour policy, or with `decoupled` to the
    /// proximal one) was clipped.
    pub clipfrac: f64,
    /// 1 − Var(returns − values) / Var(returns) before the update.
    pub explained_variance: f64,
    /// Learning rate after the update.
    pub learning_rate: f64,
    /// Mean standard deviation of the action distribution after the update.
    pub action_std: f64,
    /// Approximate KL between the behaviour policy (the log-probs the workers stored) and the
    /// learner's policy before the update: 0 up to rounding when no chunk lags. Over the whole
    /// batch with the decoupled objective; on the first minibatch with the plain one.
    pub behaviour_kl: f64,
    /// The symmetry loss [`mirror_loss`] (unweighted; 0 with `mirror_coef` 0).
    pub mirror_loss: f64,
    /// Minibatch steps taken over those planned (`epochs × minibatches`): below 1 when
    /// `target_kl` stopped the update early.
    pub update_fraction: f64,
}

/// Bounds of the adaptive learning rate (rsl_rl).
pub const LR_MIN: f64 = 1e-5;
/// See [`LR_MIN`].
pub const LR_MAX: f64 = 1e-2;

/// GAE(λ) advantages and returns `[T, N]` from rewards, values `V(s_t)` and `V(s'_t)` (the
/// state each step reached, before any reset):
///
/// δ_t = r_t + γ·(1 − term_t)·V(s'_t) − V(s_t) — a termination cuts the bootstrap, a time-out
/// bootstraps from the true last state; A_t = δ_t + γλ·(1 − done_t)·A_{t+1} with done =
/// terminated or truncated (no advantage flows across an episode boundary); returns = A + V.
pub fn gae(
    rewards: &Tensor,
    values: &Tensor,
    next_values: &Tensor,
    terminated: &Tensor,
    truncated: &Tensor,
    gamma: f64,
    lambda: f64,
) -> (Tensor, Tensor) {
    tch::no_grad(|| {
        let t_len = rewards.size()[0];
        let not_term = -terminated + 1.0;
        let not_done = (-(terminated + truncated) + 1.0).clamp(0.0, 1.0);
        let delta = rewards + next_values * &not_term * gamma - values;
        let adv = Tensor::zeros_like(rewards);
        let mut last = Tensor::zeros_like(&rewards.get(0));
        for t in (0..t_len).rev() {
            last = delta.get(t) + not_done.get(t) * &last * (gamma * lambda);
            adv.get(t).copy_(&last);
        }
        let returns = &adv + values;
        (adv, returns)
    })
}

/// Per sample max(−A·r, −A·clip(r, 1 − ε, 1 + ε)): the pessimistic side of the surrogate.
fn pessimistic_terms(advantages: &Tensor, ratio: &Tensor, eps: f64) -> Tensor {
    let unclipped = -advantages * ratio;
    let clipped = -advantages * ratio.clamp(1.0 - eps, 1.0 + eps);
    unclipped.max_other(&clipped)
}

/// The clipped surrogate loss: mean of max(−A·r, −A·clip(r, 1 − ε, 1 + ε)).
pub fn clipped_surrogate(advantages: &Tensor, ratio: &Tensor, eps: f64) -> Tensor {
    pessimistic_terms(advantages, ratio, eps).mean(Kind::Float)
}

/// The decoupled clipped surrogate (Hilton et al. 2021): mean of
/// w·max(−A·r, −A·clip(r, 1 − ε, 1 + ε)) with r = π/π_prox and w = π_prox/π_behaviour (no
/// gradient through w). With π_prox = π_behaviour (w = 1) it is [`clipped_surrogate`].
pub fn decoupled_surrogate(advantages: &Tensor, ratio_prox: &Tensor, weight: &Tensor, eps: f64) -> Tensor {
    (pessimistic_terms(advantages, ratio_prox, eps) * weight).mean(Kind::Float)
}

/// The value loss: ½·mean((V − R)²), or with `clip` ½·mean(max((V − R)², (V_clip − R)²)) where
/// V_clip = V_old + clip(V − V_old, −ε, ε).
pub fn value_loss(values: &Tensor, old_values: &Tensor, returns: &Tensor, eps: f64, clip: bool) -> Tensor {
    let unclipped = (values - returns).square();
    if clip {
        let v_clipped = old_values + (values - old_values).clamp(-eps, eps);
        unclipped.max_other(&(v_clipped - returns).square()).mean(Kind::Float) * 0.5
    } else {
        unclipped.mean(Kind::Float) * 0.5
    }
}

/// The symmetry loss's maps (the policy crate's, which also plays a policy symmetrized).
pub use dribble_policy::MirrorMap;

/// The left–right symmetry loss: mean over samples of ‖μ(o) − M_a·μ(M_o·o)‖² (squares summed
/// over the actions): 0 when the policy's mirrored action in the mirrored state is its action.
/// `mean` is μ(o), from the surrogate's forward pass.
pub fn mirror_loss(actor: &Actor, obs: &Tensor, mean: &Tensor, obs_mirror: &MirrorMap, act_mirror: &MirrorMap) -> Tensor {
    let mirrored = act_mirror.apply(&actor.mean_action(&obs_mirror.apply(obs)));
    (mean - mirrored).square().sum_dim_intlist(-1, false, Kind::Float).mean(Kind::Float)
}

/// rsl_rl's adaptive rule: ÷1.5 when `kl` > 2·`desired`, ×1.5 when 0 < `kl` < `desired`/2,
/// within [[`LR_MIN`], [`LR_MAX`]].
#[must_use]
pub fn adapt_learning_rate(lr: f64, kl: f64, desired: f64) -> f64 {
    if kl > 2.0 * desired {
        (lr / 1.5).max(LR_MIN)
    } else if kl > 0.0 && kl < desired / 2.0 {
        (lr * 1.5).min(LR_MAX)
    } else {
        lr
    }
}

/// The approximate KL `mean((r − 1) − log r)` and the clip fraction `mean(|r − 1| > ε)`.
#[must_use]
pub fn kl_and_clipfrac(log_ratio: &Tensor, eps: f64) -> (f64, f64) {
    tch::no_grad(|| {
        let ratio = log_ratio.exp();
        let kl = ((&ratio - 1.0) - log_ratio).mean(Kind::Float).double_value(&[]);
        let cf = (&ratio - 1.0).abs().gt(eps).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
        (kl, cf)
    })
}

/// The learner's model and optimiser.
pub struct Ppo {
    /// All variables (actor under `actor.`, critic under `critic.`).
    pub vs: nn::VarStore,
    /// The policy.
    pub actor: Actor,
    /// The value function on the critic observation.
    pub critic: Critic,
    opt: nn::Optimizer,
    /// Hyperparameters.
    pub cfg: PpoConfig,
    /// Current learning rate.
    pub learning_rate: f64,
    /// The observation and action mirrors of the symmetry loss (with `cfg.mirror_coef` > 0).
    pub mirror: Option<(MirrorMap, MirrorMap)>,
}

impl std::fmt::Debug for Ppo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ppo").field("learning_rate", &self.learning_rate).finish_non_exhaustive()
    }
}

impl Ppo {
    /// A fresh model for `spec`, on the CPU.
    pub fn new(spec: &ModelSpec, cfg: &PpoConfig) -> Result<Self, tch::TchError> {
        Self::new_on(spec, cfg, tch::Device::Cpu)
    }

    /// A fresh model for `spec` on `device`: the networks, the optimiser and every update's
    /// tensors live there (a batch from the CPU is copied over once per update).
    pub fn new_on(spec: &ModelSpec, cfg: &PpoConfig, device: tch::Device) -> Result<Self, tch::TchError> {
        let vs = nn::VarStore::new(device);
        let actor = Actor::new(vs.root() / "actor", &spec.actor());
        let critic = Critic::new(vs.root() / "critic", spec);
        let opt = nn::Adam::default().build(&vs, cfg.learning_rate)?;
        Ok(Self { vs, actor, critic, opt, cfg: cfg.clone(), learning_rate: cfg.learning_rate, mirror: None })
    }

    /// Takes the symmetry loss's mirrors from the dribbling robot config at `robot`
    /// (`dribble_task::mirror::dribble_mirrors`); the error says why it has none.
    pub fn set_dribble_mirrors(&mut self, robot: &std::path::Path) -> Result<(), String> {
        let (obs, act) = dribble_task::mirror::dribble_mirrors(robot)?;
        let obs_dim = self.actor.obs_norm.mean.size()[0];
        if obs.len() as i64 != obs_dim {
            return Err(format!("{}: its mirror maps {} observations, the actor takes {obs_dim}", robot.display(), obs.len()));
        }
        let device = self.vs.device();
        self.mirror = Some((MirrorMap::new(&obs).to(device), MirrorMap::new(&act).to(device)));
        Ok(())
    }

    /// Sets the learning rate (resume, schedules).
    pub fn set_learning_rate(&mut self, lr: f64) {
        self.learning_rate = lr;
        self.opt.set_lr(lr);
    }

    /// Applies the linear schedule for `iteration` of `max_iterations` (no-op for the others).
    pub fn schedule_learning_rate(&mut self, iteration: u64, max_iterations: u64) {
        if self.cfg.schedule == Schedule::Linear && max_iterations > 0 {
            self.set_learning_rate(self.cfg.learning_rate * (1.0 - iteration as f64 / max_iterations as f64).max(0.0));
        }
    }

    /// GAE(λ) advantages, returns and values `[T, N]` of `b` under the current critic.
    pub fn compute_returns(&self, b: &Batch) -> (Tensor, Tensor, Tensor) {
        let (t_len, n) = (b.rewards.size()[0], b.rewards.size()[1]);
        let flat = |x: &Tensor| x.view([t_len * n, -1]);
        let (values, next_values) = tch::no_grad(|| {
            (self.critic.value(&flat(&b.critic_obs)).view([t_len, n]), self.critic.value(&flat(&b.next_critic_obs)).view([t_len, n]))
        });
        let (adv, returns) = gae(&b.rewards, &values, &next_values, &b.terminated, &b.truncated, self.cfg.gamma, self.cfg.gae_lambda);
        (adv, returns, values)
    }

    /// One PPO update over `b`: `epochs` passes of `minibatches` shuffled minibatches. Calls
    /// `between_minibatches` after each one (the learner's heartbeat: an update of any length
    /// is seen to make progress).
    pub fn update(&mut self, b: &Batch, mut between_minibatches: impl FnMut()) -> UpdateStats {
        let device = self.vs.device();
        let b = &b.to_device(device);
        let (adv, returns, values) = self.compute_returns(b);
        let (t_len, n) = (b.rewards.size()[0], b.rewards.size()[1]);
        let total = t_len * n;
        let flat = |x: &Tensor| x.view([total, -1]);
        let (obs, cobs, act) = (flat(&b.obs), flat(&b.critic_obs), flat(&b.actions));
        let (old_lp, adv, returns, old_v) = (b.log_probs.view([total]), adv.view([total]), returns.view([total]), values.view([total]));
        let explained_variance = {
            let var_y = returns.var(false).double_value(&[]);
            if var_y > 0.0 {
                1.0 - (&returns - &old_v).var(false).double_value(&[]) / var_y
            } else {
                f64::NAN
            }
        };

        // Decoupled: the learner's policy before the update (the proximal policy) over the whole
        // batch, an extra actor pass; the ratio and the KL against it, each sample weighted by
        // π_prox/π_behaviour. Plain: both against the behaviour policy, and no extra pass — the
        // behaviour KL is then taken on the first minibatch before its step (a random quarter
        // of the batch with 4 minibatches), where the policy is still the one before the update.
        let prox_lp = self.cfg.decoupled.then(|| tch::no_grad(|| self.actor.evaluate(&obs, &act).0));
        let behaviour_kl = prox_lp.as_ref().map_or(f64::NAN, |p| kl_and_clipfrac(&(p - &old_lp), self.cfg.clip_coef).0);
        let (anchor_lp, weight) = match &prox_lp {
            Some(p) => (p, Some((p - &old_lp).exp())),
            None => (&old_lp, None),
        };
        let mb = (total / self.cfg.minibatches as i64).max(1);
        let eps = self.cfg.clip_coef;
        let mut s = UpdateStats { explained_variance, behaviour_kl, ..UpdateStats::default() };
        let mut count = 0.0;
        let mut last_epoch_kl = 0.0;
        let mut stopped = false;
        for epoch in 0..self.cfg.epochs {
            if stopped {
                break;
            }
            last_epoch_kl = 0.0;
            let mut epoch_steps = 0.0;
            let perm = Tensor::randperm(total, (Kind::Int64, device));
            for k in 0..self.cfg.minibatches as i64 {
                let idx = perm.narrow(0, k * mb, mb.min(total - k * mb));
                let mb_adv = adv.index_select(0, &idx);
                let mb_adv = if self.cfg.norm_adv { (&mb_adv - mb_adv.mean(Kind::Float)) / (mb_adv.std(true) + 1e-8) } else { mb_adv };
                let mb_obs = obs.index_select(0, &idx);
                let (lp, entropy, mean) = self.actor.evaluate_with_mean(&mb_obs, &act.index_select(0, &idx));
                let log_ratio = &lp - anchor_lp.index_select(0, &idx);
                let policy_loss = match &weight {
                    Some(w) => decoupled_surrogate(&mb_adv, &log_ratio.exp(), &w.index_select(0, &idx), eps),
                    None => clipped_surrogate(&mb_adv, &log_ratio.exp(), eps),
                };
                let v = self.critic.value(&cobs.index_select(0, &idx));
                let v_loss = value_loss(&v, &old_v.index_select(0, &idx), &returns.index_select(0, &idx), eps, self.cfg.clip_vloss);
                let entropy = entropy.mean(Kind::Float);
                // The KL this minibatch has already moved (before its own step): past 1.5 ×
                // target_kl the update ends here.
                let (kl, clipfrac) = kl_and_clipfrac(&log_ratio, eps);
                if prox_lp.is_none() && epoch == 0 && k == 0 {
                    s.behaviour_kl = kl;
                }
                if self.cfg.target_kl > 0.0 && kl > 1.5 * self.cfg.target_kl {
                    stopped = true;
                    if epoch_steps > 0.0 {
                        last_epoch_kl = last_epoch_kl * self.cfg.minibatches as f64 / epoch_steps;
                    } else {
                        last_epoch_kl = kl;
                    }
                    break;
                }
                let mut loss = &policy_loss - &entropy * self.cfg.ent_coef + &v_loss * self.cfg.vf_coef;
                if let (Some((mo, ma)), true) = (&self.mirror, self.cfg.mirror_coef > 0.0) {
                    let m = mirror_loss(&self.actor, &mb_obs, &mean, mo, ma);
                    loss += &m * self.cfg.mirror_coef;
                    s.mirror_loss += m.double_value(&[]);
                }

                self.opt.zero_grad();
                loss.backward();
                self.opt.clip_grad_norm(self.cfg.max_grad_norm);
                self.opt.step();

                s.policy_loss += policy_loss.double_value(&[]);
                s.value_loss += v_loss.double_value(&[]);
                s.entropy += entropy.double_value(&[]);
                last_epoch_kl += kl / self.cfg.minibatches as f64;
                s.clipfrac += clipfrac;
                count += 1.0;
                epoch_steps += 1.0;
                between_minibatches();
            }
        }
        s.update_fraction = count / (self.cfg.epochs * self.cfg.minibatches) as f64;
        for x in [&mut s.policy_loss, &mut s.value_loss, &mut s.entropy, &mut s.clipfrac, &mut s.mirror_loss] {
            *x /= count.max(1.0);
        }
        s.approx_kl = last_epoch_kl;
        // Once per update, on the KL the whole update reached. (Adapting after every minibatch,
        // as rsl_rl does, multiplies the rate by 1.5 on each of the first minibatches — whose
        // KL to the behaviour policy is still near 0 — and overshoots the target every update:
        // on t1-stand the update's KL stayed at 2–3× the target with the rate pinned at 1e-5.)
        if self.cfg.schedule == Schedule::Adaptive {
            self.set_learning_rate(adapt_learning_rate(self.learning_rate, s.approx_kl, self.cfg.desired_kl));
        }
        // The normalisers follow the data after the update, so behaviour and learner agree
        // within an iteration; the new statistics ship with the next weights.
        self.actor.obs_norm.update(&obs);
        self.critic.obs_norm.update(&cobs);
        s.learning_rate = self.learning_rate;
        s.action_std = tch::no_grad(|| self.actor.log_std.exp().mean(Kind::Float).double_value(&[]));
        s
    }
}
