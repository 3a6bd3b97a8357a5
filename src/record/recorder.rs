//! Recording bus traffic: one channel per topic, every sample that arrives
//! written as a JSON message (log time: when it was drained; publish time:
//! its `stamp_ns`; sequence: its number on the topic), and its drawing as
//! Foxglove well-known messages on the [`scene`](super::scene) topics, to
//! every [`Output`] (an MCAP file, a live server, or both).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use foxglove::Schema;
use serde::Serialize;

use super::output::{ChannelSpec, OutMessage, Output};
use super::scene::SceneMessage;
use super::topics::{record_port, topic_schema, RecordPort, Sample};
use super::writer::McapOutput;
use crate::actor::{Manifest, SmFunction, StepIo};
use crate::bus::Bus;
use crate::data::DATUM_NAMES;
use crate::error::{Error, Result};

/// The message encoding of robel's own channels.
pub const MESSAGE_ENCODING: &str = "json";
/// The schema encoding of robel's own schemas.
pub const SCHEMA_ENCODING: &str = "jsonschema";

struct Topic {
    port: Box<dyn RecordPort>,
    channel: usize,
}

/// What a recording holds, for reports.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RecordSummary {
    /// The MCAP file, if one was written.
    pub path: PathBuf,
    /// Bus samples recorded.
    pub messages: u64,
    /// Bus samples per topic.
    pub per_topic: BTreeMap<String, u64>,
    /// Foxglove well-known messages written besides (scans, poses, scenes).
    pub scene_messages: u64,
}

/// Subscribes to topics of one bus and sends what arrives to its outputs.
pub struct Recorder {
    outputs: Vec<Box<dyn Output>>,
    topics: Vec<Topic>,
    /// Per channel (in declaration order): the next sequence number.
    sequences: Vec<u32>,
    scene_channels: BTreeMap<&'static str, usize>,
    summary: RecordSummary,
}

/// Every datum topic, the default of `robel record`.
pub fn all_topics() -> Vec<String> {
    DATUM_NAMES.iter().map(|s| s.to_string()).collect()
}

impl Recorder {
    /// Creates the MCAP file `path` and subscribes to `topics` (datum
    /// names, or `device/laser`) on `bus`. `metadata` goes into the
    /// `robel.run` Metadata record, with the instance name.
    pub fn create(path: &Path, bus: &Bus, topics: &[String], metadata: &BTreeMap<String, String>) -> Result<Recorder> {
        let mut meta = metadata.clone();
        meta.insert("instance".into(), bus.instance().to_string());
        let file = McapOutput::create(path, &meta)?;
        let mut r = Recorder::new(bus, topics, vec![Box::new(file)])?;
        r.set_path(path);
        Ok(r)
    }

    /// Names the MCAP file in the summary.
    pub fn set_path(&mut self, path: &Path) {
        self.summary.path = path.to_path_buf();
    }

    /// Subscribes to `topics` on `bus`, for `outputs`.
    pub fn new(bus: &Bus, topics: &[String], outputs: Vec<Box<dyn Output>>) -> Result<Recorder> {
        if topics.is_empty() {
            return Err(Error::invalid("nothing to record: no topic given"));
        }
        let mut r = Recorder {
            outputs,
            topics: Vec::new(),
            sequences: Vec::new(),
            scene_channels: BTreeMap::new(),
            summary: RecordSummary::default(),
        };
        for topic in topics {
            if r.topics.iter().any(|t| t.port.topic() == topic) {
                return Err(Error::invalid(format!("topic \"{topic}\" given twice")));
            }
            let port = record_port(bus, topic)?;
            let (name, schema) = topic_schema(topic)?;
            let text = serde_json::to_vec(&schema).expect("a JSON value serializes");
            let channel = r.add_channel(ChannelSpec {
                topic: topic.clone(),
                message_encoding: MESSAGE_ENCODING.into(),
                schema: Schema::new(name, SCHEMA_ENCODING, text),
                metadata: BTreeMap::from([("service".to_string(), bus.service_name(topic))]),
            })?;
            // Its drawing's channels too, now: a channel created after a
            // Foxglove client connected is advertised to it by the SDK before
            // the SDK records it as advertised, so a client that subscribes at
            // once is refused ("Unknown channel ID") and never gets it.
            for m in port.scene_channels() {
                r.scene_channel(&m)?;
            }
            r.topics.push(Topic { port, channel });
        }
        Ok(r)
    }

    /// Declares the channel of `m`'s topic and schema now, before its
    /// first message (`m`'s data is not written); see [`Recorder::new`] for why.
    pub fn declare(&mut self, m: &SceneMessage) -> Result<()> {
        self.scene_channel(m).map(|_| ())
    }

    fn add_channel(&mut self, spec: ChannelSpec) -> Result<usize> {
        for o in &mut self.outputs {
            o.add_channel(&spec)?;
        }
        self.sequences.push(0);
        Ok(self.sequences.len() - 1)
    }

