//! The external wheel encoders: readings a base's driver publishes on `device/encoders`.

use crate::bus::{devices, Bus, Subscriber};
use crate::data::WheelEncoders;
use crate::device::EncoderDevice;
use crate::error::Result;

/// Wheel encoders whose readings a separate process publishes on
/// `robel/<instance>/device/encoders`. Each read returns the newest reading
/// (zero travel before the first one).
pub struct ExternalEncoders {
    port: Subscriber<WheelEncoders>,
}

impl ExternalEncoders {
    pub fn open(bus: &Bus) -> Result<ExternalEncoders> {
        Ok(ExternalEncoders { port: bus.subscriber_on(devices::ENCODERS)? })
    }
}

impl EncoderDevice for ExternalEncoders {
    fn read(&mut self, now_ns: u64) -> WheelEncoders {
        if let Err(e) = self.port.refresh() {
            tracing::warn!(error = %e, service = self.port.service_name(), "reading the encoders");
        }
        self.port.latest().copied().unwrap_or(WheelEncoders { stamp_ns: now_ns, ..Default::default() })
    }
}
