//! The controller's configuration: discretization thresholds of the control
//! variables, the route-projection ratio K, the MDP's failure cost and
//! discount, the learning strategy and persistence cadence.
//!
//! Every key has a documented default (see `docs/control.md`); a TOML table
//! with unknown keys is an error naming the key.

use serde::{Deserialize, Serialize};

use super::{default_backoff_order, Level, Margins, KEY_FIELDS};
use crate::{Error, Result};

/// Two thresholds cutting a variable into three levels:
/// `value < medium` is low, `medium <= value < high` is medium, `value >= high` is high.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Thresholds {
    pub medium: f64,
    pub high: f64,
}

impl Thresholds {
    pub const fn new(medium: f64, high: f64) -> Self {
        Self { medium, high }
    }

    /// The level of a (finite) value.
    pub fn level(&self, value: f64) -> Level {
        if value >= self.high {
            Level::High
        } else if value >= self.medium {
            Level::Medium
        } else {
            Level::Low
        }
    }

    fn validate(&self, key: &str) -> Result<()> {
        if !(self.medium.is_finite() && self.high.is_finite() && self.medium <= self.high) {
            return Err(Error::invalid(format!(
                "control.{key}: thresholds must be finite with medium <= high, found medium = {}, high = {}",
                self.medium, self.high
            )));
        }
        Ok(())
    }
}

/// How the controller picks a modality while it learns (paper section 3.3.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum StrategyKind {
    /// A random modality is pursued until it succeeds or fails fatally, then another random one.
    InitialExpansion,
    /// The policy, except in states with too little data, where an untried or
    /// under-sampled modality is run without computing the policy.
    Normal,
}

/// Which modalities recovery may retry from the parent state of a failure (paper section 3.3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RecoveryRule {
    /// The paper's rule: only modalities never tried in that state of Σ. Once
    /// every modality was tried there, every failure there is global.
    Untried,
    /// Any modality not yet attempted from that state during this task:
    /// untried ones first, then the one least likely to fail there.
    Unattempted,
    /// Any modality that has not yet failed from that state during this
    /// task, in the same order.
    Unfailed,
}

