//! The layout of one rollout chunk's `[f32]` payload: field after field, each `[T, E, width]`
//! row-major (time, env, feature). Workers write it in place; the learner views it in place.

use crate::wire::layout_hash;

/// Field names and per-(step, env) widths, in payload order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutLayout {
    /// Steps per env in a chunk (T).
    pub n_steps: usize,
    /// Envs in a chunk (E).
    pub n_envs: usize,
    /// Actor observation width.
    pub obs_dim: usize,
    /// Critic observation width.
    pub critic_obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// Reward terms reported per (step, env) (the task's names, `EnvDims::reward_terms`).
    pub n_reward_terms: usize,
}

/// One field of the layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// Actor observation before the step.
    Obs,
    /// Critic observation before the step.
    CriticObs,
    /// Critic observation after the step, before any auto-reset (for bootstrapping).
    NextCriticObs,
    /// Action taken (unclipped policy sample).
    Action,
    /// Log-probability of the action under the behaviour policy.
    LogProb,
    /// Reward.
    Reward,
    /// 1 if the episode terminated (no bootstrap).
    Terminated,
    /// 1 if the episode was truncated (time-out: bootstrap from `NextCriticObs`).
    Truncated,
    /// Episode return, written on the step an episode ends (else 0).
    EpisodeReturn,
    /// Episode length, written on the step an episode ends (else 0).
    EpisodeLength,
    /// The reward split into the task's terms (they sum to `Reward`), for logging.
    RewardTerms,
}

impl Field {
    /// Every field in payload order.
    pub const ALL: [Field; 11] = [
        Field::Obs,
        Field::CriticObs,
        Field::NextCriticObs,
        Field::Action,
        Field::LogProb,
        Field::Reward,
        Field::Terminated,
        Field::Truncated,
        Field::EpisodeReturn,
        Field::EpisodeLength,
        Field::RewardTerms,
    ];

    /// Stable name (enters the layout hash).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Field::Obs => "obs",
            Field::CriticObs => "critic_obs",
            Field::NextCriticObs => "next_critic_obs",
            Field::Action => "action",
            Field::LogProb => "log_prob",
            Field::Reward => "reward",
            Field::Terminated => "terminated",
            Field::Truncated => "truncated",
            Field::EpisodeReturn => "episode_return",
            Field::EpisodeLength => "episode_length",
            Field::RewardTerms => "reward_terms",
        }
    }
}

impl RolloutLayout {
    /// Width of `field` per (step, env).
    #[must_use]
    pub fn width(&self, field: Field) -> usize {
        match field {
            Field::Obs => self.obs_dim,
            Field::CriticObs | Field::NextCriticObs => self.critic_obs_dim,
            Field::Action => self.act_dim,
            Field::RewardTerms => self.n_reward_terms,
            _ => 1,
        }
    }

    /// Offset of `field` in the payload, in floats.
    #[must_use]
    pub fn offset(&self, field: Field) -> usize {
        let per = self.n_steps * self.n_envs;
        Field::ALL.iter().take_while(|f| **f != field).map(|f| self.width(*f) * per).sum()
    }

    /// Range of `field` for step `t` (all envs), in floats.
    #[must_use]
    pub fn step_range(&self, field: Field, t: usize) -> std::ops::Range<usize> {
        let w = self.width(field) * self.n_envs;
        let start = self.offset(field) + t * w;
        start..start + w
    }

    /// Payload length in floats.
    #[must_use]
    pub fn len(&self) -> usize {
        let per = self.n_steps * self.n_envs;
        Field::ALL.iter().map(|f| self.width(*f) * per).sum()
    }

    /// True for a degenerate (empty) layout.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Hash of names, widths and shapes; carried by every chunk and checked by the learner.
    #[must_use]
    pub fn hash(&self) -> u64 {
        let mut fields: Vec<(&str, usize)> =
            Field::ALL.iter().map(|f| (f.name(), self.width(*f))).collect();
        fields.push(("n_steps", self.n_steps));
        fields.push(("n_envs", self.n_envs));
        layout_hash(&fields)
    }
}

/// Splits `payload` into mutable slices over `ranges`, which must be in bounds and pairwise
/// disjoint (checked; panics otherwise). Lets a writer fill several fields of one loaned chunk.
pub fn disjoint_mut<const N: usize>(
    payload: &mut [f32],
    ranges: [std::ops::Range<usize>; N],
) -> [&mut [f32]; N] {
    let mut sorted: Vec<&std::ops::Range<usize>> = ranges.iter().collect();
    sorted.sort_by_key(|r| r.start);
    for w in sorted.windows(2) {
        assert!(w[0].end <= w[1].start, "overlapping ranges {:?} and {:?}", w[0], w[1]);
    }
    for r in &ranges {
        assert!(r.start <= r.end && r.end <= payload.len(), "range {r:?} outside 0..{}", payload.len());
    }
    let base = payload.as_mut_ptr();
    // SAFETY: every range is inside `payload` and no two overlap (both checked above), so the
    // slices alias neither each other nor anything else for the borrow of `payload`.
    ranges.map(|r| unsafe { std::slice::from_raw_parts_mut(base.add(r.start), r.end - r.start) })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_tile_the_payload_without_overlap() {
        let l = RolloutLayout { n_steps: 3, n_envs: 2, obs_dim: 4, critic_obs_dim: 5, act_dim: 1, n_reward_terms: 2 };
        let mut end = 0;
        for f in Field::ALL {
            assert_eq!(l.offset(f), end, "{f:?}");
            end += l.width(f) * 6;
        }
        assert_eq!(end, l.len());
        assert_eq!(l.step_range(Field::Obs, 2), 16..24);
    }

    #[test]
    #[should_panic(expected = "overlapping")]
    fn overlapping_ranges_are_refused() {
        let mut xs = [0f32; 10];
        let _ = disjoint_mut(&mut xs, [0..5, 4..6]);
    }

    #[test]
    fn the_hash_changes_with_any_width() {
        let a = RolloutLayout { n_steps: 3, n_envs: 2, obs_dim: 4, critic_obs_dim: 5, act_dim: 1, n_reward_terms: 2 };
        let b = RolloutLayout { obs_dim: 5, ..a };
        let c = RolloutLayout { n_envs: 3, ..a };
        assert_ne!(a.hash(), b.hash());
        assert_ne!(a.hash(), c.hash());
    }
}
