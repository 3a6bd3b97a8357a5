//! The speed reference a motion generator gives the effector.

use super::ZeroCopySend;

/// Linear and angular speed reference in the robot frame. Datum `speed_ref`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("robel::SpeedRef")]
pub struct SpeedRef {
    pub stamp_ns: u64,
    pub v_mps: f64,
    pub omega_radps: f64,
}
