//! The external bumper: a base's contact sensor, read from `device/bumper`
//! and published as the `bumper` datum the supervisor watches.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use crate::actor::{Manifest, SmFunction, StepIo};
use crate::bus::{devices, Bus, Subscriber};
use crate::data::Bumper;
use crate::error::{Error, Result};

use super::seam::{check_stamp, SeamStats, SilenceWatch};

/// The bumper driver of a base served from outside: each step forwards the
/// newest contact state that passed the seam (a stamp after the previous
/// one's, `contact` 0 or 1, a finite position; anything else is refused and
/// counted), restamped on the robot's clock. A bumper silent for longer
/// than the timeout fails the step with the service's name; the robot then
/// has no collision sensing, which the supervisor reports as an actor fault.
pub struct ExternalBumper {
    port: Subscriber<Bumper>,
    watch: SilenceWatch,
    stats: Arc<SeamStats>,
    last_stamp_ns: Option<u64>,
}

impl ExternalBumper {
    pub fn open(bus: &Bus, timeout: Duration, stats: Arc<SeamStats>) -> Result<ExternalBumper> {
        Ok(ExternalBumper {
            port: bus.subscriber_on(devices::BUMPER)?,
            watch: SilenceWatch::new(timeout),
            stats,
            last_stamp_ns: None,
        })
    }

    /// The manifest of the always-running actor that runs it.
    pub fn manifest() -> Manifest {
        let text = "name = \"bumper\"\ndescription = \"The base's bumper, read from its device service.\"\n\
                    needs = []\nproduces = [\"bumper\"]\nmode = \"cyclic\"\nfrequency_hz = 50.0\n";
        Manifest::parse(Path::new("bumper.toml"), text).expect("the built-in manifest is valid")
    }

    fn check(&self, b: &Bumper) -> std::result::Result<(), String> {
        check_stamp(self.last_stamp_ns, b.stamp_ns)?;
        if b.contact > 1 {
            return Err(format!("field 'contact': expected 0 or 1, found {}", b.contact));
        }
        if !(b.x_m.is_finite() && b.y_m.is_finite()) {
            return Err(format!("fields 'x_m', 'y_m': expected a finite position, found {}, {}", b.x_m, b.y_m));
        }
        Ok(())
    }
}

impl SmFunction for ExternalBumper {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        let now = io.now_ns();
        let mut samples = Vec::new();
        self.port.drain(|b| samples.push(*b))?;
        let mut newest = None;
        for b in samples {
            match self.check(&b) {
                Ok(()) => {
                    self.last_stamp_ns = Some(b.stamp_ns);
                    self.stats.take();
                    newest = Some(b);
                }
                Err(why) => self.stats.refuse(self.port.service_name(), why),
            }
        }
        match newest {
            Some(b) => {
                self.watch.heard(now);
                io.publish(Bumper { stamp_ns: now, ..b });
                Ok(())
            }
            None => match self.watch.quiet(now, self.port.service_name(), "bumper state") {
                Some(why) => Err(Error::actor("bumper", format!("bumper device: {why}"))),
                None => Ok(()),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actor::MemoryIo;
    use crate::bus::PrefixGuard;

    #[test]
    fn forwards_valid_states_refuses_garbage_and_reports_silence() {
        let prefix = format!("robel_extbump_{}_", std::process::id());
        let _guard = PrefixGuard(prefix.clone());
        let bus = Bus::open("hil", &prefix).unwrap();
        let driver = bus.publisher_on::<Bumper>(devices::BUMPER).unwrap();
        let stats = SeamStats::shared();
        let mut bumper = ExternalBumper::open(&bus, Duration::from_millis(500), stats.clone()).unwrap();
        let mut io = MemoryIo::new();
        driver.publish(&Bumper { stamp_ns: 5, contact: 1, contacts: 1, x_m: 1.0, y_m: 2.0 }).unwrap();
        io.step(&mut bumper, 10).unwrap();
        assert_eq!(
            io.published::<Bumper>().unwrap(),
            Bumper { stamp_ns: 10, contact: 1, contacts: 1, x_m: 1.0, y_m: 2.0 }
        );
        driver.publish(&Bumper { stamp_ns: 6, contact: 7, ..Default::default() }).unwrap();
        io.step(&mut bumper, 20).unwrap();
        driver.publish(&Bumper { stamp_ns: 7, x_m: f64::NAN, ..Default::default() }).unwrap();
        io.step(&mut bumper, 30).unwrap();
        assert_eq!(io.all_published::<Bumper>().len(), 1, "garbage is never forwarded");
        assert_eq!((stats.report().taken, stats.report().refused), (1, 2));
        let e = io.step(&mut bumper, 600_000_000).unwrap_err().to_string();
        assert!(e.contains("robel/hil/device/bumper"), "{e}");
    }
}
