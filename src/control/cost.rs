//! The cost of one observed transition (paper section 3.3.3): its traversal
//! time plus the control steps the modality needed on the way (each step
//! costing `control_step_cost_s`). The outcome is accounted for by the
//! transition's target (a failure is its own outcome, s' = failure); Σ
//! averages these costs per (s, a, s'), weighted by count.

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

/// C for one observation: `duration_s + control_step_cost_s · control_steps`, seconds.
pub fn transition_cost(t: &Traversal, config: &ControlConfig) -> Result<f64> {
    if !(t.duration_s.is_finite() && t.duration_s >= 0.0) {
        return Err(Error::invalid(format!("transition: duration {} s is not a finite number >= 0", t.duration_s)));
    }
    Ok(t.duration_s + config.control_step_cost_s * t.control_steps as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cost_adds_control_steps() {
        let c = ControlConfig { control_step_cost_s: 2.0, ..Default::default() };
        let t = Traversal { duration_s: 10.0, distance_m: 5.0, control_steps: 3 };
        assert_eq!(transition_cost(&t, &c).unwrap(), 16.0);
        assert_eq!(t.speed_mps(), 0.5);
        assert!(transition_cost(&Traversal { duration_s: f64::NAN, ..t }, &c).is_err());
    }
}
