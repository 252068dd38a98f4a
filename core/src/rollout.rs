//! The layout of one rollout chunk's `[f32]` payload: field after field, each `[T, E, width]`
//! row-major (time, env, feature). Workers write it in place; the learner views it in place.
//!
//! Every field is declared once, in the [`rollout_fields!`] invocation below: that one line
//! gives the [`Field`] variant, its stable name (which enters the layout hash), its width, a
//! slot in [`StepSlices`] (one step of a chunk, as the env and the worker fill it) and in
//! [`StepBuffers`] (the same, owned, for tests and playback). The learner copies every field
//! into its batch by iterating [`Field::ALL`], so adding a field needs no other plumbing.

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
    /// Reward terms reported per (step, env) (the task's names, `TaskSpec::reward_terms`).
    pub n_reward_terms: usize,
    /// Episode statistics reported per (step, env) (`TaskSpec::episode_metrics`).
    pub n_episode_metrics: usize,
}

/// How wide a field is per (step, env).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Width {
    /// One float.
    One,
    /// The actor observation width.
    Obs,
    /// The critic observation width.
    CriticObs,
    /// The action width.
    Act,
    /// The number of reward terms.
    RewardTerms,
    /// The number of episode metrics.
    EpisodeMetrics,
}

macro_rules! rollout_fields {
    ($( $(#[$doc:meta])* $variant:ident => $field:ident : $width:ident, )*) => {
        /// One field of the layout.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum Field {
            $( $(#[$doc])* $variant, )*
        }

        impl Field {
            /// Number of fields.
            pub const COUNT: usize = [$(stringify!($field)),*].len();
            /// Every field in payload order.
            pub const ALL: [Field; Field::COUNT] = [$(Field::$variant),*];

            /// Stable name (enters the layout hash).
            #[must_use]
            pub fn name(self) -> &'static str {
                match self { $( Field::$variant => stringify!($field), )* }
            }

            /// How wide the field is per (step, env).
            #[must_use]
            pub fn width(self) -> Width {
                match self { $( Field::$variant => Width::$width, )* }
            }
        }

        /// Every field of one step of a chunk (all envs), as mutable slices into the payload:
        /// the worker writes `obs`, `critic_obs` (through the env), `action` and `log_prob`; the
        /// env's `step` reads `action` and writes the rest.
        #[derive(Debug)]
        pub struct StepSlices<'a> {
            $( $(#[$doc])* pub $field: &'a mut [f32], )*
        }

        impl<'a> StepSlices<'a> {
            /// Step `t` of the chunk `payload` laid out by `layout`.
            pub fn of_step(payload: &'a mut [f32], layout: &RolloutLayout, t: usize) -> Self {
                let [$($field),*] = disjoint_mut(payload, Field::ALL.map(|f| layout.step_range(f, t)));
                Self { $($field),* }
            }
        }

        /// Owned buffers for one step of `n_envs` envs, for callers outside a rollout chunk
        /// (tests, playback, evaluation); the worker writes straight into the chunk instead.
        #[derive(Debug, Clone)]
        pub struct StepBuffers {
            $( $(#[$doc])* pub $field: Vec<f32>, )*
        }

        impl StepBuffers {
            /// Zeroed buffers for one step of `layout` (its `n_steps` is ignored).
            #[must_use]
            pub fn new(layout: &RolloutLayout) -> Self {
                Self { $( $field: vec![0.0; layout.n_envs * layout.width(Field::$variant)], )* }
            }

            /// The buffers as one step's slices.
            pub fn slices(&mut self) -> StepSlices<'_> {
                StepSlices { $( $field: &mut self.$field, )* }
            }
        }
    };
}

rollout_fields! {
    /// Actor observation before the step.
    Obs => obs: Obs,
    /// Critic observation before the step.
    CriticObs => critic_obs: CriticObs,
    /// Critic observation after the step, before any auto-reset (for bootstrapping).
    NextCriticObs => next_critic_obs: CriticObs,
    /// Action taken (unclipped policy sample).
    Action => action: Act,
    /// Log-probability of the action under the behaviour policy.
    LogProb => log_prob: One,
    /// Reward.
    Reward => reward: One,
    /// 1 if the episode terminated (no bootstrap).
    Terminated => terminated: One,
    /// 1 if the episode was truncated (time-out: bootstrap from `next_critic_obs`).
    Truncated => truncated: One,
    /// Episode return, written on the step an episode ends (else 0).
    EpisodeReturn => episode_return: One,
    /// Episode length, written on the step an episode ends (else 0).
    EpisodeLength => episode_length: One,
    /// The reward split into the task's terms (they sum to `reward`), for logging.
    RewardTerms => reward_terms: RewardTerms,
    /// The task's episode statistics, written on the step an episode ends (else 0).
    EpisodeMetrics => episode_metrics: EpisodeMetrics,
}

impl RolloutLayout {
    /// Width of `field` per (step, env).
    #[must_use]
    pub fn width(&self, field: Field) -> usize {
        match field.width() {
            Width::One => 1,
            Width::Obs => self.obs_dim,
            Width::CriticObs => self.critic_obs_dim,
            Width::Act => self.act_dim,
            Width::RewardTerms => self.n_reward_terms,
            Width::EpisodeMetrics => self.n_episode_metrics,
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
        let mut fields: Vec<(&str, usize)> = Field::ALL.iter().map(|f| (f.name(), self.width(*f))).collect();
        fields.push(("n_steps", self.n_steps));
        fields.push(("n_envs", self.n_envs));
        layout_hash(&fields)
    }
}

/// Splits `payload` into mutable slices over `ranges`, which must be in bounds and pairwise
/// disjoint (checked; panics otherwise). Lets a writer fill several fields of one loaned chunk.
pub fn disjoint_mut<const N: usize>(payload: &mut [f32], ranges: [std::ops::Range<usize>; N]) -> [&mut [f32]; N] {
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

    const L: RolloutLayout =
        RolloutLayout { n_steps: 3, n_envs: 2, obs_dim: 4, critic_obs_dim: 5, act_dim: 1, n_reward_terms: 2, n_episode_metrics: 1 };

    #[test]
    fn fields_tile_the_payload_without_overlap() {
        let mut end = 0;
        for f in Field::ALL {
            assert_eq!(L.offset(f), end, "{f:?}");
            end += L.width(f) * 6;
        }
        assert_eq!(end, L.len());
        assert_eq!(L.step_range(Field::Obs, 2), 16..24);
    }

    #[test]
    fn step_slices_are_the_step_ranges_of_the_payload() {
        let mut payload: Vec<f32> = (0..L.len()).map(|i| i as f32).collect();
        let s = StepSlices::of_step(&mut payload, &L, 1);
        let r = L.step_range(Field::RewardTerms, 1);
        assert_eq!(s.reward_terms.len(), 4);
        assert_eq!(s.reward_terms[0], r.start as f32);
        assert_eq!(s.critic_obs.len(), 10);
        let mut b = StepBuffers::new(&L);
        assert_eq!(b.slices().next_critic_obs.len(), 10);
    }

    #[test]
    #[should_panic(expected = "overlapping")]
    fn overlapping_ranges_are_refused() {
        let mut xs = [0f32; 10];
        let _ = disjoint_mut(&mut xs, [0..5, 4..6]);
    }

    #[test]
    fn the_hash_changes_with_any_width() {
        let b = RolloutLayout { obs_dim: 5, ..L };
        let c = RolloutLayout { n_envs: 3, ..L };
        assert_ne!(L.hash(), b.hash());
        assert_ne!(L.hash(), c.hash());
    }
}
