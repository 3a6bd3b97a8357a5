//! Reading an MCAP file from start to end with the `mcap` crate's
//! streaming (sans-io) reader: any file of any tool, chunks uncompressed or
//! compressed with zstd or lz4, in memory one chunk at a time however
//! large the file. Chunk, data-section and summary CRCs are checked; every
//! error names the file and the byte offset the reader had reached.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

use crate::error::{Error, Result};

/// A channel as the file declares it, with its schema's name and encoding.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    pub id: u16,
    pub topic: String,
    pub message_encoding: String,
    /// `""` when the channel has no schema.
    pub schema_name: String,
    pub schema_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

/// One message of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
}

/// A file being read: its channels and metadata as far as read so far.
pub struct McapReader {
    path: PathBuf,
    file: File,
    reader: LinearReader,
    /// Bytes handed to the reader so far.
    offset: u64,
    schemas: BTreeMap<u16, (String, String)>,
    pub channels: BTreeMap<u16, Channel>,
    /// Metadata records (name, entries).
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// The Header's profile and library.
    pub profile: String,
    pub library: String,
    done: bool,
}

impl McapReader {
    pub fn open(path: &Path) -> Result<McapReader> {
        let file = File::open(path).map_err(|e| Error::file(path, format!("cannot read: {e}")))?;
        let options = LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            // Before its records are yielded, so that a damaged chunk is reported as such.
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true);
        Ok(McapReader {
            path: path.to_path_buf(),
            file,
            reader: LinearReader::new_with_options(options),
            offset: 0,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            metadata: Vec::new(),
            profile: String::new(),
            library: String::new(),
            done: false,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn error(&self, e: McapError) -> Error {
        let what = match e {
            McapError::BadMagic if self.offset <= 8 => return Error::file(&self.path, "offset 0: not an MCAP file"),
            McapError::BadMagic => "the file does not end with the MCAP magic".to_string(),
            McapError::UnexpectedEof => {
                "the file is truncated: it ends inside a record or before the Footer (was the recording cut short?)"
                    .to_string()
            }
            McapError::BadChunkCrc { saved, calculated } => {
                format!("chunk CRC mismatch (stored {saved:#010x}, computed {calculated:#010x})")
            }
            McapError::BadDataCrc { saved, calculated } => {
                format!("data section CRC mismatch (stored {saved:#010x}, computed {calculated:#010x})")
            }
            McapError::BadSummaryCrc { saved, calculated } => {
                format!("summary CRC mismatch (stored {saved:#010x}, computed {calculated:#010x})")
            }
            other => other.to_string(),
        };
        Error::file(&self.path, format!("near offset {}: {what}", self.offset))
    }

    /// The next message in file order, `None` at the end of the file.
    pub fn next_message(&mut self) -> Result<Option<Message>> {
        while !self.done {
            let event = match self.reader.next_event() {
                None => {
                    self.done = true;
                    break;
                }
                Some(Err(e)) => return Err(self.error(e)),
                Some(Ok(e)) => e,
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(need) => {
                    let n = self
                        .file
                        .read(self.reader.insert(need))
                        .map_err(|e| Error::file(&self.path, format!("cannot read: {e}")))?;
                    self.reader.notify_read(n);
                    self.offset += n as u64;
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            let record = match mcap::parse_record(opcode, data) {
                Ok(r) => r,
                Err(e) => {
                    let e = e.to_string();
                    return Err(Error::file(
                        &self.path,
                        format!("near offset {}: record {opcode:#04x}: {e}", self.offset),
                    ));
                }
            };
            match record {
                Record::Header(h) => {
                    self.profile = h.profile;
                    self.library = h.library;
                }
                Record::Schema { header, .. } => {
                    self.schemas.insert(header.id, (header.name, header.encoding));
                }
                Record::Channel(c) => {
                    let (schema_name, schema_encoding) = match c.schema_id {
                        0 => Default::default(),
                        id => match self.schemas.get(&id) {
                            Some(s) => s.clone(),
                            None => {
                                return Err(Error::file(
                                    &self.path,
                                    format!(
                                    "near offset {}: channel {} (\"{}\") refers to schema {id}, not defined before it",
                                    self.offset, c.id, c.topic
                                ),
                                ))
                            }
                        },
                    };
                    self.channels.insert(
                        c.id,
                        Channel {
                            id: c.id,
                            topic: c.topic,
                            message_encoding: c.message_encoding,
                            schema_name,
                            schema_encoding,
                            metadata: c.metadata,
                        },
                    );
                }
                Record::Metadata(m) => self.metadata.push((m.name, m.metadata)),
                Record::Message { header, data } => {
                    if !self.channels.contains_key(&header.channel_id) {
                        return Err(Error::file(
                            &self.path,
                            format!(
                                "near offset {}: message {} is on channel {}, which is not defined before it",
                                self.offset, header.sequence, header.channel_id
                            ),
                        ));
                    }
                    return Ok(Some(Message {
                        channel_id: header.channel_id,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        data: data.into_owned(),
                    }));
                }
                _ => {}
            }
        }
        Ok(None)
    }
}

impl Iterator for McapReader {
    type Item = Result<Message>;
    fn next(&mut self) -> Option<Result<Message>> {
        let next = self.next_message();
        if next.is_err() {
            self.done = true;
        }
        next.transpose()
    }
}
