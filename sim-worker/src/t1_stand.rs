//! `t1-stand`: the first humanoid task on the training pipeline — keep the T1 upright at its
//! default stance with the T1's nominal gains, under the paper's domain randomization and pushes.
//! With ankle kp 50 the T1 falls in about 1.5 s at zero action (see "Standing" in
//! `docs/ARCHITECTURE.md`), so the policy has to balance it. This checks the robot scenes end to
//! end (real physics through the real transport and learner); it is not the paper's dribbling
//! task, whose observations and rewards come with the task issue.
//!
//! Observations: the terms of `T1_STAND` in `task/src/spec.rs` (also
//! `assets/observations/t1-stand.toml`). Actor (48): gravity in the base frame, base angular
//! velocity, q − default pose, 0.1 · q̇, the last action. The critic also sees (asymmetric, 56):
//! base linear velocity in the base frame, base height, foot contact flags, foot normal forces
//! over the robot's weight.
//!
//! Each scene's state is read from the engine once per step into a reused [`SceneState`]
//! (rewards, the critic's next observation and the next `observe` share it).

use std::path::Path;

use anyhow::{bail, Result};
use dribble_core::stages::{Stage, StageTimes};
use dribble_task::dribble::frames::rotate_inv;
use dribble_task::spec::{write_stand_actor_obs, ObsWriter, T1_STAND};
use dribble_task::TaskSpec;

use crate::env::{Episodes, StepSlices, VecEnv};
use crate::randomization::Randomization;
use crate::robot::{Fidelity, Terrain};
use crate::t1::{RobotScenes, SceneState, ScenesOptions};

/// Joints of the T1 (the action size).
pub const ACT_DIM: usize = T1_STAND.act;
/// Actor observation width.
pub const OBS_DIM: usize = T1_STAND.obs;
/// Critic observation width.
pub const CRITIC_OBS_DIM: usize = T1_STAND.critic_obs;
/// Reward terms, in the order of `reward_terms` (`T1_STAND.reward_terms`).
const N_TERMS: usize = 6;
const _: () = assert!(OBS_DIM == 6 + 3 * ACT_DIM && CRITIC_OBS_DIM == OBS_DIM + 8 && T1_STAND.reward_terms.len() == N_TERMS);
/// Episodes end after this many policy steps (10 s at 50 Hz).
pub const MAX_EPISODE_STEPS: u32 = 500;
/// The base height the reward asks for: where the stiff-ankled T1 settles at the default pose.
pub const TARGET_HEIGHT: f32 = 0.66;
/// Below this base height the episode terminates (booster_gym `terminate_height`).
pub const FALL_HEIGHT: f32 = 0.45;

/// The physics step and the physics steps per policy step (`env.dt`, `env.decimation`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicyStep {
    /// Physics step, s.
    pub dt: f32,
    /// Physics steps per policy step.
    pub decimation: u32,
}

impl PolicyStep {
    /// 2 ms × 10, the policy at 50 Hz: the evaluation reference of the physics-step study (the
    /// training default is the config's, `env.dt` × `env.decimation`).
    pub const REFERENCE: PolicyStep = PolicyStep { dt: 0.002, decimation: 10 };

    /// The step a training config asks for.
    #[must_use]
    pub fn of(env: &dribble_task::config::EnvConfig) -> Self {
        Self { dt: env.dt as f32, decimation: env.decimation }
    }
}

/// M T1 scenes as a [`VecEnv`].
pub struct T1Stand {
    scenes: RobotScenes,
    last_action: Vec<f32>,
    episodes: Episodes,
    weight: f32,
    /// Each scene's state now: after the last step, or after its reset.
    states: Vec<SceneState>,
    times: StageTimes,
}

impl std::fmt::Debug for T1Stand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("T1Stand").field("scenes", &self.scenes).finish_non_exhaustive()
    }
}

impl T1Stand {
    /// `n` envs of the T1 of `robot` (its `robot.toml`) stepped by `step`, seeded with `seed`,
    /// drawing from `randomization` (`None`: no randomization at all).
    pub fn new(robot: &Path, step: PolicyStep, n: usize, seed: u64, randomization: Option<&Randomization>) -> Result<Self> {
        let opts = ScenesOptions {
            // One solver iteration: the fastest setting that stands (docs/BENCHMARKS.md).
            fidelity: Fidelity { dt: step.dt, solver_iterations: 1 },
            decimation: step.decimation,
            action_scale: T1_STAND.action.scale,
            action_clip: T1_STAND.action.clip,
            joint_action_scale: Vec::new(),
            randomization: randomization.cloned().unwrap_or_else(Randomization::none),
            seed,
        };
        let scenes = RobotScenes::new(robot, n, &Terrain::Flat, opts)?;
        if scenes.n_joints() != ACT_DIM {
            bail!("t1-stand needs a robot with {ACT_DIM} joints; {} has {}", robot.display(), scenes.n_joints());
        }
        let weight = scenes.scene(0).total_mass() * 9.81;
        let mut env = Self {
            scenes,
            last_action: vec![0.0; n * ACT_DIM],
            episodes: Episodes::new(n, MAX_EPISODE_STEPS),
            weight,
            states: vec![SceneState::default(); n],
            times: StageTimes::default(),
        };
        env.read_states();
        Ok(env)
    }

