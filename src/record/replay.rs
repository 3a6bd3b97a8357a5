//! Reading a recording back and publishing it through the bus at its
//! recorded pace (or as fast as possible), so actors consume it as if the
//! recorded producers were running.
//!
//! A recording is read twice, streamed both times ([`McapReader`]): once
//! when it is opened, to check every record and every robel message, and
//! once to replay. Channels of robel's topics (`laser_scan`, ...) are
//! replayed; the others (Foxglove's drawings, other tools' topics) are
//! skipped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::reader::{Channel, McapReader, Message};
use super::recorder::MESSAGE_ENCODING;
use super::topics::{check_message, replay_port, topic_datum, ReplayPort};
use super::writer::RUN_METADATA;
use crate::bus::Bus;
use crate::error::{Error, Result};

/// A recording on disk, checked: every channel of a robel topic has the
/// JSON encoding and every message on one decodes.
#[derive(Debug, Clone)]
pub struct Recording {
    pub path: PathBuf,
    /// The Header's library (`robel 0.1.0`, or another tool's).
    pub library: String,
    /// Every channel of the file, robel's and others'.
    pub channels: BTreeMap<u16, Channel>,
    /// The Metadata records (name, entries).
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Messages in the file, on any channel.
    pub message_count: u64,
    /// Messages per channel.
    pub counts: BTreeMap<u16, u64>,
    /// The first and last log times of robel messages.
    pub log_range: Option<(u64, u64)>,
}

/// A message's place in errors: `message <sequence> on "<topic>"`.
fn at(m: &Message, topic: &str) -> String {
    format!("message {} on \"{topic}\" (log time {})", m.sequence, m.log_time)
}

impl Recording {
    /// Reads and checks `path`; errors name the file, where and what is wrong.
    pub fn open(path: &Path) -> Result<Recording> {
        let mut reader = McapReader::open(path)?;
        let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
        let mut message_count = 0;
        let mut log_range: Option<(u64, u64)> = None;
        while let Some(m) = reader.next_message()? {
            message_count += 1;
            *counts.entry(m.channel_id).or_default() += 1;
            let ch = &reader.channels[&m.channel_id];
            if topic_datum(&ch.topic).is_none() {
                continue;
            }
            if ch.message_encoding != MESSAGE_ENCODING {
                return Err(Error::file(
                    path,
                    format!(
                        "channel {} (\"{}\"): message encoding \"{}\", expected \"{MESSAGE_ENCODING}\"",
                        ch.id, ch.topic, ch.message_encoding
                    ),
                ));
            }
            check_message(&ch.topic, &m.data).map_err(|e| Error::file(path, format!("{}: {e}", at(&m, &ch.topic))))?;
            log_range = Some(match log_range {
                None => (m.log_time, m.log_time),
                Some((a, b)) => (a.min(m.log_time), b.max(m.log_time)),
            });
        }
        let rec = Recording {
            path: path.to_path_buf(),
            library: reader.library.clone(),
            channels: reader.channels.clone(),
            metadata: reader.metadata.clone(),
            message_count,
            counts,
            log_range,
        };
        if message_count > 0 && log_range.is_none() {
            let names: Vec<&str> = rec.channels.values().map(|c| c.topic.as_str()).collect();
            return Err(Error::file(
                path,
                format!("no message on a robel topic (topics: {}); nothing to replay", names.join(", ")),
            ));
        }
        Ok(rec)
    }

    /// Every message in file order (robel writes in log-time order), streamed from the file.
    pub fn messages(&self) -> Result<McapReader> {
        McapReader::open(&self.path)
    }

    /// The messages on `topic`, in file order.
    pub fn messages_on(&self, topic: &str) -> Result<Vec<Message>> {
        let mut out = Vec::new();
        for m in self.messages()? {
            let m = m?;
            if self.topic_of(&m) == topic {
                out.push(m);
            }
        }
        Ok(out)
    }

    /// The topic of a message of this recording.
    pub fn topic_of(&self, m: &Message) -> &str {
        self.channels.get(&m.channel_id).map(|c| c.topic.as_str()).unwrap_or("")
    }

    /// The run's description (`robel.run` metadata), if recorded by robel.
    pub fn run_metadata(&self) -> Option<&BTreeMap<String, String>> {
        self.metadata.iter().find(|(name, _)| name == RUN_METADATA).map(|(_, m)| m)
    }

    /// The robel topics recorded (those a replay publishes), with their message counts.
    pub fn topics(&self) -> BTreeMap<String, u64> {
        self.channel_counts(true)
    }

    /// The other topics (Foxglove's drawings, other tools'), with their message counts.
    pub fn other_topics(&self) -> BTreeMap<String, u64> {
        self.channel_counts(false)
    }

    fn channel_counts(&self, robel: bool) -> BTreeMap<String, u64> {
        let mut t = BTreeMap::new();
        for c in self.channels.values().filter(|c| topic_datum(&c.topic).is_some() == robel) {
            *t.entry(c.topic.clone()).or_default() += self.counts.get(&c.id).copied().unwrap_or(0);
        }
        t
    }

    /// Messages on robel topics.
    pub fn robel_messages(&self) -> u64 {
        self.topics().values().sum()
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

    /// The first and last log times of the messages replayed (one pass over the file).
    fn log_range(&self) -> Result<Option<(u64, u64, u64)>> {
        let mut range: Option<(u64, u64, u64)> = None;
        for m in self.recording.messages()? {
            let m = m?;
            if self.replays(&m) {
                range = Some(match range {
                    None => (m.log_time, m.log_time, 1),
                    Some((a, b, n)) => (a.min(m.log_time), b.max(m.log_time), n + 1),
                });
            }
        }
        Ok(range)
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
        port.publish_json(&m.data, restamp)
            .map_err(|e| Error::file(&self.recording.path, format!("{}: {e}", at(m, topic))))?;
        Ok(true)
    }
}

/// Publishes `recording` on `bus` (see [`ReplayOptions`]) until it ends or `stop` is set.
pub fn replay(bus: &Bus, recording: &Recording, options: &ReplayOptions, stop: &AtomicBool) -> Result<ReplaySummary> {
    let replayer = Replayer::new(bus, recording, &options.topics, &options.remap)?;
    let mut summary = ReplaySummary::default();
    let Some((first, last, count)) = replayer.log_range()? else { return Ok(summary) };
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
    let span = last - first;
    // One mean period between loops, so a loop's first message does not go out with the previous loop's last.
    let gap = if count > 1 { span / (count - 1) } else { 0 };
    'outer: for lap in 0..options.loops.max(1) as u64 {
        let lap_offset = lap * (span + gap);
        for m in recording.messages()? {
            let m = m?;
            if !replayer.replays(&m) {
                continue;
            }
            if stop.load(Ordering::Relaxed) {
                summary.stopped = true;
                break 'outer;
            }
            if !options.fast {
                // Messages out of log-time order (other tools' files) go out as soon as they are read.
                let due = Duration::from_nanos(lap_offset + m.log_time.saturating_sub(first));
                let elapsed = started.elapsed();
                if due > elapsed {
                    std::thread::sleep(due - elapsed);
                }
            }
            let restamp = options.restamp.then(|| started.elapsed().as_nanos() as u64);
            replayer.publish(&m, restamp)?;
            *summary.per_topic.entry(recording.topic_of(&m).to_string()).or_default() += 1;
            summary.messages += 1;
        }
    }
    summary.wall_time_s = started.elapsed().as_secs_f64();
    Ok(summary)
}
