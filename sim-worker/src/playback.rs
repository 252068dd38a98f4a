//! Playing a policy back in an env (evaluation, renders, studies): every env stepped with the
//! actor's mean action, no exploration and no rollout.

use dribble_policy::Actor;

use crate::env::{StepSlices, VecEnv};

/// One playback step of every env with `actor`'s mean action (evaluation, renders, studies):
/// observe into `s`, act deterministically, step.
pub fn step_mean_action(env: &mut dyn VecEnv, actor: &Actor, s: &mut StepSlices<'_>) {
    env.observe(s);
    let obs = tch::Tensor::from_slice(s.obs).view([env.num_envs() as i64, env.spec().obs as i64]);
    let mean = tch::no_grad(|| actor.mean_action(&obs));
    mean.view([-1]).copy_data(s.action, s.action.len());
    env.step(s);
}
