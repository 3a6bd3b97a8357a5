//! The link between a Rust message type and the datum name used in
//! manifests, modalities and iceoryx2 service names.

use super::*;

/// A message type that travels on its own bus service, `robel/<instance>/<NAME>`.
pub trait Datum: ZeroCopySend + Copy + std::fmt::Debug + Default + Send + 'static {
    /// The datum name used in manifests (`needs`, `produces`) and service names.
    const NAME: &'static str;
    /// The clock time at which the message was produced, in nanoseconds.
    fn stamp_ns(&self) -> u64;
}

macro_rules! datum {
    ($ty:ty, $name:literal) => {
        impl Datum for $ty {
            const NAME: &'static str = $name;
            fn stamp_ns(&self) -> u64 {
                self.stamp_ns
            }
        }
    };
}

datum!(LaserScan, "laser_scan");
datum!(WheelEncoders, "wheel_encoders");
datum!(OdoPose, "odo_pose");
datum!(PoseEstimate, "pose");
datum!(SpeedRef, "speed_ref");
datum!(Waypoints, "waypoints");
datum!(Goal, "goal");
datum!(Bumper, "bumper");
datum!(Motion, "motion");
datum!(GroundTruth, "ground_truth");

/// Every datum name that has a message type in this crate.
pub const DATUM_NAMES: &[&str] = &[
    LaserScan::NAME,
    WheelEncoders::NAME,
    OdoPose::NAME,
    PoseEstimate::NAME,
    SpeedRef::NAME,
    Waypoints::NAME,
    Goal::NAME,
    Bumper::NAME,
    Motion::NAME,
    GroundTruth::NAME,
];
