//! The networks: the actor (Gaussian policy with a state-independent log-std and an observation
//! normaliser inside it) and the critic (on the privileged critic observation). The actor is the
//! one policy definition used by the learner, the sim workers and deploy.

use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// Shapes of the networks.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelSpec {
    /// Actor observation size.
    pub obs_dim: i64,
    /// Critic observation size.
    pub critic_obs_dim: i64,
    /// Action size.
    pub act_dim: i64,
    /// Actor hidden layer widths (paper: 512, 256, 128).
    pub actor_hidden: Vec<i64>,
    /// Critic hidden layer widths (paper: 768, 256, 128).
    pub critic_hidden: Vec<i64>,
    /// Initial log standard deviation of the action distribution.
    pub init_log_std: f64,
}

impl ModelSpec {
    /// The networks a training config asks for (sizes from the configured task).
    #[must_use]
    pub fn for_config(cfg: &dribble_core::config::TrainConfig) -> Self {
        let l = cfg.rollout_layout();
        Self {
            obs_dim: l.obs_dim as i64,
            critic_obs_dim: l.critic_obs_dim as i64,
            act_dim: l.act_dim as i64,
            actor_hidden: cfg.model.actor_hidden.clone(),
            critic_hidden: cfg.model.critic_hidden.clone(),
            init_log_std: cfg.model.init_log_std,
        }
    }
}

fn mlp(p: nn::Path<'_>, input: i64, hidden: &[i64], output: i64, out_gain: f64) -> nn::Sequential {
    let mut seq = nn::seq();
    let mut d = input;
    for (i, &h) in hidden.iter().enumerate() {
        let cfg = nn::LinearConfig {
            ws_init: nn::Init::Orthogonal { gain: 2f64.sqrt() },
            bs_init: Some(nn::Init::Const(0.0)),
            bias: true,
        };
        seq = seq.add(nn::linear(&p / format!("l{i}"), d, h, cfg)).add_fn(Tensor::elu);
        d = h;
    }
    let cfg = nn::LinearConfig {
        ws_init: nn::Init::Orthogonal { gain: out_gain },
        bs_init: Some(nn::Init::Const(0.0)),
        bias: true,
    };
    seq.add(nn::linear(&p / "out", d, output, cfg))
}

/// Running mean and variance of observations (Welford over batches), applied inside the model.
#[derive(Debug)]
pub struct Normalizer {
    /// Running mean.
    pub mean: Tensor,
    /// Running variance.
    pub var: Tensor,
    /// Number of samples seen (a 1-element tensor so it is saved with the weights).
    pub count: Tensor,
}

impl Normalizer {
    fn new(p: nn::Path<'_>, dim: i64) -> Self {
        Self {
            mean: p.zeros_no_train("mean", &[dim]),
            var: p.ones_no_train("var", &[dim]),
            count: p.zeros_no_train("count", &[1]),
        }
    }

    /// Normalises `x` and clips to ±5 standard deviations.
    pub fn apply(&self, x: &Tensor) -> Tensor {
        ((x - &self.mean) / (&self.var + 1e-8).sqrt()).clamp(-5.0, 5.0)
    }

    /// Folds a batch `[n, dim]` into the running statistics.
    pub fn update(&mut self, batch: &Tensor) {
        tch::no_grad(|| {
            let n = batch.size()[0] as f64;
            if n < 1.0 {
                return;
            }
            let b_mean = batch.mean_dim(0, false, Kind::Float);
            let b_var = batch.var_dim(0, false, false);
            let count = self.count.double_value(&[0]);
            let total = count + n;
            let delta = &b_mean - &self.mean;
            let new_mean = &self.mean + &delta * (n / total);
            let m2 = &self.var * count + b_var * n + delta.square() * (count * n / total);
            self.mean.copy_(&new_mean);
            self.var.copy_(&(m2 / total));
            let _ = self.count.fill_(total);
        });
    }
}

/// The actor: normaliser → MLP → action mean; plus the learned log-std.
#[derive(Debug)]
pub struct Actor {
    /// Observation normaliser (part of the policy, so exported policies carry it).
    pub obs_norm: Normalizer,
    net: nn::Sequential,
    /// State-independent log standard deviation, one per action.
    pub log_std: Tensor,
}

impl Actor {
    /// Builds the actor under `p` (variable names `obs_norm/*`, `net/*`, `log_std`).
    pub fn new(p: nn::Path<'_>, spec: &ModelSpec) -> Self {
        let obs_norm = Normalizer::new(&p / "obs_norm", spec.obs_dim);
        let net = mlp(&p / "net", spec.obs_dim, &spec.actor_hidden, spec.act_dim, 0.01);
        let log_std = p.var("log_std", &[spec.act_dim], nn::Init::Const(spec.init_log_std));
        Self { obs_norm, net, log_std }
    }

