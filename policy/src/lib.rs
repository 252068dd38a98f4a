//! The policy, the one definition used by the sim workers (sampling), the learner (PPO's
//! log-probabilities and entropy) and deploy (the mean action): an observation normaliser, an
//! ELU MLP and a state-independent log-std, owning its Gaussian distribution.
//!
//! It depends on neither PPO, checkpoints' metadata nor TensorBoard, so a deployment binary
//! links only what it runs. [`load_actor`] reads the actor out of a checkpoint's weights file
//! (safetensors, variables under `actor.`) and infers the networks' sizes from it.

use std::path::Path;

use anyhow::{bail, Context, Result};
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

/// Sizes of the actor.
#[derive(Debug, Clone, PartialEq)]
pub struct ActorSpec {
    /// Observation width.
    pub obs_dim: i64,
    /// Action width.
    pub act_dim: i64,
    /// Hidden layer widths (paper: 512, 256, 128).
    pub hidden: Vec<i64>,
    /// Initial log standard deviation of the action distribution.
    pub init_log_std: f64,
}

impl ActorSpec {
    /// The actor a training config asks for (sizes from its task's entry in the task table).
    #[must_use]
    pub fn for_config(cfg: &dribble_task::config::TrainConfig) -> Self {
        let t = cfg.task_spec();
        Self { obs_dim: t.obs as i64, act_dim: t.act as i64, hidden: cfg.model.actor_hidden.clone(), init_log_std: cfg.model.init_log_std }
    }
}

/// An ELU MLP with orthogonal initialisation (gain √2 inside, `out_gain` at the output) and
/// zero biases; layers are named `l0`, `l1`, …, `out` under `p`.
pub fn mlp(p: nn::Path<'_>, input: i64, hidden: &[i64], output: i64, out_gain: f64) -> nn::Sequential {
    let layer = |gain| nn::LinearConfig { ws_init: nn::Init::Orthogonal { gain }, bs_init: Some(nn::Init::Const(0.0)), bias: true };
    let mut seq = nn::seq();
    let mut d = input;
    for (i, &h) in hidden.iter().enumerate() {
        seq = seq.add(nn::linear(&p / format!("l{i}"), d, h, layer(2f64.sqrt()))).add_fn(Tensor::elu);
        d = h;
    }
    seq.add(nn::linear(&p / "out", d, output, layer(out_gain)))
}

/// Running mean and variance of observations (merged batch by batch, Chan et al.), applied
/// inside the model so that exported policies carry it.
#[derive(Debug)]
pub struct Normalizer {
    /// Running mean.
    pub mean: Tensor,
    /// Running (population) variance.
    pub var: Tensor,
    /// Number of samples seen (a 1-element tensor so it is saved with the weights).
    pub count: Tensor,
}

