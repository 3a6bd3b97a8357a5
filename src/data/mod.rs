//! Typed messages exchanged between sm functions: the SDK's
//! ([`robel_sm::data`]), so that a driver or an external function built on
//! the SDK alone has the same layouts.
//!
//! Every message is `#[repr(C)]`, `Copy` and `ZeroCopySend`, so it travels
//! through iceoryx2 shared memory without serialization. Every message
//! carries `stamp_ns`, the time of the clock that produced it (virtual or
//! real), in nanoseconds. Units are in field names.

pub use robel_sm::data::*;

/// The covariance of a [`PoseEstimate`] as a nalgebra matrix (the SDK's
/// messages do not depend on nalgebra).
pub trait PoseCovariance {
    /// The covariance as a matrix.
    fn covariance_matrix(&self) -> nalgebra::Matrix3<f64>;
    /// Stores a covariance matrix (row-major).
    fn set_covariance(&mut self, p: &nalgebra::Matrix3<f64>);
}

impl PoseCovariance for PoseEstimate {
    fn covariance_matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::from_row_slice(&self.covariance)
    }

    fn set_covariance(&mut self, p: &nalgebra::Matrix3<f64>) {
        for r in 0..3 {
            for c in 0..3 {
                self.covariance[r * 3 + c] = p[(r, c)];
            }
        }
    }
}
