//! Typed messages exchanged between sm functions.
//!
//! Every message is `#[repr(C)]`, `Copy` and [`ZeroCopySend`], so it travels
//! through iceoryx2 shared memory without serialization and a process outside
//! the daemon (a hardware driver, a recorder) can publish or read it with the
//! same layout. Every message carries `stamp_ns`, the time of the clock that
//! produced it (virtual or real), in nanoseconds. Units are in field names.
//!
//! This module owns the layouts and the datum names; it imports nothing else
//! from the crate.

mod contact;
mod datum;
mod goal;
mod laser;
mod motion;
mod odometry;
mod pose;
mod speed;
mod waypoints;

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