/// The controller's parameters. Defaults are those of [`ControlConfig::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Levels of the cluttering (weighted mean nearness, in [0, 1]).
    pub clutter: Thresholds,
    /// Range at which an obstacle has zero nearness, metres.
    pub clutter_range_m: f64,
    /// Width (1-σ) of the dominant weight around the motion axis, radians.
    pub clutter_axis_width_rad: f64,
    /// Weight of the beams far from the motion axis, relative to the axis (1).
    pub clutter_side_weight: f64,
    /// Levels of the angular variation (range discontinuities per scan).
    pub angular: Thresholds,
    /// A jump between neighbouring beams is a discontinuity when it exceeds
    /// both this many metres and `jump_ratio` times the nearer range.
    pub jump_min_m: f64,
    pub jump_ratio: f64,
    /// Levels of the position inaccuracy (worst-axis 1-σ of the localizer), metres.
    pub inaccuracy_m: Thresholds,
    /// Levels of the localizer's confidence, in [0, 1].
    pub confidence: Thresholds,
    /// Levels of the share of nearby laser returns the map does not explain
    /// (see `control::unmapped_share`); absent (the default): the variable is
    /// not part of the control state, as in the paper.
    pub unmapped: Option<Thresholds>,
    /// Areas left on the route to the goal (colour runs of σ_r, the current
    /// one included), counted up to this cap; absent (the default): the
    /// variable is not part of the control state, as in the paper.
    pub route_areas: Option<u32>,
    /// Returns nearer than this count for `unmapped`, metres.
    pub unmapped_range_m: f64,
    /// A return is unmapped when the map's range along its bearing is longer by more than this, metres.
    pub unmapped_margin_m: f64,
    /// K: a path in Σ projects the route only if its cost is at least K · l_r (seconds per metre).
    pub route_cost_ratio: f64,
    /// F: the cost of a failure outcome and the cap of every state's value, seconds.
    pub failure_cost: f64,
    /// γ: discount of the successor's value (1 = stochastic shortest path).
    pub discount: f64,
    /// Value iteration stops when the largest change in a sweep is below this.
    pub tolerance: f64,
    /// Value iteration gives up after this many sweeps (the values are then reported as they are).
    pub max_sweeps: usize,
    /// Threads for the full sweeps of solves of at least 20,000 states (0 = one per core, 1 = serial).
    pub solve_threads: usize,
    /// Cost of one control step (a modality switch or retry inside a transition), seconds.
    pub control_step_cost_s: f64,
    /// v_ref: progress towards the goal is credited at this speed in a
    /// transition's cost (m/s; 0 = plain traversal time). See `control::transition_cost`.
    pub reference_speed_mps: f64,
    /// The learning strategy.
    pub strategy: StrategyKind,
    /// Under normal control, which modalities recovery retries (initial expansion retries any not yet attempted).
    pub recovery: RecoveryRule,
    /// Under normal control, a modality with fewer samples than this in the
    /// current state is run to gather statistics (1 = only untried modalities).
    pub min_samples: u64,
    /// A failure of a modality chosen less than this many seconds before is
    /// not charged to it in Σ (recovery goes on as usual). 0 (the default)
    /// charges every failure: the parent state's key names the modality
    /// switched from, so Σ learns that switching there failed; a grace
    /// period hid most failures from a controller that switches often.
    pub min_charged_attempt_s: f64,
    /// π does not switch away from a modality that has run less than this
    /// many seconds (since it was switched to or restarted): the decision at
    /// a control-state change keeps it, as `Reason::Held`. A failure ends
    /// the hold (recovery chooses as usual). 0 = switch at any decision.
    pub min_run_s: f64,
    /// The persistent automaton writes a snapshot (and truncates its journal) every this many transitions.
    pub snapshot_every: u64,
    /// Back-off for unseen states: the key fields dropped one after another,
    /// most specific first, to find the seen state that decides for a state Σ
    /// has no outcome for (see `control::find_proxy`); empty: no back-off (the
    /// paper's rule: an unseen state runs a random modality).
    pub backoff: Vec<String>,
    /// Back off also while Σ learns (the first visit of a never-seen state;
    /// later visits explore); false: only a frozen Σ backs off, a learning
    /// one explores unseen states as in the paper.
    pub backoff_learning: bool,
    /// Hysteresis margins of the discretized variables (0 = plain thresholds).
    pub hysteresis: Margins,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            clutter: Thresholds::new(0.05, 0.15),
            clutter_range_m: 3.0,
            clutter_axis_width_rad: 0.35,
            clutter_side_weight: 0.2,
            angular: Thresholds::new(3.0, 7.0),
            jump_min_m: 0.3,
            jump_ratio: 0.2,
            inaccuracy_m: Thresholds::new(0.15, 0.5),
            confidence: Thresholds::new(0.4, 0.75),
            unmapped: None,
            route_areas: None,
            unmapped_range_m: 4.0,
            unmapped_margin_m: 0.4,
            route_cost_ratio: 1.0,
            failure_cost: 200.0,
            discount: 1.0,
            tolerance: 1e-9,
            max_sweeps: 100_000,
            solve_threads: 0,
            control_step_cost_s: 1.0,
            reference_speed_mps: 1.0,
            strategy: StrategyKind::Normal,
            recovery: RecoveryRule::Unfailed,
            min_samples: 1,
            min_charged_attempt_s: 0.0,
            min_run_s: 0.0,
            snapshot_every: 100,
            backoff: default_backoff_order(),
            backoff_learning: false,
            hysteresis: Margins::default(),
        }
    }
}

impl ControlConfig {
    /// Parses a `[control]`-style TOML table (the whole text is the table), naming the file on error.
    pub fn from_toml(path: &std::path::Path, text: &str) -> Result<Self> {
        let config: ControlConfig = crate::error::parse_toml(path, text)?;
        config.validate().map_err(|e| Error::file(path, e.to_string()))?;
        Ok(config)
    }

