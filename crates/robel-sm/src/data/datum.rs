//! The link between a Rust message type and the datum name used in
//! manifests, modalities and iceoryx2 service names, and the one list of
//! every message type: [`for_each_datum!`](crate::for_each_datum).

use super::*;

/// A message type that travels on its own bus service, `robel/<instance>/<NAME>`.
pub trait Datum: ZeroCopySend + Copy + std::fmt::Debug + Default + Send + 'static {
    /// The datum name used in manifests (`needs`, `produces`) and service names.
    const NAME: &'static str;
    /// The clock time at which the message was produced, in nanoseconds.
    fn stamp_ns(&self) -> u64;
}

/// Calls `callback! { args [Type = "datum name", ...] }` with every message
/// type and its datum name, the one place they are listed. Code that turns a
/// datum name into a type (ports, recording, replay, copies of type-erased
/// values) matches on this list instead of keeping its own, so a new message
/// type is added here and nowhere else:
///
/// ```
/// macro_rules! names {
///     ([$($t:ty = $name:literal),*]) => { [$($name),*] };
/// }
/// let names: &[&str] = &robel_sm::for_each_datum!(names!());
/// assert_eq!(names[0], "laser_scan");
/// ```
#[macro_export]
macro_rules! for_each_datum {
    ($callback:ident ! ( $($args:tt)* )) => {
        $callback! { $($args)* [
            $crate::data::LaserScan = "laser_scan",
            $crate::data::WheelEncoders = "wheel_encoders",
            $crate::data::OdoPose = "odo_pose",
            $crate::data::PoseEstimate = "pose",
            $crate::data::SpeedRef = "speed_ref",
            $crate::data::Waypoints = "waypoints",
            $crate::data::Goal = "goal",
            $crate::data::Bumper = "bumper",
            $crate::data::Motion = "motion",
            $crate::data::GroundTruth = "ground_truth",
            $crate::data::ElasticBand = "band"
        ] }
    };
}

macro_rules! impl_datums {
    ([$($ty:ty = $name:literal),*]) => {
        $(
            impl Datum for $ty {
                const NAME: &'static str = $name;
                fn stamp_ns(&self) -> u64 {
                    self.stamp_ns
                }
            }
        )*

        /// Every datum name that has a message type in this crate.
        pub const DATUM_NAMES: &[&str] = &[$($name),*];
    };
}

crate::for_each_datum!(impl_datums!());
