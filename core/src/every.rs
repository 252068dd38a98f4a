//! Rate limiting for repeated reports ("still waiting for rollouts…"): at most one per period.

use std::time::{Duration, Instant};

/// Lets an action through at most once per `period`.
#[derive(Debug, Clone)]
pub struct Every {
    period: Duration,
    last: Option<Instant>,
}

impl Every {
    /// A limiter that lets the first call through, then one per `period`.
    #[must_use]
    pub fn new(period: Duration) -> Self {
        Self { period, last: None }
    }

    /// A limiter whose first call passes only after `period` (for "waiting for N s" reports).
    #[must_use]
    pub fn after(period: Duration) -> Self {
        Self { period, last: Some(Instant::now()) }
    }

    /// True (and the clock restarts) when `period` has passed since the last `true`.
    pub fn due(&mut self) -> bool {
        let now = Instant::now();
        if self.last.is_some_and(|t| now.duration_since(t) < self.period) {
            return false;
        }
        self.last = Some(now);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_call_passes_and_the_next_within_the_period_does_not() {
        let mut e = Every::new(Duration::from_secs(3600));
        assert!(e.due());
        assert!(!e.due());
        let mut later = Every::after(Duration::from_secs(3600));
        assert!(!later.due());
        let mut zero = Every::new(Duration::ZERO);
        assert!(zero.due() && zero.due());
    }
}
