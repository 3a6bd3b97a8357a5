//! The interfaces between device-driver sm functions and the hardware they
//! drive: a laser, wheel encoders, motors. The simulator implements them;
//! a real robot would implement them over its buses. Also the robot's
//! physical description, shared by the simulator and the sm functions.

use crate::data::{LaserScan, WheelEncoders};

/// A planar laser range finder.
pub trait LaserDevice: Send {
    /// The scan taken at `now_ns`, or `None` when the device has no new scan.
    fn read_scan(&mut self, now_ns: u64) -> Option<LaserScan>;

    /// Why the device gives no scans, when it is faulty (e.g. an external
    /// driver that stopped publishing); `None` while it works.
    fn fault(&self) -> Option<String> {
        None
    }
}

/// Wheel encoders of a differential-drive base.
pub trait EncoderDevice: Send {
    /// The cumulative wheel travel at `now_ns`.
    fn read(&mut self, now_ns: u64) -> WheelEncoders;
}

/// The motor controller of a differential-drive base.
pub trait MotorDevice: Send {
    /// Commands the base to move at (v, ω) from `now_ns` on.
    fn command(&mut self, now_ns: u64, v_mps: f64, omega_radps: f64);
}

/// The devices a robot offers to its driver functions. A device is taken by
/// the one function that claims it (the manifest's `resources.devices`).
#[derive(Default)]
pub struct Devices {
    pub laser: Option<Box<dyn LaserDevice>>,
    pub encoders: Option<Box<dyn EncoderDevice>>,
    pub motors: Option<Box<dyn MotorDevice>>,
}

/// Where a device's data come from: the simulator, or a separate process
/// publishing on the device's iceoryx2 service (docs/devices.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeviceBinding {
    #[default]
    Sim,
    External,
}

/// Which of a simulated robot's devices are external. Only the laser can
/// be: the simulated encoders and motors are the simulated base itself
/// (the motors move the robot whose pose the encoders integrate), so an
/// external one would drive or report a robot the simulator does not move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceChoice {
    pub laser: DeviceBinding,
    /// How long an external device may stay silent (and how long the robot
    /// waits for its first message at start) before it counts as missing.
    pub external_timeout_s: f64,
}

impl Default for DeviceChoice {
    fn default() -> Self {
        DeviceChoice { laser: DeviceBinding::Sim, external_timeout_s: 2.0 }
    }
}

impl DeviceChoice {
    /// Whether any device is external.
    pub fn any_external(&self) -> bool {
        self.laser == DeviceBinding::External
    }
}

/// Physical description of a differential-drive robot.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotSpec {
    /// Radius of the robot's circular footprint, metres.
    pub radius_m: f64,
    /// Distance between the wheels, metres.
    pub wheel_base_m: f64,
    pub max_v_mps: f64,
    pub max_omega_radps: f64,
    pub max_accel_mps2: f64,
    pub max_angular_accel_radps2: f64,
    /// Laser maximum range, metres.
    pub laser_range_max_m: f64,
}

impl Default for RobotSpec {
    fn default() -> Self {
        Self {
            radius_m: 0.3,
            wheel_base_m: 0.5,
            max_v_mps: 1.0,
            max_omega_radps: 1.5,
            max_accel_mps2: 0.8,
            max_angular_accel_radps2: 2.5,
            laser_range_max_m: 8.0,
        }
    }
}
