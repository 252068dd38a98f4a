//! Pendulum-v1 with gymnasium's exact dynamics: the standard continuous-control check task.
//!
//! θ̈ = 3g/(2l)·sin θ + 3/(m l²)·u, semi-implicit Euler with dt 0.05, g 10, m 1, l 1; u clipped to
//! ±2, θ̇ clipped to ±8; reward −(θ² + 0.1·θ̇² + 0.001·u²) with θ normalised to [−π, π);
//! episodes are truncated after 200 steps (never terminated); reset θ ~ U(−π, π), θ̇ ~ U(−1, 1);
//! observation (cos θ, sin θ, θ̇). The critic sees the same observation.

use dribble_task::spec::PENDULUM;
use dribble_task::TaskSpec;

use crate::env::{Episodes, StepSlices, VecEnv};

const MAX_SPEED: f32 = 8.0;
const MAX_TORQUE: f32 = dribble_task::spec::PENDULUM.action.clip;
const DT: f32 = 0.05;
const G: f32 = 10.0;
const M: f32 = 1.0;
const L: f32 = 1.0;
/// gymnasium's TimeLimit for Pendulum-v1.
pub const MAX_EPISODE_STEPS: u32 = 200;

/// Reward terms (cost parts, negated), in the order of `reward_terms`: `PENDULUM.reward_terms`.
const N_TERMS: usize = 3;
const _: () = assert!(PENDULUM.reward_terms.len() == N_TERMS && PENDULUM.obs == 3 && PENDULUM.critic_obs == 3 && PENDULUM.act == 1);

use dribble_core::rng::SplitMix;

/// `x` wrapped to [−π, π), as gymnasium's `angle_normalize`.
#[must_use]
pub fn angle_normalize(x: f32) -> f32 {
    use std::f32::consts::PI;
    (x + PI).rem_euclid(2.0 * PI) - PI
}

/// M pendulums.
#[derive(Debug)]
pub struct Pendulum {
    th: Vec<f32>,
    thdot: Vec<f32>,
    episodes: Episodes,
    rng: SplitMix,
}

impl Pendulum {
    /// `n` pendulums, reset from `seed`.
    #[must_use]
    pub fn new(n: usize, seed: u64) -> Self {
        let mut p = Self { th: vec![0.0; n], thdot: vec![0.0; n], episodes: Episodes::new(n, MAX_EPISODE_STEPS), rng: SplitMix::new(seed) };
        p.reset_all(seed);
        p
    }

    fn reset_one(&mut self, i: usize) {
        self.th[i] = self.rng.uniform(-std::f32::consts::PI, std::f32::consts::PI);
        self.thdot[i] = self.rng.uniform(-1.0, 1.0);
    }

    fn write_obs(&self, i: usize, dst: &mut [f32]) {
        dst[0] = self.th[i].cos();
        dst[1] = self.th[i].sin();
        dst[2] = self.thdot[i];
    }
}

impl VecEnv for Pendulum {
    fn spec(&self) -> TaskSpec {
        PENDULUM
    }
    fn num_envs(&self) -> usize {
        self.th.len()
    }

    fn reset_all(&mut self, seed: u64) {
        self.rng = SplitMix::new(seed);
        self.episodes.reset_all();
        for i in 0..self.num_envs() {
            self.reset_one(i);
        }
    }

    fn observe(&mut self, s: &mut StepSlices<'_>) {
        for i in 0..self.num_envs() {
            self.write_obs(i, &mut s.obs[i * 3..i * 3 + 3]);
            self.write_obs(i, &mut s.critic_obs[i * 3..i * 3 + 3]);
        }
    }

    fn step(&mut self, s: &mut StepSlices<'_>) {
        for i in 0..self.num_envs() {
            let u = s.action[i].clamp(-MAX_TORQUE, MAX_TORQUE);
            let (th, thdot) = (self.th[i], self.thdot[i]);
            let a = angle_normalize(th).powi(2);
            let v = 0.1 * thdot * thdot;
            let t = 0.001 * u * u;
            s.reward_terms[i * N_TERMS..(i + 1) * N_TERMS].copy_from_slice(&[-a, -v, -t]);
            let newthdot = (thdot + (3.0 * G / (2.0 * L) * th.sin() + 3.0 / (M * L * L) * u) * DT).clamp(-MAX_SPEED, MAX_SPEED);
            self.th[i] = th + newthdot * DT;
            self.thdot[i] = newthdot;
            self.write_obs(i, &mut s.next_critic_obs[i * 3..i * 3 + 3]);
            if self.episodes.record(i, -(a + v + t), false, s) {
                self.reset_one(i);
            }
        }
    }
}

/// The deterministic evaluation: `episodes` pendulums reset from `seed`, each run for one whole
/// episode (200 steps) under the actor's mean action; returns each episode's return
/// (gymnasium's reward, the torque clipped to ±2 as in training).
#[must_use]
pub fn evaluate(actor: &dribble_policy::Actor, episodes: usize, seed: u64) -> Vec<f64> {
    let mut env = Pendulum::new(episodes, seed);
    let mut b = crate::env::StepBuffers::new(&PENDULUM.layout(1, episodes));
    let mut returns = vec![0.0f64; episodes];
    for _ in 0..MAX_EPISODE_STEPS {
        crate::playback::step_mean_action(&mut env, actor, &mut b.slices());
        for (r, x) in returns.iter_mut().zip(&b.reward) {
            *r += f64::from(*x);
        }
    }
    returns
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step1(p: &mut Pendulum, u: f32) -> (f32, f32) {
        let mut b = crate::env::StepBuffers::new(&PENDULUM.layout(1, 1));
        b.action[0] = u;
        p.step(&mut b.slices());
        (b.reward[0], b.truncated[0])
    }

    #[test]
    fn one_step_matches_gymnasium_by_hand() {
        let mut p = Pendulum::new(1, 0);
        p.th[0] = 1.0;
        p.thdot[0] = 0.5;
        let (r, _) = step1(&mut p, 5.0); // clipped to 2
        let expected_cost = 1.0 + 0.1 * 0.25 + 0.001 * 4.0;
        assert!((r + expected_cost).abs() < 1e-6, "{r}");
        let thdot = 0.5 + (15.0 * 1f32.sin() + 3.0 * 2.0) * 0.05;
        assert!((p.thdot[0] - thdot).abs() < 1e-6);
        assert!((p.th[0] - (1.0 + thdot * 0.05)).abs() < 1e-6);
    }

    #[test]
    fn episodes_are_truncated_after_200_steps_and_reset() {
        let mut p = Pendulum::new(1, 3);
        for k in 1..=200 {
            let (_, tr) = step1(&mut p, 0.0);
            assert_eq!(tr == 1.0, k == 200, "step {k}");
        }
        assert_eq!(p.episodes.steps(0), 0);
    }

    #[test]
    fn angles_wrap_to_minus_pi_pi() {
        assert!((angle_normalize(3.0 * std::f32::consts::PI) + std::f32::consts::PI).abs() < 1e-5);
        assert!((angle_normalize(0.5) - 0.5).abs() < 1e-7);
    }
}
