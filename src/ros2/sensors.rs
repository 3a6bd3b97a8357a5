//! The robot's sensor topics to robel's device services, one message at a
//! time: `/scan` through [`laser::resample`] to `device/laser`, `/odom`
//! through [`WheelTravel`] to `device/encoders`, the bumper topic to
//! `device/bumper`. A message refused is counted with its reason and never
//! forwarded; what is forwarded is stamped with `CLOCK_MONOTONIC`.

use crate::bus::{devices, Publisher};
use crate::data::{Bumper, LaserScan as RobelScan, WheelEncoders};
use crate::error::Result;

use super::bridge::RobotGeometry;
use super::citizen::Planar;
use super::laser::{self, Mounting};
use super::msgs::{self, Time};
use super::odom::{Travel, WheelTravel};
use super::stamps::{MonotonicStamper, StampOrder};
use super::status::TopicCounts;

/// The device services the sensors are forwarded to.
pub struct SensorPorts {
    pub laser: Publisher<RobelScan>,
    pub encoders: Publisher<WheelEncoders>,
    pub bumper: Option<Publisher<Bumper>>,
}

/// The state of the forwarding: stamps seen, wheel travel, bumper contacts.
pub struct Sensors {
    ports: SensorPorts,
    mounting: Mounting,
    travel: WheelTravel,
    scan_order: StampOrder,
    odom_order: StampOrder,
    scan_stamp: MonotonicStamper,
    odom_stamp: MonotonicStamper,
    bumper_stamp: MonotonicStamper,
    contacts: u32,
    in_contact: bool,
    /// The latest odometry taken: its stamp and pose in the odom frame.
    pub last_odom: Option<(Time, Planar)>,
    /// Odometry poses that jumped: re-based, not taken as motion.
    pub odom_jumps: u64,
}

impl Sensors {
    pub fn new(ports: SensorPorts, mounting: Mounting, robot: RobotGeometry) -> Sensors {
        Sensors {
            ports,
            mounting,
            travel: WheelTravel::new(robot.wheel_base_m, robot.max_v_mps, robot.max_omega_radps),
            scan_order: StampOrder::default(),
            odom_order: StampOrder::default(),
            scan_stamp: MonotonicStamper::default(),
            odom_stamp: MonotonicStamper::default(),
            bumper_stamp: MonotonicStamper::default(),
            contacts: 0,
            in_contact: false,
            last_odom: None,
            odom_jumps: 0,
        }
    }

    /// One `/scan`: resampled and forwarded, or refused.
    pub fn scan(&mut self, s: &msgs::LaserScan, counts: &mut TopicCounts) -> Result<()> {
        counts.received += 1;
        let stamp_ns = self.scan_stamp.stamp(devices::monotonic_ns());
        match self.scan_order.check(s.header.stamp).and_then(|()| laser::resample(s, self.mounting, stamp_ns)) {
            Ok(scan) => {
                self.ports.laser.publish(&scan)?;
                counts.forwarded += 1;
            }
            Err(reason) => counts.refuse(reason),
        }
        Ok(())
    }

    /// One `/odom`: the wheel travel forwarded (unchanged after a jump), or refused.
    pub fn odom(&mut self, o: &msgs::Odometry, counts: &mut TopicCounts) -> Result<()> {
        counts.received += 1;
        let taken = self.odom_order.check(o.header.stamp).and_then(|()| self.travel.take(o));
        let (left_m, right_m) = match taken {
            Ok(Travel::Wheels { left_m, right_m }) => (left_m, right_m),
            Ok(Travel::Jump { left_m, right_m, moved_m, turned_rad, dt_s }) => {
                self.odom_jumps += 1;
                if self.odom_jumps == 1 || self.odom_jumps.is_multiple_of(100) {
                    tracing::warn!(
                        topic = counts.topic,
                        jumps = self.odom_jumps,
                        "the pose jumped {moved_m:.3} m and {turned_rad:.3} rad in {dt_s:.3} s: taken as no motion \
                         (re-based)"
                    );
                }
                (left_m, right_m)
            }
            Err(reason) => {
                counts.refuse(reason);
                return Ok(());
            }
        };
        let p = o.pose.pose;
        let yaw = p.orientation.yaw_rad().unwrap_or(0.0);
        self.last_odom = Some((o.header.stamp, (p.position.x, p.position.y, yaw)));
        let stamp_ns = self.odom_stamp.stamp(devices::monotonic_ns());
        self.ports.encoders.publish(&WheelEncoders { stamp_ns, left_m, right_m })?;
        counts.forwarded += 1;
        Ok(())
    }

    /// One bumper state (`std_msgs/Bool` has no stamp: arrival order is the order).
    pub fn bumper(&mut self, b: msgs::Bool, counts: &mut TopicCounts) -> Result<()> {
        let Some(out) = &self.ports.bumper else { return Ok(()) };
        counts.received += 1;
        if b.data && !self.in_contact {
            self.contacts += 1;
        }
        self.in_contact = b.data;
        let stamp_ns = self.bumper_stamp.stamp(devices::monotonic_ns());
        out.publish(&Bumper { stamp_ns, contact: b.data as u32, contacts: self.contacts, x_m: 0.0, y_m: 0.0 })?;
        counts.forwarded += 1;
        Ok(())
    }
}
