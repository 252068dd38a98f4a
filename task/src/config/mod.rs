//! The training config: one TOML file (`deny_unknown_fields`), validated once with errors that
//! name the field, the value and what is allowed. The broker writes the resolved config into the
//! run directory; the learner and the workers read that file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use dribble_core::check::{check_range, err, robot_joint_count, ConfigError};

use crate::spec::{TaskKind, TaskSpec};

pub mod ppo;
pub mod remote;
pub mod run;

use ppo::{ModelConfig, PpoConfig};
use remote::RemoteConfig;
use run::{LearnerConfig, RunConfig};

/// Everything a training run needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Run-level settings.
    pub run: RunConfig,
    /// Environment settings.
    pub env: EnvConfig,
    /// PPO hyperparameters.
    pub ppo: PpoConfig,
    /// Network shapes.
    pub model: ModelConfig,
    /// The two-stage curriculum (`dribble` only): start stage, stage-2 task, automatic switch.
    pub curriculum: crate::curriculum::CurriculumConfig,
    /// Sim-worker hosts over Zenoh (`broker join`): off unless `remote.listen` is set.
    pub remote: RemoteConfig,
    /// Where the learner computes (`[learner] device`).
    pub learner: LearnerConfig,
}

/// Environment settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Which task (`task/src/spec.rs`): `pendulum` (gymnasium Pendulum-v1 dynamics) or
    /// `t1-stand` (keep the Booster T1 upright, `sim-worker/src/t1_stand.rs`).
    pub kind: TaskKind,
    /// Robot tasks: the robot config (`robot.toml` beside its MJCF). A relative path is taken
    /// relative to the config file's directory, else to the repository; the broker writes the
    /// absolute path into the run's config. Default `assets/t1/robot.toml`.
    pub robot: PathBuf,
    /// Robot tasks: the physics step, s. Default 0.005: the largest step whose policies behave
    /// like those trained at booster_gym's 0.002 (docs/ARCHITECTURE.md, "The physics step");
    /// 0.002 stays the evaluation reference. With `decimation` it must make the policy period
    /// 0.02 s (the paper's 50 Hz control).
    pub dt: f64,
    /// Robot tasks: physics steps per policy step. Default 4.
    pub decimation: u32,
    /// Environments per worker process. Default 8.
    pub envs_per_worker: usize,
    /// Steps per environment in one rollout chunk (the PPO horizon). Default 128.
    pub horizon: usize,
    /// Robot tasks: draw domain randomization (and pushes) per env from `randomization`.
    /// Default true; false = none at all.
    pub randomize: bool,
    /// Robot tasks: the ranges (`[env.randomization]`); the paper's by default.
    pub randomization: crate::randomization::Randomization,
    /// The dribbling task (`[env.dribble]`: commands, camera, curriculum, terrain, reward
    /// weights); stage 1's by default.
    pub dribble: crate::dribble::DribbleConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            kind: TaskKind::Pendulum,
            robot: PathBuf::from("assets/t1/robot.toml"),
            dt: 0.005,
            decimation: 4,
            envs_per_worker: 8,
            horizon: 128,
            randomize: true,
            randomization: Default::default(),
            dribble: Default::default(),
        }
    }
}

/// The policy period of the robot tasks, s: the paper's 50 Hz control.
pub const POLICY_PERIOD_S: f64 = 0.02;

impl TrainConfig {
    /// The layout of one worker's rollout chunk.
    #[must_use]
    pub fn rollout_layout(&self) -> dribble_core::rollout::RolloutLayout {
        self.task_spec().layout(self.env.horizon, self.env.envs_per_worker)
    }

