//! The vectorised environment interface every task implements.

/// What one vectorised step writes, one entry (or row) per env.
#[derive(Debug)]
pub struct StepOut<'a> {
    /// Reward of the step.
    pub reward: &'a mut [f32],
    /// 1.0 where the episode terminated (no bootstrapping).
    pub terminated: &'a mut [f32],
    /// 1.0 where the episode was cut by the time limit (bootstrap).
    pub truncated: &'a mut [f32],
    /// Critic observation reached by the step, before auto-reset, `[n_envs, critic_obs_dim]`.
    pub next_critic_obs: &'a mut [f32],
    /// Return of the episode that ended on this step (else 0).
    pub episode_return: &'a mut [f32],
    /// Length of the episode that ended on this step (else 0).
    pub episode_length: &'a mut [f32],
    /// The reward split into the task's terms, `[n_envs, n_terms]` (they sum to `reward`).
    pub reward_terms: &'a mut [f32],
}

/// Owned buffers for one vectorised step, for callers outside a rollout chunk (tests,
/// playback); the worker writes straight into the chunk instead.
#[derive(Debug, Clone)]
pub struct StepBuffers {
    /// See [`StepOut::reward`].
    pub reward: Vec<f32>,
    /// See [`StepOut::terminated`].
    pub terminated: Vec<f32>,
    /// See [`StepOut::truncated`].
    pub truncated: Vec<f32>,
    /// See [`StepOut::next_critic_obs`].
    pub next_critic_obs: Vec<f32>,
    /// See [`StepOut::episode_return`].
    pub episode_return: Vec<f32>,
    /// See [`StepOut::episode_length`].
    pub episode_length: Vec<f32>,
    /// See [`StepOut::reward_terms`].
    pub reward_terms: Vec<f32>,
}

impl StepBuffers {
    /// Zeroed buffers for `n_envs` envs, critic observations `critic_obs_dim` wide and
    /// `n_terms` reward terms.
    #[must_use]
    pub fn new(n_envs: usize, critic_obs_dim: usize, n_terms: usize) -> Self {
        let v = || vec![0.0; n_envs];
        Self {
            reward: v(),
            terminated: v(),
            truncated: v(),
            next_critic_obs: vec![0.0; n_envs * critic_obs_dim],
            episode_return: v(),
            episode_length: v(),
            reward_terms: vec![0.0; n_envs * n_terms],
        }
    }

    /// The buffers as a step's output.
    pub fn out(&mut self) -> StepOut<'_> {
        StepOut {
            reward: &mut self.reward,
            terminated: &mut self.terminated,
            truncated: &mut self.truncated,
            next_critic_obs: &mut self.next_critic_obs,
            episode_return: &mut self.episode_return,
            episode_length: &mut self.episode_length,
            reward_terms: &mut self.reward_terms,
        }
    }
}

/// M environments stepped together. Envs whose episode ends are reset automatically inside
/// `step`, so `observe` after `step` always describes the next state to act in.
pub trait VecEnv {
    /// Number of envs.
    fn num_envs(&self) -> usize;
    /// Actor observation width.
    fn obs_dim(&self) -> usize;
    /// Critic observation width.
    fn critic_obs_dim(&self) -> usize;
    /// Action width.
    fn act_dim(&self) -> usize;
    /// Names of the reward terms written to [`StepOut::reward_terms`].
    fn reward_term_names(&self) -> &'static [&'static str];
    /// Resets every env from `seed`.
    fn reset_all(&mut self, seed: u64);
    /// Writes the current observations: `obs` `[n_envs, obs_dim]`, `critic_obs`
    /// `[n_envs, critic_obs_dim]`.
    fn observe(&self, obs: &mut [f32], critic_obs: &mut [f32]);
    /// Applies `actions` `[n_envs, act_dim]`, advances one step and fills `out`.
    fn step(&mut self, actions: &[f32], out: StepOut<'_>);
}
