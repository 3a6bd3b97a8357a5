//! The speed reference a motion generator gives the effector.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{json_float, ZeroCopySend};

/// Linear and angular speed reference in the robot frame. Datum `speed_ref`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::SpeedRef")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.SpeedRef")]
pub struct SpeedRef {
    pub stamp_ns: u64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub v_mps: f64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub omega_radps: f64,
}
