//! Recording bus traffic as MCAP files that Foxglove opens, serving it live
//! to Foxglove, and replaying recordings through the bus.
//!
//! Each topic (a datum's service `robel/<instance>/<datum>`, or a device
//! service such as `device/laser`) becomes one channel with message
//! encoding `json` and a `jsonschema` schema named after its type
//! (`robel.LaserScan`); each sample one Message: log time when the
//! recorder took it off the bus, publish time its `stamp_ns`, sequence its
//! number on the topic. Beside them, the samples Foxglove can draw are
//! also written as its well-known messages ([`scene`]: `/scan`, `/tf`,
//! `/pose`, `/plan`, `/map`, ...). docs/recording.md gives the layout.
//!
//! - [`Recorder`] subscribes to topics of a bus and sends what arrives to
//!   its [`Output`]s: an MCAP file ([`McapOutput`], the `mcap` crate) and/or
//!   the live view ([`LiveServer`], the Foxglove SDK's WebSocket server);
//!   [`RecorderActor`] runs one inside a robot's actor graph (one drain per
//!   tick, deterministic on the virtual clock).
//! - [`Recording`] reads a file back ([`McapReader`], streamed), checking
//!   every record and message; [`replay`] publishes it at its recorded
//!   pace or as fast as possible.
//!
//! The JSON form of each datum is derived on the SDK's types; [`decode`],
//! [`encode`] and [`schema`] wrap it for recordings.

mod json;
mod live;
mod output;
mod reader;
mod recorder;
mod replay;
pub mod scene;
mod topics;
mod writer;

pub use json::{decode, encode, schema, JsonMessage};
pub use live::{parse_listen, FoxgloveConfig, LiveOutput, LiveServer};
pub use output::{ChannelSpec, OutMessage, Output};
pub use reader::{Channel, McapReader, Message};
pub use recorder::{
    all_topics, recorder_manifest, RecordSummary, Recorder, RecorderActor, SharedRecorder, MESSAGE_ENCODING,
    SCHEMA_ENCODING,
};
pub use replay::{replay, Recording, ReplayOptions, ReplaySummary, Replayer};
pub use scene::{map_scene, Outline};
pub use topics::{check_message, record_port, replay_port, topic_datum, topic_schema, RecordPort, ReplayPort, Sample};
pub use writer::{McapOutput, LIBRARY, PROFILE, RUN_METADATA};