    fn read_states(&mut self) {
        for (i, s) in self.states.iter_mut().enumerate() {
            self.scenes.state_into(i, s);
        }
    }

    /// The scenes underneath (counters, state).
    #[must_use]
    pub fn scenes(&self) -> &RobotScenes {
        &self.scenes
    }

    /// The scenes underneath, mutably (e.g. to push a robot in a rendering).
    pub fn scenes_mut(&mut self) -> &mut RobotScenes {
        &mut self.scenes
    }

    /// Writes scene `i`'s actor observation into `obs` and its critic observation into `critic`
    /// (the terms of `T1_STAND.actor_terms`, then `privileged_terms`).
    fn write_obs(&self, i: usize, s: &SceneState, obs: &mut [f32], critic: &mut [f32]) {
        let q = s.base_orientation;
        let default = &self.scenes.scene(i).nominal().default_pose;
        let rel: [f32; ACT_DIM] = std::array::from_fn(|k| s.q[k] - default[k]);
        let gravity = rotate_inv(q, [0.0, 0.0, -1.0]);
        let last = &self.last_action[i * ACT_DIM..(i + 1) * ACT_DIM];
        write_stand_actor_obs(gravity, rotate_inv(q, s.base_angvel), &rel, &s.qd, last, obs);
        critic[..OBS_DIM].copy_from_slice(obs);
        let mut w = ObsWriter::new(&mut critic[OBS_DIM..], T1_STAND.privileged_terms);
        w.put("base_linvel", rotate_inv(q, s.base_linvel));
        w.put("base_height", [s.base_position[2]]);
        w.put("foot_contact", s.feet.iter().take(2).map(|f| if f.in_contact { 1.0 } else { 0.0 }));
        w.put("foot_force", s.feet.iter().take(2).map(|f| f.force[2] / self.weight));
        w.finish();
    }

    /// The reward of scene `i` after a step, term by term (`T1_STAND.reward_terms`).
    fn reward_terms_of(&self, i: usize, s: &SceneState, action: &[f32]) -> [f32; N_TERMS] {
        let g = rotate_inv(s.base_orientation, [0.0, 0.0, -1.0]);
        let dh = s.base_position[2] - TARGET_HEIGHT;
        let qd2: f32 = s.qd.iter().map(|v| v * v).sum();
        let last = &self.last_action[i * ACT_DIM..(i + 1) * ACT_DIM];
        let da2: f32 = action.iter().zip(last).map(|(a, b)| (a - b) * (a - b)).sum();
        let tau2: f32 = s.tau.iter().map(|t| t * t).sum();
        [1.0, -2.0 * (g[0] * g[0] + g[1] * g[1]), -10.0 * dh * dh, -1e-3 * qd2, -0.01 * da2, -1e-5 * tau2]
    }
}

impl VecEnv for T1Stand {
    fn spec(&self) -> TaskSpec {
        T1_STAND
    }
    fn counts(&self) -> dribble_core::env_counts::EnvCounts {
        self.scenes.counters.env_counts()
    }
    fn num_envs(&self) -> usize {
        self.last_action.len() / ACT_DIM
    }

    fn reset_all(&mut self, seed: u64) {
        self.scenes.reseed(seed);
        self.last_action.fill(0.0);
        self.episodes.reset_all();
        self.read_states();
    }

    fn observe(&mut self, out: &mut StepSlices<'_>) {
        let mut t0 = std::time::Instant::now();
        for i in 0..self.num_envs() {
            let o = &mut out.obs[i * OBS_DIM..(i + 1) * OBS_DIM];
            let c = &mut out.critic_obs[i * CRITIC_OBS_DIM..(i + 1) * CRITIC_OBS_DIM];
            self.write_obs(i, &self.states[i], o, c);
        }
        self.times.lap(Stage::Observe, &mut t0);
    }

    fn step(&mut self, out: &mut StepSlices<'_>) {
        let broken = self.scenes.step(out.action);
        self.times.add(&self.scenes.times.take());
        let mut scratch = [0.0; OBS_DIM];
        let mut t0 = std::time::Instant::now();
        for i in 0..self.num_envs() {
            self.scenes.state_into(i, &mut self.states[i]);
            self.times.lap(Stage::State, &mut t0);
            let s = &self.states[i];
            let action = &out.action[i * ACT_DIM..(i + 1) * ACT_DIM];
            let terms = self.reward_terms_of(i, s, action);
            out.reward_terms[i * N_TERMS..(i + 1) * N_TERMS].copy_from_slice(&terms);
            self.last_action[i * ACT_DIM..(i + 1) * ACT_DIM].copy_from_slice(action);
            self.times.lap(Stage::Reward, &mut t0);
            let c = &mut out.next_critic_obs[i * CRITIC_OBS_DIM..(i + 1) * CRITIC_OBS_DIM];
            self.write_obs(i, s, &mut scratch, c);
            self.times.lap(Stage::Observe, &mut t0);
            // A broken scene was already reset by the scenes (and counted there).
            let fell = broken.contains(&i) || s.base_position[2] < FALL_HEIGHT;
            let ended = self.episodes.record(i, terms.iter().sum(), fell, out);
            self.times.lap(Stage::Reward, &mut t0);
            if ended {
                if !broken.contains(&i) {
                    self.scenes.reset(i);
                }
                self.last_action[i * ACT_DIM..(i + 1) * ACT_DIM].fill(0.0);
                self.scenes.state_into(i, &mut self.states[i]);
                self.times.lap(Stage::Reset, &mut t0);
            }
        }
    }

