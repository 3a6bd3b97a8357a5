//! Reading a recording back and publishing it through the bus at its
//! recorded pace (or as fast as possible), so actors consume it as if the
//! recorded producers were running.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::recorder::{MESSAGE_ENCODING, RUN_METADATA};
use super::topics::{check_message, replay_port, topic_datum, ReplayPort};
use crate::bus::Bus;
use crate::error::{Error, Result};
use crate::mcap::{McapFile, Message};

/// A recording read from disk and checked: every channel has a known topic
/// and the JSON encoding, every message decodes.
#[derive(Debug, Clone)]
pub struct Recording {
    pub path: PathBuf,
    pub file: McapFile,
}

impl Recording {
    /// Reads and checks `path`; errors name the file, the byte offset and what is wrong.
    pub fn open(path: &Path) -> Result<Recording> {
        let bytes = std::fs::read(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
        let file = McapFile::parse(&bytes).map_err(|e| Error::file(path, e.to_string()))?;
        let rec = Recording { path: path.to_path_buf(), file };
        rec.check()?;
        Ok(rec)
    }

    fn check(&self) -> Result<()> {
        for ch in self.file.channels.values() {
            if topic_datum(&ch.topic).is_none() {
                return Err(Error::file(
                    &self.path,
                    format!("channel {} has topic \"{}\", which carries no robel message type", ch.id, ch.topic),
                ));
            }
            if ch.message_encoding != MESSAGE_ENCODING {
                return Err(Error::file(
                    &self.path,
                    format!(
                        "channel {} (\"{}\"): message encoding \"{}\", expected \"{MESSAGE_ENCODING}\"",
                        ch.id, ch.topic, ch.message_encoding
                    ),
                ));
            }
        }
        for m in &self.file.messages {
            let topic = self.topic_of(m);
            check_message(topic, &m.data).map_err(|e| {
                Error::file(&self.path, format!("offset {}: message {} on \"{topic}\": {e}", m.offset, m.sequence))
            })?;
        }
        Ok(())
    }

    /// The topic of a message of this recording.
    pub fn topic_of(&self, m: &Message) -> &str {
        &self.file.channels[&m.channel_id].topic
    }

    /// The messages in log-time order (file order among equal times).
    pub fn in_log_order(&self) -> Vec<&Message> {
        let mut v: Vec<&Message> = self.file.messages.iter().collect();
        v.sort_by_key(|m| m.log_time);
        v
    }

    /// The run's description (`robel.run` metadata), if recorded by robel.
    pub fn run_metadata(&self) -> Option<&BTreeMap<String, String>> {
        self.file.metadata.iter().find(|m| m.name == RUN_METADATA).map(|m| &m.entries)
    }

    /// The topics recorded, with their message counts.
    pub fn topics(&self) -> BTreeMap<String, u64> {
        let mut t: BTreeMap<String, u64> = self.file.channels.values().map(|c| (c.topic.clone(), 0)).collect();
        for m in &self.file.messages {
            *t.entry(self.topic_of(m).to_string()).or_default() += 1;
        }
        t
    }
}

/// How to replay.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// Publish as fast as possible instead of at the recorded pace.
    pub fast: bool,
    /// Only these topics (all when empty).
    pub topics: Vec<String>,
    /// Publish these topics' messages on another topic of the same type
    /// (e.g. `laser_scan` → `device/laser`, to feed an external laser).
    pub remap: BTreeMap<String, String>,
    /// Replace each message's `stamp_ns` with the time since the replay started.
    pub restamp: bool,
    /// Play the recording this many times in a row (at least once).
    pub loops: u32,
    /// Start only once every replayed topic has a subscriber (or `stop` is set).
    pub wait_for_subscribers: bool,
}

/// What a replay published.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ReplaySummary {
    pub messages: u64,
    pub per_topic: BTreeMap<String, u64>,
    pub wall_time_s: f64,
    /// Whether `stop` ended it early.
    pub stopped: bool,
}

/// The publishers of a recording's topics on one bus.
pub struct Replayer<'a> {
    recording: &'a Recording,
    ports: BTreeMap<String, Box<dyn ReplayPort>>,
}

