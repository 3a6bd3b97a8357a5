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

    /// Why the readings are not current, when the device is faulty (e.g. an
    /// external driver that stopped publishing); `None` while it works.
    fn fault(&self) -> Option<String> {
        None
    }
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum DeviceBinding {
    #[default]
    Sim,
    External,
}

/// Where each of the robot's devices comes from. Either the simulator runs
/// in the executive and only the laser may be external (a replayed or real
/// laser on a simulated base: the simulated encoders and motors *are* the
/// simulated base, so an external one would report or move a robot the
/// simulator does not move), or every device is external and no simulator
/// runs at all: a base's drivers (a real robot, or `robel sim serve`) serve
/// them on their device services.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceChoice {
    pub laser: DeviceBinding,
    pub encoders: DeviceBinding,
    pub motors: DeviceBinding,
    pub bumper: DeviceBinding,
    /// How long an external device may stay silent (and how long the robot
    /// waits for its first message at start) before it counts as missing.
    pub external_timeout_s: f64,
}

impl Default for DeviceChoice {
    fn default() -> Self {
        DeviceChoice {
            laser: DeviceBinding::Sim,
            encoders: DeviceBinding::Sim,
            motors: DeviceBinding::Sim,
            bumper: DeviceBinding::Sim,
            external_timeout_s: 2.0,
        }
    }
}

impl DeviceChoice {
    /// Every device external: the robot outside the executive (a hardware base).
    pub fn hardware(external_timeout_s: f64) -> DeviceChoice {
        let e = DeviceBinding::External;
        DeviceChoice { laser: e, encoders: e, motors: e, bumper: e, external_timeout_s }
    }

    /// Whether any device is external.
    pub fn any_external(&self) -> bool {
        self.bindings().iter().any(|(_, b)| *b == DeviceBinding::External)
    }

    /// Whether every device is external, so no simulator runs.
    pub fn all_external(&self) -> bool {
        self.bindings().iter().all(|(_, b)| *b == DeviceBinding::External)
    }

    /// Each device's name (as in `[robot.devices]`) and binding.
    pub fn bindings(&self) -> [(&'static str, DeviceBinding); 4] {
        [("laser", self.laser), ("encoders", self.encoders), ("motors", self.motors), ("bumper", self.bumper)]
    }

    /// Checks that the choice can be built: with a simulator only the laser
    /// may be external; the error names the device.
    pub fn check(&self) -> Result<(), String> {
        let t = self.external_timeout_s;
        if !(t.is_finite() && t > 0.0 && t <= 3600.0) {
            return Err(format!("external device timeout: expected 0 < seconds <= 3600, found {t}"));
        }
        if self.all_external() {
            return Ok(());
        }
        for (name, binding) in &self.bindings()[1..] {
            if *binding == DeviceBinding::External {
                return Err(format!(
                    "device \"{name}\" is external but others are simulated: the simulated encoders, motors and \
                     bumper are the simulated base itself, so either only the laser is external or every device \
                     is (a base served by its drivers, e.g. `robel sim serve`)"
                ));
            }
        }
        Ok(())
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

impl RobotSpec {
    /// The fastest a wheel can move, m/s: full speed while turning at full rate.
    pub fn max_wheel_speed_mps(&self) -> f64 {
        self.max_v_mps + self.max_omega_radps * self.wheel_base_m / 2.0
    }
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
