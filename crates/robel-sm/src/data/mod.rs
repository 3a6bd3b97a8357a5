//! Typed messages exchanged between sm functions.
//!
//! Every message is `#[repr(C)]`, `Copy` and [`ZeroCopySend`], so it travels
//! through iceoryx2 shared memory without serialization and a process outside
//! the daemon (a hardware driver, a recorder) can publish or read it with the
//! same layout. Every message carries `stamp_ns`, the time of the clock that
//! produced it (virtual or real), in nanoseconds. Units are in field names.
//!
//! Every message also has a JSON form and a JSON Schema (serde and schemars
//! derives; non-finite floats as strings, see [`json_float`]), for
//! recordings and logs.
//!
//! This module owns the layouts, the datum names and the one list of
//! message types ([`for_each_datum!`](crate::for_each_datum)); it imports
//! nothing else from the crate.

mod band;
mod contact;
mod datum;
mod goal;
pub mod json_float;
mod laser;
mod motion;
mod odometry;
mod pose;
mod speed;
mod waypoints;

pub use band::{ElasticBand, BAND_CAPACITY};
pub use contact::Bumper;
pub use datum::{Datum, DATUM_NAMES};
pub use goal::Goal;
pub use laser::{LaserScan, LASER_BEAMS};
pub use motion::Motion;
pub use odometry::{OdoPose, WheelEncoders};
pub use pose::{GroundTruth, Pose, PoseEstimate};
pub use speed::SpeedRef;
pub use waypoints::{Waypoints, WAYPOINTS_CAPACITY};

pub use iceoryx2::prelude::ZeroCopySend;

/// Copies `src` into the front of `dst` and returns how many entries are
/// used: all of `src` when it fits, else `dst.len()` entries taken evenly
/// along it, both ends kept (a path or a band thinned to a message's
/// fixed capacity).
fn thin_into<T: Copy>(src: &[T], dst: &mut [T]) -> usize {
    let (n, cap) = (src.len(), dst.len());
    if n <= cap {
        dst[..n].copy_from_slice(src);
        return n;
    }
    for (i, d) in dst.iter_mut().enumerate() {
        *d = src[i * (n - 1) / (cap - 1)];
    }
    cap
}

#[cfg(test)]
mod layout_tests {
    //! The layouts documented in docs/devices.md ("Wire layout of every
    //! message"), which C, C++ and Python authors rely on.
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn every_message_has_its_documented_size_alignment_and_offsets() {
        assert_eq!((size_of::<Pose>(), align_of::<Pose>()), (24, 8));
        assert_eq!((size_of::<LaserScan>(), align_of::<LaserScan>()), (1472, 8));
        assert_eq!(offset_of!(LaserScan, ranges_m), 24);
        assert_eq!((size_of::<WheelEncoders>(), offset_of!(WheelEncoders, right_m)), (24, 16));
        assert_eq!((size_of::<PoseEstimate>(), offset_of!(PoseEstimate, covariance)), (112, 32));
        assert_eq!(offset_of!(PoseEstimate, confidence), 104);
        assert_eq!((size_of::<OdoPose>(), offset_of!(OdoPose, travelled_m)), (128, 120));
        assert_eq!(size_of::<SpeedRef>(), 24);
        assert_eq!((size_of::<Waypoints>(), offset_of!(Waypoints, xy_m)), (1048, 24));
        assert_eq!((size_of::<Goal>(), offset_of!(Goal, x_m)), (40, 16));
        assert_eq!((size_of::<Bumper>(), offset_of!(Bumper, x_m)), (32, 16));
        assert_eq!((size_of::<Motion>(), offset_of!(Motion, stale)), (32, 24));
        assert_eq!((size_of::<GroundTruth>(), offset_of!(GroundTruth, v_mps)), (48, 32));
        assert_eq!((size_of::<ElasticBand>(), offset_of!(ElasticBand, bubbles)), (3096, 24));
    }
}
