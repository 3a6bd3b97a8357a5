//! The external motors: wheel commands published on `device/motors` for a base's driver.

use crate::bus::{devices, Bus, Publisher};
use crate::data::SpeedRef;
use crate::device::MotorDevice;
use crate::error::Result;

/// Motors driven by a separate process: each command is published on
/// `robel/<instance>/device/motors` as a [`SpeedRef`] stamped with the
/// caller's clock.
pub struct ExternalMotors {
    port: Publisher<SpeedRef>,
}

impl ExternalMotors {
    pub fn open(bus: &Bus) -> Result<ExternalMotors> {
        Ok(ExternalMotors { port: bus.publisher_on(devices::MOTORS)? })
    }
}

impl MotorDevice for ExternalMotors {
    fn command(&mut self, now_ns: u64, v_mps: f64, omega_radps: f64) {
        let command = SpeedRef { stamp_ns: now_ns, v_mps, omega_radps };
        if let Err(e) = self.port.publish(&command) {
            tracing::warn!(error = %e, service = self.port.service_name(), "commanding the motors");
        }
    }
}
