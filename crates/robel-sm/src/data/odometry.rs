//! Wheel encoder readings and the dead-reckoning pose built from them.

use super::{PoseEstimate, ZeroCopySend};

/// Cumulative distance travelled by each wheel since power-on, in metres,
/// as the encoders report it (drift and slip included). Datum `wheel_encoders`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("robel::WheelEncoders")]
pub struct WheelEncoders {
    pub stamp_ns: u64,
    pub left_m: f64,
    pub right_m: f64,
}

/// The dead-reckoning pose of the odometry function, with its growing
/// covariance. Datum `odo_pose`.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("robel::OdoPose")]
pub struct OdoPose {
    pub stamp_ns: u64,
    pub estimate: PoseEstimate,
    /// Total distance integrated so far, in metres.
    pub travelled_m: f64,
}
