//! `t1-stand`: the first humanoid task on the training pipeline — keep the T1 upright at its
//! default stance with the facts' gains, under the paper's domain randomization and pushes.
//! With ankle kp 50 the T1 falls in about 1.5 s at zero action (see "Standing" in
//! `docs/ARCHITECTURE.md`), so the policy has to balance it. This checks the robot scenes end to
//! end (real physics through the real transport and learner); it is not the paper's dribbling
//! task, whose observations and rewards come with the task issue.
//!
//! Actor observation (48): gravity in the base frame (3), base angular velocity in the base
//! frame (3), q − default pose (14), 0.1 · q̇ (14), the last action (14). The critic also sees
//! (asymmetric, 56): base linear velocity in the base frame (3), base height (1), foot contact
//! flags (2), foot normal forces over the robot's weight (2).

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

use crate::env::{StepOut, VecEnv};
use crate::randomization::Randomization;
use crate::robot::{Fidelity, Terrain};
use crate::t1::{RobotScenes, SceneState, ScenesOptions};

/// Joints of the T1 (the action size).
pub const ACT_DIM: usize = 14;
/// Actor observation width.
pub const OBS_DIM: usize = 6 + 3 * ACT_DIM;
/// Critic observation width.
pub const CRITIC_OBS_DIM: usize = OBS_DIM + 8;
/// Reward terms, in the order of `StepOut::reward_terms`.
pub const TERMS: &[&str] = &["alive", "upright", "height", "joint_velocity", "action_rate", "torque"];
/// Episodes end after this many policy steps (10 s at 50 Hz).
pub const MAX_EPISODE_STEPS: u32 = 500;
/// The base height the reward asks for: where the stiff-ankled T1 settles at the default pose.
pub const TARGET_HEIGHT: f32 = 0.66;
/// Below this base height the episode terminates (booster_gym `terminate_height`).
pub const FALL_HEIGHT: f32 = 0.45;

/// The T1 robot config shipped with the repo.
#[must_use]
pub fn t1_config_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/t1/robot.toml")
}

/// M T1 scenes as a [`VecEnv`].
pub struct T1Stand {
    scenes: RobotScenes,
    last_action: Vec<f32>,
    steps: Vec<u32>,
    ret: Vec<f32>,
    weight: f32,
}

impl std::fmt::Debug for T1Stand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("T1Stand").field("scenes", &self.scenes).finish_non_exhaustive()
    }
}

/// `v` rotated by the inverse of the unit quaternion `q` (xyzw): a world vector in the body frame.
fn rotate_inv(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let (x, y, z, w) = (-q[0], -q[1], -q[2], q[3]);
    // t = 2 · (q_vec × v); v' = v + w·t + q_vec × t
    let t = [2.0 * (y * v[2] - z * v[1]), 2.0 * (z * v[0] - x * v[2]), 2.0 * (x * v[1] - y * v[0])];
    [
        v[0] + w * t[0] + (y * t[2] - z * t[1]),
        v[1] + w * t[1] + (z * t[0] - x * t[2]),
        v[2] + w * t[2] + (x * t[1] - y * t[0]),
    ]
}

