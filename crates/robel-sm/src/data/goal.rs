//! The navigation goal given by the task.

use super::ZeroCopySend;

/// A navigation goal in the map frame. `goal_id` changes with each new task;
/// `tolerance_m` is the distance at which the goal counts as reached.
/// Datum `goal`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("robel::Goal")]
pub struct Goal {
    pub stamp_ns: u64,
    pub goal_id: u32,
    pub _pad: u32,
    pub x_m: f64,
    pub y_m: f64,
    pub tolerance_m: f64,
}