    /// The task table this run lays out: for a robot task, the table whose sizes follow the
    /// robot config's joints (`TaskKind::spec_for_joints`: the dribble task on the T1's 14 or
    /// a legs-only robot's 12); the task's default table when the robot file cannot be read
    /// (the env then refuses to load it, naming the file; `validate` names a joint count
    /// without a table).
    #[must_use]
    pub fn task_spec(&self) -> TaskSpec {
        let kind = self.env.kind;
        if !kind.spec().uses_robot {
            return kind.spec();
        }
        robot_joint_count(&self.env.robot).and_then(|n| kind.spec_for_joints(n)).unwrap_or(kind.spec())
    }

    /// The rollout service settings of this run. The learner and every worker must open the
    /// service with the same values, so both take them from here.
    #[must_use]
    pub fn rollout_spec(&self) -> dribble_core::transport::RolloutSpec {
        let l = self.rollout_layout();
        let mut spec = dribble_core::transport::RolloutSpec::new(l.len(), l.hash());
        // One spare slot for a restarted worker whose predecessor is not yet cleaned up.
        spec.max_publishers = self.run.workers + 1;
        if self.remote.enabled() {
            // The learner host's gateway republishes each remote worker's chunks under its id.
            spec.max_publishers += self.remote.max_remote_workers;
        }
        spec
    }

    /// Subscribers the weights service allows: every worker plus deploy and tools.
    #[must_use]
    pub fn weights_subscribers(&self) -> usize {
        self.run.workers + 4
    }

    /// Env steps in one PPO batch (all workers).
    #[must_use]
    pub fn batch_steps(&self) -> usize {
        self.run.workers * self.env.envs_per_worker * self.env.horizon
    }
}