impl Normalizer {
    /// A normaliser for `dim` features under `p` (variables `mean`, `var`, `count`).
    pub fn new(p: nn::Path<'_>, dim: i64) -> Self {
        Self { mean: p.zeros_no_train("mean", &[dim]), var: p.ones_no_train("var", &[dim]), count: p.zeros_no_train("count", &[1]) }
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

/// A signed permutation of the last dimension as tensors (`dribble_task::mirror::Mirror`).
#[derive(Debug)]
pub struct MirrorMap {
    index: Tensor,
    sign: Tensor,
}

impl MirrorMap {
    /// The tensors of `m`.
    #[must_use]
    pub fn new(m: &dribble_task::mirror::Mirror) -> Self {
        let index: Vec<i64> = m.source.iter().map(|&j| j as i64).collect();
        Self { index: Tensor::from_slice(&index), sign: Tensor::from_slice(&m.sign) }
    }

    /// The map on `device`.
    #[must_use]
    pub fn to(self, device: Device) -> Self {
        Self { index: self.index.to_device(device), sign: self.sign.to_device(device) }
    }

    /// `x[..., source] · sign`.
    pub fn apply(&self, x: &Tensor) -> Tensor {
        x.index_select(-1, &self.index) * &self.sign
    }
}

/// The actor: normaliser → MLP → action mean, with a learned state-independent log-std.
#[derive(Debug)]
pub struct Actor {
    /// Observation normaliser.
    pub obs_norm: Normalizer,
    net: nn::Sequential,
    /// Log standard deviation, one per action.
    pub log_std: Tensor,
    /// With [`Actor::symmetrize`]: the observation and action mirrors the mean action is
    /// averaged over.
    symmetric: Option<(MirrorMap, MirrorMap)>,
}

impl Actor {
    /// Builds the actor under `p` (variable names `obs_norm.*`, `net.*`, `log_std`).
    pub fn new(p: nn::Path<'_>, spec: &ActorSpec) -> Self {
        let obs_norm = Normalizer::new(&p / "obs_norm", spec.obs_dim);
        let net = mlp(&p / "net", spec.obs_dim, &spec.hidden, spec.act_dim, 0.01);
        let log_std = p.var("log_std", &[spec.act_dim], nn::Init::Const(spec.init_log_std));
        Self { obs_norm, net, log_std, symmetric: None }
    }

    /// The mean action for raw (unnormalised) observations `[n, obs_dim]`: what deploy runs.
    /// Symmetrized ([`Actor::symmetrize`]): ½ (μ(o) + M_a·μ(M_o·o)), exactly left–right
    /// symmetric.
    pub fn mean_action(&self, obs: &Tensor) -> Tensor {
        let mean = self.net.forward(&self.obs_norm.apply(obs));
        match &self.symmetric {
            None => mean,
            Some((mo, ma)) => (mean + ma.apply(&self.net.forward(&self.obs_norm.apply(&mo.apply(obs))))) * 0.5,
        }
    }

    /// Makes the mean action the average of the policy's action and its mirrored action in the
    /// mirrored state (`obs` and `act` map an observation and an action to their mirror
    /// images: `dribble_task::mirror::dribble_mirrors`): a policy trained with the symmetry loss
    /// is nearly symmetric, and this makes it exactly so, so that what it does turning left it
    /// does turning right. For playing a policy (evaluation, deploy), not for training: the
    /// learner's log-probabilities and symmetry loss are of the plain policy.
    ///
    /// # Errors
    ///
    /// When a map's width is not the actor's observation or action width.
    pub fn symmetrize(&mut self, obs: &dribble_task::mirror::Mirror, act: &dribble_task::mirror::Mirror) -> Result<()> {
        let (obs_dim, act_dim) = (self.obs_norm.mean.size()[0], self.log_std.size()[0]);
        if obs.source.len() as i64 != obs_dim || act.source.len() as i64 != act_dim {
            bail!(
                "symmetrize: the mirrors map {} observations and {} actions; the actor has {obs_dim} and {act_dim}",
                obs.source.len(),
                act.source.len()
            );
        }
        self.symmetric = Some((MirrorMap::new(obs), MirrorMap::new(act)));
        Ok(())
    }

    /// [`Actor::symmetrize`] with the dribbling task's mirrors for the robot config at `robot`
    /// (`dribble_task::mirror::dribble_mirrors`): what `dribble-eval` and `deploy --symmetric` play.
    ///
    /// # Errors
    ///
    /// When the robot config has no mirror, or the mirrors do not fit the actor.
    pub fn symmetrize_dribble(&mut self, robot: &Path) -> Result<()> {
        let (obs, act) = dribble_task::mirror::dribble_mirrors(robot).map_err(anyhow::Error::msg)?;
        self.symmetrize(&obs, &act)
    }

    /// A sampled action and its log-probability, `([n, act_dim], [n])`, without gradients.
    pub fn act(&self, obs: &Tensor) -> (Tensor, Tensor) {
        tch::no_grad(|| {
            let mean = self.mean_action(obs);
            let action = &mean + Tensor::randn_like(&mean) * self.log_std.exp();
            let log_prob = gaussian_log_prob(&mean, &self.log_std, &action);
            (action, log_prob)
        })
    }

    /// Log-probabilities `[n]` of `actions` and the entropy `[n]` of the distribution at `obs`,
    /// with gradients (PPO's ratio and entropy bonus).
    pub fn evaluate(&self, obs: &Tensor, actions: &Tensor) -> (Tensor, Tensor) {
        let (log_prob, entropy, _) = self.evaluate_with_mean(obs, actions);
        (log_prob, entropy)
    }

    /// [`Actor::evaluate`] and the mean action it used (the learner's symmetry loss reuses it).
    pub fn evaluate_with_mean(&self, obs: &Tensor, actions: &Tensor) -> (Tensor, Tensor, Tensor) {
        let mean = self.mean_action(obs);
        let log_prob = gaussian_log_prob(&mean, &self.log_std, actions);
        let entropy = gaussian_entropy(&self.log_std).expand([obs.size()[0]], false);
        (log_prob, entropy, mean)
    }
}

/// The actor's variables in the fixed broadcast order (sorted by name, `prefix` stripped).
#[must_use]
pub fn actor_variables(vs: &nn::VarStore, prefix: &str) -> Vec<(String, Tensor)> {
    let mut vars: Vec<(String, Tensor)> =
        vs.variables().into_iter().filter_map(|(k, v)| k.strip_prefix(prefix).map(|k| (k.to_owned(), v))).collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    vars
}

/// Total number of floats in a variable list.
#[must_use]
pub fn flat_len(vars: &[(String, Tensor)]) -> usize {
    vars.iter().map(|(_, v)| v.numel()).sum()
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
pub fn weights_spec(vars: &[(String, Tensor)], cfg: &dribble_task::config::TrainConfig) -> dribble_core::WeightsSpec {
    dribble_core::WeightsSpec { len: flat_len(vars), layout_hash: variables_layout_hash(vars), max_subscribers: cfg.weights_subscribers() }
}

/// Copies the variables, in order, into `dst` (e.g. a loaned shared-memory sample).
pub fn flatten_into(vars: &[(String, Tensor)], dst: &mut [f32]) {
    let mut off = 0;
    for (_, v) in vars {
        let n = v.numel();
        // A learner on a GPU: the copy back to the CPU happens here, once per publish.
        let flat = v.detach().to_device(tch::Device::Cpu).to_kind(Kind::Float).contiguous().view([-1]);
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

/// An actor with the variable store that owns its tensors.
#[derive(Debug)]
pub struct LoadedActor {
    /// The variables (under `actor.`).
    pub vs: nn::VarStore,
    /// The actor.
    pub actor: Actor,
    /// Its sizes, as read from the file.
    pub spec: ActorSpec,
}

/// The file stem of the checkpoint of `iteration` in a run's `checkpoints/`:
/// `ckpt-<iteration, 8 digits>`, with `.safetensors` (weights) and `.msgpack` (metadata). The
/// learner writes them (`learner/src/checkpoint.rs`); these names are the one definition.
#[must_use]
pub fn checkpoint_stem(iteration: u64) -> String {
    format!("ckpt-{iteration:08}")
}

/// The weights file of the checkpoint of `iteration` in a run's `checkpoints/` directory `dir`.
#[must_use]
pub fn checkpoint_weights(dir: &Path, iteration: u64) -> std::path::PathBuf {
    dir.join(format!("{}.safetensors", checkpoint_stem(iteration)))
}

/// Iterations of the complete checkpoints in `dir`: both files present (the metadata is written
/// last, so its presence marks a complete checkpoint).
#[must_use]
pub fn complete_checkpoints(dir: &Path) -> Vec<u64> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    entries
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let n = name.strip_prefix("ckpt-")?.strip_suffix(".msgpack")?;
            let it = n.parse::<u64>().ok()?;
            dir.join(format!("ckpt-{n}.safetensors")).exists().then_some(it)
        })
        .collect()
}

/// The curriculum stage a checkpoint was saved in: its `.msgpack` metadata's `task_stage`
/// (`None` without metadata, or for checkpoints from before stages).
#[must_use]
pub fn checkpoint_stage(weights: &Path) -> Option<u32> {
    #[derive(serde::Deserialize)]
    struct StageOnly {
        #[serde(default)]
        task_stage: Option<u32>,
    }
    let bytes = std::fs::read(weights.with_extension("msgpack")).ok()?;
    rmp_serde::from_slice::<StageOnly>(&bytes).ok()?.task_stage
}

/// The dribbling task settings a checkpoint's policy was trained under: those of the stage its
/// metadata records (`checkpoint_stage`), else of the run's start stage.
#[must_use]
pub fn checkpoint_task(cfg: &dribble_task::config::TrainConfig, weights: &Path) -> dribble_task::dribble::DribbleConfig {
    let stage = checkpoint_stage(weights).unwrap_or(cfg.curriculum.start_stage);
    cfg.curriculum.task(stage, &cfg.env.dribble).clone()
}

/// The weights file a run's policy is played from: `checkpoints/best.safetensors`, else the
/// newest complete checkpoint's.
pub fn find_checkpoint(run_dir: &Path) -> Result<std::path::PathBuf> {
    let dir = run_dir.join("checkpoints");
    let best = dir.join("best.safetensors");
    if best.is_file() {
        return Ok(best);
    }
    let newest = complete_checkpoints(&dir).into_iter().max();
    newest.map(|it| checkpoint_weights(&dir, it)).with_context(|| format!("no complete checkpoint in {}", dir.display()))
}

/// The weights file of a run's checkpoint at `iteration` (a complete one: weights and metadata),
/// or an error that names the iterations the run has — for judging one checkpoint of a run
/// (`dribble-eval --iteration`) without copying it out.
pub fn checkpoint_at(run_dir: &Path, iteration: u64) -> Result<std::path::PathBuf> {
    let dir = run_dir.join("checkpoints");
    let mut have = complete_checkpoints(&dir);
    if have.contains(&iteration) {
        return Ok(checkpoint_weights(&dir, iteration));
    }
    have.sort_unstable();
    let names: Vec<String> = have.iter().map(ToString::to_string).collect();
    let list = match names.len() {
        0 => "none".to_string(),
        1..=8 => names.join(", "),
        n => format!("{}, …, {} ({n} checkpoints)", names[..3].join(", "), names[n - 3..].join(", ")),
    };
    bail!("--iteration {iteration}: {} has no complete checkpoint of that iteration; it has {list}", dir.display())
}

/// Reads the actor out of a checkpoint's weights file (safetensors with the actor under
/// `actor.`, as the learner writes them): the sizes come from the tensors' shapes, the values
/// from the file, the normaliser included.
pub fn load_actor(weights: &Path) -> Result<LoadedActor> {
    let tensors = Tensor::read_safetensors(weights).with_context(|| format!("read {}", weights.display()))?;
    let get = |name: &str| tensors.iter().find(|(k, _)| k == name).map(|(_, t)| t);
    let shape = |name: &str| -> Result<Vec<i64>> {
        get(name).map(Tensor::size).with_context(|| format!("{}: no tensor {name:?}; not a dribble checkpoint", weights.display()))
    };
    let obs_dim = shape("actor.obs_norm.mean")?[0];
    let act_dim = shape("actor.log_std")?[0];
    let mut hidden = Vec::new();
    while let Some(w) = get(&format!("actor.net.l{}.weight", hidden.len())) {
        hidden.push(w.size()[0]);
    }
    let spec = ActorSpec { obs_dim, act_dim, hidden, init_log_std: 0.0 };
    let vs = nn::VarStore::new(Device::Cpu);
    let actor = Actor::new(vs.root() / "actor", &spec);
    tch::no_grad(|| -> Result<()> {
        for (name, mut var) in vs.variables() {
            let src = get(&name).with_context(|| format!("{}: no tensor {name:?}", weights.display()))?;
            if src.size() != var.size() {
                bail!("{}: {name} has shape {:?}, the actor it describes needs {:?}", weights.display(), src.size(), var.size());
            }
            var.copy_(src);
        }
        Ok(())
    })?;
    Ok(LoadedActor { vs, actor, spec })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> ActorSpec {
        ActorSpec { obs_dim: 3, act_dim: 2, hidden: vec![8, 4], init_log_std: -0.5 }
    }

    #[test]
    fn a_symmetrized_actor_acts_mirrored_in_the_mirrored_state() {
        use dribble_task::mirror::Mirror;
        tch::manual_seed(5);
        let vs = nn::VarStore::new(Device::Cpu);
        let mut actor = Actor::new(vs.root() / "actor", &spec());
        // Bigger weights than the init's 0.01 output gain, so that asymmetry shows (the
        // normaliser's statistics stay as they are).
        tch::no_grad(|| {
            for (name, mut v) in vs.variables() {
                if name.contains(".net.") {
                    v.copy_(&(Tensor::randn_like(&v) * 0.5));
                }
            }
        });
        // Observations: x0 ↔ x1 swapped, x2 negated; actions: a0 negated, a1 kept.
        let mo = Mirror { source: vec![1, 0, 2], sign: vec![1.0, 1.0, -1.0] };
        let ma = Mirror { source: vec![0, 1], sign: vec![-1.0, 1.0] };
        let obs = Tensor::randn([6, 3], (Kind::Float, Device::Cpu));
        let mirrored = MirrorMap::new(&mo).apply(&obs);
        let gap = |a: &Actor| {
            let want = MirrorMap::new(&ma).apply(&a.mean_action(&obs));
            f64::try_from((a.mean_action(&mirrored) - want).abs().max()).expect("scalar")
        };
        let plain = actor.mean_action(&obs);
        assert!(gap(&actor) > 1e-2, "the random actor is asymmetric: {}", gap(&actor));
        actor.symmetrize(&mo, &ma).expect("widths fit");
        assert!(gap(&actor) < 1e-6, "symmetrized: {}", gap(&actor));
        // The average of the two: ½ (μ(o) + M_a μ(M_o o)), by hand from the plain actor's values.
        let by_hand = (&plain + MirrorMap::new(&ma).apply(&actor.net.forward(&actor.obs_norm.apply(&mirrored)))) * 0.5;
        assert!(f64::try_from((actor.mean_action(&obs) - by_hand).abs().max()).expect("scalar") < 1e-6);
        let e = actor.symmetrize(&Mirror { source: vec![0, 1], sign: vec![1.0, 1.0] }, &ma).expect_err("2 of 3 observations");
        assert!(e.to_string().contains("2 observations") && e.to_string().contains("the actor has 3"), "{e}");
    }

    #[test]
    fn the_log_prob_of_act_is_the_one_evaluate_gives() {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(Device::Cpu);
        let actor = Actor::new(vs.root() / "actor", &spec());
        let obs = Tensor::randn([5, 3], (Kind::Float, Device::Cpu));
        let (a, lp) = actor.act(&obs);
        let (lp2, ent) = actor.evaluate(&obs, &a);
        assert!(f64::try_from((&lp - &lp2).abs().max()).expect("scalar") < 1e-5);
        // Entropy of a diagonal Gaussian: Σ (log σ + ½ log 2πe), the same for every sample.
        let want = 2.0 * (-0.5 + 0.5 * (1.0 + (2.0 * std::f64::consts::PI).ln()));
        assert!((ent.double_value(&[4]) - want).abs() < 1e-5);
    }

    #[test]
    fn the_log_prob_is_the_normal_density_by_hand() {
        let mean = Tensor::from_slice(&[0.0f32, 1.0]).view([1, 2]);
        let log_std = Tensor::from_slice(&[0.0f32, 2f32.ln()]);
        let a = Tensor::from_slice(&[1.0f32, 1.0]).view([1, 2]);
        // N(1; 0, 1) · N(1; 1, 2): −½ − ½ln2π  +  −ln2 − ½ln2π
        let want = -0.5 - (2.0 * std::f64::consts::PI).ln() - 2f64.ln();
        assert!((gaussian_log_prob(&mean, &log_std, &a).double_value(&[0]) - want).abs() < 1e-5);
    }

    #[test]
    fn weights_flatten_and_unflatten_round_trip_in_name_order() {
        tch::manual_seed(1);
        let (a, b) = (nn::VarStore::new(Device::Cpu), nn::VarStore::new(Device::Cpu));
        let _ = Actor::new(a.root() / "actor", &spec());
        let _ = Actor::new(b.root() / "actor", &spec());
        let (va, vb) = (actor_variables(&a, "actor."), actor_variables(&b, "actor."));
        let names: Vec<&str> = va.iter().map(|(k, _)| k.as_str()).collect();
        let mut sorted = names.clone();
        sorted.sort_unstable();
        assert_eq!(names, sorted);
        assert_eq!(flat_len(&va), 3 + 3 + 1 + (3 * 8 + 8) + (8 * 4 + 4) + (4 * 2 + 2) + 2);
        let mut flat = vec![0f32; flat_len(&va)];
        flatten_into(&va, &mut flat);
        unflatten_from(&vb, &flat);
        for ((k, x), (_, y)) in va.iter().zip(&vb) {
            assert!(x.equal(y), "{k} differs after the round trip");
        }
        assert_eq!(variables_layout_hash(&va), variables_layout_hash(&vb));
    }

    #[test]
    fn checkpoint_at_finds_a_complete_checkpoint_and_names_the_others() {
        let run = tempfile::tempdir().expect("tempdir");
        let dir = run.path().join("checkpoints");
        std::fs::create_dir(&dir).expect("mkdir");
        for it in [25u64, 50, 75] {
            std::fs::write(checkpoint_weights(&dir, it), b"w").expect("write");
            if it != 75 {
                std::fs::write(dir.join(format!("{}.msgpack", checkpoint_stem(it))), b"m").expect("write");
            }
        }
        assert_eq!(checkpoint_at(run.path(), 50).expect("50 is there"), dir.join("ckpt-00000050.safetensors"));
        // 75 has no metadata yet (the learner writes it last): not complete.
        let e = format!("{:#}", checkpoint_at(run.path(), 75).expect_err("incomplete"));
        assert!(e.contains("--iteration 75") && e.ends_with("it has 25, 50"), "{e}");
        let empty = tempfile::tempdir().expect("tempdir");
        let e = format!("{:#}", checkpoint_at(empty.path(), 1).expect_err("no checkpoints"));
        assert!(e.ends_with("it has none"), "{e}");
    }

    #[test]
    fn an_actor_loads_from_a_weights_file_with_its_sizes() {
        tch::manual_seed(2);
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("w.safetensors");
        let vs = nn::VarStore::new(Device::Cpu);
        let actor = Actor::new(vs.root() / "actor", &spec());
        let _critic = mlp(vs.root() / "critic" / "net", 3, &[5], 1, 1.0);
        let _ = actor.obs_norm.mean.shallow_clone().fill_(0.25);
        vs.save(&path).expect("save");
        let loaded = load_actor(&path).expect("load");
        assert_eq!((loaded.spec.obs_dim, loaded.spec.act_dim, loaded.spec.hidden.clone()), (3, 2, vec![8, 4]));
        let obs = Tensor::randn([4, 3], (Kind::Float, Device::Cpu));
        let (x, y) = tch::no_grad(|| (actor.mean_action(&obs), loaded.actor.mean_action(&obs)));
        assert!(x.equal(&y), "the loaded actor computes the same mean action");
        std::fs::write(&path, b"not safetensors").expect("write");
        let e = load_actor(&path).expect_err("garbage");
        assert!(format!("{e:#}").contains("w.safetensors"), "{e:#}");
    }
}
