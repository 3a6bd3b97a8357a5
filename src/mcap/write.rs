//! Writing an MCAP file: records into uncompressed chunks with message
//! indexes, then the summary (schemas, channels, statistics, chunk and
//! metadata indexes, summary offsets) and the footer.

use std::collections::BTreeMap;
use std::io::{self, Write};

use super::crc::Crc32;
use super::{op, MAGIC};

/// A chunk is closed once its records reach this size, bytes.
const CHUNK_BYTES: usize = 1 << 20;

pub(crate) fn put_u16(b: &mut Vec<u8>, v: u16) {
    b.extend_from_slice(&v.to_le_bytes());
}
pub(crate) fn put_u32(b: &mut Vec<u8>, v: u32) {
    b.extend_from_slice(&v.to_le_bytes());
}
pub(crate) fn put_u64(b: &mut Vec<u8>, v: u64) {
    b.extend_from_slice(&v.to_le_bytes());
}
fn put_str(b: &mut Vec<u8>, s: &str) {
    put_u32(b, s.len() as u32);
    b.extend_from_slice(s.as_bytes());
}
fn put_bytes(b: &mut Vec<u8>, s: &[u8]) {
    put_u32(b, s.len() as u32);
    b.extend_from_slice(s);
}
fn put_str_map(b: &mut Vec<u8>, m: &BTreeMap<String, String>) {
    let mut entries = Vec::new();
    for (k, v) in m {
        put_str(&mut entries, k);
        put_str(&mut entries, v);
    }
    put_bytes(b, &entries);
}
fn record(b: &mut Vec<u8>, opcode: u8, content: &[u8]) {
    b.push(opcode);
    put_u64(b, content.len() as u64);
    b.extend_from_slice(content);
}

fn invalid(message: String) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, message)
}

struct ChunkIndex {
    start_ns: u64,
    end_ns: u64,
    offset: u64,
    length: u64,
    message_index_offsets: BTreeMap<u16, u64>,
    message_index_length: u64,
    size: u64,
}

/// The chunk being filled.
#[derive(Default)]
struct OpenChunk {
    records: Vec<u8>,
    start_ns: u64,
    end_ns: u64,
    messages: u64,
    /// Per channel: (log time, offset of the message in `records`).
    index: BTreeMap<u16, Vec<(u64, u64)>>,
}

/// Writes an MCAP file to `W` (see the module doc for the layout).
/// Schemas and channels are declared before the messages that use them;
/// [`Writer::finish`] must be called, or the file has no summary and footer.
pub struct Writer<W: Write> {
    out: W,
    pos: u64,
    data_crc: Crc32,
    schemas: Vec<Vec<u8>>,
    channels: Vec<(u16, Vec<u8>)>,
    chunk: OpenChunk,
    chunks: Vec<ChunkIndex>,
    metadata: Vec<(u64, u64, String)>,
    message_count: u64,
    channel_counts: BTreeMap<u16, u64>,
    start_ns: u64,
    end_ns: u64,
}

impl<W: Write> Writer<W> {
    /// Writes the magic and the Header (`profile` may be empty).
    pub fn new(out: W, profile: &str, library: &str) -> io::Result<Writer<W>> {
        let mut w = Writer {
            out,
            pos: 0,
            data_crc: Crc32::new(),
            schemas: Vec::new(),
            channels: Vec::new(),
            chunk: OpenChunk::default(),
            chunks: Vec::new(),
            metadata: Vec::new(),
            message_count: 0,
            channel_counts: BTreeMap::new(),
            start_ns: u64::MAX,
            end_ns: 0,
        };
        w.emit(MAGIC)?;
        let mut c = Vec::new();
        put_str(&mut c, profile);
        put_str(&mut c, library);
        let mut r = Vec::new();
        record(&mut r, op::HEADER, &c);
        w.emit(&r)?;
        Ok(w)
    }

    fn emit(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.out.write_all(bytes)?;
        self.data_crc.update(bytes);
        self.pos += bytes.len() as u64;
        Ok(())
    }

    /// Declares a schema; returns its id (1, 2, ...; 0 means "no schema").
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> io::Result<u16> {
        let id = u16::try_from(self.schemas.len() + 1).map_err(|_| invalid("more than 65535 schemas".into()))?;
        let mut c = Vec::new();
        put_u16(&mut c, id);
        put_str(&mut c, name);
        put_str(&mut c, encoding);
        put_bytes(&mut c, data);
        let mut r = Vec::new();
        record(&mut r, op::SCHEMA, &c);
        self.chunk.records.extend_from_slice(&r);
        self.schemas.push(r);
        Ok(id)
    }

