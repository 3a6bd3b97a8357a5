//! Bumper / contact events.

use super::ZeroCopySend;

/// The bumper state: `contact` is 1 while the robot touches an obstacle;
/// `contacts` counts contact events since start; (`x_m`, `y_m`) is where the
/// last one happened (map frame). Datum `bumper`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("robel::Bumper")]
pub struct Bumper {
    pub stamp_ns: u64,
    pub contact: u32,
    pub contacts: u32,
    pub x_m: f64,
    pub y_m: f64,
}
