//! What the envs did that a reader of `metrics.csv` should see — values clipped or clamped,
//! scenes rebuilt, pushes, episodes ended by the ball-lost rule — counted by each worker's env,
//! carried per chunk in `RolloutHeader::env_counts` and logged per iteration as
//! `counts/<name>` (the sum over the batch's chunks).

/// One counter; its index in [`EnvCounts::n`] is `self as usize`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EnvCount {
    /// Scenes reset because their state broke (NaN, explosion).
    BrokenResets,
    /// Action entries clipped to ±`action_clip`.
    ActionsClipped,
    /// Non-finite action entries, replaced by 0.
    ActionsNonFinite,
    /// Joint targets clamped to their joint's position limits (as deploy clamps them).
    TargetsClamped,
    /// Drawn actuation delays of a whole policy step or more, shortened to its last substep.
    DelaysShortened,
    /// Pushes applied to a base.
    Pushes,
    /// Dribble: episodes ended because the ball got farther than `ball_lost_distance`.
    BallLost,
    /// Dribble: episodes cut short, unreported, by a change of task settings (a stage switch).
    EpisodesRestarted,
    /// Dribble: commands turned within an episode (`command.turn_share`).
    CommandTurns,
    /// Dribble: episodes begun as turn drills (`drill.share`).
    TurnDrills,
    /// Dribble: policy steps on which the training aid turned a ball (`ball_assist_rad_s`).
    BallAssists,
    /// Dribble: random ball kicks applied in training (`ball_kick_probability`).
    BallKicks,
}

impl EnvCount {
    /// How many counters there are.
    pub const COUNT: usize = 12;
    /// Every counter, in index order.
    pub const ALL: [Self; Self::COUNT] = [
        Self::BrokenResets,
        Self::ActionsClipped,
        Self::ActionsNonFinite,
        Self::TargetsClamped,
        Self::DelaysShortened,
        Self::Pushes,
        Self::BallLost,
        Self::EpisodesRestarted,
        Self::CommandTurns,
        Self::TurnDrills,
        Self::BallAssists,
        Self::BallKicks,
    ];

    /// Its name in `metrics.csv` (after `counts/`).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::BrokenResets => "broken_resets",
            Self::ActionsClipped => "actions_clipped",
            Self::ActionsNonFinite => "actions_non_finite",
            Self::TargetsClamped => "targets_clamped",
            Self::DelaysShortened => "delays_shortened",
            Self::Pushes => "pushes",
            Self::BallLost => "ball_lost",
            Self::EpisodesRestarted => "episodes_restarted",
            Self::CommandTurns => "command_turns",
            Self::TurnDrills => "turn_drills",
            Self::BallAssists => "ball_assists",
            Self::BallKicks => "ball_kicks",
        }
    }
}

/// A value per [`EnvCount`].
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct EnvCounts {
    /// Indexed by `EnvCount as usize`.
    pub n: [u64; EnvCount::COUNT],
}

impl EnvCounts {
    /// Sets `c`.
    pub fn set(&mut self, c: EnvCount, v: u64) {
        self.n[c as usize] = v;
    }

    /// The value of `c`.
    #[must_use]
    pub fn get(&self, c: EnvCount) -> u64 {
        self.n[c as usize]
    }

    /// Adds `other` counter by counter.
    pub fn add(&mut self, other: &Self) {
        for (a, b) in self.n.iter_mut().zip(other.n) {
            *a = a.saturating_add(b);
        }
    }

    /// What was counted since `earlier` (both totals of one env).
    #[must_use]
    pub fn since(&self, earlier: &Self) -> Self {
        Self { n: std::array::from_fn(|k| self.n[k].saturating_sub(earlier.n[k])) }
    }

    /// `name=value` for every counter that is not 0 (a worker's exit line).
    #[must_use]
    pub fn line(&self) -> String {
        let parts: Vec<String> =
            EnvCount::ALL.iter().filter(|&&c| self.get(c) > 0).map(|&c| format!("{}={}", c.name(), self.get(c))).collect();
        if parts.is_empty() {
            "none".to_owned()
        } else {
            parts.join(" ")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_counter_has_its_index_and_a_distinct_name() {
        for (k, c) in EnvCount::ALL.iter().enumerate() {
            assert_eq!(*c as usize, k);
        }
        let mut names: Vec<&str> = EnvCount::ALL.iter().map(|c| c.name()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), EnvCount::COUNT);
    }

    #[test]
    fn deltas_add_up_to_the_totals() {
        let mut a = EnvCounts::default();
        a.set(EnvCount::Pushes, 3);
        let mut b = a;
        b.set(EnvCount::Pushes, 5);
        b.set(EnvCount::BallLost, 1);
        let d = b.since(&a);
        assert_eq!((d.get(EnvCount::Pushes), d.get(EnvCount::BallLost)), (2, 1));
        let mut sum = a;
        sum.add(&d);
        assert_eq!(sum, b);
        assert_eq!(d.line(), "pushes=2 ball_lost=1");
        assert_eq!(EnvCounts::default().line(), "none");
    }
}
