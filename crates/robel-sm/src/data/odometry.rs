//! Wheel encoder readings and the dead-reckoning pose built from them.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{json_float, PoseEstimate, ZeroCopySend};

/// Cumulative distance travelled by each wheel since power-on, in metres,
/// as the encoders report it (drift and slip included). Datum `wheel_encoders`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::WheelEncoders")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.WheelEncoders")]
pub struct WheelEncoders {
    pub stamp_ns: u64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub left_m: f64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub right_m: f64,
}

/// The dead-reckoning pose of the odometry function, with its growing
/// covariance. Datum `odo_pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::OdoPose")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.OdoPose")]
pub struct OdoPose {
    pub stamp_ns: u64,
    pub estimate: PoseEstimate,
    /// Total distance integrated so far, in metres.
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub travelled_m: f64,
}
