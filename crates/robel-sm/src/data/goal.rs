//! The navigation goal given by the task.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{json_float, ZeroCopySend};

/// A navigation goal in the map frame. `goal_id` changes with each new task;
/// `tolerance_m` is the distance at which the goal counts as reached.
/// Datum `goal`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::Goal")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.Goal")]
pub struct Goal {
    pub stamp_ns: u64,
    pub goal_id: u32,
    #[serde(skip)]
    pub _pad: u32,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub x_m: f64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub y_m: f64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub tolerance_m: f64,
}
