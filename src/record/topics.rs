//! Recorded topics: which message type each topic carries, and type-erased
//! ports that turn bus samples into JSON (and their Foxglove drawing, see
//! [`scene`](super::scene)) and JSON back into bus samples.
//!
//! A topic is the part of the service name after `robel/<instance>/`: a
//! datum name (`laser_scan`, `pose`, ...) or an external device's service
//! ([`DEVICE_LASER`](crate::external::DEVICE_LASER), carrying `LaserScan`).

use serde_json::Value;

use super::json::{self, JsonMessage};
use super::scene::{SceneMessage, ToScene};
use crate::bus::{Bus, Publisher, Subscriber};
use crate::data::*;
use crate::error::{Error, Result};

/// One sample taken off the bus, encoded.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Its `stamp_ns`.
    pub stamp_ns: u64,
    /// Its JSON form.
    pub json: Vec<u8>,
    /// Its drawing in Foxglove's well-known messages (none for most types).
    pub scene: Vec<SceneMessage>,
}

/// Drains a topic's samples.
pub trait RecordPort: Send {
    fn topic(&self) -> &str;
    /// Every sample that arrived since the last call, oldest first.
    fn drain(&mut self, each: &mut dyn FnMut(Sample)) -> Result<usize>;
    /// The drawing of a sample of this topic (its topics and schemas; the
    /// data is a default sample's), so that its channels can be declared
    /// before the first sample arrives.
    fn scene_channels(&self) -> Vec<SceneMessage>;
}

/// Publishes JSON-encoded messages of a topic.
pub trait ReplayPort: Send {
    fn topic(&self) -> &str;
    /// Decodes `data` and publishes it; with `restamp`, its `stamp_ns` is
    /// replaced first. A decoding error names the field.
    fn publish_json(&self, data: &[u8], restamp: Option<u64>) -> Result<()>;
    /// How many subscribers the topic's service has.
    fn subscriber_count(&self) -> usize;
}

struct Rec<T: JsonMessage> {
    topic: String,
    port: Subscriber<T>,
}

impl<T: JsonMessage + ToScene> RecordPort for Rec<T> {
    fn topic(&self) -> &str {
        &self.topic
    }
    fn drain(&mut self, each: &mut dyn FnMut(Sample)) -> Result<usize> {
        self.port.drain(|v| {
            let mut scene = Vec::new();
            v.scene(&mut scene);
            each(Sample { stamp_ns: v.stamp_ns(), json: json::encode(v), scene })
        })
    }
    fn scene_channels(&self) -> Vec<SceneMessage> {
        let mut scene = Vec::new();
        T::default().scene(&mut scene);
        scene
    }
}

struct Rep<T: JsonMessage> {
    topic: String,
    port: Publisher<T>,
}

impl<T: JsonMessage> ReplayPort for Rep<T> {
    fn topic(&self) -> &str {
        &self.topic
    }
    fn publish_json(&self, data: &[u8], restamp: Option<u64>) -> Result<()> {
        let value: T = json::decode(data, restamp).map_err(Error::invalid)?;
        self.port.publish(&value)
    }
    fn subscriber_count(&self) -> usize {
        self.port.subscriber_count()
    }
}

/// The datum whose type a topic carries (the device services carry their datum's type).
pub fn topic_datum(topic: &str) -> Option<&'static str> {
    if topic == crate::external::DEVICE_LASER {
        return Some(LaserScan::NAME);
    }
    DATUM_NAMES.iter().copied().find(|d| *d == topic)
}

fn unknown(topic: &str) -> Error {
    Error::invalid(format!(
        "topic \"{topic}\" carries no known message type (known: {}, {})",
        DATUM_NAMES.join(", "),
        crate::external::DEVICE_LASER
    ))
}

/// `f::<T>(args)` for the message type `T` that `topic` carries.
macro_rules! by_type {
    ($topic:expr, $f:ident $args:tt) => {
        robel_sm::for_each_datum!(by_type!(@match $topic, $f $args,))
    };
    (@match $topic:expr, $f:ident $args:tt, [$($t:ty = $name:literal),*]) => {
        match topic_datum($topic) {
            $(Some($name) => $f::<$t> $args,)*
            _ => Err(unknown($topic)),
        }
    };
}

fn rec<T: JsonMessage + ToScene>(bus: &Bus, topic: &str) -> Result<Box<dyn RecordPort>> {
    Ok(Box::new(Rec::<T> { topic: topic.to_string(), port: bus.subscriber_on::<T>(topic)? }))
}

fn rep<T: JsonMessage>(bus: &Bus, topic: &str) -> Result<Box<dyn ReplayPort>> {
    Ok(Box::new(Rep::<T> { topic: topic.to_string(), port: bus.publisher_on::<T>(topic)? }))
}

fn schema<T: JsonMessage>() -> Result<(String, Value)> {
    let s = json::schema::<T>();
    Ok((s["title"].as_str().unwrap_or(T::NAME).to_string(), s))
}

fn check<T: JsonMessage>(data: &[u8]) -> Result<()> {
    json::decode::<T>(data, None).map(|_| ()).map_err(Error::invalid)
}

/// A port that records `topic` from `bus`.
pub fn record_port(bus: &Bus, topic: &str) -> Result<Box<dyn RecordPort>> {
    by_type!(topic, rec(bus, topic))
}

/// A port that replays `topic` onto `bus`.
pub fn replay_port(bus: &Bus, topic: &str) -> Result<Box<dyn ReplayPort>> {
    by_type!(topic, rep(bus, topic))
}

/// The schema name (`robel.LaserScan`) and JSON Schema of `topic`'s type.
pub fn topic_schema(topic: &str) -> Result<(String, Value)> {
    by_type!(topic, schema())
}

/// Checks that `data` decodes as `topic`'s message type; the error names the field.
pub fn check_message(topic: &str, data: &[u8]) -> Result<()> {
    by_type!(topic, check(data))
}
