//! The external laser: scans a driver process publishes on `device/laser`.

use std::time::{Duration, Instant};

use crate::bus::{Bus, Subscriber};
use crate::data::LaserScan;
use crate::device::LaserDevice;
use crate::error::{Error, Result};

/// The topic (service `robel/<instance>/device/laser`) a laser driver publishes `LaserScan`s on.
pub const DEVICE_LASER: &str = crate::bus::devices::LASER;

/// A laser whose scans a separate process publishes on [`DEVICE_LASER`].
/// Each read returns the newest scan published since the previous read.
/// When none has arrived for longer than the timeout (counted on the
/// caller's clock from the first read or the last scan), reads return
/// nothing and [`LaserDevice::fault`] says which service is silent.
pub struct ExternalLaser {
    port: Subscriber<LaserScan>,
    timeout_ns: u64,
    last_scan_ns: Option<u64>,
    first_read_ns: Option<u64>,
    fault: Option<String>,
}

impl ExternalLaser {
    /// Subscribes to the driver's service on `bus`.
    pub fn open(bus: &Bus, timeout: Duration) -> Result<ExternalLaser> {
        Ok(ExternalLaser {
            port: bus.subscriber_on::<LaserScan>(DEVICE_LASER)?,
            timeout_ns: timeout.as_nanos() as u64,
            last_scan_ns: None,
            first_read_ns: None,
            fault: None,
        })
    }

    /// The service read, `robel/<instance>/device/laser`.
    pub fn service_name(&self) -> &str {
        self.port.service_name()
    }
}

impl LaserDevice for ExternalLaser {
    fn read_scan(&mut self, now_ns: u64) -> Option<LaserScan> {
        self.first_read_ns.get_or_insert(now_ns);
        match self.port.refresh() {
            Err(e) => {
                self.fault = Some(format!("cannot read \"{}\": {e}", self.port.service_name()));
                None
            }
            Ok(true) => {
                self.last_scan_ns = Some(now_ns);
                self.fault = None;
                self.port.latest().copied()
            }
            Ok(false) => {
                let since = self.last_scan_ns.or(self.first_read_ns).unwrap_or(now_ns);
                let silent_ns = now_ns.saturating_sub(since);
                if silent_ns > self.timeout_ns {
                    self.fault = Some(format!(
                        "no scan on \"{}\" for {:.2} s (timeout {:.2} s){}: is the laser driver running?",
                        self.port.service_name(),
                        silent_ns as f64 * 1e-9,
                        self.timeout_ns as f64 * 1e-9,
                        if self.last_scan_ns.is_none() { ", none since it was opened" } else { "" }
                    ));
                }
                None
            }
        }
    }

    fn fault(&self) -> Option<String> {
        self.fault.clone()
    }
}

/// Waits until a laser driver has published on `bus`'s [`DEVICE_LASER`]
/// service, for at most `timeout`; the error names the service.
pub fn wait_for_laser_driver(bus: &Bus, timeout: Duration) -> Result<()> {
    let mut port = bus.subscriber_on::<LaserScan>(DEVICE_LASER)?;
    let started = Instant::now();
    loop {
        if port.refresh()? {
            return Ok(());
        }
        if started.elapsed() >= timeout {
            return Err(Error::Bus(format!(
                "no laser driver: nothing was published on \"{}\" within {:.1} s (start the driver, e.g. \
                 `robel-laser-replay FILE --instance {}`, or set [robot.devices] laser = \"sim\")",
                port.service_name(),
                timeout.as_secs_f64(),
                bus.instance()
            )));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::PrefixGuard;

    fn bus(tag: &str) -> (PrefixGuard, Bus) {
        let prefix = format!("robel_extlaser_{tag}_{}_", std::process::id());
        (PrefixGuard(prefix.clone()), Bus::open("hil", &prefix).unwrap())
    }

    #[test]
    fn reads_the_newest_scan_then_reports_a_silent_driver() {
        let (_guard, bus) = bus("newest");
        let driver = bus.publisher_on::<LaserScan>(DEVICE_LASER).unwrap();
        let mut laser = ExternalLaser::open(&bus, Duration::from_millis(500)).unwrap();
        assert!(laser.read_scan(0).is_none() && laser.fault().is_none());
        for k in 1..=2u64 {
            driver.publish(&LaserScan { stamp_ns: k, ..Default::default() }).unwrap();
        }
        assert_eq!(laser.read_scan(100_000_000).unwrap().stamp_ns, 2);
        assert!(laser.read_scan(200_000_000).is_none() && laser.fault().is_none());
        assert!(laser.read_scan(700_000_000).is_none());
        let why = laser.fault().expect("silent for 0.6 s");
        assert!(why.contains("robel/hil/device/laser") && why.contains("0.60 s"), "{why}");
        driver.publish(&LaserScan { stamp_ns: 3, ..Default::default() }).unwrap();
        assert_eq!(laser.read_scan(800_000_000).unwrap().stamp_ns, 3);
        assert!(laser.fault().is_none());
    }

    #[test]
    fn waiting_for_a_missing_driver_names_the_service() {
        let (_guard, bus) = bus("missing");
        let e = wait_for_laser_driver(&bus, Duration::from_millis(50)).unwrap_err().to_string();
        assert!(e.contains("robel/hil/device/laser") && e.contains("no laser driver"), "{e}");
        let driver = bus.publisher_on::<LaserScan>(DEVICE_LASER).unwrap();
        let publishing = std::thread::spawn(move || {
            for _ in 0..100 {
                driver.publish(&LaserScan::default()).unwrap();
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        wait_for_laser_driver(&bus, Duration::from_secs(2)).unwrap();
        publishing.join().unwrap();
    }
}
