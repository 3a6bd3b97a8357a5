//! Hysteresis of the discretization: a stateful discretizer that moves a
//! control variable's level only when its value passes the threshold by a
//! margin, so a value hovering at a threshold does not make the control state
//! flicker at the control rate.
//!
//! From the previous level, a level higher up is reached when the value is at
//! least its threshold plus the margin, a level lower down when the value is
//! below its threshold minus the margin; otherwise the level stays. The first
//! observation (and margin 0) gives the plain thresholds.

use serde::{Deserialize, Serialize};

use super::{ControlConfig, ControlState, ControlVariables, Level, Thresholds};
use crate::{Error, Result};

/// Hysteresis margins, one per discretized variable, in the variable's unit
/// (0 = none: the plain thresholds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Margins {
    pub clutter: f64,
    pub angular: f64,
    pub inaccuracy_m: f64,
    pub confidence: f64,
    pub unmapped: f64,
}

impl Margins {
    /// No hysteresis anywhere.
    pub const NONE: Margins = Margins { clutter: 0.0, angular: 0.0, inaccuracy_m: 0.0, confidence: 0.0, unmapped: 0.0 };

    pub(super) fn validate(&self) -> Result<()> {
        for (key, v) in [
            ("clutter", self.clutter),
            ("angular", self.angular),
            ("inaccuracy_m", self.inaccuracy_m),
            ("confidence", self.confidence),
            ("unmapped", self.unmapped),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(format!("control.hysteresis.{key}: expected a number >= 0, found {v}")));
            }
        }
        Ok(())
    }
}

/// Measured on the paper's open hall (docs/control.md, "Hysteresis").
impl Default for Margins {
    fn default() -> Self {
        Margins { clutter: 0.02, angular: 1.5, inaccuracy_m: 0.02, confidence: 0.05, unmapped: 0.02 }
    }
}

/// The level of `value` given the previous level: a move away from
/// `previous` needs the value past the threshold by `margin`.
pub fn level_with_hysteresis(t: &Thresholds, previous: Option<Level>, margin: f64, value: f64) -> Level {
    let plain = t.level(value);
    match previous {
        None => plain,
        Some(p) if plain > p => t.level(value - margin).max(p),
        Some(p) if plain < p => t.level(value + margin).min(p),
        Some(p) => p,
    }
}

/// The previous levels of one navigation.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Discretizer {
    clutter: Option<Level>,
    angular: Option<Level>,
    inaccuracy: Option<Level>,
    confidence: Option<Level>,
    unmapped: Option<Level>,
}

impl Discretizer {
    /// Forgets the previous levels (at the start of a navigation).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// The control state of `v` with the configured margins; remembers its levels.
    pub fn discretize(&mut self, v: &ControlVariables, config: &ControlConfig) -> ControlState {
        let m = &config.hysteresis;
        let step = |t: &Thresholds, previous: &mut Option<Level>, margin: f64, value: f64| {
            let level = level_with_hysteresis(t, *previous, margin, value);
            *previous = Some(level);
            level
        };
        let mut state = ControlState::from_variables(v, config);
        state.clutter = step(&config.clutter, &mut self.clutter, m.clutter, v.clutter);
        state.angular = step(&config.angular, &mut self.angular, m.angular, v.angular_variation);
        state.inaccuracy = step(&config.inaccuracy_m, &mut self.inaccuracy, m.inaccuracy_m, v.inaccuracy_m);
        state.confidence = step(&config.confidence, &mut self.confidence, m.confidence, v.confidence);
        state.unmapped = config.unmapped.zip(v.unmapped).map(|(t, u)| step(&t, &mut self.unmapped, m.unmapped, u));
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Level::*;

    #[test]
    fn a_value_hovering_within_the_margin_keeps_its_level() {
        let t = Thresholds::new(3.0, 7.0);
        let mut level = None;
        let mut levels = Vec::new();
        // the angular variation of an open hall: 2, 3, 2, 3, ... crossing the medium threshold each step
        for value in [2.0, 3.0, 2.0, 3.0, 3.5, 2.5, 4.0, 3.0, 2.5, 2.0, 1.5] {
            let l = level_with_hysteresis(&t, level, 1.0, value);
            level = Some(l);
            levels.push(l);
        }
        assert_eq!(levels, [Low, Low, Low, Low, Low, Low, Medium, Medium, Medium, Medium, Low]);
    }

    #[test]
    fn passing_by_the_margin_moves_and_may_skip_a_level() {
        let t = Thresholds::new(0.05, 0.15);
        assert_eq!(level_with_hysteresis(&t, Some(Low), 0.01, 0.059), Low);
        assert_eq!(level_with_hysteresis(&t, Some(Low), 0.01, 0.061), Medium);
        assert_eq!(level_with_hysteresis(&t, Some(Low), 0.01, 0.155), Medium, "past high, not by the margin");
        assert_eq!(level_with_hysteresis(&t, Some(Low), 0.01, 0.161), High);
        assert_eq!(level_with_hysteresis(&t, Some(High), 0.01, 0.145), High);
        assert_eq!(level_with_hysteresis(&t, Some(High), 0.01, 0.139), Medium);
        assert_eq!(level_with_hysteresis(&t, Some(High), 0.01, 0.03), Low);
        assert_eq!(level_with_hysteresis(&t, Some(Medium), 0.01, 0.045), Medium);
        assert_eq!(level_with_hysteresis(&t, Some(Medium), 0.01, 0.039), Low);
        assert_eq!(level_with_hysteresis(&t, None, 0.01, 0.051), Medium, "the first observation: plain thresholds");
    }

    #[test]
    fn margin_zero_gives_the_plain_thresholds() {
        let t = Thresholds::new(0.4, 0.75);
        for previous in [None, Some(Low), Some(Medium), Some(High)] {
            for i in 0..=100 {
                let value = i as f64 / 100.0;
                assert_eq!(level_with_hysteresis(&t, previous, 0.0, value), t.level(value), "{previous:?} {value}");
            }
        }
    }

    #[test]
    fn the_discretizer_remembers_each_variable_until_reset() {
        let config = ControlConfig { hysteresis: Margins { clutter: 0.01, ..Margins::NONE }, ..Default::default() };
        let v = |clutter: f64| ControlVariables {
            clutter,
            angular_variation: 0.0,
            inaccuracy_m: 0.0,
            confidence: 1.0,
            unmapped: None,
            route_areas_left: None,
            cell: None,
            colour: None,
            modality: None,
            invalid_beams: 0,
        };
        let mut d = Discretizer::default();
        assert_eq!(d.discretize(&v(0.049), &config).clutter, Low);
        assert_eq!(d.discretize(&v(0.055), &config).clutter, Low, "within the margin");
        assert_eq!(d.discretize(&v(0.061), &config).clutter, Medium);
        assert_eq!(d.discretize(&v(0.045), &config).clutter, Medium);
        d.reset();
        assert_eq!(d.discretize(&v(0.045), &config).clutter, Low, "a new navigation starts plain");
        assert_eq!(
            d.discretize(&v(0.045), &ControlConfig::default()),
            ControlState::from_variables(&v(0.045), &ControlConfig::default())
        );
    }
}
