//! The MCAP file a recording goes to, written by the `mcap` crate:
//! zstd-compressed chunks of at most 1 MiB with message indexes and CRCs,
//! the summary (schemas, channels, statistics, chunk and metadata
//! indexes), one Schema per schema name, and the `robel.run` Metadata.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::output::{ChannelSpec, OutMessage, Output};
use crate::error::{Error, Result};

/// The MCAP profile robel writes (none of the registered ones applies).
pub const PROFILE: &str = "";
/// The name of the Metadata record that describes the run.
pub const RUN_METADATA: &str = "robel.run";
/// The `library` field of the Header.
pub const LIBRARY: &str = concat!("robel ", env!("CARGO_PKG_VERSION"));

/// An MCAP file being written.
pub struct McapOutput {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    schemas: BTreeMap<String, u16>,
    channels: Vec<u16>,
}

impl McapOutput {
    /// Creates `path` with a `robel.run` Metadata record holding `run`.
    pub fn create(path: &Path, run: &BTreeMap<String, String>) -> Result<McapOutput> {
        let file = File::create(path).map_err(|e| Error::file(path, format!("cannot write: {e}")))?;
        let options = mcap::WriteOptions::new()
            .profile(PROFILE)
            .library(LIBRARY)
            .compression(Some(mcap::Compression::Zstd))
            // Single-threaded: the same bytes on every machine, and no threads beside a robot's executor.
            .compression_threads(0);
        let mut writer = options.create(BufWriter::new(file)).map_err(|e| write_error(path, e))?;
        writer
            .write_metadata(&mcap::records::Metadata { name: RUN_METADATA.into(), metadata: run.clone() })
            .map_err(|e| write_error(path, e))?;
        Ok(McapOutput { path: path.to_path_buf(), writer, schemas: BTreeMap::new(), channels: Vec::new() })
    }
}

fn write_error(path: &Path, e: mcap::McapError) -> Error {
    Error::file(path, format!("cannot write: {e}"))
}

impl Output for McapOutput {
    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<()> {
        let s = &spec.schema;
        let schema = match self.schemas.get(&s.name) {
            Some(id) => *id,
            None => {
                let id =
                    self.writer.add_schema(&s.name, &s.encoding, &s.data).map_err(|e| write_error(&self.path, e))?;
                self.schemas.insert(s.name.clone(), id);
                id
            }
        };
        let id = self
            .writer
            .add_channel(schema, &spec.topic, &spec.message_encoding, &spec.metadata)
            .map_err(|e| write_error(&self.path, e))?;
        self.channels.push(id);
        Ok(())
    }

    fn write(&mut self, m: &OutMessage<'_>) -> Result<()> {
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[m.channel],
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        self.writer.write_to_known_channel(&header, m.data).map_err(|e| write_error(&self.path, e))
    }

    fn finish(mut self: Box<Self>) -> Result<()> {
        self.writer.finish().map_err(|e| write_error(&self.path, e))?;
        let out = self.writer.into_inner();
        out.into_inner()
            .map_err(|e| Error::file(&self.path, format!("cannot write: {}", e.error())))?
            .sync_all()
            .map_err(|e| Error::file(&self.path, format!("cannot write: {e}")))
    }
}
