//! A planned path as a fixed-capacity list of waypoints.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{json_float, ZeroCopySend};

/// Largest number of waypoints a path carries.
pub const WAYPOINTS_CAPACITY: usize = 64;

/// A path in the map frame from (near) the robot to the goal, in metres.
/// Only the first `len` entries of `xy_m` are meaningful. `plan_id` changes
/// with every new plan; `goal_id` is the [`Goal`](super::Goal) it leads to;
/// `status` is 0 for a valid plan and 1 when no path exists. Datum `waypoints`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Serialize, Deserialize, JsonSchema)]
#[repr(C)]
#[type_name("robel::Waypoints")]
#[serde(deny_unknown_fields)]
#[schemars(title = "robel.Waypoints")]
pub struct Waypoints {
    pub stamp_ns: u64,
    pub plan_id: u32,
    pub status: u32,
    pub len: u32,
    pub goal_id: u32,
    #[serde(serialize_with = "json_float::ser", deserialize_with = "json_float::de")]
    #[schemars(schema_with = "json_float::schema::<[[f64; 2]; WAYPOINTS_CAPACITY]>")]
    pub xy_m: [[f64; 2]; WAYPOINTS_CAPACITY],
}

impl Default for Waypoints {
    fn default() -> Self {
        Self { stamp_ns: 0, plan_id: 0, status: 0, len: 0, goal_id: 0, xy_m: [[0.0; 2]; WAYPOINTS_CAPACITY] }
    }
}

impl Waypoints {
    pub const STATUS_OK: u32 = 0;
    pub const STATUS_NO_PATH: u32 = 1;

    /// The meaningful waypoints.
    pub fn as_slice(&self) -> &[[f64; 2]] {
        &self.xy_m[..self.len as usize]
    }

    /// Builds a path from points; extra points beyond the capacity are
    /// dropped from the middle so the path keeps its final point.
    pub fn from_points(stamp_ns: u64, plan_id: u32, points: &[[f64; 2]]) -> Self {
        let mut w = Self { stamp_ns, plan_id, ..Self::default() };
        w.len = super::thin_into(points, &mut w.xy_m) as u32;
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_paths_keep_both_ends() {
        let pts: Vec<[f64; 2]> = (0..200).map(|i| [i as f64, 0.0]).collect();
        let w = Waypoints::from_points(0, 1, &pts);
        assert_eq!(w.len as usize, WAYPOINTS_CAPACITY);
        assert_eq!(w.as_slice()[0], [0.0, 0.0]);
        assert_eq!(w.as_slice()[WAYPOINTS_CAPACITY - 1], [199.0, 0.0]);
    }
}
