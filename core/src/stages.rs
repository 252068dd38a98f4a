//! Where a worker's time goes, stage by stage (like rapier's `StagesCounters`): each chunk's
//! header carries the nanoseconds its worker spent per [`Stage`] on it, the learner sums them per
//! iteration into `stage/<name>_us` columns (µs per env step) and its progress line.

use std::time::Instant;

/// One stage of a worker's policy step, and what surrounds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Actions → clipped, scaled joint targets; pushes.
    Actions,
    /// The physics substeps: the engine, the ball's losses and the per-substep finiteness guard.
    Physics,
    /// Reading each scene's state back from the engine.
    State,
    /// Building observations (actor and critic) from the state.
    Observe,
    /// Reward terms, episode bookkeeping.
    Reward,
    /// Resetting the envs whose episode ended (a fresh randomization draw).
    Reset,
    /// Actor inference (normaliser, MLP, sampling) and copying actions out.
    Infer,
    /// Loan, header, send, heartbeat: the transport's share of a chunk.
    Send,
    /// Waiting for fresh weights before the chunk (the policy-lag rule).
    Wait,
}

impl Stage {
    /// Every stage, in header order.
    pub const ALL: [Stage; 9] =
        [Stage::Actions, Stage::Physics, Stage::State, Stage::Observe, Stage::Reward, Stage::Reset, Stage::Infer, Stage::Send, Stage::Wait];
    /// Number of stages (the header's array length).
    pub const COUNT: usize = Self::ALL.len();

    /// The metric name (`stage/<name>_us`).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Stage::Actions => "actions",
            Stage::Physics => "physics",
            Stage::State => "state",
            Stage::Observe => "observe",
            Stage::Reward => "reward",
            Stage::Reset => "reset",
            Stage::Infer => "infer",
            Stage::Send => "send",
            Stage::Wait => "wait",
        }
    }
}

/// Nanoseconds per stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StageTimes {
    /// Indexed by `Stage as usize`.
    pub ns: [u64; Stage::COUNT],
}

impl StageTimes {
    /// Adds the time since `*since` to `stage` and moves `*since` to now (a lap timer).
    pub fn lap(&mut self, stage: Stage, since: &mut Instant) {
        let now = Instant::now();
        self.ns[stage as usize] += u64::try_from((now - *since).as_nanos()).unwrap_or(u64::MAX);
        *since = now;
    }

    /// Adds every stage of `other`.
    pub fn add(&mut self, other: &StageTimes) {
        for (a, b) in self.ns.iter_mut().zip(other.ns) {
            *a = a.saturating_add(b);
        }
    }

    /// Returns the times so far and starts again from zero.
    pub fn take(&mut self) -> StageTimes {
        std::mem::take(self)
    }

    /// Seconds in `stage`.
    #[must_use]
    pub fn seconds(&self, stage: Stage) -> f64 {
        self.ns[stage as usize] as f64 * 1e-9
    }

    /// `name=<µs per env step>` for each stage over `env_steps`, space-separated (log lines).
    #[must_use]
    pub fn per_step_line(&self, env_steps: u64) -> String {
        let n = env_steps.max(1) as f64;
        Stage::ALL.iter().map(|&s| format!("{}={:.1}", s.name(), self.seconds(s) * 1e6 / n)).collect::<Vec<_>>().join(" ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn laps_add_to_their_stage_and_take_starts_again() {
        let mut t = StageTimes::default();
        let mut since = Instant::now() - std::time::Duration::from_millis(3);
        t.lap(Stage::Physics, &mut since);
        t.lap(Stage::Reset, &mut since);
        assert!(t.seconds(Stage::Physics) >= 0.003);
        assert!(t.seconds(Stage::Reset) < t.seconds(Stage::Physics));
        let mut u = StageTimes::default();
        u.add(&t);
        u.add(&t);
        assert_eq!(u.ns[Stage::Physics as usize], 2 * t.ns[Stage::Physics as usize]);
        let taken = t.take();
        assert_eq!(2 * taken.ns[Stage::Reset as usize], u.ns[Stage::Reset as usize]);
        assert_eq!(t, StageTimes::default());
        assert!(u.per_step_line(1).starts_with("actions=0.0 physics="));
    }
}
