//! Bumper / contact events.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{json_float, ZeroCopySend};

/// The bumper state: `contact` is 1 while the robot touches an obstacle;
/// `contacts` counts contact events since start; (`x_m`, `y_m`) is where the
/// last one happened (map frame). Datum `bumper`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::Bumper")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.Bumper")]
pub struct Bumper {
    pub stamp_ns: u64,
    pub contact: u32,
    pub contacts: u32,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub x_m: f64,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    pub y_m: f64,
}
