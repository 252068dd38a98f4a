//! The vectorised environment interface every task implements, and the episode bookkeeping
//! they share. A step's buffers are `dribble_core::rollout::StepSlices`: in a worker they are
//! the loaned shared-memory chunk itself; elsewhere a `StepBuffers` owns them.

use dribble_core::env_counts::EnvCounts;
pub use dribble_core::rollout::{StepBuffers, StepSlices};
use dribble_core::stages::StageTimes;
use dribble_task::TaskSpec;

/// M environments stepped together. Envs whose episode ends are reset automatically inside
/// `step`, so `observe` after `step` always describes the next state to act in.
pub trait VecEnv {
    /// The task's sizes and reward terms (its entry in `dribble_task::spec`).
    fn spec(&self) -> TaskSpec;
    /// Number of envs.
    fn num_envs(&self) -> usize;
    /// Resets every env from `seed`.
    fn reset_all(&mut self, seed: u64);
    /// Writes the current observations into `s.obs` `[n_envs, obs]` and `s.critic_obs`
    /// `[n_envs, critic_obs]`.
    fn observe(&mut self, s: &mut StepSlices<'_>);
    /// Applies `s.action` `[n_envs, act]`, advances one step and writes `reward`,
    /// `terminated`, `truncated`, `next_critic_obs`, `episode_return`, `episode_length` and
    /// `reward_terms` (see `dribble_core::rollout`).
    fn step(&mut self, s: &mut StepSlices<'_>);
    /// Time per stage (`dribble_core::stages`) of `observe` and `step` since the last call,
    /// for an env that measures them; the worker times the rest (and an env that does not
    /// measure as physics).
    fn take_stage_times(&mut self) -> StageTimes {
        StageTimes::default()
    }
    /// What the envs counted since they were made (`dribble_core::env_counts`): clipped and
    /// clamped values, rebuilt scenes, pushes, ...; none for an env that counts nothing.
    fn counts(&self) -> EnvCounts {
        EnvCounts::default()
    }
    /// Switches to curriculum stage `stage` (`dribble_task::curriculum`), its settings from
    /// `cfg`, and starts every episode afresh. Only the dribbling task has stages.
    fn switch_stage(&mut self, stage: u32, cfg: &dribble_task::config::TrainConfig) -> anyhow::Result<()> {
        let _ = cfg;
        anyhow::bail!("env {} has no curriculum stages (stage {stage} asked for)", self.spec().name)
    }
    /// Tells the envs how far training has come (env steps: the learner's iteration × the
    /// batch), for training aids that fade (`env.dribble.ball_assist_rad_s`). Only workers
    /// call it; an env never told runs without them.
    fn set_training_progress(&mut self, env_steps: u64) {
        let _ = env_steps;
    }
}

/// Per-env episode length and return, and the end-of-episode fields of a step.
#[derive(Debug, Clone)]
pub struct Episodes {
    steps: Vec<u32>,
    returns: Vec<f32>,
    time_limit: u32,
    /// Each env's limit for its episode in progress (`time_limit` unless set for it).
    limits: Vec<u32>,
}

impl Episodes {
    /// `n` envs whose episodes are truncated after `time_limit` steps.
    #[must_use]
    pub fn new(n: usize, time_limit: u32) -> Self {
        Self { steps: vec![0; n], returns: vec![0.0; n], time_limit, limits: vec![time_limit; n] }
    }

    /// Forgets every episode in progress.
    pub fn reset_all(&mut self) {
        self.steps.fill(0);
        self.returns.fill(0.0);
        self.limits.fill(self.time_limit);
    }

    /// Steps env `i` has taken in its episode.
    #[must_use]
    pub fn steps(&self, i: usize) -> u32 {
        self.steps[i]
    }

    /// Sets the time limit, steps (every env's, the episodes in progress too).
    pub fn set_time_limit(&mut self, steps: u32) {
        self.time_limit = steps;
        self.limits.fill(steps);
    }

    /// Sets env `i`'s time limit for its episode in progress only, steps: the next one has
    /// the common limit again.
    pub fn set_episode_time_limit(&mut self, i: usize, steps: u32) {
        self.limits[i] = steps;
    }

    /// Records env `i`'s step with `reward`, `terminated` or not, and writes `reward`,
    /// `terminated`, `truncated` (the time limit, unless terminated), `episode_return` and
    /// `episode_length` (both 0 unless the episode ended). True when the episode ended: the
    /// caller resets the env.
    pub fn record(&mut self, i: usize, reward: f32, terminated: bool, s: &mut StepSlices<'_>) -> bool {
        self.steps[i] += 1;
        self.returns[i] += reward;
        let truncated = !terminated && self.steps[i] >= self.limits[i];
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        s.reward[i] = reward;
        s.terminated[i] = flag(terminated);
        s.truncated[i] = flag(truncated);
        let ended = terminated || truncated;
        s.episode_return[i] = if ended { self.returns[i] } else { 0.0 };
        s.episode_length[i] = if ended { self.steps[i] as f32 } else { 0.0 };
        if ended {
            self.steps[i] = 0;
            self.returns[i] = 0.0;
            self.limits[i] = self.time_limit;
        }
        ended
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_reports_its_return_and_length_once_when_it_ends() {
        let layout = dribble_task::spec::PENDULUM.layout(1, 2);
        let mut b = StepBuffers::new(&layout);
        let mut e = Episodes::new(2, 3);
        for k in 1..=3 {
            let mut s = b.slices();
            let end0 = e.record(0, 1.0, false, &mut s);
            let end1 = e.record(1, 2.0, k == 2, &mut s);
            assert_eq!(end0, k == 3, "env 0 is truncated at the limit");
            assert_eq!(end1, k == 2, "env 1 terminates at step 2");
            if k == 2 {
                assert_eq!((b.episode_return[1], b.episode_length[1], b.terminated[1], b.truncated[1]), (4.0, 2.0, 1.0, 0.0));
            }
            if k == 3 {
                assert_eq!((b.episode_return[0], b.episode_length[0], b.truncated[0]), (3.0, 3.0, 1.0));
                assert_eq!((b.episode_return[1], b.episode_length[1]), (0.0, 0.0), "env 1's new episode runs on");
            }
        }
        assert_eq!((e.steps(0), e.steps(1)), (0, 1));
    }

    #[test]
    fn an_episode_s_own_time_limit_lasts_for_that_episode_only() {
        let layout = dribble_task::spec::PENDULUM.layout(1, 2);
        let mut b = StepBuffers::new(&layout);
        let mut e = Episodes::new(2, 3);
        e.set_episode_time_limit(0, 2);
        // Env 0: its episode ends at 2 steps, the next ones at the common 3.
        let at: Vec<u32> = (1..=8).filter(|_| e.record(0, 1.0, false, &mut b.slices())).collect();
        assert_eq!(at, [2, 5, 8]);
        assert!(b.truncated[0] == 1.0 && b.terminated[0] == 0.0, "a time-out, bootstrapped");
        // A limit set for an episode is gone after reset_all.
        e.set_episode_time_limit(1, 1);
        e.reset_all();
        assert!(!e.record(1, 1.0, false, &mut b.slices()), "the common limit again");
    }
}
