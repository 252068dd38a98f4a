//! PPO with an asymmetric actor-critic, in one file with the paper's names: GAE(λ) that
//! bootstraps on time-outs, the clipped surrogate, the clipped value loss, the entropy bonus,
//! grad-norm clipping, minibatches × epochs and the adaptive-KL learning-rate rule.

use dribble_core::config::PpoConfig;
use tch::{nn, nn::OptimizerConfig, Kind, Tensor};

use crate::model::{gaussian_entropy, gaussian_log_prob, Actor, Critic, ModelSpec};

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

/// Losses and diagnostics of one update, averaged over every minibatch of every epoch.
#[derive(Debug, Default, Clone, Copy)]
pub struct UpdateStats {
    /// Clipped surrogate loss.
    pub policy_loss: f64,
    /// Value loss.
    pub value_loss: f64,
    /// Mean policy entropy.
    pub entropy: f64,
    /// Approximate KL(old‖new), the `(r − 1) − log r` estimator.
    pub approx_kl: f64,
    /// Fraction of samples whose ratio was clipped.
    pub clipfrac: f64,
    /// 1 − Var(returns − values) / Var(returns) before the update.
    pub explained_variance: f64,
    /// Learning rate after the update.
    pub learning_rate: f64,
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
}

impl std::fmt::Debug for Ppo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ppo").field("learning_rate", &self.learning_rate).finish_non_exhaustive()
    }
}

/// Bounds of the adaptive learning rate (rsl_rl).
const LR_MIN: f64 = 1e-5;
const LR_MAX: f64 = 1e-2;

impl Ppo {
    /// A fresh model for `spec`.
    pub fn new(spec: &ModelSpec, cfg: &PpoConfig) -> Result<Self, tch::TchError> {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let actor = Actor::new(vs.root() / "actor", spec);
        let critic = Critic::new(vs.root() / "critic", spec);
        let opt = nn::Adam::default().build(&vs, cfg.learning_rate)?;
        Ok(Self { vs, actor, critic, opt, cfg: cfg.clone(), learning_rate: cfg.learning_rate })
    }

    /// Sets the learning rate (resume, schedules).
    pub fn set_learning_rate(&mut self, lr: f64) {
        self.learning_rate = lr;
        self.opt.set_lr(lr);
    }

    /// GAE(λ) advantages and returns `[T, N]`, with values `[T, N]`.
    ///
    /// δ_t = r_t + γ·(1 − term_t)·V(s'_t) − V(s_t), where s'_t is the state the step reached
    /// (so a time-out bootstraps from the true last state); A_t = δ_t + γλ·(1 − done_t)·A_{t+1}
    /// with done = terminated or truncated.
    pub fn compute_returns(&self, b: &Batch) -> (Tensor, Tensor, Tensor) {
        tch::no_grad(|| {
            let (t_len, n) = (b.rewards.size()[0], b.rewards.size()[1]);
            let flat = |x: &Tensor| x.view([t_len * n, -1]);
            let values = self.critic.value(&flat(&b.critic_obs)).view([t_len, n]);
            let next_values = self.critic.value(&flat(&b.next_critic_obs)).view([t_len, n]);
            let (g, lam) = (self.cfg.gamma, self.cfg.gae_lambda);
            let not_term = -&b.terminated + 1.0;
            let done: Tensor = &b.terminated + &b.truncated;
            let not_done = (-done + 1.0).clamp(0.0, 1.0);
            let delta = &b.rewards + &next_values * &not_term * g - &values;
            let adv = Tensor::zeros([t_len, n], (Kind::Float, tch::Device::Cpu));
            let mut last = Tensor::zeros([n], (Kind::Float, tch::Device::Cpu));
            for t in (0..t_len).rev() {
                last = delta.get(t) + not_done.get(t) * &last * (g * lam);
                adv.get(t).copy_(&last);
            }
            let returns = &adv + &values;
            (adv, returns, values)
        })
    }

