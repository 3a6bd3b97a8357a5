//! The bus: the SDK's iceoryx2 services and ports ([`robel_sm::bus`]: one
//! publish-subscribe service per datum, `robel/<instance>/<datum>`, paired
//! with an event service for wake-ups; typed and type-erased ports; the
//! quality of service; isolation by prefix and stale-node cleanup), plus
//! what only the executive needs: event wake-ups into tokio ([`Wakeup`]).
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

mod wakeup;

pub use robel_sm::bus::*;
pub use wakeup::Wakeup;