impl T1Stand {
    /// `n` envs of the shipped T1, seeded with `seed`, drawing from `randomization` (`None`:
    /// no randomization at all).
    pub fn new(n: usize, seed: u64, randomization: Option<&Randomization>) -> Result<Self> {
        let opts = ScenesOptions {
            // One solver iteration: the fastest setting that stands (docs/BENCHMARKS.md).
            fidelity: Fidelity { dt: 0.002, solver_iterations: 1 },
            randomization: randomization.cloned().unwrap_or_else(Randomization::none),
            seed,
            ..ScenesOptions::default()
        };
        let scenes = RobotScenes::new(&t1_config_path(), n, &Terrain::Flat, opts)?;
        if scenes.n_joints() != ACT_DIM {
            bail!("t1-stand needs a robot with {ACT_DIM} joints; {} has {}", t1_config_path().display(), scenes.n_joints());
        }
        let weight = scenes.scene(0).total_mass() * 9.81;
        Ok(Self {
            scenes,
            last_action: vec![0.0; n * ACT_DIM],
            steps: vec![0; n],
            ret: vec![0.0; n],
            weight,
        })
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

    /// Writes scene `i`'s actor observation into `obs` and its critic observation into `critic`.
    fn write_obs(&self, i: usize, s: &SceneState, obs: &mut [f32], critic: &mut [f32]) {
        let q = s.base_orientation;
        let g = rotate_inv(q, [0.0, 0.0, -1.0]);
        let w = rotate_inv(q, s.base_angvel);
        let default = &self.scenes.scene(i).nominal().default_pose;
        obs[0..3].copy_from_slice(&g);
        obs[3..6].copy_from_slice(&w);
        for k in 0..ACT_DIM {
            obs[6 + k] = s.q[k] - default[k];
            obs[6 + ACT_DIM + k] = 0.1 * s.qd[k];
            obs[6 + 2 * ACT_DIM + k] = self.last_action[i * ACT_DIM + k];
        }
        critic[..OBS_DIM].copy_from_slice(obs);
        let v = rotate_inv(q, s.base_linvel);
        critic[OBS_DIM..OBS_DIM + 3].copy_from_slice(&v);
        critic[OBS_DIM + 3] = s.base_position[2];
        for (f, foot) in s.feet.iter().take(2).enumerate() {
            critic[OBS_DIM + 4 + f] = if foot.in_contact { 1.0 } else { 0.0 };
            critic[OBS_DIM + 6 + f] = foot.force[2] / self.weight;
        }
    }

    /// The reward of scene `i` after a step, term by term (see [`TERMS`]).
    fn reward_terms_of(&self, i: usize, s: &SceneState, action: &[f32]) -> [f32; 6] {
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
    fn num_envs(&self) -> usize {
        self.steps.len()
    }
    fn obs_dim(&self) -> usize {
        OBS_DIM
    }
    fn critic_obs_dim(&self) -> usize {
        CRITIC_OBS_DIM
    }
    fn act_dim(&self) -> usize {
        ACT_DIM
    }
    fn reward_term_names(&self) -> &'static [&'static str] {
        TERMS
    }

    fn reset_all(&mut self, seed: u64) {
        self.scenes.reseed(seed);
        self.last_action.fill(0.0);
        self.steps.fill(0);
        self.ret.fill(0.0);
    }

    fn observe(&self, obs: &mut [f32], critic_obs: &mut [f32]) {
        for i in 0..self.num_envs() {
            let s = self.scenes.state(i);
            let (o, c) = (&mut obs[i * OBS_DIM..(i + 1) * OBS_DIM], &mut critic_obs[i * CRITIC_OBS_DIM..(i + 1) * CRITIC_OBS_DIM]);
            self.write_obs(i, &s, o, c);
        }
    }

    fn step(&mut self, actions: &[f32], out: StepOut<'_>) {
        let broken = self.scenes.step(actions);
        let mut scratch = [0.0; OBS_DIM];
        for i in 0..self.num_envs() {
            let s = self.scenes.state(i);
            let action = &actions[i * ACT_DIM..(i + 1) * ACT_DIM];
            let terms = self.reward_terms_of(i, &s, action);
            out.reward_terms[i * TERMS.len()..(i + 1) * TERMS.len()].copy_from_slice(&terms);
            let reward: f32 = terms.iter().sum();
            self.last_action[i * ACT_DIM..(i + 1) * ACT_DIM].copy_from_slice(action);
            self.steps[i] += 1;
            self.ret[i] += reward;
            out.reward[i] = reward;
            let c = &mut out.next_critic_obs[i * CRITIC_OBS_DIM..(i + 1) * CRITIC_OBS_DIM];
            self.write_obs(i, &s, &mut scratch, c);
            // A broken scene was already reset by the scenes (and counted there).
            let fell = broken.contains(&i) || s.base_position[2] < FALL_HEIGHT;
            let timeout = self.steps[i] >= MAX_EPISODE_STEPS;
            out.terminated[i] = if fell { 1.0 } else { 0.0 };
            out.truncated[i] = if timeout && !fell { 1.0 } else { 0.0 };
            if fell || timeout {
                out.episode_return[i] = self.ret[i];
                out.episode_length[i] = self.steps[i] as f32;
                if !broken.contains(&i) {
                    self.scenes.reset(i);
                }
                self.steps[i] = 0;
                self.ret[i] = 0.0;
                self.last_action[i * ACT_DIM..(i + 1) * ACT_DIM].fill(0.0);
            } else {
                out.episode_return[i] = 0.0;
                out.episode_length[i] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_config_dims_are_the_env_dims() {
        let cfg = dribble_core::config::EnvConfig { kind: "t1-stand".into(), ..Default::default() };
        let d = cfg.dims().expect("t1-stand is a known kind");
        assert_eq!((d.obs, d.critic_obs, d.act, d.reward_terms), (OBS_DIM, CRITIC_OBS_DIM, ACT_DIM, TERMS));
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
        let env = T1Stand::new(2, 1, None).expect("env");
        let (mut obs, mut critic) = (vec![0.0; 2 * OBS_DIM], vec![0.0; 2 * CRITIC_OBS_DIM]);
        env.observe(&mut obs, &mut critic);
        assert!((obs[2] + 1.0).abs() < 1e-6, "gravity straight down: {:?}", &obs[..3]);
        assert!(obs[6..OBS_DIM].iter().all(|x| x.abs() < 1e-4), "joints at the default pose, at rest");
        assert_eq!(&critic[..OBS_DIM], &obs[..OBS_DIM]);
        assert!((critic[OBS_DIM + 3] - 0.72).abs() < 1e-4, "base height {}", critic[OBS_DIM + 3]);
    }

    #[test]
    fn with_zero_action_the_t1_falls_terminates_and_restarts() {
        let mut env = T1Stand::new(1, 2, None).expect("env");
        let mut b = crate::env::StepBuffers::new(1, CRITIC_OBS_DIM, TERMS.len());
        let zero = vec![0.0; ACT_DIM];
        let mut ended = None;
        for k in 1..=200 {
            env.step(&zero, b.out());
            assert!(b.reward[0].is_finite());
            if b.terminated[0] == 1.0 {
                ended = Some((k, b.episode_length[0], b.episode_return[0]));
                break;
            }
        }
        let (k, len, ret) = ended.expect("the facts' gains do not stand: the episode terminates");
        assert_eq!(len, k as f32);
        assert!(ret > 0.0 && ret < k as f32, "alive bonus minus penalties: {ret} over {k} steps");
        // The critic's next observation is the fallen state; the env itself restarted.
        assert!(b.next_critic_obs[OBS_DIM + 3] < FALL_HEIGHT, "fallen base height {}", b.next_critic_obs[OBS_DIM + 3]);
        let (mut obs, mut critic) = (vec![0.0; OBS_DIM], vec![0.0; CRITIC_OBS_DIM]);
        env.observe(&mut obs, &mut critic);
        assert!((critic[OBS_DIM + 3] - 0.72).abs() < 0.05, "restarted at {}", critic[OBS_DIM + 3]);
        let sum: f32 = b.reward_terms.iter().sum();
        assert!((sum - b.reward[0]).abs() < 1e-4, "terms add up to the reward");
        assert_eq!(b.reward_terms[0], 1.0, "alive");
    }
}
