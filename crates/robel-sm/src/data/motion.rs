//! What the effector actually commands the wheels to do.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{json_float, ZeroCopySend};

/// The motion command sent to the base after acceleration limits, and
/// whether the effector stopped the robot because its speed reference went
/// stale (`stale` = 1). Datum `motion`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::Motion")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.Motion")]
pub struct Motion {
    pub stamp_ns: u64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub v_mps: f64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub omega_radps: f64,
    pub stale: u32,
    #[serde(skip)]
    pub _pad: u32,
}
