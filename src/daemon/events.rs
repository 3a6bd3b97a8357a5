//! The event stream subscribers receive: every [`Event`] becomes one JSON
//! line `{"event": ..., "seq": N, "uptime_s": T, ...}` broadcast to every
//! subscribed connection. A subscriber that falls behind loses the oldest
//! lines and is told how many (`{"event": "lagged", "missed": N}`).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use serde_json::Value;
use tokio::sync::broadcast;

use super::executive::Event;

/// How many lines a subscriber may fall behind before it loses some.
pub const EVENT_BACKLOG: usize = 1024;

/// The broadcast of event lines, numbered in publication order.
#[derive(Debug, Clone)]
pub struct EventBus {
    tx: broadcast::Sender<Arc<str>>,
    seq: Arc<AtomicU64>,
    started: Instant,
}

impl EventBus {
    pub fn new(started: Instant) -> EventBus {
        let (tx, _) = broadcast::channel(EVENT_BACKLOG);
        EventBus { tx, seq: Arc::new(AtomicU64::new(0)), started }
    }

    /// Sends one event to every subscriber (none subscribed: dropped).
    pub fn publish(&self, event: &Event) {
        let mut v = serde_json::to_value(event).unwrap_or(Value::Null);
        if let Value::Object(m) = &mut v {
            m.insert("seq".into(), self.seq.fetch_add(1, Ordering::Relaxed).into());
            let t = (self.started.elapsed().as_secs_f64() * 1e3).round() / 1e3;
            m.insert("uptime_s".into(), t.into());
        }
        let mut line = v.to_string();
        line.push('\n');
        let _ = self.tx.send(line.into());
    }

    /// A new subscription, starting with the next event.
    pub fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.tx.subscribe()
    }

    /// How many subscriptions are open.
    pub fn subscribers(&self) -> usize {
        self.tx.receiver_count()
    }
}

/// The line telling a subscriber it missed `n` events.
pub fn lagged_line(n: u64) -> String {
    format!("{{\"event\":\"lagged\",\"missed\":{n}}}\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_numbered_json() {
        let bus = EventBus::new(Instant::now());
        let mut rx = bus.subscribe();
        bus.publish(&Event::LearningChanged { on: true });
        bus.publish(&Event::ShuttingDown);
        let a: Value = serde_json::from_str(rx.try_recv().unwrap().trim_end()).unwrap();
        let b: Value = serde_json::from_str(rx.try_recv().unwrap().trim_end()).unwrap();
        assert_eq!(
            (a["event"].as_str(), a["seq"].as_u64(), a["on"].as_bool()),
            (Some("learning_changed"), Some(0), Some(true))
        );
        assert_eq!((b["event"].as_str(), b["seq"].as_u64()), (Some("shutting_down"), Some(1)));
        assert!(a["uptime_s"].as_f64().unwrap() >= 0.0);
    }
}
