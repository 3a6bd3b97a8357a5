//! Devices for a process driver: a driver function (`sick`, `odometry`,
//! `effector`) running as a process reads and drives its device over the
//! device services (`robel/<instance>/device/laser`, `device/encoders`,
//! `device/motors`), as it would on a real base. When the devices are the
//! simulator's, the executive serves them at the driver's steps: before a
//! step it publishes what the driver would have read at that instant, after
//! the step it hands the motor commands published to the simulated base. On
//! the virtual clock this is exactly what the in-process driver would have
//! read and commanded, so the run stays the same.

use robel_sm::bus::devices;

use crate::bus::{Bus, Publisher, Subscriber};
use crate::data::{LaserScan, SpeedRef, WheelEncoders};
use crate::device::{EncoderDevice, LaserDevice, MotorDevice};
use crate::error::Result;

/// The in-process devices a process driver claims, served on its device services.
#[derive(Default)]
pub struct DeviceBridge {
    laser: Option<(Box<dyn LaserDevice>, Publisher<LaserScan>)>,
    encoders: Option<(Box<dyn EncoderDevice>, Publisher<WheelEncoders>)>,
    motors: Option<(Box<dyn MotorDevice>, Subscriber<SpeedRef>)>,
}

impl DeviceBridge {
    /// No devices (a function that claims none, or devices served by a base).
    pub fn none() -> DeviceBridge {
        DeviceBridge::default()
    }

    pub fn with_laser(mut self, bus: &Bus, laser: Box<dyn LaserDevice>) -> Result<Self> {
        self.laser = Some((laser, bus.publisher_on(devices::LASER)?));
        Ok(self)
    }

    pub fn with_encoders(mut self, bus: &Bus, encoders: Box<dyn EncoderDevice>) -> Result<Self> {
        self.encoders = Some((encoders, bus.publisher_on(devices::ENCODERS)?));
        Ok(self)
    }

    pub fn with_motors(mut self, bus: &Bus, motors: Box<dyn MotorDevice>) -> Result<Self> {
        self.motors = Some((motors, bus.subscriber_on(devices::MOTORS)?));
        Ok(self)
    }

    /// Publishes what the devices give at `now_ns`.
    pub fn before_step(&mut self, now_ns: u64) -> Result<()> {
        if let Some((laser, port)) = &mut self.laser {
            if let Some(scan) = laser.read_scan(now_ns) {
                port.publish(&scan)?;
            }
        }
        if let Some((encoders, port)) = &mut self.encoders {
            port.publish(&encoders.read(now_ns))?;
        }
        Ok(())
    }

    /// Hands the motor commands published since the last call to the motors.
    pub fn after_step(&mut self, now_ns: u64) -> Result<()> {
        if let Some((motors, port)) = &mut self.motors {
            let mut commands = Vec::new();
            port.drain(|c| commands.push(*c))?;
            for c in commands {
                motors.command(c.stamp_ns.min(now_ns), c.v_mps, c.omega_radps);
            }
        }
        Ok(())
    }
}
