//! Whether a base's drivers are alive: the robot's own subscriptions to
//! the device services it reads (laser, encoders, bumper), polled whether
//! or not a navigation runs, so a daemon reports a missing device while
//! idle too. The motors have no feedback service: a base that stopped
//! reading them shows as its encoders going silent.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::bus::{devices, Bus, Subscriber};
use crate::data::{Bumper, LaserScan, WheelEncoders};
use crate::device::{DeviceBinding, DeviceChoice};
use crate::error::Result;

/// A device's presence as last polled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Presence {
    /// Nothing was ever published on the service.
    NeverSeen,
    Present,
    /// Silent for longer than the timeout.
    Missing,
}

/// One device's line in the robot's status.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeviceStatus {
    pub service: String,
    pub state: Presence,
    /// Seconds since the last sample (None before the first).
    pub silent_s: Option<f64>,
}

/// A change of presence: `device` went missing or came back.
#[derive(Debug, Clone, PartialEq)]
pub struct PresenceChange {
    pub device: &'static str,
    pub present: bool,
    pub message: String,
}

enum Port {
    Laser(Box<Subscriber<LaserScan>>),
    Encoders(Subscriber<WheelEncoders>),
    Bumper(Subscriber<Bumper>),
}

impl Port {
    fn fresh(&mut self) -> Result<bool> {
        Ok(match self {
            Port::Laser(p) => p.drain(|_| {})? > 0,
            Port::Encoders(p) => p.drain(|_| {})? > 0,
            Port::Bumper(p) => p.drain(|_| {})? > 0,
        })
    }

    fn service(&self) -> &str {
        match self {
            Port::Laser(p) => p.service_name(),
            Port::Encoders(p) => p.service_name(),
            Port::Bumper(p) => p.service_name(),
        }
    }
}

struct Watched {
    device: &'static str,
    port: Port,
    last_seen: Option<Instant>,
    state: Presence,
}

/// Watches the external devices of a robot.
pub struct DeviceMonitor {
    watched: Vec<Watched>,
    timeout: Duration,
    opened: Instant,
}

impl DeviceMonitor {
    /// Subscribes to the services of the devices `choice` makes external.
    pub fn open(bus: &Bus, choice: &DeviceChoice) -> Result<DeviceMonitor> {
        let mut watched = Vec::new();
        let mut watch =
            |device, port| watched.push(Watched { device, port, last_seen: None, state: Presence::NeverSeen });
        if choice.laser == DeviceBinding::External {
            watch("laser", Port::Laser(Box::new(bus.subscriber_on(devices::LASER)?)));
        }
        if choice.encoders == DeviceBinding::External {
            watch("encoders", Port::Encoders(bus.subscriber_on(devices::ENCODERS)?));
        }
        if choice.bumper == DeviceBinding::External {
            watch("bumper", Port::Bumper(bus.subscriber_on(devices::BUMPER)?));
        }
        let timeout = Duration::from_secs_f64(choice.external_timeout_s);
        Ok(DeviceMonitor { watched, timeout, opened: Instant::now() })
    }

    /// Reads what arrived; returns the devices that went missing or came back.
    pub fn poll(&mut self) -> Vec<PresenceChange> {
        let now = Instant::now();
        let mut changes = Vec::new();
        for w in &mut self.watched {
            let fresh = match w.port.fresh() {
                Ok(f) => f,
                Err(e) => {
                    tracing::warn!(error = %e, service = w.port.service(), "polling a device");
                    false
                }
            };
            if fresh {
                w.last_seen = Some(now);
            }
            let silent = now.duration_since(w.last_seen.unwrap_or(self.opened));
            let state = match w.last_seen {
                None => Presence::NeverSeen,
                Some(_) if silent > self.timeout => Presence::Missing,
                Some(_) => Presence::Present,
            };
            let change = match (w.state, state) {
                (Presence::Present, Presence::Missing) => {
                    Some(format!("nothing on \"{}\" for {:.1} s", w.port.service(), silent.as_secs_f64()))
                }
                (Presence::Missing, Presence::Present) => Some(format!("\"{}\" publishes again", w.port.service())),
                _ => None,
            };
            if let Some(message) = change {
                changes.push(PresenceChange { device: w.device, present: state == Presence::Present, message });
            }
            w.state = state;
        }
        changes
    }

    /// Each watched device's presence, by name.
    pub fn report(&self) -> std::collections::BTreeMap<&'static str, DeviceStatus> {
        let now = Instant::now();
        self.watched
            .iter()
            .map(|w| {
                let status = DeviceStatus {
                    service: w.port.service().to_string(),
                    state: w.state,
                    silent_s: w.last_seen.map(|t| (now.duration_since(t).as_secs_f64() * 1e3).round() / 1e3),
                };
                (w.device, status)
            })
            .collect()
    }

    /// Whether every watched device is present.
    pub fn all_present(&self) -> bool {
        self.watched.iter().all(|w| w.state == Presence::Present)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bus::PrefixGuard;

    #[test]
    fn a_silent_device_goes_missing_and_comes_back() {
        let prefix = format!("robel_devmon_{}_", std::process::id());
        let _guard = PrefixGuard(prefix.clone());
        let bus = Bus::open("hil", &prefix).unwrap();
        let choice = DeviceChoice { external_timeout_s: 0.1, ..DeviceChoice::hardware(0.1) };
        let mut monitor = DeviceMonitor::open(&bus, &choice).unwrap();
        assert!(monitor.poll().is_empty());
        assert_eq!(monitor.report()["laser"].state, Presence::NeverSeen);
        let laser = bus.publisher_on::<LaserScan>(devices::LASER).unwrap();
        laser.publish(&LaserScan::default()).unwrap();
        assert!(monitor.poll().is_empty(), "the first sample is no change");
        assert_eq!(monitor.report()["laser"].state, Presence::Present);
        std::thread::sleep(Duration::from_millis(150));
        let changes = monitor.poll();
        assert_eq!(changes.len(), 1, "{changes:?}");
        assert!(!changes[0].present && changes[0].message.contains("robel/hil/device/laser"));
        assert_eq!(monitor.report()["laser"].state, Presence::Missing);
        assert_eq!(monitor.report()["encoders"].state, Presence::NeverSeen);
        laser.publish(&LaserScan::default()).unwrap();
        let changes = monitor.poll();
        assert!(changes.len() == 1 && changes[0].present && changes[0].device == "laser", "{changes:?}");
        assert!(!monitor.all_present(), "encoders and bumper were never seen");
    }
}
