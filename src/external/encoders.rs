//! The external wheel encoders: readings a base's driver publishes on `device/encoders`.

use std::sync::Arc;
use std::time::Duration;

use crate::bus::{devices, Bus, Subscriber};
use crate::data::WheelEncoders;
use crate::device::EncoderDevice;
use crate::error::Result;

use super::seam::{check_stamp, SeamStats, SilenceWatch};

/// Wheel encoders whose readings a separate process publishes on
/// `robel/<instance>/device/encoders`. Each read returns the newest reading
/// that passed the seam, as cumulative travel continuing from where the
/// robot last knew it:
/// - a reading with a non-finite travel, or a stamp not after the
///   previous one's, is refused, counted and never forwarded;
/// - a reading that jumps further than the base can move in the time since
///   the previous one (a driver restarted and counting from zero again, a
///   counter wrap) re-bases the count: the jump is not taken as motion;
/// - the first reading after a silence re-bases too: a base whose driver
///   stopped also stopped its motors (its watchdog), so it has not moved.
///
/// When no reading has come for longer than the timeout, [`EncoderDevice::fault`]
/// says which service is silent.
pub struct ExternalEncoders {
    port: Subscriber<WheelEncoders>,
    watch: SilenceWatch,
    stats: Arc<SeamStats>,
    /// The fastest a wheel can turn, m/s, with a margin.
    max_wheel_speed_mps: f64,
    /// The last raw reading taken.
    last_raw: Option<WheelEncoders>,
    /// Added to raw travel so that the output continues across re-bases.
    offset_m: [f64; 2],
    fault: Option<String>,
}

/// Travel a wheel may show between two readings beyond what its top speed
/// allows (slip, timer jitter), metres.
const JUMP_MARGIN_M: f64 = 0.05;

impl ExternalEncoders {
    /// Subscribes to the driver's service; `max_speed_mps` is the base's top
    /// wheel speed (the seam's bound on plausible motion).
    pub fn open(bus: &Bus, timeout: Duration, max_speed_mps: f64, stats: Arc<SeamStats>) -> Result<ExternalEncoders> {
        Ok(ExternalEncoders {
            port: bus.subscriber_on(devices::ENCODERS)?,
            watch: SilenceWatch::new(timeout),
            stats,
            max_wheel_speed_mps: 2.0 * max_speed_mps.max(0.1),
            last_raw: None,
            offset_m: [0.0, 0.0],
            fault: None,
        })
    }

    /// Takes one raw reading; `rebase` when the count must not be taken as motion.
    fn take(&mut self, raw: WheelEncoders, rebase: bool) -> std::result::Result<(), String> {
        if !(raw.left_m.is_finite() && raw.right_m.is_finite()) {
            return Err(format!(
                "fields 'left_m', 'right_m': expected finite travel, found {}, {}",
                raw.left_m, raw.right_m
            ));
        }
        check_stamp(self.last_raw.map(|r| r.stamp_ns), raw.stamp_ns)?;
        if let Some(last) = self.last_raw {
            let dt_s = (raw.stamp_ns - last.stamp_ns) as f64 * 1e-9;
            let bound = self.max_wheel_speed_mps * dt_s + JUMP_MARGIN_M;
            let jump = (raw.left_m - last.left_m).abs().max((raw.right_m - last.right_m).abs());
            if rebase || jump > bound {
                if !rebase {
                    tracing::warn!(
                        service = self.port.service_name(),
                        "the wheel travel jumped {jump:.3} m in {dt_s:.3} s (at most {bound:.3} m possible): re-based"
                    );
                }
                let continued = self.output(last);
                self.offset_m = [continued.left_m - raw.left_m, continued.right_m - raw.right_m];
            }
        }
        self.last_raw = Some(raw);
        Ok(())
    }

    fn output(&self, raw: WheelEncoders) -> WheelEncoders {
        WheelEncoders { left_m: raw.left_m + self.offset_m[0], right_m: raw.right_m + self.offset_m[1], ..raw }
    }
}

