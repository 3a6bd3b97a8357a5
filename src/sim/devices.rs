//! The simulated devices: handles bound to a [`Simulation`] that implement
//! the device traits the driver sm functions use. Each call first advances
//! the simulation to the caller's time, so the result does not depend on
//! the order in which actors run within a tick.

use crate::data::{LaserScan, WheelEncoders};
use crate::device::{EncoderDevice, LaserDevice, MotorDevice};

use super::simulation::Simulation;

/// The simulated SICK-like laser.
pub struct SimLaser(Simulation);

/// The simulated wheel encoders.
pub struct SimEncoders(Simulation);

/// The simulated motor controller.
pub struct SimMotors(Simulation);

impl SimLaser {
    pub fn new(sim: Simulation) -> Self {
        Self(sim)
    }
}

impl SimEncoders {
    pub fn new(sim: Simulation) -> Self {
        Self(sim)
    }
}

impl SimMotors {
    pub fn new(sim: Simulation) -> Self {
        Self(sim)
    }
}

impl LaserDevice for SimLaser {
    fn read_scan(&mut self, now_ns: u64) -> Option<LaserScan> {
        self.0.read_scan(now_ns)
    }
}

impl EncoderDevice for SimEncoders {
    fn read(&mut self, now_ns: u64) -> WheelEncoders {
        self.0.read_encoders(now_ns)
    }
}

impl MotorDevice for SimMotors {
    fn command(&mut self, now_ns: u64, v_mps: f64, omega_radps: f64) {
        self.0.command(now_ns, v_mps, omega_radps);
    }
}
