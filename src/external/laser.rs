//! The external laser: scans a driver process publishes on `device/laser`.

use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::bus::{Bus, Subscriber};
use crate::data::LaserScan;
use crate::device::LaserDevice;
use crate::error::{Error, Result};

use super::seam::{check_stamp, SeamStats, SilenceWatch};

/// The topic (service `robel/<instance>/device/laser`) a laser driver publishes `LaserScan`s on.
pub const DEVICE_LASER: &str = crate::bus::devices::LASER;

/// A laser whose scans a separate process publishes on [`DEVICE_LASER`].
/// Each read returns the newest scan published since the previous read,
/// once it passed the seam: a scan whose stamp is not after the previous
/// one's or whose angle and range fields do not describe the fan (see
/// [`LaserScan::geometry_error`]) is refused, counted and never forwarded
/// (per-beam problems, NaN or out-of-range ranges, are `sick`'s to turn
/// into "no return"). When no scan has arrived for longer than the timeout
/// (counted on the caller's clock from the first read or the last scan),
/// reads return nothing and [`LaserDevice::fault`] says which service is silent.
pub struct ExternalLaser {
    port: Subscriber<LaserScan>,
    watch: SilenceWatch,
    stats: Arc<SeamStats>,
    last_stamp_ns: Option<u64>,
    fault: Option<String>,
}

impl ExternalLaser {
    /// Subscribes to the driver's service on `bus`; `stats` counts what the seam takes and refuses.
    pub fn open(bus: &Bus, timeout: Duration, stats: Arc<SeamStats>) -> Result<ExternalLaser> {
        Ok(ExternalLaser {
            port: bus.subscriber_on::<LaserScan>(DEVICE_LASER)?,
            watch: SilenceWatch::new(timeout),
            stats,
            last_stamp_ns: None,
            fault: None,
        })
    }

    /// The service read, `robel/<instance>/device/laser`.
    pub fn service_name(&self) -> &str {
        self.port.service_name()
    }

    /// The newest scan published since the last read that passes the seam.
    fn newest_valid(&mut self) -> Result<Option<LaserScan>> {
        let mut scans = Vec::new();
        self.port.drain(|s| scans.push(*s))?;
        let mut newest = None;
        for scan in scans {
            let verdict =
                check_stamp(self.last_stamp_ns, scan.stamp_ns).and_then(|()| scan.geometry_error().map_or(Ok(()), Err));
            match verdict {
                Ok(()) => {
                    self.last_stamp_ns = Some(scan.stamp_ns);
                    self.stats.take();
                    newest = Some(scan);
                }
                Err(why) => self.stats.refuse(self.port.service_name(), why),
            }
        }
        Ok(newest)
    }
}

impl LaserDevice for ExternalLaser {
    fn read_scan(&mut self, now_ns: u64) -> Option<LaserScan> {
        match self.newest_valid() {
            Err(e) => {
                self.fault = Some(format!("cannot read \"{}\": {e}", self.port.service_name()));
                None
            }
            Ok(Some(scan)) => {
                self.watch.heard(now_ns);
                self.fault = None;
                Some(scan)
            }
            Ok(None) => {
                if let Some(why) = self.watch.quiet(now_ns, self.port.service_name(), "scan") {
                    self.fault = Some(why);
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
        let stats = SeamStats::shared();
        let mut laser = ExternalLaser::open(&bus, Duration::from_millis(500), stats.clone()).unwrap();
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
        assert_eq!(stats.report().taken, 3);
    }

    #[test]
    fn scans_going_back_in_time_or_with_a_bad_fan_are_refused_and_counted() {
        let (_guard, bus) = bus("garbage");
        let driver = bus.publisher_on::<LaserScan>(DEVICE_LASER).unwrap();
        let stats = SeamStats::shared();
        let mut laser = ExternalLaser::open(&bus, Duration::from_millis(500), stats.clone()).unwrap();
        driver.publish(&LaserScan { stamp_ns: 10, ..Default::default() }).unwrap();
        assert_eq!(laser.read_scan(1).unwrap().stamp_ns, 10);
        driver.publish(&LaserScan { stamp_ns: 9, ..Default::default() }).unwrap();
        assert!(laser.read_scan(2).is_none());
        driver.publish(&LaserScan { stamp_ns: 11, angle_increment_rad: f32::NAN, ..Default::default() }).unwrap();
        assert!(laser.read_scan(3).is_none());
        let r = stats.report();
        assert_eq!((r.taken, r.refused), (1, 2));
        assert!(r.last_refusal.unwrap().contains("angle_increment_rad"));
        driver.publish(&LaserScan { stamp_ns: 12, ..Default::default() }).unwrap();
        assert_eq!(laser.read_scan(4).unwrap().stamp_ns, 12);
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