impl EncoderDevice for ExternalEncoders {
    fn read(&mut self, now_ns: u64) -> WheelEncoders {
        let mut readings = Vec::new();
        match self.port.drain(|r| readings.push(*r)) {
            Err(e) => self.fault = Some(format!("cannot read \"{}\": {e}", self.port.service_name())),
            Ok(_) => {
                let mut heard = false;
                for raw in readings {
                    let came_back = !heard && self.watch.heard(now_ns);
                    heard = true;
                    match self.take(raw, came_back) {
                        Ok(()) => self.stats.take(),
                        Err(why) => self.stats.refuse(self.port.service_name(), why),
                    }
                }
                self.fault = if heard { None } else { self.watch.quiet(now_ns, self.port.service_name(), "reading") };
            }
        }
        match self.last_raw {
            Some(raw) => WheelEncoders { stamp_ns: now_ns, ..self.output(raw) },
            None => WheelEncoders { stamp_ns: now_ns, ..Default::default() },
        }
    }

    fn fault(&self) -> Option<String> {
        self.fault.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::{PrefixGuard, Publisher};

    const MS: u64 = 1_000_000;

    fn open(tag: &str) -> (PrefixGuard, Publisher<WheelEncoders>, ExternalEncoders, Arc<SeamStats>) {
        let prefix = format!("robel_extenc_{tag}_{}_", std::process::id());
        let guard = PrefixGuard(prefix.clone());
        let bus = Bus::open("hil", &prefix).unwrap();
        let driver = bus.publisher_on(devices::ENCODERS).unwrap();
        let stats = SeamStats::shared();
        let enc = ExternalEncoders::open(&bus, Duration::from_millis(500), 1.0, stats.clone()).unwrap();
        (guard, driver, enc, stats)
    }

    fn reading(stamp_ms: u64, left_m: f64, right_m: f64) -> WheelEncoders {
        WheelEncoders { stamp_ns: stamp_ms * MS, left_m, right_m }
    }

    #[test]
    fn garbage_is_refused_and_counted_and_a_reset_is_not_motion() {
        let (_g, driver, mut enc, stats) = open("garbage");
        driver.publish(&reading(100, 1.0, 1.0)).unwrap();
        assert_eq!(enc.read(0).left_m, 1.0);
        driver.publish(&reading(120, f64::NAN, 1.0)).unwrap();
        assert_eq!(enc.read(20 * MS).left_m, 1.0);
        driver.publish(&reading(90, 1.01, 1.01)).unwrap();
        assert_eq!(enc.read(40 * MS).left_m, 1.0);
        assert_eq!(stats.report().refused, 2);
        assert!(stats.report().last_refusal.unwrap().contains("backwards"));
        // 20 ms later the driver counts from zero: re-based, no motion.
        driver.publish(&reading(140, 0.0, 0.0)).unwrap();
        assert_eq!(enc.read(60 * MS).left_m, 1.0);
        driver.publish(&reading(160, 0.01, 0.02)).unwrap();
        let r = enc.read(80 * MS);
        assert!((r.left_m - 1.01).abs() < 1e-12 && (r.right_m - 1.02).abs() < 1e-12, "{r:?}");
        assert!(enc.fault().is_none());
    }

    #[test]
    fn a_silent_driver_is_a_fault_and_its_return_rebases() {
        let (_g, driver, mut enc, _stats) = open("silent");
        driver.publish(&reading(0, 2.0, 2.0)).unwrap();
        enc.read(0);
        enc.read(400 * MS);
        assert!(enc.fault().is_none());
        enc.read(700 * MS);
        let why = enc.fault().expect("silent for 0.7 s");
        assert!(why.contains("robel/hil/device/encoders") && why.contains("0.70 s"), "{why}");
        // Back after 3 s with a count that moved less than the speed bound allows.
        driver.publish(&reading(3000, 2.5, 2.5)).unwrap();
        assert_eq!(enc.read(3000 * MS).left_m, 2.0);
        assert!(enc.fault().is_none());
    }
}
