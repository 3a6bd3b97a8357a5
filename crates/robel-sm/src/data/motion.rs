//! What the effector actually commands the wheels to do.

use super::ZeroCopySend;

/// The motion command sent to the base after acceleration limits, and
/// whether the effector stopped the robot because its speed reference went
/// stale (`stale` = 1). Datum `motion`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("robel::Motion")]
pub struct Motion {
    pub stamp_ns: u64,
    pub v_mps: f64,
    pub omega_radps: f64,
    pub stale: u32,
    pub _pad: u32,
}