    /// Mean action for raw (unnormalised) observations `[n, obs_dim]`.
    pub fn mean(&self, obs: &Tensor) -> Tensor {
        self.net.forward(&self.obs_norm.apply(obs))
    }
}

/// The critic: normaliser → MLP → value, on the critic observation.
#[derive(Debug)]
pub struct Critic {
    /// Critic observation normaliser.
    pub obs_norm: Normalizer,
    net: nn::Sequential,
}

impl Critic {
    /// Builds the critic under `p`.
    pub fn new(p: nn::Path<'_>, spec: &ModelSpec) -> Self {
        let obs_norm = Normalizer::new(&p / "obs_norm", spec.critic_obs_dim);
        let net = mlp(&p / "net", spec.critic_obs_dim, &spec.critic_hidden, 1, 1.0);
        Self { obs_norm, net }
    }

    /// Values `[n]` for raw critic observations `[n, critic_obs_dim]`.
    pub fn value(&self, critic_obs: &Tensor) -> Tensor {
        self.net.forward(&self.obs_norm.apply(critic_obs)).squeeze_dim(-1)
    }
}

/// Log-density of `actions` under N(mean, exp(log_std)), summed over action dims: `[n]`.
pub fn gaussian_log_prob(mean: &Tensor, log_std: &Tensor, actions: &Tensor) -> Tensor {
    let var = (log_std * 2.0).exp();
    let lp = -((actions - mean).square() / (&var * 2.0)) - log_std - 0.5 * (2.0 * std::f64::consts::PI).ln();
    lp.sum_dim_intlist(-1, false, Kind::Float)
}

/// Entropy of N(·, exp(log_std)) summed over action dims (a scalar).
pub fn gaussian_entropy(log_std: &Tensor) -> Tensor {
    (log_std + 0.5 * (1.0 + (2.0 * std::f64::consts::PI).ln())).sum(Kind::Float)
}

/// The actor's variables in the fixed broadcast order (sorted by name), with their sizes.
#[must_use]
pub fn actor_variables(vs: &nn::VarStore, prefix: &str) -> Vec<(String, Tensor)> {
    let mut vars: Vec<(String, Tensor)> = vs
        .variables()
        .into_iter()
        .filter(|(k, _)| k.starts_with(prefix))
        .map(|(k, v)| (k[prefix.len()..].to_owned(), v))
        .collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    vars
}

/// Layout hash of a flattened variable list (names and sizes in order).
#[must_use]
pub fn variables_layout_hash(vars: &[(String, Tensor)]) -> u64 {
    let fields: Vec<(&str, usize)> = vars.iter().map(|(k, v)| (k.as_str(), v.numel())).collect();
    dribble_core::wire::layout_hash(&fields)
}

/// The weights service settings for broadcasting `vars` in a run of `cfg` (learner and
/// workers must agree, so both take them from here).
#[must_use]
pub fn weights_spec(vars: &[(String, Tensor)], cfg: &dribble_core::config::TrainConfig) -> dribble_core::WeightsSpec {
    dribble_core::WeightsSpec {
        len: flat_len(vars),
        layout_hash: variables_layout_hash(vars),
        max_subscribers: cfg.weights_subscribers(),
    }
}

/// Total number of floats in a variable list.
#[must_use]
pub fn flat_len(vars: &[(String, Tensor)]) -> usize {
    vars.iter().map(|(_, v)| v.numel()).sum()
}

/// Copies the variables, in order, into `dst` (e.g. a loaned shared-memory sample).
pub fn flatten_into(vars: &[(String, Tensor)], dst: &mut [f32]) {
    let mut off = 0;
    for (_, v) in vars {
        let n = v.numel();
        let flat = v.detach().to_kind(Kind::Float).contiguous().view([-1]);
        flat.copy_data(&mut dst[off..off + n], n);
        off += n;
    }
}

/// Loads the variables, in order, from `src` (e.g. a received shared-memory sample).
pub fn unflatten_from(vars: &[(String, Tensor)], src: &[f32]) {
    let mut off = 0;
    tch::no_grad(|| {
        for (_, v) in vars {
            let n = v.numel();
            let t = Tensor::from_slice(&src[off..off + n]).view(v.size().as_slice());
            let mut v = v.shallow_clone();
            v.copy_(&t);
            off += n;
        }
    });
}
