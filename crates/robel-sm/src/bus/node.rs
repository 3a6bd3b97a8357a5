//! Opening the bus: the iceoryx2 node of one robel instance.

use std::sync::atomic::AtomicU64;
use std::sync::Arc;

use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use super::{Publisher, Service, Subscriber};
use crate::data::Datum;
use crate::error::{Error, Result};

/// Counters of what went through the bus, for the `actors`/status reports.
#[derive(Debug, Default)]
pub struct BusStats {
    pub published: AtomicU64,
    pub received: AtomicU64,
}

/// One instance's connection to iceoryx2.
pub struct Bus {
    node: Node<Service>,
    instance: String,
    stats: Arc<BusStats>,
}

impl Bus {
    /// Opens the bus of `instance` with iceoryx2 file prefix `prefix`
    /// (e.g. `robel_`, or a unique one per test). Removes the stale
    /// resources of dead nodes of that prefix first. iceoryx2's own signal
    /// handling is disabled: the daemon handles SIGTERM/SIGINT itself.
    pub fn open(instance: &str, prefix: &str) -> Result<Bus> {
        if instance.is_empty() || !instance.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
            return Err(Error::invalid(format!("bus instance: expected [A-Za-z0-9_-]+, found \"{instance}\"")));
        }
        let mut config = Config::default();
        config.global.prefix = FileName::new(prefix.as_bytes())
            .map_err(|e| Error::Bus(format!("prefix \"{prefix}\" is not a valid file name: {e:?}")))?;
        let node = NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Service>()
            .map_err(|e| Error::Bus(format!("cannot create node for prefix \"{prefix}\": {e:?}")))?;
        let cleanup = node.try_cleanup_dead_nodes();
        if cleanup.cleanups > 0 || cleanup.failed_cleanups > 0 {
            tracing::info!(
                removed = cleanup.cleanups,
                failed = cleanup.failed_cleanups,
                "removed stale resources of dead nodes"
            );
        }
        Ok(Bus { node, instance: instance.to_string(), stats: Arc::default() })
    }

    /// `robel/<instance>/<datum>`.
    pub fn service_name(&self, datum: &str) -> String {
        format!("robel/{}/{datum}", self.instance)
    }

    pub fn instance(&self) -> &str {
        &self.instance
    }

    pub fn stats(&self) -> &Arc<BusStats> {
        &self.stats
    }

    pub(crate) fn node(&self) -> &Node<Service> {
        &self.node
    }

    pub(crate) fn iceoryx_name(&self, datum: &str) -> Result<ServiceName> {
        let name = self.service_name(datum);
        ServiceName::new(&name).map_err(|e| Error::Bus(format!("invalid service name \"{name}\": {e:?}")))
    }

    /// A publisher of `T` on its datum's service (and its wake-up notifier).
    pub fn publisher<T: Datum>(&self) -> Result<Publisher<T>> {
        Publisher::create(self, T::NAME)
    }

    /// A publisher of `T` on the service `robel/<instance>/<service>`, for
    /// messages of a datum's type that are not that datum (a device's raw
    /// output, e.g. `device/laser`). Same quality of service as every datum.
    pub fn publisher_on<T: Datum>(&self, service: &str) -> Result<Publisher<T>> {
        Publisher::create(self, service)
    }

    /// A subscriber of `T` on its datum's service (and its wake-up listener).
    pub fn subscriber<T: Datum>(&self) -> Result<Subscriber<T>> {
        Subscriber::create(self, T::NAME)
    }

    /// A subscriber of `T` on the service `robel/<instance>/<service>` (see [`Bus::publisher_on`]).
    pub fn subscriber_on<T: Datum>(&self, service: &str) -> Result<Subscriber<T>> {
        Subscriber::create(self, service)
    }

    /// The number of live nodes under this bus's prefix (this one included).
    pub fn live_nodes(&self) -> Result<usize> {
        let mut n = 0;
        Node::<Service>::list(self.node.config(), |state| {
            if matches!(state, NodeState::Alive(_)) {
                n += 1;
            }
            CallbackProgression::Continue
        })
        .map_err(|e| Error::Bus(format!("cannot list nodes: {e:?}")))?;
        Ok(n)
    }
}

/// Removes what iceoryx2 keeps of a prefix after its last node is gone (the
/// prefix's global management segment in /dev/shm), so tests and short-lived
/// instances leave nothing behind. Refuses while a node of the prefix lives.
pub fn remove_unused_prefix(prefix: &str) -> Result<usize> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|e| Error::Bus(format!("prefix \"{prefix}\" is not a valid file name: {e:?}")))?;
    let mut alive = 0;
    Node::<Service>::list(&config, |state| {
        if matches!(state, NodeState::Alive(_)) {
            alive += 1;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| Error::Bus(format!("cannot list nodes: {e:?}")))?;
    if alive > 0 {
        return Err(Error::Bus(format!("prefix \"{prefix}\" still has {alive} live node(s)")));
    }
    let mut removed = 0;
    if let Ok(dir) = std::fs::read_dir("/dev/shm") {
        for entry in dir.flatten() {
            if entry.file_name().to_string_lossy().starts_with(prefix) && std::fs::remove_file(entry.path()).is_ok() {
                removed += 1;
            }
        }
    }
    Ok(removed)
}

/// Removes a prefix's leftovers when dropped (see [`remove_unused_prefix`]):
/// keep one alive for as long as the prefix is used.
pub struct PrefixGuard(pub String);

impl Drop for PrefixGuard {
    fn drop(&mut self) {
        let _ = remove_unused_prefix(&self.0);
    }
}