    /// Declares a channel (a topic) whose messages follow `schema_id`; returns its id (0, 1, ...).
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> io::Result<u16> {
        if schema_id as usize > self.schemas.len() {
            return Err(invalid(format!("channel \"{topic}\": schema {schema_id} was not added")));
        }
        let id = u16::try_from(self.channels.len()).map_err(|_| invalid("more than 65536 channels".into()))?;
        let mut c = Vec::new();
        put_u16(&mut c, id);
        put_u16(&mut c, schema_id);
        put_str(&mut c, topic);
        put_str(&mut c, message_encoding);
        put_str_map(&mut c, metadata);
        let mut r = Vec::new();
        record(&mut r, op::CHANNEL, &c);
        self.chunk.records.extend_from_slice(&r);
        self.channels.push((id, r));
        Ok(id)
    }

    /// Writes one message of `channel_id`: `log_time` is when it was
    /// recorded, `publish_time` when it was published, nanoseconds.
    pub fn write_message(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> io::Result<()> {
        if channel_id as usize >= self.channels.len() {
            return Err(invalid(format!("message on channel {channel_id}, which was not added")));
        }
        let ch = &mut self.chunk;
        if ch.messages == 0 {
            (ch.start_ns, ch.end_ns) = (log_time, log_time);
        }
        ch.start_ns = ch.start_ns.min(log_time);
        ch.end_ns = ch.end_ns.max(log_time);
        ch.messages += 1;
        ch.index.entry(channel_id).or_default().push((log_time, ch.records.len() as u64));
        let mut c = Vec::with_capacity(22 + data.len());
        put_u16(&mut c, channel_id);
        put_u32(&mut c, sequence);
        put_u64(&mut c, log_time);
        put_u64(&mut c, publish_time);
        c.extend_from_slice(data);
        record(&mut ch.records, op::MESSAGE, &c);
        self.message_count += 1;
        *self.channel_counts.entry(channel_id).or_default() += 1;
        self.start_ns = self.start_ns.min(log_time);
        self.end_ns = self.end_ns.max(log_time);
        if self.chunk.records.len() >= CHUNK_BYTES {
            self.flush_chunk()?;
        }
        Ok(())
    }

    /// Writes a Metadata record (name and string pairs), outside any chunk.
    pub fn write_metadata(&mut self, name: &str, entries: &BTreeMap<String, String>) -> io::Result<()> {
        self.flush_chunk()?;
        let mut c = Vec::new();
        put_str(&mut c, name);
        put_str_map(&mut c, entries);
        let mut r = Vec::new();
        record(&mut r, op::METADATA, &c);
        self.metadata.push((self.pos, r.len() as u64, name.to_string()));
        self.emit(&r)
    }

    /// Writes the open chunk and its message indexes.
    pub fn flush_chunk(&mut self) -> io::Result<()> {
        let ch = std::mem::take(&mut self.chunk);
        if ch.records.is_empty() {
            return Ok(());
        }
        let mut c = Vec::with_capacity(ch.records.len() + 48);
        put_u64(&mut c, ch.start_ns);
        put_u64(&mut c, ch.end_ns);
        put_u64(&mut c, ch.records.len() as u64);
        put_u32(&mut c, super::crc32(&ch.records));
        put_str(&mut c, "");
        put_u64(&mut c, ch.records.len() as u64);
        c.extend_from_slice(&ch.records);
        let mut r = Vec::new();
        record(&mut r, op::CHUNK, &c);
        let offset = self.pos;
        self.emit(&r)?;
        let length = r.len() as u64;
        let index_start = self.pos;
        let mut message_index_offsets = BTreeMap::new();
        for (channel, entries) in &ch.index {
            let mut c = Vec::new();
            put_u16(&mut c, *channel);
            put_u32(&mut c, (entries.len() * 16) as u32);
            for (t, o) in entries {
                put_u64(&mut c, *t);
                put_u64(&mut c, *o);
            }
            let mut r = Vec::new();
            record(&mut r, op::MESSAGE_INDEX, &c);
            message_index_offsets.insert(*channel, self.pos);
            self.emit(&r)?;
        }
        self.chunks.push(ChunkIndex {
            start_ns: ch.start_ns,
            end_ns: ch.end_ns,
            offset,
            length,
            message_index_offsets,
            message_index_length: self.pos - index_start,
            size: ch.records.len() as u64,
        });
        Ok(())
    }

    /// Closes the data section and writes the summary, the footer and the
    /// closing magic; returns the output.
    pub fn finish(mut self) -> io::Result<W> {
        self.flush_chunk()?;
        let mut r = Vec::new();
        let mut c = Vec::new();
        put_u32(&mut c, self.data_crc.value());
        record(&mut r, op::DATA_END, &c);
        self.emit(&r)?;

        let summary_start = self.pos;
        let mut summary = Vec::new();
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |summary: &mut Vec<u8>, opcode: u8, records: &[Vec<u8>]| {
            if records.is_empty() {
                return;
            }
            let start = summary.len() as u64;
            for r in records {
                summary.extend_from_slice(r);
            }
            groups.push((opcode, summary_start + start, summary.len() as u64 - start));
        };
        group(&mut summary, op::SCHEMA, &self.schemas);
        let channels: Vec<Vec<u8>> = self.channels.iter().map(|(_, r)| r.clone()).collect();
        group(&mut summary, op::CHANNEL, &channels);
        let mut c = Vec::new();
        put_u64(&mut c, self.message_count);
        put_u16(&mut c, self.schemas.len() as u16);
        put_u32(&mut c, self.channels.len() as u32);
        put_u32(&mut c, 0);
        put_u32(&mut c, self.metadata.len() as u32);
        put_u32(&mut c, self.chunks.len() as u32);
        let (start, end) = if self.message_count == 0 { (0, 0) } else { (self.start_ns, self.end_ns) };
        put_u64(&mut c, start);
        put_u64(&mut c, end);
        put_u32(&mut c, (self.channel_counts.len() * 10) as u32);
        for (id, n) in &self.channel_counts {
            put_u16(&mut c, *id);
            put_u64(&mut c, *n);
        }
        let mut stats = Vec::new();
        record(&mut stats, op::STATISTICS, &c);
        group(&mut summary, op::STATISTICS, &[stats]);
        let chunk_indexes: Vec<Vec<u8>> = self
            .chunks
            .iter()
            .map(|ci| {
                let mut c = Vec::new();
                put_u64(&mut c, ci.start_ns);
                put_u64(&mut c, ci.end_ns);
                put_u64(&mut c, ci.offset);
                put_u64(&mut c, ci.length);
                put_u32(&mut c, (ci.message_index_offsets.len() * 10) as u32);
                for (id, o) in &ci.message_index_offsets {
                    put_u16(&mut c, *id);
                    put_u64(&mut c, *o);
                }
                put_u64(&mut c, ci.message_index_length);
                put_str(&mut c, "");
                put_u64(&mut c, ci.size);
                put_u64(&mut c, ci.size);
                let mut r = Vec::new();
                record(&mut r, op::CHUNK_INDEX, &c);
                r
            })
            .collect();
        group(&mut summary, op::CHUNK_INDEX, &chunk_indexes);
        let metadata_indexes: Vec<Vec<u8>> = self
            .metadata
            .iter()
            .map(|(offset, length, name)| {
                let mut c = Vec::new();
                put_u64(&mut c, *offset);
                put_u64(&mut c, *length);
                put_str(&mut c, name);
                let mut r = Vec::new();
                record(&mut r, op::METADATA_INDEX, &c);
                r
            })
            .collect();
        group(&mut summary, op::METADATA_INDEX, &metadata_indexes);
        let summary_offset_start = summary_start + summary.len() as u64;
        for (opcode, start, length) in groups {
            let mut c = vec![opcode];
            put_u64(&mut c, start);
            put_u64(&mut c, length);
            record(&mut summary, op::SUMMARY_OFFSET, &c);
        }
        let mut footer = Vec::new();
        footer.push(op::FOOTER);
        put_u64(&mut footer, 20);
        put_u64(&mut footer, summary_start);
        put_u64(&mut footer, summary_offset_start);
        let mut crc = Crc32::new();
        crc.update(&summary);
        crc.update(&footer);
        put_u32(&mut footer, crc.value());
        summary.extend_from_slice(&footer);
        summary.extend_from_slice(MAGIC);
        self.out.write_all(&summary)?;
        self.out.flush()?;
        Ok(self.out)
    }
}