    /// One PPO update over `b`: `epochs` passes of `minibatches` shuffled minibatches.
    pub fn update(&mut self, b: &Batch) -> UpdateStats {
        let (adv, returns, values) = self.compute_returns(b);
        let (t_len, n) = (b.rewards.size()[0], b.rewards.size()[1]);
        let total = t_len * n;
        let flat = |x: &Tensor| x.view([total, -1]);
        let obs = flat(&b.obs);
        let cobs = flat(&b.critic_obs);
        let act = flat(&b.actions);
        let old_lp = b.log_probs.view([total]);
        let adv = adv.view([total]);
        let returns = returns.view([total]);
        let old_v = values.view([total]);
        let explained_variance = {
            let var_y = returns.var(false).double_value(&[]);
            if var_y > 0.0 { 1.0 - (&returns - &old_v).var(false).double_value(&[]) / var_y } else { f64::NAN }
        };

        let mb = (total / self.cfg.minibatches as i64).max(1);
        let eps = self.cfg.clip_coef;
        let mut s = UpdateStats { explained_variance, ..UpdateStats::default() };
        let mut count = 0.0;
        for _ in 0..self.cfg.epochs {
            let perm = Tensor::randperm(total, (Kind::Int64, tch::Device::Cpu));
            for k in 0..self.cfg.minibatches as i64 {
                let idx = perm.narrow(0, k * mb, mb.min(total - k * mb));
                let mb_adv = adv.index_select(0, &idx);
                let mb_adv = if self.cfg.norm_adv {
                    (&mb_adv - mb_adv.mean(Kind::Float)) / (mb_adv.std(true) + 1e-8)
                } else {
                    mb_adv
                };
                let mean = self.actor.mean(&obs.index_select(0, &idx));
                let lp = gaussian_log_prob(&mean, &self.actor.log_std, &act.index_select(0, &idx));
                let log_ratio = &lp - old_lp.index_select(0, &idx);
                let ratio = log_ratio.exp();
                let pg1 = -&mb_adv * &ratio;
                let pg2 = -&mb_adv * ratio.clamp(1.0 - eps, 1.0 + eps);
                let policy_loss = pg1.max_other(&pg2).mean(Kind::Float);

                let v = self.critic.value(&cobs.index_select(0, &idx));
                let mb_ret = returns.index_select(0, &idx);
                let value_loss = if self.cfg.clip_vloss {
                    let mb_old_v = old_v.index_select(0, &idx);
                    let v_clipped = &mb_old_v + (&v - &mb_old_v).clamp(-eps, eps);
                    (&v - &mb_ret).square().max_other(&(&v_clipped - &mb_ret).square()).mean(Kind::Float) * 0.5
                } else {
                    (&v - &mb_ret).square().mean(Kind::Float) * 0.5
                };
                let entropy = gaussian_entropy(&self.actor.log_std);
                let loss = &policy_loss - &entropy * self.cfg.ent_coef + &value_loss * self.cfg.vf_coef;

                self.opt.zero_grad();
                loss.backward();
                self.opt.clip_grad_norm(self.cfg.max_grad_norm);
                self.opt.step();

                let (kl, clipfrac) = tch::no_grad(|| {
                    let kl = ((&ratio - 1.0) - &log_ratio).mean(Kind::Float).double_value(&[]);
                    let cf = (&ratio - 1.0).abs().gt(eps).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
                    (kl, cf)
                });
                if self.cfg.schedule == "adaptive" {
                    let target = self.cfg.desired_kl;
                    if kl > 2.0 * target {
                        self.set_learning_rate((self.learning_rate / 1.5).max(LR_MIN));
                    } else if kl < target / 2.0 && kl > 0.0 {
                        self.set_learning_rate((self.learning_rate * 1.5).min(LR_MAX));
                    }
                }
                s.policy_loss += policy_loss.double_value(&[]);
                s.value_loss += value_loss.double_value(&[]);
                s.entropy += entropy.double_value(&[]);
                s.approx_kl += kl;
                s.clipfrac += clipfrac;
                count += 1.0;
            }
        }
        for x in [&mut s.policy_loss, &mut s.value_loss, &mut s.entropy, &mut s.approx_kl, &mut s.clipfrac] {
            *x /= count;
        }
        // The normalisers follow the data after the update, so behaviour and learner agree
        // within an iteration; the new statistics ship with the next weights.
        self.actor.obs_norm.update(&obs);
        self.critic.obs_norm.update(&cobs);
        s.learning_rate = self.learning_rate;
        s
    }
}
