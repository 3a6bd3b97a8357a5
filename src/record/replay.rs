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

/// Publishes `recording` on `bus` (see [`ReplayOptions`]) until it ends or `stop` is set.
pub fn replay(bus: &Bus, recording: &Recording, options: &ReplayOptions, stop: &AtomicBool) -> Result<ReplaySummary> {
    let known = recording.topics();
    for t in options.topics.iter().chain(options.remap.keys()) {
        if !known.contains_key(t) {
            let names: Vec<&str> = known.keys().map(String::as_str).collect();
            return Err(Error::file(&recording.path, format!("no topic \"{t}\" recorded (topics: {})", names.join(", "))));
        }
    }
    for (from, to) in &options.remap {
        if topic_datum(from) != topic_datum(to) {
            return Err(Error::invalid(format!("cannot publish \"{from}\" as \"{to}\": their message types differ")));
        }
    }
    let selected = |t: &str| options.topics.is_empty() || options.topics.iter().any(|s| s == t);
    let mut ports: BTreeMap<String, Box<dyn ReplayPort>> = BTreeMap::new();
    for t in known.keys().filter(|t| selected(t)) {
        let target = options.remap.get(t).unwrap_or(t);
        ports.insert(t.clone(), replay_port(bus, target)?);
    }
    let messages: Vec<&Message> = recording.in_log_order().into_iter().filter(|m| selected(recording.topic_of(m))).collect();
    let mut summary = ReplaySummary::default();
    let started = Instant::now();
    let span = match (messages.first(), messages.last()) {
        (Some(a), Some(b)) => b.log_time - a.log_time,
        _ => 0,
    };
    // One period more between loops, so the first message of a loop is not sent with the last of the previous one.
    let gap = if messages.len() > 1 { span / (messages.len() as u64 - 1) } else { 0 };
    'outer: for lap in 0..options.loops.max(1) as u64 {
        let Some(first) = messages.first() else { break };
        let lap_offset = lap * (span + gap);
        for m in &messages {
            if stop.load(Ordering::Relaxed) {
                summary.stopped = true;
                break 'outer;
            }
            let due = Duration::from_nanos(lap_offset + (m.log_time - first.log_time));
            if !options.fast {
                let elapsed = started.elapsed();
                if due > elapsed {
                    std::thread::sleep(due - elapsed);
                }
            }
            let topic = recording.topic_of(m);
            let restamp = options.restamp.then(|| started.elapsed().as_nanos() as u64);
            ports[topic].publish_json(&m.data, restamp).map_err(|e| {
                Error::file(&recording.path, format!("offset {}: message {} on \"{topic}\": {e}", m.offset, m.sequence))
            })?;
            *summary.per_topic.entry(topic.to_string()).or_default() += 1;
            summary.messages += 1;
        }
    }
    summary.wall_time_s = started.elapsed().as_secs_f64();
    Ok(summary)
}