    /// Checks ranges; the error names the key.
    pub fn validate(&self) -> Result<()> {
        self.clutter.validate("clutter")?;
        self.angular.validate("angular")?;
        self.inaccuracy_m.validate("inaccuracy_m")?;
        self.confidence.validate("confidence")?;
        if let Some(t) = &self.unmapped {
            t.validate("unmapped")?;
        }
        if self.route_areas == Some(0) {
            return Err(Error::invalid("control.route_areas: expected a cap of at least 1, found 0"));
        }
        let positive = [
            ("clutter_range_m", self.clutter_range_m),
            ("clutter_axis_width_rad", self.clutter_axis_width_rad),
            ("unmapped_range_m", self.unmapped_range_m),
            ("failure_cost", self.failure_cost),
            ("tolerance", self.tolerance),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(format!("control.{key}: expected a positive number, found {v}")));
            }
        }
        let non_negative = [
            ("clutter_side_weight", self.clutter_side_weight),
            ("jump_min_m", self.jump_min_m),
            ("jump_ratio", self.jump_ratio),
            ("route_cost_ratio", self.route_cost_ratio),
            ("control_step_cost_s", self.control_step_cost_s),
            ("unmapped_margin_m", self.unmapped_margin_m),
            ("min_charged_attempt_s", self.min_charged_attempt_s),
            ("min_run_s", self.min_run_s),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(format!("control.{key}: expected a number >= 0, found {v}")));
            }
        }
        if !(self.discount > 0.0 && self.discount <= 1.0) {
            return Err(Error::invalid(format!("control.discount: expected 0 < γ <= 1, found {}", self.discount)));
        }
        for (i, field) in self.backoff.iter().enumerate() {
            if !KEY_FIELDS.contains(&field.as_str()) {
                return Err(Error::invalid(format!(
                    "control.backoff: \"{field}\" is not a state-key field (expected one of {})",
                    KEY_FIELDS.join(", ")
                )));
            }
            if self.backoff[..i].contains(field) {
                return Err(Error::invalid(format!("control.backoff: \"{field}\" listed twice")));
            }
        }
        self.hysteresis.validate()?;
        if self.max_sweeps == 0 || self.snapshot_every == 0 {
            return Err(Error::invalid("control.max_sweeps and control.snapshot_every must be at least 1"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn defaults_validate_and_partial_toml_keeps_defaults() {
        ControlConfig::default().validate().unwrap();
        let c =
            ControlConfig::from_toml(Path::new("c.toml"), "failure_cost = 50.0\nstrategy = \"initial_expansion\"\n")
                .unwrap();
        assert_eq!(c.failure_cost, 50.0);
        assert_eq!(c.strategy, StrategyKind::InitialExpansion);
        assert_eq!(c.clutter, ControlConfig::default().clutter);
    }

    #[test]
    fn unknown_key_and_bad_range_are_named() {
        for (toml, named) in [
            ("clutter_rang_m = 3.0\n", "clutter_rang_m"),
            ("clutter = { medium = 0.5, high = 0.1 }\n", "control.clutter"),
            ("discount = 0.0\n", "discount"),
            ("unmapped = { medium = 0.5, high = 0.1 }\n", "control.unmapped"),
            ("unmapped_margin_m = -1.0\n", "unmapped_margin_m"),
            ("route_areas = 0\n", "control.route_areas"),
            ("backoff = [\"areas\", \"colours\"]\n", "control.backoff"),
            ("backoff = [\"areas\", \"areas\"]\n", "control.backoff"),
            ("hysteresis = { clutter = -0.1 }\n", "control.hysteresis.clutter"),
            ("hysteresis = { angle = 1.0 }\n", "angle"),
        ] {
            let e = ControlConfig::from_toml(Path::new("c.toml"), toml).unwrap_err().to_string();
            assert!(e.contains("c.toml") && e.contains(named), "{toml}: {e}");
        }
    }

    #[test]
    fn the_unmapped_variable_is_off_unless_configured() {
        assert_eq!(ControlConfig::default().unmapped, None);
        let c = ControlConfig::from_toml(Path::new("c.toml"), "unmapped = { medium = 0.1, high = 0.3 }\n").unwrap();
        assert_eq!(c.unmapped, Some(Thresholds::new(0.1, 0.3)));
    }

    #[test]
    fn backoff_and_hysteresis_are_on_by_default_and_can_be_turned_off() {
        let d = ControlConfig::default();
        assert_eq!(d.backoff[0], "areas");
        assert!(d.hysteresis.angular > 0.0);
        let off = ControlConfig::from_toml(
            Path::new("c.toml"),
            "backoff = []\nhysteresis = { clutter = 0.0, angular = 0.0, inaccuracy_m = 0.0, confidence = 0.0, unmapped = 0.0 }\n",
        )
        .unwrap();
        assert!(off.backoff.is_empty());
        assert_eq!(off.hysteresis, Margins::NONE);
        let some = ControlConfig::from_toml(Path::new("c.toml"), "hysteresis = { angular = 2.0 }\n").unwrap();
        assert_eq!(some.hysteresis, Margins { angular: 2.0, ..Margins::default() }, "the others keep their defaults");
    }

    #[test]
    fn thresholds_cut_three_levels() {
        let t = Thresholds::new(1.0, 2.0);
        assert_eq!(t.level(0.5), Level::Low);
        assert_eq!(t.level(1.0), Level::Medium);
        assert_eq!(t.level(2.5), Level::High);
    }
}