impl TrainConfig {
    /// Parses TOML text; unknown keys and wrong types are errors naming the key.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| {
            // Name the offending line and its section, so an unknown variant or a wrong type
            // reads `[env] kind = "walk": unknown variant ...`.
            let at = e.span().map_or(0, |s| s.start).min(text.len());
            let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
            let line = text[line_start..].lines().next().unwrap_or("").trim();
            let section = text[..line_start].lines().rev().map(str::trim).find(|l| l.starts_with('[')).unwrap_or("");
            let field = match (section, line.is_empty() || line.starts_with('[')) {
                (_, true) | ("", _) => line.to_owned(),
                (sec, false) => format!("{sec} {line}"),
            };
            ConfigError {
                field: if field.is_empty() { "config".into() } else { field },
                value: e.message().to_owned(),
                allowed: "the keys and types documented in task/src/config/".into(),
            }
        })
    }

    /// Resolves `env.robot` for tasks that use a robot: an absolute path stays; a relative one is
    /// looked up in `config_dir` (the config file's directory), then in `repo_root`. Refused
    /// with the places tried when the file is in none of them.
    pub fn resolve_robot_path(&mut self, config_dir: Option<&Path>, repo_root: Option<&Path>) -> Result<(), ConfigError> {
        if !self.env.kind.spec().uses_robot {
            return Ok(());
        }
        let given = self.env.robot.clone();
        let candidates: Vec<PathBuf> = if given.is_absolute() {
            vec![given.clone()]
        } else {
            config_dir.into_iter().chain(repo_root).map(|d| d.join(&given)).collect()
        };
        match candidates.iter().find(|c| c.is_file()) {
            Some(found) => {
                self.env.robot = found.canonicalize().unwrap_or_else(|_| found.clone());
                Ok(())
            }
            None => Err(err(
                "env.robot",
                format!("{:?}", given.display().to_string()),
                &format!(
                    "a robot config file; looked for {}",
                    candidates.iter().map(|c| c.display().to_string()).collect::<Vec<_>>().join(" and ")
                ),
            )),
        }
    }

    /// The config as TOML.
    #[must_use]
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    /// Applies a `section.key=value` override (the value in TOML syntax).
    pub fn set(&mut self, assignment: &str) -> Result<(), ConfigError> {
        let Some((key, value)) = assignment.split_once('=') else {
            return Err(err("--set", assignment, "section.key=value"));
        };
        let (key, value) = (key.trim(), value.trim());
        let mut doc: toml::Table = toml::from_str(&self.to_toml()).map_err(|e| err("config", e.message(), "valid TOML"))?;
        let path: Vec<&str> = key.split('.').collect();
        if path.len() < 2 {
            return Err(err("--set", key, "a dotted key such as ppo.learning_rate"));
        }
        let parsed: toml::Value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_owned()));
        let mut sec: &mut toml::Table = match doc.get_mut(path[0]) {
            Some(toml::Value::Table(t)) => t,
            _ => return Err(err("--set", key, "a section among run, env, ppo, model, curriculum, remote, learner")),
        };
        // Nested tables, e.g. env.randomization.kp_scale.
        for part in &path[1..path.len() - 1] {
            match sec.get_mut(*part) {
                Some(toml::Value::Table(t)) => sec = t,
                _ => return Err(err(key, value, "a known key of that section (see task/src/config/)")),
            }
        }
        let field = path[path.len() - 1];
        if !sec.contains_key(field) {
            return Err(err(key, value, "a known key of that section (see task/src/config/)"));
        }
        sec.insert(field.to_owned(), parsed);
        *self = toml::from_str(&toml::to_string(&doc).unwrap_or_default()).map_err(|e| ConfigError {
            field: key.into(),
            value: value.into(),
            allowed: e.message().to_owned(),
        })?;
        Ok(())
    }

    /// The curriculum stage a new run starts in: `curriculum.start_stage` for the dribbling
    /// task, 1 for tasks without stages.
    #[must_use]
    pub fn start_stage(&self) -> u32 {
        if self.env.kind == TaskKind::Dribble {
            self.curriculum.start_stage
        } else {
            1
        }
    }

    /// Every out-of-range value, each naming its field, value and the allowed range.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut out = Vec::new();
        let r = &self.run;
        if r.name.is_empty() || !r.name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') || r.name.len() > 32 {
            out.push(err("run.name", format!("{:?}", r.name), "1 to 32 characters from [A-Za-z0-9_-]"));
        }
        if !(1..=64).contains(&r.workers) {
            out.push(err("run.workers", r.workers, "1 to 64"));
        }
        if r.checkpoint_every == 0 {
            out.push(err("run.checkpoint_every", 0, "at least 1"));
        }
        check_range(&mut out, "run.hang_timeout_s", r.hang_timeout_s, 0.0, 86_400.0, "0 (off) to 86400 s");
        if r.keep_checkpoints == 0 {
            out.push(err("run.keep_checkpoints", 0, "at least 1"));
        }
        if !(1..=256).contains(&r.learner_threads) {
            out.push(err("run.learner_threads", r.learner_threads, "1 to 256"));
        }
        if r.crash_loop_exits < 2 {
            out.push(err("run.crash_loop_exits", r.crash_loop_exits, "at least 2"));
        }
        check_range(&mut out, "run.crash_loop_window_s", r.crash_loop_window_s, 1.0, 86_400.0, "1 to 86400 s");
        if !(0..=19).contains(&r.worker_nice) {
            out.push(err("run.worker_nice", r.worker_nice, "0 to 19"));
        }
        if !(r.init_std == 0.0 || (r.init_std.is_finite() && (0.01..=3.0).contains(&r.init_std))) {
            out.push(err("run.init_std", r.init_std, "0 (keep the checkpoint's) or 0.01 to 3"));
        }
        let e = &self.env;
        if e.kind.spec().uses_robot {
            check_range(&mut out, "env.dt", e.dt, 0.0005, 0.02, "0.0005 to 0.02 s");
            if !(1..=200).contains(&e.decimation) {
                out.push(err("env.decimation", e.decimation, "1 to 200"));
            } else if e.dt.is_finite() && (e.dt * f64::from(e.decimation) - POLICY_PERIOD_S).abs() > 1e-9 {
                let allowed = format!(
                    "env.dt × env.decimation = {POLICY_PERIOD_S} s (the policy at 50 Hz); with env.dt = {} that is env.decimation = {}",
                    e.dt,
                    (POLICY_PERIOD_S / e.dt).round()
                );
                out.push(err("env.decimation", e.decimation, &allowed));
            }
        }
        if !(1..=65536).contains(&e.envs_per_worker) {
            out.push(err("env.envs_per_worker", e.envs_per_worker, "1 to 65536"));
        }
        if !(1..=100_000).contains(&e.horizon) {
            out.push(err("env.horizon", e.horizon, "1 to 100000"));
        }
        out.extend(e.randomization.validate());
        if e.kind == TaskKind::Dribble {
            e.dribble.validate(&mut out);
        }
        if let Some(n) = e.kind.spec().uses_robot.then(|| robot_joint_count(&e.robot)).flatten() {
            if e.kind.spec_for_joints(n).is_none() {
                let allowed = match e.kind {
                    TaskKind::Dribble => crate::spec::DRIBBLE_ROBOTS,
                    _ => "a robot of 14 joints (the T1)",
                };
                out.push(err("env.robot", format!("{} ({n} joints)", e.robot.display()), allowed));
            }
        }
        let p = &self.ppo;
        check_range(&mut out, "ppo.gamma", p.gamma, 0.0, 1.0, "0 to 1");
        check_range(&mut out, "ppo.gae_lambda", p.gae_lambda, 0.0, 1.0, "0 to 1");
        check_range(&mut out, "ppo.clip_coef", p.clip_coef, 1e-6, 10.0, "greater than 0, at most 10");
        check_range(&mut out, "ppo.vf_coef", p.vf_coef, 0.0, 1e6, "0 or more");
        check_range(&mut out, "ppo.ent_coef", p.ent_coef, -1e3, 1e3, "a finite number");
        check_range(&mut out, "ppo.max_grad_norm", p.max_grad_norm, 1e-9, 1e9, "greater than 0");
        check_range(&mut out, "ppo.learning_rate", p.learning_rate, 1e-12, 1.0, "greater than 0, at most 1");
        check_range(&mut out, "ppo.desired_kl", p.desired_kl, 1e-9, 10.0, "greater than 0");
        check_range(&mut out, "ppo.target_kl", p.target_kl, 0.0, 10.0, "0 (off) or greater");
        if !(1..=1000).contains(&p.epochs) {
            out.push(err("ppo.epochs", p.epochs, "1 to 1000"));
        }
        let batch = r.workers * e.envs_per_worker * e.horizon;
        if p.minibatches == 0 || p.minibatches > batch.max(1) {
            out.push(err("ppo.minibatches", p.minibatches, "1 to the batch size (workers × envs_per_worker × horizon)"));
        }
        if p.max_policy_lag > 16 {
            out.push(err("ppo.max_policy_lag", p.max_policy_lag, "0 to 16"));
        }
        check_range(&mut out, "ppo.mirror_coef", p.mirror_coef, 0.0, 1e3, "0 (off) to 1000");
        if p.mirror_coef > 0.0 && e.kind != TaskKind::Dribble {
            out.push(err("ppo.mirror_coef", p.mirror_coef, "0 unless env.kind = \"dribble\" (the only task with a mirror map)"));
        } else if p.mirror_coef > 0.0 && robot_joint_count(&e.robot).is_some() {
            if let Err(why) = crate::mirror::dribble_mirrors(&e.robot) {
                out.push(err("ppo.mirror_coef", p.mirror_coef, &format!("0 for a robot without a left–right mirror ({why})")));
            }
        }
        let m = &self.model;
        for (field, h) in [("model.actor_hidden", &m.actor_hidden), ("model.critic_hidden", &m.critic_hidden)] {
            if h.is_empty() || h.iter().any(|&w| !(1..=8192).contains(&w)) {
                out.push(err(field, format!("{h:?}"), "a non-empty list of widths, each 1 to 8192"));
            }
        }
        check_range(&mut out, "model.init_log_std", m.init_log_std, -20.0, 5.0, "-20 to 5");
        self.curriculum.validate(e.kind == TaskKind::Dribble, &mut out);
        self.remote.validate(r.workers, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::ppo::Schedule;
    use super::run::{auto_learner_threads, auto_workers, available_cores, LearnerDevice};
    use super::*;

    #[test]
    fn the_default_config_is_valid_and_round_trips_through_toml() {
        let c = TrainConfig::default();
        assert!(c.validate().is_empty(), "{:?}", c.validate());
        assert_eq!(TrainConfig::from_toml(&c.to_toml()).expect("parse"), c);
    }

    #[test]
    fn workers_and_learner_threads_may_be_auto_and_resolve_on_this_machine() {
        let c = TrainConfig::from_toml("[run]\nworkers = \"auto\"\nlearner_threads = \"auto\"\n").expect("parse");
        let cores = available_cores();
        assert_eq!(c.run.learner_threads, auto_learner_threads(cores));
        assert_eq!(c.run.workers, auto_workers(cores));
        // The resolved config holds the numbers.
        assert!(c.to_toml().contains(&format!("workers = {}", c.run.workers)));
        assert_eq!((auto_learner_threads(2), auto_workers(2)), (1, 1));
        assert_eq!((auto_learner_threads(16), auto_workers(16)), (4, 12));
        assert_eq!((auto_learner_threads(128), auto_workers(128)), (8, 64));
        let e = TrainConfig::from_toml("[run]\nworkers = \"many\"\n").expect_err("a word other than auto");
        assert!(e.to_string().contains("workers") && e.to_string().contains("auto"), "{e}");
        let mut c = TrainConfig::default();
        c.set("run.workers=auto").expect("--set run.workers=auto");
        assert_eq!(c.run.workers, auto_workers(cores));
    }

    #[test]
    fn the_learner_device_is_auto_by_default_and_takes_cpu_or_cuda() {
        assert_eq!(TrainConfig::default().learner.device, LearnerDevice::Auto);
        let c = TrainConfig::from_toml("[learner]\ndevice = \"cuda\"\n").expect("parse");
        assert_eq!(c.learner.device, LearnerDevice::Cuda);
        let mut c = TrainConfig::default();
        c.set("learner.device=cpu").expect("--set learner.device=cpu");
        assert_eq!(c.learner.device, LearnerDevice::Cpu);
        let e = TrainConfig::from_toml("[learner]\ndevice = \"tpu\"\n").expect_err("tpu");
        assert!(e.to_string().contains("device"), "{e}");
    }

    #[test]
    fn an_unknown_key_is_refused_with_its_name() {
        let e = TrainConfig::from_toml("[ppo]\nlearning_rat = 0.1\n").expect_err("unknown key");
        assert!(e.to_string().contains("learning_rat"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_field_value_and_range() {
        let mut c = TrainConfig::default();
        c.set("run.workers=0").expect("set");
        c.set("ppo.learning_rate=-0.1").expect("set");
        let msgs: Vec<String> = c.validate().iter().map(ToString::to_string).collect();
        assert!(msgs.iter().any(|m| m.contains("run.workers = 0") && m.contains("1 to 64")), "{msgs:?}");
        assert!(msgs.iter().any(|m| m.contains("ppo.learning_rate = -0.1")), "{msgs:?}");
    }

    #[test]
    fn an_unknown_task_or_schedule_names_the_line_and_the_allowed_values() {
        let e = TrainConfig::from_toml("[run]\nseed = 2\n[env]\nkind = \"walk\"\n").expect_err("unknown kind");
        let m = e.to_string();
        assert!(m.contains("[env] kind = \"walk\"") && m.contains("pendulum") && m.contains("t1-stand"), "{m}");
        let e = TrainConfig::from_toml("[ppo]\nschedule = \"cosine\"\n").expect_err("unknown schedule");
        assert!(e.to_string().contains("adaptive"), "{e}");
        let c = TrainConfig::from_toml("[env]\nkind = \"t1-stand\"\n[ppo]\nschedule = \"linear\"\n").expect("parse");
        assert_eq!((c.env.kind, c.ppo.schedule), (TaskKind::T1Stand, Schedule::Linear));
    }

    #[test]
    fn the_robot_path_resolves_against_the_config_dir_then_the_repo() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (cfg_dir, repo) = (dir.path().join("configs"), dir.path().join("repo"));
        std::fs::create_dir_all(cfg_dir.join("r")).expect("mkdir");
        std::fs::create_dir_all(repo.join("assets")).expect("mkdir");
        std::fs::write(repo.join("assets/robot.toml"), "").expect("write");
        std::fs::write(cfg_dir.join("r/robot.toml"), "").expect("write");
        let mut c = TrainConfig::from_toml("[env]\nkind = \"t1-stand\"\nrobot = \"assets/robot.toml\"\n").expect("parse");
        c.resolve_robot_path(Some(&cfg_dir), Some(&repo)).expect("found in the repo");
        assert!(c.env.robot.is_absolute() && c.env.robot.ends_with("repo/assets/robot.toml"), "{}", c.env.robot.display());
        c.env.robot = PathBuf::from("r/robot.toml");
        c.resolve_robot_path(Some(&cfg_dir), Some(&repo)).expect("found beside the config");
        assert!(c.env.robot.ends_with("configs/r/robot.toml"));
        c.env.robot = PathBuf::from("nope.toml");
        let e = c.resolve_robot_path(Some(&cfg_dir), Some(&repo)).expect_err("missing");
        assert!(e.to_string().contains("env.robot") && e.to_string().contains("nope.toml"), "{e}");
    }

    #[test]
    fn the_mirror_loss_needs_the_dribble_task_and_a_robot_with_a_mirror() {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut c = TrainConfig::from_toml("[env]\nkind = \"dribble\"\n[ppo]\nmirror_coef = 0.5\n").expect("parse");
        for robot in ["assets/t1/robot.toml", "assets/g1/robot.toml"] {
            c.env.robot = repo.join(robot);
            assert!(c.validate().is_empty(), "{robot}: {:?}", c.validate());
        }
        let msgs = |c: &TrainConfig| c.validate().iter().map(ToString::to_string).collect::<Vec<_>>();
        c.ppo.mirror_coef = -1.0;
        assert!(msgs(&c).iter().any(|m| m.contains("ppo.mirror_coef = -1") && m.contains("0 (off)")), "{:?}", msgs(&c));
        c.ppo.mirror_coef = 0.5;
        c.env.kind = TaskKind::Pendulum;
        assert!(msgs(&c).iter().any(|m| m.contains("ppo.mirror_coef = 0.5") && m.contains("dribble")), "{:?}", msgs(&c));
        // A left joint without its right partner has no mirror.
        let dir = tempfile::tempdir().expect("tempdir");
        let t1 = std::fs::read_to_string(repo.join("assets/t1/robot.toml")).expect("t1");
        std::fs::write(dir.path().join("robot.toml"), t1.replace("\"Right_Hip_Yaw\"", "\"Right_Hip_Twist\"")).expect("write");
        let mjcf = std::fs::read_to_string(repo.join("assets/t1/t1.xml")).expect("mjcf");
        std::fs::write(dir.path().join("t1.xml"), mjcf.replace("\"Right_Hip_Yaw\"", "\"Right_Hip_Twist\"")).expect("write");
        c.env = EnvConfig { kind: TaskKind::Dribble, robot: dir.path().join("robot.toml"), ..c.env.clone() };
        assert!(msgs(&c).iter().any(|m| m.contains("ppo.mirror_coef") && m.contains("Left_Hip_Yaw")), "{:?}", msgs(&c));
    }

    #[test]
    fn the_dribble_table_follows_the_robot_s_joints_and_other_counts_are_refused() {
        let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let mut c = TrainConfig::from_toml("[env]\nkind = \"dribble\"\n").expect("parse");
        c.env.robot = repo.join("assets/t1/robot.toml");
        assert_eq!(c.task_spec(), crate::spec::DRIBBLE);
        c.env.robot = repo.join("assets/g1/robot.toml");
        let g1 = c.task_spec();
        assert_eq!((g1.obs, g1.critic_obs, g1.act), (80, 123, 12));
        assert_eq!(c.rollout_layout().act_dim, 12);
        assert!(c.validate().is_empty(), "{:?}", c.validate());
        // The stand task has one size: the G1 is refused for it, by name.
        c.env.kind = TaskKind::T1Stand;
        let msgs: Vec<String> = c.validate().iter().map(ToString::to_string).collect();
        assert!(msgs.iter().any(|m| m.contains("env.robot") && m.contains("12 joints") && m.contains("14")), "{msgs:?}");
        // A robot of 13 joints has no dribble table.
        let dir = tempfile::tempdir().expect("tempdir");
        let odd = dir.path().join("robot.toml");
        std::fs::write(&odd, format!("joints = [{}]\n", vec!["\"j\""; 13].join(", "))).expect("write");
        c.env = EnvConfig { kind: TaskKind::Dribble, robot: odd, ..c.env.clone() };
        let msgs: Vec<String> = c.validate().iter().map(ToString::to_string).collect();
        assert!(msgs.iter().any(|m| m.contains("env.robot") && m.contains("13 joints") && m.contains("12 (legs only")), "{msgs:?}");
    }

    #[test]
    fn the_physics_step_is_validated_against_the_50_hz_policy() {
        let mut c = TrainConfig::from_toml("[env]\nkind = \"t1-stand\"\n").expect("parse");
        assert!(c.validate().is_empty(), "dt 5 ms × 4 is 50 Hz: {:?}", c.validate());
        c.set("env.dt=0.002").expect("set");
        let msgs: Vec<String> = c.validate().iter().map(ToString::to_string).collect();
        assert!(msgs.iter().any(|m| m.contains("env.decimation = 4") && m.contains("env.decimation = 10")), "{msgs:?}");
        c.set("env.decimation=10").expect("set");
        assert!(c.validate().is_empty(), "{:?}", c.validate());
        c.set("env.dt=0.05").expect("set");
        assert!(c.validate().iter().any(|e| e.field == "env.dt"), "{:?}", c.validate());
        // The pendulum has its own fixed step: the keys do not apply.
        let mut p = TrainConfig::default();
        p.set("env.decimation=3").expect("set");
        assert!(p.validate().is_empty());
    }

    #[test]
    fn overrides_of_unknown_keys_are_refused() {
        let mut c = TrainConfig::default();
        assert!(c.set("ppo.nonsense=1").is_err());
        assert!(c.set("nosection.x=1").is_err());
        c.set("env.horizon=64").expect("known key");
        assert_eq!(c.env.horizon, 64);
    }

    #[test]
    fn randomization_ranges_are_config_keys_with_named_errors() {
        let mut c = TrainConfig::from_toml("[env]\nkind = \"t1-stand\"\n[env.randomization]\nkp_scale = [0.9, 1.1]\n").expect("parse");
        assert_eq!(c.env.randomization.kp_scale, [0.9, 1.1]);
        assert_eq!(c.env.randomization.friction, [0.5, 1.5], "the rest keeps the paper's ranges");
        c.set("env.randomization.delay_s=[0.0, 0.5]").expect("nested key");
        assert!(c.set("env.randomization.nonsense=1").is_err());
        let msgs: Vec<String> = c.validate().iter().map(ToString::to_string).collect();
        assert!(msgs.iter().any(|m| m.contains("env.randomization.delay_s = [0.0, 0.5]")), "{msgs:?}");
        assert!(TrainConfig::from_toml("[env.randomization]\nkp = 1\n").is_err(), "unknown range key");
    }
}