    fn scene_channel(&mut self, m: &SceneMessage) -> Result<usize> {
        if let Some(c) = self.scene_channels.get(m.topic) {
            return Ok(*c);
        }
        let c = self.add_channel(ChannelSpec {
            topic: m.topic.to_string(),
            message_encoding: m.message_encoding.clone(),
            schema: m.schema.clone(),
            metadata: BTreeMap::new(),
        })?;
        self.scene_channels.insert(m.topic, c);
        Ok(c)
    }

    fn send(&mut self, channel: usize, log_time: u64, publish_time: u64, data: &[u8], fixed: bool) -> Result<()> {
        let m = OutMessage { channel, sequence: self.sequences[channel], log_time, publish_time, data };
        self.sequences[channel] = m.sequence.wrapping_add(1);
        for o in &mut self.outputs {
            if fixed {
                o.write_static(&m)?;
            } else {
                o.write(&m)?;
            }
        }
        Ok(())
    }

    /// Writes a drawing that does not change during the run (the map,
    /// [`map_scene`](super::map_scene)), logged at `now_ns`.
    pub fn write_static(&mut self, m: &SceneMessage, now_ns: u64) -> Result<()> {
        self.write_scene(m, now_ns, true)
    }

    /// Writes a message that is not a bus sample (robel's own reports, see
    /// [`SceneMessage::json`]), logged and published at `now_ns`.
    pub fn write_message(&mut self, m: &SceneMessage, now_ns: u64) -> Result<()> {
        self.write_scene(m, now_ns, false)
    }

    fn write_scene(&mut self, m: &SceneMessage, now_ns: u64, fixed: bool) -> Result<()> {
        let c = self.scene_channel(m)?;
        self.send(c, now_ns, now_ns, &m.data, fixed)?;
        self.summary.scene_messages += 1;
        Ok(())
    }

    /// Writes every sample that arrived since the last poll, logged at `now_ns`; returns how many.
    pub fn poll(&mut self, now_ns: u64) -> Result<usize> {
        let mut total = 0;
        let mut pending: Vec<(usize, Sample)> = Vec::new();
        for (i, t) in self.topics.iter_mut().enumerate() {
            t.port.drain(&mut |s| pending.push((i, s)))?;
        }
        for (i, s) in pending {
            let channel = self.topics[i].channel;
            self.send(channel, now_ns, s.stamp_ns, &s.json, false)?;
            *self.summary.per_topic.entry(self.topics[i].port.topic().to_string()).or_default() += 1;
            self.summary.messages += 1;
            total += 1;
            for m in &s.scene {
                let c = self.scene_channel(m)?;
                self.send(c, now_ns, s.stamp_ns, &m.data, false)?;
                self.summary.scene_messages += 1;
            }
        }
        Ok(total)
    }

    /// Bus samples recorded so far.
    pub fn messages(&self) -> u64 {
        self.summary.messages
    }

    /// Completes every output (a file's summary and footer).
    pub fn finish(self) -> Result<RecordSummary> {
        for o in self.outputs {
            o.finish()?;
        }
        Ok(self.summary)
    }
}

/// A recorder shared between the actor that polls it and whoever finishes it.
#[derive(Clone)]
pub struct SharedRecorder(Arc<Mutex<Option<Recorder>>>);

impl SharedRecorder {
    pub fn new(recorder: Recorder) -> Self {
        SharedRecorder(Arc::new(Mutex::new(Some(recorder))))
    }

    /// Polls the recorder (nothing once finished).
    pub fn poll(&self, now_ns: u64) -> Result<usize> {
        match self.0.lock().unwrap_or_else(|p| p.into_inner()).as_mut() {
            Some(r) => r.poll(now_ns),
            None => Ok(0),
        }
    }

    /// Writes a message that is not a bus sample ([`Recorder::write_message`]; nothing once finished).
    pub fn write_message(&self, m: &SceneMessage, now_ns: u64) -> Result<()> {
        match self.0.lock().unwrap_or_else(|p| p.into_inner()).as_mut() {
            Some(r) => r.write_message(m, now_ns),
            None => Ok(()),
        }
    }

    /// Finishes the file; an error if it was finished already.
    pub fn finish(&self) -> Result<RecordSummary> {
        let r = self.0.lock().unwrap_or_else(|p| p.into_inner()).take();
        r.ok_or_else(|| Error::invalid("the recording was finished already"))?.finish()
    }
}

/// The recorder as an always-running actor of a robot's graph: on the
/// virtual clock it drains the bus once per tick, so a recorded simulated
/// run is as deterministic as the run.
pub struct RecorderActor(pub SharedRecorder);

/// The recorder actor's manifest: it subscribes by itself, needs and produces nothing on its ports.
pub fn recorder_manifest(frequency_hz: f64) -> Manifest {
    let text = format!(
        "name = \"recorder\"\nneeds = []\nproduces = [\"recorder\"]\nmode = \"cyclic\"\nfrequency_hz = {frequency_hz:?}\n"
    );
    let mut m = Manifest::parse(Path::new("recorder.toml"), &text).expect("the built-in manifest is valid");
    m.produces.clear();
    m
}

impl SmFunction for RecorderActor {
    fn step(&mut self, io: &mut StepIo<'_>) -> Result<()> {
        self.0.poll(io.now_ns()).map(|_| ())
    }
}
