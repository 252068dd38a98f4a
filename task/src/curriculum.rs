//! The two-stage curriculum (paper §III-B): which stage a run starts in, the stage-2 task
//! settings, and the automatic switch — stage 1 → 2 once the stage-1 episode metrics have held
//! the config's thresholds for `sustain_iterations` learner iterations in a row.
//!
//! The learner owns the stage: it evaluates [`SwitchRule`] on its episode window every
//! iteration, and tags every weights broadcast with the stage (`WeightsHeader::task_stage`); a
//! worker that sees a new stage rebuilds its task settings from `[curriculum.stage2]` and starts
//! every episode afresh. The paper's manual switch is a new run of the stage-2 config from a
//! stage-1 checkpoint (`broker train --config configs/dribble-stage2.toml --init …`, or
//! `--stage 2` with this section).

use serde::{Deserialize, Serialize};

use crate::dribble::DribbleConfig;
use dribble_core::check::{check_range, err, ConfigError};

/// `[curriculum]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurriculumConfig {
    /// The stage the run starts in: 1 (`env.dribble`) or 2 (`curriculum.stage2`). Default 1.
    pub start_stage: u32,
    /// Switch from stage 1 to stage 2 on the thresholds below. Default false.
    pub auto_switch: bool,
    /// Threshold: mean episode length over the longest possible (`env.dribble.episode_s`) at
    /// least this (the robot stays up). Default 0.9.
    pub min_episode_fraction: f64,
    /// Threshold: mean robot–ball distance at the episode's end at most this, m (it reaches
    /// the ball). Default 0.6.
    pub max_end_distance: f64,
    /// Threshold: mean share of an episode with the ball in the camera's view at least this.
    /// Default 0.5.
    pub min_in_view_fraction: f64,
    /// The thresholds must hold this many iterations in a row. Default 10.
    pub sustain_iterations: u32,
    /// At the switch the policy's standard deviation is reset to this; 0 keeps it. Default 0.
    pub switch_std: f64,
    /// A config file whose `[env.dribble]` is stage 2's task; the broker reads it into
    /// `stage2` (so the run directory's config holds everything). "" = none.
    pub stage2_config: String,
    /// Stage 2's task settings (written by the broker from `stage2_config`, or by hand).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage2: Option<DribbleConfig>,
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        Self {
            start_stage: 1,
            auto_switch: false,
            min_episode_fraction: 0.9,
            max_end_distance: 0.6,
            min_in_view_fraction: 0.5,
            sustain_iterations: 10,
            switch_std: 0.0,
            stage2_config: String::new(),
            stage2: None,
        }
    }
}

impl CurriculumConfig {
    /// True when the run uses a second stage at all.
    #[must_use]
    pub fn staged(&self) -> bool {
        self.start_stage == 2 || self.auto_switch
    }

    /// The task settings of `stage` (1: `stage1`, the run's `env.dribble`).
    #[must_use]
    pub fn task<'a>(&'a self, stage: u32, stage1: &'a DribbleConfig) -> &'a DribbleConfig {
        match (stage, &self.stage2) {
            (2, Some(s2)) => s2,
            _ => stage1,
        }
    }

    /// Appends every value that is not allowed; `dribble` says whether the task is `dribble`
    /// (the only one with stages).
    pub fn validate(&self, dribble: bool, out: &mut Vec<ConfigError>) {
        if !(1..=2).contains(&self.start_stage) {
            out.push(err("curriculum.start_stage", self.start_stage, "1 or 2"));
        }
        check_range(out, "curriculum.min_episode_fraction", self.min_episode_fraction, 0.0, 1.0, "0 to 1");
        check_range(out, "curriculum.max_end_distance", self.max_end_distance, 0.0, 100.0, "0 to 100 m");
        check_range(out, "curriculum.min_in_view_fraction", self.min_in_view_fraction, 0.0, 1.0, "0 to 1");
        if !(1..=100_000).contains(&self.sustain_iterations) {
            out.push(err("curriculum.sustain_iterations", self.sustain_iterations, "1 to 100000"));
        }
        if !(self.switch_std == 0.0 || (self.switch_std.is_finite() && (0.01..=3.0).contains(&self.switch_std))) {
            out.push(err("curriculum.switch_std", self.switch_std, "0 (keep) or 0.01 to 3"));
        }
        if self.staged() {
            if !dribble {
                out.push(err("curriculum", "start_stage 2 or auto_switch", "only env.kind = \"dribble\" has stages"));
            } else if self.stage2.is_none() {
                out.push(err(
                    "curriculum.stage2",
                    "missing",
                    "stage 2's [env.dribble] settings: curriculum.stage2_config = \"configs/dribble-stage2.toml\" (the broker reads it) or a [curriculum.stage2] table",
                ));
            }
        }
        if let Some(s2) = &self.stage2 {
            let mut inner = Vec::new();
            s2.validate(&mut inner);
            out.extend(inner.into_iter().map(|e| ConfigError { field: e.field.replacen("env.dribble", "curriculum.stage2", 1), ..e }));
        }
    }

