//! Planar poses, with and without uncertainty.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{json_float, ZeroCopySend};

/// A planar pose in the map frame: metres and radians (θ in (-π, π]).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::Pose")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.Pose")]
pub struct Pose {
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub x_m: f64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub y_m: f64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub theta_rad: f64,
}

impl Pose {
    pub const fn new(x_m: f64, y_m: f64, theta_rad: f64) -> Self {
        Self { x_m, y_m, theta_rad }
    }

    /// Euclidean distance between the positions, in metres.
    pub fn distance_to(&self, other: &Pose) -> f64 {
        (self.x_m - other.x_m).hypot(self.y_m - other.y_m)
    }
}

/// A localizer's estimate: the pose, its 3x3 covariance over (x, y, θ) in
/// row-major order (m², m·rad, rad²), and the localizer's own confidence in
/// the estimate, in [0, 1]. Datum `pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::PoseEstimate")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.PoseEstimate")]
pub struct PoseEstimate {
    pub stamp_ns: u64,
    pub pose: Pose,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub covariance: [f64; 9],
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub confidence: f64,
}

impl PoseEstimate {
    /// Position inaccuracy: the square root of the largest eigenvalue of the
    /// position block of the covariance, in metres (1-σ along the worst axis).
    pub fn position_sigma_m(&self) -> f64 {
        let (a, b, d) = (self.covariance[0], self.covariance[1], self.covariance[4]);
        let mean = 0.5 * (a + d);
        let spread = (0.25 * (a - d) * (a - d) + b * b).sqrt();
        (mean + spread).max(0.0).sqrt()
    }
}

/// The simulator's true pose of the robot, for scoring and plots only:
/// nothing in the control loop may read it. Datum `ground_truth`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::GroundTruth")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.GroundTruth")]
pub struct GroundTruth {
    pub stamp_ns: u64,
    pub pose: Pose,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub v_mps: f64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub omega_radps: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn position_sigma_is_the_worst_axis() {
        let p = PoseEstimate { covariance: [4.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.1], ..Default::default() };
        assert!((p.position_sigma_m() - 2.0).abs() < 1e-12);
    }
}
