//! Hardware in the loop: devices whose data come from a process outside the
//! robot (a real driver, or a replay of a recording) over iceoryx2.
//!
//! The seam is the device trait: [`ExternalLaser`] is a
//! [`LaserDevice`](crate::device::LaserDevice) that reads the newest scan a
//! driver published on `robel/<instance>/device/laser` ([`DEVICE_LASER`]),
//! with the `#[repr(C)]` layout of [`LaserScan`](crate::data::LaserScan)
//! and the bus's quality of service. The `sick` sm function runs unchanged
//! on top of it: it validates the driver's scans (NaN, out-of-range beams,
//! inconsistent angles) and publishes `laser_scan` as with the simulated
//! laser, so modalities and every consumer stay the same. A driver that
//! stops publishing makes `sick` fail with an error naming the service.
//!
//! [`ExternalEncoders`] and [`ExternalMotors`] do the same for the wheel
//! encoders (`device/encoders`) and the motors (`device/motors`), and
//! [`ExternalBumper`] is the always-running bumper driver of a base served
//! from outside (`device/bumper`). Every seam refuses, counts and never
//! forwards garbage (time going backwards, non-finite values, a fan of beams
//! that is not one), and reports a driver silent for longer than its
//! timeout ([`seam`]). A robot whose devices are all external runs no
//! simulator: `robel sim serve` or a real base serves them.
//!
//! `robel-laser-replay` (src/bin) is such a driver: it replays the laser
//! scans of an MCAP recording onto the service. docs/devices.md describes
//! the service for drivers written in other languages.

mod bumper;
mod encoders;
mod laser;
mod monitor;
mod motors;
pub mod seam;

pub use bumper::ExternalBumper;
pub use encoders::ExternalEncoders;
pub use laser::{wait_for_laser_driver, ExternalLaser, DEVICE_LASER};
pub use monitor::{DeviceMonitor, DeviceStatus, Presence, PresenceChange};
pub use motors::ExternalMotors;
