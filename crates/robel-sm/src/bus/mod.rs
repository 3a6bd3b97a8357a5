//! The bus: one iceoryx2 publish-subscribe service per datum, named
//! `robel/<instance>/<datum>`, paired with an event service of the same name
//! for wake-ups. Typed ports ([`Publisher`], [`Subscriber`]) and their
//! type-erased forms, picked by datum name ([`input_port`], [`output_port`]).
//! Each [`Bus`] has an iceoryx2 prefix of its own so that instances and
//! tests never collide, and removes the stale resources of dead nodes when
//! it opens.
//!
//! Quality of service, the same for every service (an external process that
//! opens a service must use the same settings): history 1 (a late
//! subscriber gets the last sample), subscriber buffer 2 with safe overflow
//! (a slow reader loses old samples, never blocks the writer), up to 8
//! publishers and 32 subscribers; event services up to 32 notifiers and 32
//! listeners. See [`qos`].
//!
//! ```no_run
//! use robel_sm::bus::Bus;
//! use robel_sm::data::SpeedRef;
//! let bus = Bus::open("robot1", "robel_").unwrap();
//! let publisher = bus.publisher::<SpeedRef>().unwrap();
//! let mut subscriber = bus.subscriber::<SpeedRef>().unwrap();
//! publisher.publish(&SpeedRef { v_mps: 0.5, ..Default::default() }).unwrap();
//! assert!(subscriber.refresh().unwrap());
//! assert_eq!(subscriber.latest().unwrap().v_mps, 0.5);
//! ```

mod erased;
mod node;
mod port;
mod step_ports;

pub use erased::{input_port, output_port, InputPort, OutputPort};
pub use node::{remove_unused_prefix, Bus, BusStats, PrefixGuard};
pub use port::{qos, Publisher, Subscriber};
pub use step_ports::{PortInputs, PortSink};

/// The iceoryx2 service flavour used throughout: ports are `Send + Sync`, so
/// an actor's ports can be created on one thread and used on another.
pub type Service = iceoryx2::service::ipc_threadsafe::Service;

/// The iceoryx2 prefix of a robel instance: `robel_<instance>_`.
pub fn instance_prefix(instance: &str) -> String {
    format!("robel_{instance}_")
}

/// A process-unique iceoryx2 prefix, `robel_<tag>_<pid>_<n>_`, for a run that
/// must never share services with another (experiments, benches, tests).
pub fn unique_prefix(tag: &str) -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    format!("robel_{tag}_{}_{}_", std::process::id(), N.fetch_add(1, Ordering::Relaxed))
}

/// The services of a robot's devices, under `robel/<instance>/`: what a
/// base's drivers (or the simulator) serve and the driver sm functions
/// (`sick`, `odometry`, `effector`) read and drive. A base's drivers stamp
/// what they publish with `CLOCK_MONOTONIC` in nanoseconds
/// ([`monotonic_ns`]); docs/devices.md gives every layout and rate.
pub mod devices {
    /// Raw scans, [`LaserScan`](crate::data::LaserScan), at the sensor's rate.
    pub const LASER: &str = "device/laser";
    /// Cumulative wheel travel, [`WheelEncoders`](crate::data::WheelEncoders).
    pub const ENCODERS: &str = "device/encoders";
    /// The wheel command (v, ω) the base must follow, [`SpeedRef`](crate::data::SpeedRef).
    pub const MOTORS: &str = "device/motors";
    /// The bumper's contact state, [`Bumper`](crate::data::Bumper).
    pub const BUMPER: &str = "device/bumper";

    /// `CLOCK_MONOTONIC` now, in nanoseconds: the clock of device stamps,
    /// shared by every process of the machine.
    pub fn monotonic_ns() -> u64 {
        let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: clock_gettime writes the timespec it is given and nothing else.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut t) };
        t.tv_sec as u64 * 1_000_000_000 + t.tv_nsec as u64
    }
}
