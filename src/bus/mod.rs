//! The bus: one iceoryx2 publish-subscribe service per datum, named
//! `robel/<instance>/<datum>`, paired with an event service of the same name
//! for wake-ups. Typed ports ([`Publisher`], [`Subscriber`]), latest-sample
//! reads for cyclic actors, event wake-ups into tokio (`AsyncFd`) for
//! synchronous ones. Each [`Bus`] has an iceoryx2 prefix of its own so that
//! instances and tests never collide, and removes the stale resources of dead
//! nodes when it opens.
//!
//! Quality of service, the same for every datum (an external process that
//! opens a service must use the same settings): history 1 (a late
//! subscriber gets the last sample), subscriber buffer 2 with safe overflow
//! (a slow reader loses old samples, never blocks the writer), up to 8
//! publishers and 32 subscribers.
//!
//! ```no_run
//! use robel::bus::Bus;
//! use robel::data::SpeedRef;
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
mod wakeup;

pub use erased::{input_port, output_port, InputPort, OutputPort};
pub use node::{remove_unused_prefix, Bus, BusStats, PrefixGuard};
pub use port::{Publisher, Subscriber};
pub use wakeup::Wakeup;

/// The iceoryx2 service flavour used throughout: ports are `Send + Sync`, so
/// an actor's ports can be created on one thread and used on another.
pub type Service = iceoryx2::service::ipc_threadsafe::Service;
