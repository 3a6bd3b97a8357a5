//! Stamps across the bridge. A ROS 2 message carries its driver's stamp
//! (`header.stamp`: the robot's system time, or simulated time); robel's
//! device services carry `CLOCK_MONOTONIC` ([`devices::monotonic_ns`]). The
//! bridge refuses a message whose ROS stamp is not after the previous one's
//! on the same topic ([`StampOrder`]: out of order, a repeat, a clock going
//! backwards) and stamps what it forwards with the monotonic time of its
//! arrival, strictly increasing ([`MonotonicStamper`]).
//!
//! [`devices::monotonic_ns`]: crate::bus::devices::monotonic_ns

use super::msgs::Time;

/// The last accepted ROS stamp of one topic.
#[derive(Debug, Clone, Default)]
pub struct StampOrder {
    last_ns: Option<i128>,
}

impl StampOrder {
    /// Accepts `stamp` when it is after the last accepted one.
    pub fn check(&mut self, stamp: Time) -> Result<(), String> {
        let t = stamp.as_ns();
        if let Some(last) = self.last_ns {
            if t <= last {
                return Err(format!(
                    "header.stamp {}.{:09} is not after the previous message's ({:.9} s): out of order or repeated",
                    stamp.sec,
                    stamp.nanosec,
                    last as f64 * 1e-9
                ));
            }
        }
        self.last_ns = Some(t);
        Ok(())
    }

    /// Forgets the last stamp (the driver restarted and its clock began again).
    pub fn reset(&mut self) {
        self.last_ns = None;
    }
}

/// Stamps forwarded messages with the monotonic clock, strictly increasing.
#[derive(Debug, Clone, Default)]
pub struct MonotonicStamper {
    last_ns: u64,
}

impl MonotonicStamper {
    /// A stamp for now (`now_ns`, monotonic), after every earlier one.
    pub fn stamp(&mut self, now_ns: u64) -> u64 {
        self.last_ns = now_ns.max(self.last_ns + 1);
        self.last_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_must_increase() {
        let mut o = StampOrder::default();
        assert!(o.check(Time { sec: 1, nanosec: 0 }).is_ok());
        assert!(o.check(Time { sec: 1, nanosec: 5 }).is_ok());
        assert!(o.check(Time { sec: 1, nanosec: 5 }).unwrap_err().contains("not after"));
        assert!(o.check(Time { sec: 0, nanosec: 9 }).is_err());
        assert!(o.check(Time { sec: 2, nanosec: 0 }).is_ok());
        o.reset();
        assert!(o.check(Time { sec: 0, nanosec: 1 }).is_ok());
    }

    #[test]
    fn forwarded_stamps_strictly_increase() {
        let mut s = MonotonicStamper::default();
        assert_eq!(s.stamp(100), 100);
        assert_eq!(s.stamp(100), 101);
        assert_eq!(s.stamp(50), 102);
        assert_eq!(s.stamp(500), 500);
    }
}
