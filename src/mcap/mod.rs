//! MCAP files (<https://mcap.dev/spec>): a writer and a reader of the
//! container format, with no knowledge of what the messages mean.
//!
//! A file is the magic `\x89MCAP0\r\n`, a Header, the data section (Schema,
//! Channel and Message records, here grouped into uncompressed Chunks each
//! followed by its MessageIndex records, plus Metadata), DataEnd (with the
//! CRC-32 of the data section), the summary section (Schema, Channel,
//! Statistics, ChunkIndex, MetadataIndex records and their SummaryOffsets),
//! the Footer and the magic again. Every record is an opcode byte, a
//! little-endian u64 length and the content.
//!
//! The [`Writer`] writes exactly that; [`McapFile::parse`] reads a whole file in
//! memory, checks every CRC that is not zero, the record lengths, the
//! references between records and the statistics, and reads files written
//! by other tools as long as their chunks are uncompressed. Every error
//! names the byte offset and what is wrong there ([`McapError`]).
//!
//! ```
//! use robel::mcap::{McapFile, Writer};
//! let mut w = Writer::new(Vec::new(), "", "robel").unwrap();
//! let schema = w.add_schema("Speed", "jsonschema", br#"{"type":"object"}"#).unwrap();
//! let channel = w.add_channel(schema, "speed_ref", "json", &Default::default()).unwrap();
//! w.write_message(channel, 0, 1_000, 1_000, br#"{"v_mps":0.5}"#).unwrap();
//! let bytes = w.finish().unwrap();
//! let file = McapFile::parse(&bytes).unwrap();
//! assert_eq!(file.messages[0].data, br#"{"v_mps":0.5}"#);
//! ```
//!
//! This module does not compress (a chunk with `zstd` or `lz4` compression
//! is an error naming it) and does not encode messages: see
//! [`record`](crate::record) for robel's JSON encoding.

mod crc;
mod read;
mod write;

pub use crc::crc32;
pub use read::{Channel, Header, McapError, McapFile, Message, Metadata, Schema, Statistics};
pub use write::Writer;

/// The 8 bytes a file starts and ends with.
pub const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Record opcodes.
pub(crate) mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}
