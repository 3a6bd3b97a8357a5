//! Typed ports: a publisher that also wakes synchronous readers, and a
//! subscriber that keeps the latest sample.

use std::sync::atomic::Ordering;
use std::sync::Arc;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher as IoxPublisher;
use iceoryx2::port::subscriber::Subscriber as IoxSubscriber;

use super::node::BusStats;
use super::{Bus, Service};
use crate::data::Datum;
use crate::error::{Error, Result};

/// The quality of service of every robel service; a process outside robel
/// must open the services with exactly these settings.
pub mod qos {
    /// Samples a late subscriber receives on connecting.
    pub const HISTORY: usize = 1;
    /// Samples a subscriber holds; older ones are overwritten (safe overflow).
    pub const BUFFER: usize = 2;
    pub const MAX_PUBLISHERS: usize = 8;
    pub const MAX_SUBSCRIBERS: usize = 32;
    /// Notifiers and listeners of each event service.
    pub const MAX_EVENT_PORTS: usize = 32;
}
use qos::*;

fn bus_err(what: &str, datum: &str, e: impl std::fmt::Debug) -> Error {
    Error::Bus(format!("{what} of \"{datum}\": {e:?}"))
}

fn pubsub<T: Datum>(
    bus: &Bus,
    service: &str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Service, T, ()>> {
    bus.node()
        .service_builder(&bus.iceoryx_name(service)?)
        .publish_subscribe::<T>()
        .history_size(HISTORY)
        .subscriber_max_buffer_size(BUFFER)
        .enable_safe_overflow(true)
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .open_or_create()
        .map_err(|e| bus_err("service", service, e))
}

pub(super) fn event_service(
    bus: &Bus,
    datum: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Service>> {
    bus.node()
        .service_builder(&bus.iceoryx_name(datum)?)
        .event()
        .max_notifiers(MAX_EVENT_PORTS)
        .max_listeners(MAX_EVENT_PORTS)
        .open_or_create()
        .map_err(|e| bus_err("event service", datum, e))
}

/// Publishes samples of `T` and notifies the datum's listeners.
pub struct Publisher<T: Datum> {
    factory: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Service, T, ()>,
    port: IoxPublisher<Service, T, ()>,
    notifier: Notifier<Service>,
    stats: Arc<BusStats>,
    service: String,
}

impl<T: Datum> Publisher<T> {
    pub(super) fn create(bus: &Bus, service: &str) -> Result<Self> {
        let factory = pubsub::<T>(bus, service)?;
        let port = factory.publisher_builder().create().map_err(|e| bus_err("publisher", service, e))?;
        let notifier =
            event_service(bus, service)?.notifier_builder().create().map_err(|e| bus_err("notifier", service, e))?;
        Ok(Self { factory, port, notifier, stats: bus.stats().clone(), service: bus.service_name(service) })
    }

    /// How many subscribers the service has now (in any process).
    pub fn subscriber_count(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory;
        self.factory.dynamic_config().number_of_subscribers()
    }

    /// The full iceoryx2 service name (`robel/<instance>/<service>`).
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// Writes `value` straight into a loaned shared-memory sample, sends it
    /// and wakes the synchronous readers.
    pub fn publish(&self, value: &T) -> Result<()> {
        let sample = self.port.loan_uninit().map_err(|e| bus_err("loan", &self.service, e))?;
        sample.write_payload(*value).send().map_err(|e| bus_err("send", &self.service, e))?;
        self.notifier.notify().map_err(|e| bus_err("notify", &self.service, e))?;
        self.stats.published.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }

    /// Connects subscribers created since the last send and delivers them
    /// the history (the last sample), without sending anything new.
    pub fn update_connections(&self) -> Result<()> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.port.update_connections().map_err(|e| bus_err("update connections", &self.service, e))
    }
}

/// Receives samples of `T`, keeping the latest one.
pub struct Subscriber<T: Datum> {
    port: IoxSubscriber<Service, T, ()>,
    listener: Listener<Service>,
    latest: Option<T>,
    stats: Arc<BusStats>,
    service: String,
}

impl<T: Datum> Subscriber<T> {
    pub(super) fn create(bus: &Bus, service: &str) -> Result<Self> {
        let port =
            pubsub::<T>(bus, service)?.subscriber_builder().create().map_err(|e| bus_err("subscriber", service, e))?;
        let listener =
            event_service(bus, service)?.listener_builder().create().map_err(|e| bus_err("listener", service, e))?;
        Ok(Self { port, listener, latest: None, stats: bus.stats().clone(), service: bus.service_name(service) })
    }

    /// The full iceoryx2 service name (`robel/<instance>/<service>`).
    pub fn service_name(&self) -> &str {
        &self.service
    }

    /// Hands every sample that arrived since the last call to `each`, oldest
    /// first (at most the buffer's 2 per publisher: older ones were
    /// overwritten), and keeps the newest; returns how many arrived.
    pub fn drain(&mut self, mut each: impl FnMut(&T)) -> Result<usize> {
        let mut n = 0;
        while let Some(sample) = self.port.receive().map_err(|e| bus_err("receive", &self.service, e))? {
            each(&sample);
            self.latest = Some(*sample);
            n += 1;
            self.stats.received.fetch_add(1, Ordering::Relaxed);
        }
        Ok(n)
    }

    /// Drains what arrived and keeps the newest sample; true if anything arrived.
    pub fn refresh(&mut self) -> Result<bool> {
        Ok(self.drain(|_| {})? > 0)
    }

    /// The newest sample received so far.
    pub fn latest(&self) -> Option<&T> {
        self.latest.as_ref()
    }

    /// The event listener that fires when a publisher sends (for wake-ups).
    pub fn listener(&self) -> &Listener<Service> {
        &self.listener
    }

    /// Waits until a publisher notifies or `timeout` passes; true if
    /// notified. Consumes the pending notifications (not the samples).
    pub fn wait(&self, timeout: std::time::Duration) -> bool {
        self.listener.timed_wait(|_| {}, timeout).is_ok_and(|n| n > 0)
    }

    /// Drops pending wake-up notifications without blocking.
    pub fn drain_wakeups(&self) {
        let _ = self.listener.try_wait(|_| {});
    }
}