impl<'a> Replayer<'a> {
    /// Publishers for `topics` of `recording` (all when empty), each on its
    /// `remap` target when it has one; errors name an unknown topic.
    pub fn new(
        bus: &Bus,
        recording: &'a Recording,
        topics: &[String],
        remap: &BTreeMap<String, String>,
    ) -> Result<Replayer<'a>> {
        let known = recording.topics();
        for t in topics.iter().chain(remap.keys()) {
            if !known.contains_key(t) {
                let names: Vec<&str> = known.keys().map(String::as_str).collect();
                return Err(Error::file(
                    &recording.path,
                    format!("no topic \"{t}\" recorded (topics: {})", names.join(", ")),
                ));
            }
        }
        for (from, to) in remap {
            if topic_datum(from) != topic_datum(to) {
                return Err(Error::invalid(format!(
                    "cannot publish \"{from}\" as \"{to}\": their message types differ"
                )));
            }
        }
        let mut ports = BTreeMap::new();
        for t in known.keys().filter(|t| topics.is_empty() || topics.contains(t)) {
            ports.insert(t.clone(), replay_port(bus, remap.get(t).unwrap_or(t))?);
        }
        Ok(Replayer { recording, ports })
    }

    /// Whether `m`'s topic is replayed.
    pub fn replays(&self, m: &Message) -> bool {
        self.ports.contains_key(self.recording.topic_of(m))
    }

    /// Whether every replayed topic has a subscriber.
    pub fn all_subscribed(&self) -> bool {
        self.ports.values().all(|p| p.subscriber_count() > 0)
    }

    /// Publishes one message of the recording (skipped if its topic is not
    /// replayed); with `restamp`, its `stamp_ns` replaced.
    pub fn publish(&self, m: &Message, restamp: Option<u64>) -> Result<bool> {
        let topic = self.recording.topic_of(m);
        let Some(port) = self.ports.get(topic) else { return Ok(false) };
        port.publish_json(&m.data, restamp).map_err(|e| {
            Error::file(
                &self.recording.path,
                format!("offset {}: message {} on \"{topic}\": {e}", m.offset, m.sequence),
            )
        })?;
        Ok(true)
    }
}

/// Publishes `recording` on `bus` (see [`ReplayOptions`]) until it ends or `stop` is set.
pub fn replay(bus: &Bus, recording: &Recording, options: &ReplayOptions, stop: &AtomicBool) -> Result<ReplaySummary> {
    let replayer = Replayer::new(bus, recording, &options.topics, &options.remap)?;
    let messages: Vec<&Message> = recording.in_log_order().into_iter().filter(|m| replayer.replays(m)).collect();
    let mut summary = ReplaySummary::default();
    if options.wait_for_subscribers {
        while !replayer.all_subscribed() {
            if stop.load(Ordering::Relaxed) {
                summary.stopped = true;
                return Ok(summary);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    let started = Instant::now();
    let span = match (messages.first(), messages.last()) {
        (Some(a), Some(b)) => b.log_time - a.log_time,
        _ => 0,
    };
    // One mean period between loops, so a loop's first message does not go out with the previous loop's last.
    let gap = if messages.len() > 1 { span / (messages.len() as u64 - 1) } else { 0 };
    'outer: for lap in 0..options.loops.max(1) as u64 {
        let Some(first) = messages.first() else { break };
        let lap_offset = lap * (span + gap);
        for m in &messages {
            if stop.load(Ordering::Relaxed) {
                summary.stopped = true;
                break 'outer;
            }
            if !options.fast {
                let due = Duration::from_nanos(lap_offset + (m.log_time - first.log_time));
                let elapsed = started.elapsed();
                if due > elapsed {
                    std::thread::sleep(due - elapsed);
                }
            }
            let restamp = options.restamp.then(|| started.elapsed().as_nanos() as u64);
            replayer.publish(m, restamp)?;
            *summary.per_topic.entry(recording.topic_of(m).to_string()).or_default() += 1;
            summary.messages += 1;
        }
    }
    summary.wall_time_s = started.elapsed().as_secs_f64();
    Ok(summary)
}
