//! Recording and replaying bus traffic as MCAP files that Foxglove opens.
//!
//! Each topic (a datum's service `robel/<instance>/<datum>`, or a device
//! service such as `device/laser`) becomes one MCAP channel with message
//! encoding `json` and a `jsonschema` schema named after its type
//! (`robel.LaserScan`); each sample one Message: log time when the
//! recorder took it off the bus, publish time its `stamp_ns`, sequence its
//! number on the topic. A `robel.run` Metadata record describes the run.
//! docs/recording.md gives the layout and the reasons for JSON.
//!
//! - [`Recorder`] subscribes to topics of a bus and writes what arrives;
//!   [`RecorderActor`] runs one inside a robot's actor graph (one drain per
//!   tick, deterministic on the virtual clock).
//! - [`Recording`] reads a file back, checking every record and message;
//!   [`replay`] publishes it at its recorded pace or as fast as possible.
//!
//! The container format is [`mcap`](crate::mcap); the JSON form of each
//! datum is [`JsonField`].

mod json;
mod recorder;
mod replay;
mod topics;

pub use json::JsonField;
pub use recorder::{
    all_topics, recorder_manifest, RecordSummary, Recorder, RecorderActor, SharedRecorder, MESSAGE_ENCODING, PROFILE,
    RUN_METADATA, SCHEMA_ENCODING,
};
pub use replay::{replay, Recording, ReplayOptions, ReplaySummary, Replayer};
pub use topics::{check_message, decode, record_port, replay_port, topic_datum, topic_schema, RecordPort, ReplayPort};
