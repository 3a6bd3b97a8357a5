//! The cost of one observed transition (paper section 3.3.3): its traversal
//! time, less the progress it made towards the goal valued at a reference
//! speed, plus the control steps the modality needed on the way (each step
//! costing `control_step_cost_s`):
//!
//! C = max(0, duration − progress / v_ref) + control_step_cost_s · steps
//!
//! With `reference_speed_mps` = v_ref at least the robot's top speed, C is
//! the time lost against driving straight at the goal at v_ref: summed over
//! a navigation it is the navigation's time less a constant (the initial
//! distance / v_ref), so minimizing it minimizes the time to the goal, and
//! it tells a modality that makes progress from one that merely keeps the
//! robot busy in a state. `reference_speed_mps = 0` gives the plain traversal
//! time. The outcome is accounted for by the transition's target (a failure
//! is its own outcome, s' = failure); Σ averages these costs per (s, a, s'),
//! weighted by count.

use super::ControlConfig;
use crate::{Error, Result};

/// What the supervisor measured while a modality took the robot from s to s'.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Traversal {
    /// Time from entering s to entering s' (or to the failure), seconds.
    pub duration_s: f64,
    /// Distance travelled, metres (recorded for the average speed; not part of the cost).
    pub distance_m: f64,
    /// Control steps during the transition: retries, replans, modality restarts.
    pub control_steps: u32,
    /// Reduction of the (estimated) distance to the goal, metres; negative when the robot moved away.
    pub progress_m: f64,
}

impl Traversal {
    /// The average speed of the transition, m/s (0 for an instantaneous one).
    pub fn speed_mps(&self) -> f64 {
        if self.duration_s > 0.0 {
            self.distance_m / self.duration_s
        } else {
            0.0
        }
    }
}

/// C for one observation (see the module doc), seconds.
pub fn transition_cost(t: &Traversal, config: &ControlConfig) -> Result<f64> {
    if !(t.duration_s.is_finite() && t.duration_s >= 0.0) {
        return Err(Error::invalid(format!("transition: duration {} s is not a finite number >= 0", t.duration_s)));
    }
    let credit = if config.reference_speed_mps > 0.0 && t.progress_m.is_finite() {
        t.progress_m / config.reference_speed_mps
    } else {
        0.0
    };
    Ok((t.duration_s - credit).max(0.0) + config.control_step_cost_s * t.control_steps as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cost_adds_control_steps() {
        let c = ControlConfig { control_step_cost_s: 2.0, ..Default::default() };
        let c = ControlConfig { reference_speed_mps: 0.0, ..c };
        let t = Traversal { duration_s: 10.0, distance_m: 5.0, control_steps: 3, progress_m: 4.0 };
        assert_eq!(transition_cost(&t, &c).unwrap(), 16.0);
        assert_eq!(t.speed_mps(), 0.5);
        assert!(transition_cost(&Traversal { duration_s: f64::NAN, ..t }, &c).is_err());
    }

    #[test]
    fn progress_is_credited_at_the_reference_speed() {
        let c = ControlConfig { control_step_cost_s: 0.0, reference_speed_mps: 1.0, ..Default::default() };
        let fast = Traversal { duration_s: 10.0, distance_m: 8.0, control_steps: 0, progress_m: 8.0 };
        let slow = Traversal { progress_m: 4.5, ..fast };
        let away = Traversal { progress_m: -2.0, ..fast };
        assert!((transition_cost(&fast, &c).unwrap() - 2.0).abs() < 1e-12);
        assert!((transition_cost(&slow, &c).unwrap() - 5.5).abs() < 1e-12);
        assert!((transition_cost(&away, &c).unwrap() - 12.0).abs() < 1e-12);
        let jump = Traversal { progress_m: 30.0, ..fast };
        assert_eq!(transition_cost(&jump, &c).unwrap(), 0.0, "never negative");
    }
}
