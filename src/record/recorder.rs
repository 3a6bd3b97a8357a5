//! Recording bus traffic into an MCAP file: one channel per topic, every
//! sample that arrives written as a JSON message (log time: when it was
//! drained; publish time: its `stamp_ns`; sequence: its number on the topic).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use serde::Serialize;

use super::topics::{record_port, topic_schema, RecordPort};
use crate::actor::{Manifest, SmFunction, StepIo};
use crate::bus::Bus;
use crate::data::DATUM_NAMES;
use crate::error::{Error, Result};
use crate::mcap::Writer;

/// The MCAP profile robel writes (none of the registered ones applies).
pub const PROFILE: &str = "";
/// The message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// The schema encoding of every schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The name of the Metadata record that describes the run.
pub const RUN_METADATA: &str = "robel.run";

struct Topic {
    port: Box<dyn RecordPort>,
    channel: u16,
    sequence: u32,
}

/// What a recording holds, for reports.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RecordSummary {
    pub path: PathBuf,
    pub messages: u64,
    pub per_topic: BTreeMap<String, u64>,
}

/// Subscribes to topics of one bus and writes what arrives to an MCAP file.
pub struct Recorder {
    writer: Writer<BufWriter<File>>,
    topics: Vec<Topic>,
    summary: RecordSummary,
}

/// Every datum topic, the default of `robel record`.
pub fn all_topics() -> Vec<String> {
    DATUM_NAMES.iter().map(|s| s.to_string()).collect()
}

impl Recorder {
    /// Creates `path` and subscribes to `topics` (datum names, or
    /// `device/laser`) on `bus`. `metadata` goes into the `robel.run`
    /// Metadata record, with the instance name.
    pub fn create(path: &Path, bus: &Bus, topics: &[String], metadata: &BTreeMap<String, String>) -> Result<Recorder> {
        if topics.is_empty() {
            return Err(Error::invalid("nothing to record: no topic given"));
        }
        let io = |e: std::io::Error| Error::file(path, format!("cannot write: {e}"));
        let file = File::create(path).map_err(io)?;
        let mut writer =
            Writer::new(BufWriter::new(file), PROFILE, concat!("robel ", env!("CARGO_PKG_VERSION"))).map_err(io)?;
        let mut meta = metadata.clone();
        meta.insert("instance".into(), bus.instance().to_string());
        writer.write_metadata(RUN_METADATA, &meta).map_err(io)?;
        let mut out = Vec::new();
        let mut schemas: BTreeMap<String, u16> = BTreeMap::new();
        for topic in topics {
            if out.iter().any(|t: &Topic| t.port.topic() == topic) {
                return Err(Error::invalid(format!("topic \"{topic}\" given twice")));
            }
            let port = record_port(bus, topic)?;
            let (name, schema) = topic_schema(topic)?;
            let schema_id = match schemas.get(&name) {
                Some(id) => *id,
                None => {
                    let text = serde_json::to_vec(&schema).expect("a JSON value serializes");
                    let id = writer.add_schema(&name, SCHEMA_ENCODING, &text).map_err(io)?;
                    schemas.insert(name, id);
                    id
                }
            };
            let channel_meta = BTreeMap::from([("service".to_string(), bus.service_name(topic))]);
            let channel = writer.add_channel(schema_id, topic, MESSAGE_ENCODING, &channel_meta).map_err(io)?;
            out.push(Topic { port, channel, sequence: 0 });
        }
        let summary = RecordSummary { path: path.to_path_buf(), ..Default::default() };
        Ok(Recorder { writer, topics: out, summary })
    }

    /// Writes every sample that arrived since the last poll, logged at `now_ns`; returns how many.
    pub fn poll(&mut self, now_ns: u64) -> Result<usize> {
        let mut total = 0;
        for t in &mut self.topics {
            let mut pending = Vec::new();
            t.port.drain(&mut |stamp, data| pending.push((stamp, data)))?;
            for (stamp, data) in pending {
                self.writer
                    .write_message(t.channel, t.sequence, now_ns, stamp, &data)
                    .map_err(|e| Error::file(&self.summary.path, format!("cannot write: {e}")))?;
                t.sequence = t.sequence.wrapping_add(1);
                *self.summary.per_topic.entry(t.port.topic().to_string()).or_default() += 1;
                self.summary.messages += 1;
                total += 1;
            }
        }
        Ok(total)
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.summary.messages
    }

    /// Writes the summary and the footer.
    pub fn finish(self) -> Result<RecordSummary> {
        let path = self.summary.path.clone();
        let out = self.writer.finish().map_err(|e| Error::file(&path, format!("cannot write: {e}")))?;
        out.into_inner()
            .map_err(|e| Error::file(&path, format!("cannot write: {}", e.error())))?
            .sync_all()
            .map_err(|e| Error::file(&path, format!("cannot write: {e}")))?;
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
