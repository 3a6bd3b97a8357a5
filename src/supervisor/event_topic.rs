//! A navigation's events as robel's own messages on `/robel/events`, each
//! written when it happens to every recorder of the robot (an MCAP file,
//! Foxglove's live view), so the live view shows each switch, failure,
//! recovery and arrival as it happens. The schema is derived from
//! [`NavEvent`].

use std::sync::OnceLock;

use serde_json::Value;

use super::NavEvent;
use crate::error::{Error, Result};
use crate::record::scene::SceneMessage;
use crate::record::SharedRecorder;

/// Topic of the navigation's events (switches, failures, recoveries, the goal reached).
pub const EVENTS_TOPIC: &str = "/robel/events";
/// Schema name of an event.
pub const EVENT_SCHEMA: &str = "robel.NavEvent";

/// The schema of [`NavEvent`], derived once.
fn event_schema() -> &'static Value {
    static SCHEMA: OnceLock<Value> = OnceLock::new();
    SCHEMA.get_or_init(crate::record::schema::<NavEvent>)
}

/// The events' channel, to declare before the first event ([`crate::record::Recorder::declare`]).
pub fn event_channel() -> SceneMessage {
    SceneMessage::json(EVENTS_TOPIC, EVENT_SCHEMA, event_schema(), &Value::Null)
}

/// Writes the events of `events` after the first `*sent` to `recorders`, at
/// `now_ns`, and counts them as sent.
pub fn send_events(recorders: &[SharedRecorder], events: &[NavEvent], sent: &mut usize, now_ns: u64) -> Result<()> {
    if recorders.is_empty() || *sent >= events.len() {
        *sent = events.len();
        return Ok(());
    }
    let schema = event_schema();
    for e in &events[*sent..] {
        let value = serde_json::to_value(e).map_err(|e| Error::invalid(e.to_string()))?;
        let message = SceneMessage::json(EVENTS_TOPIC, EVENT_SCHEMA, schema, &value);
        for r in recorders {
            r.write_message(&message, now_ns)?;
        }
    }
    *sent = events.len();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schema_is_the_events_with_a_missing_position_as_null() {
        let s = event_schema();
        assert_eq!(s["title"], EVENT_SCHEMA);
        assert_eq!(s["properties"]["x_m"]["type"], serde_json::json!(["number", "null"]));
        assert_eq!(s["properties"]["kind"]["type"], "string");
        let e = NavEvent { t_s: 1.5, x_m: f64::NAN, y_m: 2.0, kind: "switch".into(), detail: "M1".into() };
        let v = serde_json::to_value(&e).unwrap();
        assert_eq!(v["x_m"], Value::Null, "JSON has no NaN: an unknown position is null");
    }

    #[test]
    fn only_new_events_are_sent_and_none_without_recorders() {
        let events = vec![NavEvent { t_s: 0.0, x_m: 0.0, y_m: 0.0, kind: "switch".into(), detail: "M2".into() }];
        let mut sent = 0;
        send_events(&[], &events, &mut sent, 5).unwrap();
        assert_eq!(sent, 1);
    }
}