    /// The switch rule of these thresholds.
    #[must_use]
    pub fn rule(&self) -> SwitchRule {
        SwitchRule {
            min_episode_fraction: self.min_episode_fraction,
            max_end_distance: self.max_end_distance,
            min_in_view_fraction: self.min_in_view_fraction,
            sustain_iterations: self.sustain_iterations,
            held: 0,
        }
    }
}

/// What the switch reads each iteration: means over the learner's window of recent episodes
/// (NaN before the first episode).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageMetrics {
    /// Mean episode length over the longest possible.
    pub episode_fraction: f64,
    /// Mean robot–ball distance at the end, m.
    pub end_distance: f64,
    /// Mean in-view share.
    pub in_view_fraction: f64,
}

/// Stage 1 → 2 once every threshold has held `sustain_iterations` iterations in a row.
#[derive(Debug, Clone, PartialEq)]
pub struct SwitchRule {
    min_episode_fraction: f64,
    max_end_distance: f64,
    min_in_view_fraction: f64,
    sustain_iterations: u32,
    /// Iterations in a row the thresholds have held.
    held: u32,
}

impl SwitchRule {
    /// True when `m` meets every threshold (a NaN meets none).
    #[must_use]
    pub fn met(&self, m: &StageMetrics) -> bool {
        m.episode_fraction >= self.min_episode_fraction
            && m.end_distance <= self.max_end_distance
            && m.in_view_fraction >= self.min_in_view_fraction
    }

    /// Takes one iteration's metrics; true on the iteration the switch fires (once the
    /// thresholds have held `sustain_iterations` in a row; after that it keeps returning true).
    pub fn update(&mut self, m: &StageMetrics) -> bool {
        self.held = if self.met(m) { self.held + 1 } else { 0 };
        self.held >= self.sustain_iterations
    }

    /// Iterations in a row the thresholds have held.
    #[must_use]
    pub fn held(&self) -> u32 {
        self.held
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(fraction: f64, distance: f64, view: f64) -> StageMetrics {
        StageMetrics { episode_fraction: fraction, end_distance: distance, in_view_fraction: view }
    }

    #[test]
    fn the_switch_fires_on_the_iteration_the_thresholds_have_held_long_enough() {
        let cfg = CurriculumConfig { sustain_iterations: 3, ..CurriculumConfig::default() };
        let mut rule = cfg.rule();
        let good = m(0.95, 0.4, 0.8);
        // Before the first episode (NaN) and below each threshold: nothing.
        for bad in [m(f64::NAN, f64::NAN, f64::NAN), m(0.89, 0.4, 0.8), m(0.95, 0.61, 0.8), m(0.95, 0.4, 0.49)] {
            assert!(!rule.update(&bad), "{bad:?}");
            assert_eq!(rule.held(), 0);
        }
        assert!(!rule.update(&good) && !rule.update(&good));
        // A miss starts the count again.
        assert!(!rule.update(&m(0.5, 0.4, 0.8)));
        assert!(!rule.update(&good) && !rule.update(&good));
        assert!(rule.update(&good), "the third iteration in a row fires");
        // Exactly at the thresholds counts as met.
        let mut edge = CurriculumConfig { sustain_iterations: 1, ..CurriculumConfig::default() }.rule();
        assert!(edge.update(&m(0.9, 0.6, 0.5)));
    }

    #[test]
    fn a_staged_run_needs_the_dribble_task_and_stage_2_settings() {
        let mut out = Vec::new();
        let cfg = CurriculumConfig { auto_switch: true, ..CurriculumConfig::default() };
        cfg.validate(true, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].field, "curriculum.stage2");
        out.clear();
        cfg.validate(false, &mut out);
        assert!(out[0].allowed.contains("dribble"), "{}", out[0]);
        out.clear();
        let mut s2 = DribbleConfig { fov_scale: 7.0, ..DribbleConfig::default() };
        s2.stage = 2;
        let cfg = CurriculumConfig { start_stage: 2, stage2: Some(s2), ..CurriculumConfig::default() };
        cfg.validate(true, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].field, "curriculum.stage2.fov_scale", "the stage-2 table's errors name its own keys");
        assert_eq!(cfg.task(2, &DribbleConfig::default()).fov_scale, 7.0);
        assert_eq!(cfg.task(1, &DribbleConfig::default()).fov_scale, 2.0);
    }
}
