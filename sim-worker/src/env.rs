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
    /// Names of the reward terms reported by [`VecEnv::reward_terms`].
    fn reward_term_names(&self) -> &'static [&'static str];
    /// Resets every env from `seed`.
    fn reset_all(&mut self, seed: u64);
    /// Writes the current observations: `obs` `[n_envs, obs_dim]`, `critic_obs`
    /// `[n_envs, critic_obs_dim]`.
    fn observe(&self, obs: &mut [f32], critic_obs: &mut [f32]);
    /// Applies `actions` `[n_envs, act_dim]`, advances one step and fills `out`.
    fn step(&mut self, actions: &[f32], out: StepOut<'_>);
    /// Per-term reward sums of the last step, `[n_terms]` summed over envs.
    fn reward_terms(&self) -> &[f64];
}