    fn take_stage_times(&mut self) -> StageTimes {
        self.times.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t1() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml")
    }

    #[test]
    fn the_configured_physics_step_reaches_the_scenes_and_the_t1_still_falls_without_a_policy() {
        let mut cfg = dribble_task::config::TrainConfig::default();
        cfg.set("env.kind=\"t1-stand\"").expect("set");
        cfg.set("env.dt=0.005").expect("set");
        cfg.set("env.decimation=4").expect("set");
        assert!(cfg.validate().is_empty(), "{:?}", cfg.validate());
        let mut env = T1Stand::new(&t1(), PolicyStep::of(&cfg.env), 1, 2, None).expect("env");
        let o = env.scenes().options();
        assert_eq!((o.fidelity.dt, o.decimation), (0.005, 4));
        let mut b = crate::env::StepBuffers::new(&T1_STAND.layout(1, 1));
        let fell = (1..=200).find(|_| {
            env.step(&mut b.slices());
            b.terminated[0] == 1.0
        });
        assert!(fell.is_some_and(|k| k < 150), "zero action falls within 3 s at dt 5 ms too: {fell:?}");
    }

    #[test]
    fn a_quaternion_turns_world_gravity_into_the_base_frame() {
        // 90° about +y: the body's x axis points down, so gravity (−z world) is +x in the body.
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let g = rotate_inv([0.0, h, 0.0, h], [0.0, 0.0, -1.0]);
        assert!((g[0] - 1.0).abs() < 1e-6 && g[1].abs() < 1e-6 && g[2].abs() < 1e-6, "{g:?}");
        assert_eq!(rotate_inv([0.0, 0.0, 0.0, 1.0], [1.0, 2.0, 3.0]), [1.0, 2.0, 3.0]);
    }

    #[test]
    fn at_the_start_the_observation_is_the_upright_default_pose() {
        let mut env = T1Stand::new(&t1(), PolicyStep::REFERENCE, 2, 1, None).expect("env");
        let mut b = crate::env::StepBuffers::new(&T1_STAND.layout(1, 2));
        env.observe(&mut b.slices());
        let (obs, critic) = (&b.obs, &b.critic_obs);
        assert!((obs[2] + 1.0).abs() < 1e-6, "gravity straight down: {:?}", &obs[..3]);
        assert!(obs[6..OBS_DIM].iter().all(|x| x.abs() < 1e-4), "joints at the default pose, at rest");
        assert_eq!(&critic[..OBS_DIM], &obs[..OBS_DIM]);
        assert!((critic[OBS_DIM + 3] - 0.72).abs() < 1e-4, "base height {}", critic[OBS_DIM + 3]);
    }

    #[test]
    fn with_zero_action_the_t1_falls_terminates_and_restarts() {
        let mut env = T1Stand::new(&t1(), PolicyStep::REFERENCE, 1, 2, None).expect("env");
        let mut b = crate::env::StepBuffers::new(&T1_STAND.layout(1, 1));
        let mut ended = None;
        for k in 1..=200 {
            env.step(&mut b.slices());
            assert!(b.reward[0].is_finite());
            if b.terminated[0] == 1.0 {
                ended = Some((k, b.episode_length[0], b.episode_return[0]));
                break;
            }
        }
        let (k, len, ret) = ended.expect("the T1's nominal gains do not stand: the episode terminates");
        assert_eq!(len, k as f32);
        assert!(ret > 0.0 && ret < k as f32, "alive bonus minus penalties: {ret} over {k} steps");
        // The critic's next observation is the fallen state; the env itself restarted.
        assert!(b.next_critic_obs[OBS_DIM + 3] < FALL_HEIGHT, "fallen base height {}", b.next_critic_obs[OBS_DIM + 3]);
        env.observe(&mut b.slices());
        assert!((b.critic_obs[OBS_DIM + 3] - 0.72).abs() < 0.05, "restarted at {}", b.critic_obs[OBS_DIM + 3]);
        let sum: f32 = b.reward_terms.iter().sum();
        assert!((sum - b.reward[0]).abs() < 1e-4, "terms add up to the reward");
        assert_eq!(b.reward_terms[0], 1.0, "alive");
    }
}
