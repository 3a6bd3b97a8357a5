//! Reading an MCAP file held in memory: every record checked, every error
//! naming the byte offset where it was found.

use std::collections::BTreeMap;

use super::crc::crc32;
use super::{op, MAGIC};

/// What is wrong with a file, and where.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("offset {offset}: {message}")]
pub struct McapError {
    /// Byte offset from the start of the file.
    pub offset: u64,
    pub message: String,
}

fn err<T>(offset: u64, message: impl Into<String>) -> Result<T, McapError> {
    Err(McapError { offset, message: message.into() })
}

#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header {
    pub profile: String,
    pub library: String,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Schema {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
    pub data: Vec<u8>,
    /// Where the Message record starts in the file (inside its chunk).
    pub offset: u64,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Metadata {
    pub name: String,
    pub entries: BTreeMap<String, String>,
}

#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Statistics {
    pub message_count: u64,
    pub schema_count: u16,
    pub channel_count: u32,
    pub attachment_count: u32,
    pub metadata_count: u32,
    pub chunk_count: u32,
    pub message_start_time: u64,
    pub message_end_time: u64,
    pub channel_message_counts: BTreeMap<u16, u64>,
}

/// A whole MCAP file, read and checked.
#[derive(Debug, Clone, Default)]
pub struct McapFile {
    pub header: Header,
    pub schemas: BTreeMap<u16, Schema>,
    pub channels: BTreeMap<u16, Channel>,
    /// Every message, in file order.
    pub messages: Vec<Message>,
    pub metadata: Vec<Metadata>,
    /// The summary's statistics, when the file has them.
    pub statistics: Option<Statistics>,
    pub chunk_count: u32,
    /// Whether the data section and summary CRCs were present (non-zero) and checked.
    pub data_crc_checked: bool,
    pub summary_crc_checked: bool,
}

/// A reader over a byte slice that knows its absolute offset in the file.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    base: u64,
    what: &'static str,
}

impl<'a> Cursor<'a> {
    fn new(bytes: &'a [u8], base: u64, what: &'static str) -> Self {
        Cursor { bytes, pos: 0, base, what }
    }
    fn at(&self) -> u64 {
        self.base + self.pos as u64
    }
    fn left(&self) -> usize {
        self.bytes.len() - self.pos
    }
    fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8], McapError> {
        if self.left() < n {
            return err(
                self.at(),
                format!("{} field '{field}' needs {n} bytes, only {} left in the record", self.what, self.left()),
            );
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }
    fn u8(&mut self, f: &str) -> Result<u8, McapError> {
        Ok(self.take(1, f)?[0])
    }
    fn u16(&mut self, f: &str) -> Result<u16, McapError> {
        Ok(u16::from_le_bytes(self.take(2, f)?.try_into().expect("2 bytes")))
    }
    fn u32(&mut self, f: &str) -> Result<u32, McapError> {
        Ok(u32::from_le_bytes(self.take(4, f)?.try_into().expect("4 bytes")))
    }
    fn u64(&mut self, f: &str) -> Result<u64, McapError> {
        Ok(u64::from_le_bytes(self.take(8, f)?.try_into().expect("8 bytes")))
    }
    fn bytes32(&mut self, f: &str) -> Result<&'a [u8], McapError> {
        let n = self.u32(f)? as usize;
        self.take(n, f)
    }
    fn string(&mut self, f: &str) -> Result<String, McapError> {
        let at = self.at();
        let b = self.bytes32(f)?;
        String::from_utf8(b.to_vec())
            .map_err(|e| McapError { offset: at, message: format!("{} field '{f}' is not UTF-8: {e}", self.what) })
    }
    fn string_map(&mut self, f: &str) -> Result<BTreeMap<String, String>, McapError> {
        let at = self.at();
        let mut inner = Cursor::new(self.bytes32(f)?, at + 4, self.what);
        let mut m = BTreeMap::new();
        while inner.left() > 0 {
            let k = inner.string(f)?;
            let v = inner.string(f)?;
            m.insert(k, v);
        }
        Ok(m)
    }
    fn rest(&mut self) -> &'a [u8] {
        let s = &self.bytes[self.pos..];
        self.pos = self.bytes.len();
        s
    }
    /// The next record: (offset, opcode, content).
    fn record(&mut self) -> Result<(u64, u8, &'a [u8]), McapError> {
        let at = self.at();
        if self.left() < 9 {
            return err(at, format!("a record needs 9 bytes of opcode and length, only {} left", self.left()));
        }
        let opcode = self.u8("opcode")?;
        let len = self.u64("length")?;
        if len > self.left() as u64 {
            return err(
                at,
                format!("record 0x{opcode:02x} claims {len} bytes, only {} left: the file is truncated", self.left()),
            );
        }
        Ok((at, opcode, self.take(len as usize, "content")?))
    }
}

fn record_name(opcode: u8) -> &'static str {
    match opcode {
        op::HEADER => "Header",
        op::FOOTER => "Footer",
        op::SCHEMA => "Schema",
        op::CHANNEL => "Channel",
        op::MESSAGE => "Message",
        op::CHUNK => "Chunk",
        op::MESSAGE_INDEX => "MessageIndex",
        op::CHUNK_INDEX => "ChunkIndex",
        op::ATTACHMENT => "Attachment",
        op::ATTACHMENT_INDEX => "AttachmentIndex",
        op::STATISTICS => "Statistics",
        op::METADATA => "Metadata",
        op::METADATA_INDEX => "MetadataIndex",
        op::SUMMARY_OFFSET => "SummaryOffset",
        op::DATA_END => "DataEnd",
        _ => "unknown",
    }
}

impl McapFile {
    /// Reads and checks a whole file.
    pub fn parse(bytes: &[u8]) -> Result<McapFile, McapError> {
        if bytes.len() < 8 || &bytes[..8] != MAGIC {
            return err(0, "not an MCAP file: it does not start with the magic \\x89MCAP0\\r\\n");
        }
        let mut file = McapFile::default();
        let mut cur = Cursor::new(bytes, 0, "record");
        cur.pos = 8;
        let mut seen_header = false;
        let mut in_summary = false;
        let mut statistics_at = 0;
        loop {
            if cur.left() == 0 {
                return err(cur.at(), "the file ends without a Footer: it is truncated (was the recording cut short?)");
            }
            let (at, opcode, content) = cur.record()?;
            if !seen_header && opcode != op::HEADER {
                return err(
                    at,
                    format!("expected the Header record first, found {} (0x{opcode:02x})", record_name(opcode)),
                );
            }
            let mut c = Cursor::new(content, at + 9, record_name(opcode));
            match opcode {
                op::HEADER => {
                    if seen_header {
                        return err(at, "a second Header record");
                    }
                    seen_header = true;
                    file.header = Header { profile: c.string("profile")?, library: c.string("library")? };
                }
                op::SCHEMA | op::CHANNEL | op::MESSAGE => file.data_record(at, opcode, &mut c, in_summary)?,
                op::CHUNK => {
                    if in_summary {
                        return err(at, "a Chunk record in the summary section");
                    }
                    file.chunk(&mut c)?;
                }
                op::METADATA => {
                    file.metadata.push(Metadata { name: c.string("name")?, entries: c.string_map("metadata")? })
                }
                op::STATISTICS => {
                    statistics_at = at;
                    file.statistics = Some(statistics(&mut c)?);
                }
                op::DATA_END => {
                    let crc = c.u32("data_section_crc")?;
                    if crc != 0 {
                        let actual = crc32(&bytes[..at as usize]);
                        if actual != crc {
                            return err(
                                at,
                                format!(
                                    "data section CRC mismatch: DataEnd says {crc:08x}, the bytes give {actual:08x}"
                                ),
                            );
                        }
                        file.data_crc_checked = true;
                    }
                    in_summary = true;
                }
                op::FOOTER => {
                    let summary_start = c.u64("summary_start")?;
                    let _summary_offset_start = c.u64("summary_offset_start")?;
                    let crc = c.u32("summary_crc")?;
                    if crc != 0 && summary_start != 0 {
                        if summary_start > at {
                            return err(at, format!("Footer: summary_start {summary_start} is past the Footer"));
                        }
                        let actual = crc32(&bytes[summary_start as usize..(at + 9 + 16) as usize]);
                        if actual != crc {
                            return err(
                                at,
                                format!("summary CRC mismatch: the Footer says {crc:08x}, the bytes give {actual:08x}"),
                            );
                        }
                        file.summary_crc_checked = true;
                    }
                    let end = cur.at();
                    if cur.left() != 8 || &bytes[end as usize..] != MAGIC {
                        return err(end, "expected the closing magic right after the Footer");
                    }
                    break;
                }
                // Indexes, attachments and records of other opcodes are skipped.
                _ => {}
            }
        }
        file.check_statistics(statistics_at)?;
        Ok(file)
    }

    fn data_record(&mut self, at: u64, opcode: u8, c: &mut Cursor<'_>, in_summary: bool) -> Result<(), McapError> {
        match opcode {
            op::SCHEMA => {
                let s = Schema {
                    id: c.u16("id")?,
                    name: c.string("name")?,
                    encoding: c.string("encoding")?,
                    data: c.bytes32("data")?.to_vec(),
                };
                if s.id == 0 {
                    return err(at, "Schema id 0 is reserved for \"no schema\"");
                }
                match self.schemas.get(&s.id) {
                    Some(old) if *old != s => return err(at, format!("Schema {} is defined twice, differently", s.id)),
                    Some(_) => {}
                    None if in_summary => {
                        return err(
                            at,
                            format!("the summary lists Schema {}, which the data section does not define", s.id),
                        )
                    }
                    None => {
                        self.schemas.insert(s.id, s);
                    }
                }
            }
            op::CHANNEL => {
                let ch = Channel {
                    id: c.u16("id")?,
                    schema_id: c.u16("schema_id")?,
                    topic: c.string("topic")?,
                    message_encoding: c.string("message_encoding")?,
                    metadata: c.string_map("metadata")?,
                };
                if ch.schema_id != 0 && !self.schemas.contains_key(&ch.schema_id) {
                    return err(
                        at,
                        format!(
                            "Channel {} (\"{}\") refers to Schema {}, which no record before it defines",
                            ch.id, ch.topic, ch.schema_id
                        ),
                    );
                }
                match self.channels.get(&ch.id) {
                    Some(old) if *old != ch => {
                        return err(at, format!("Channel {} is defined twice, differently", ch.id))
                    }
                    Some(_) => {}
                    None if in_summary => {
                        return err(
                            at,
                            format!("the summary lists Channel {}, which the data section does not define", ch.id),
                        )
                    }
                    None => {
                        self.channels.insert(ch.id, ch);
                    }
                }
            }
            _ => {
                if in_summary {
                    return err(at, "a Message record in the summary section");
                }
                let m = Message {
                    channel_id: c.u16("channel_id")?,
                    sequence: c.u32("sequence")?,
                    log_time: c.u64("log_time")?,
                    publish_time: c.u64("publish_time")?,
                    data: c.rest().to_vec(),
                    offset: at,
                };
                if !self.channels.contains_key(&m.channel_id) {
                    return err(at, format!("Message on Channel {}, which no record before it defines", m.channel_id));
                }
                self.messages.push(m);
            }
        }
        Ok(())
    }

    fn chunk(&mut self, c: &mut Cursor<'_>) -> Result<(), McapError> {
        let _start = c.u64("message_start_time")?;
        let _end = c.u64("message_end_time")?;
        let size = c.u64("uncompressed_size")?;
        let crc = c.u32("uncompressed_crc")?;
        let at_compression = c.at();
        let compression = c.string("compression")?;
        let len = c.u64("records length")?;
        let records_at = c.at();
        let records = c.take(len.min(usize::MAX as u64) as usize, "records")?;
        if !compression.is_empty() {
            return err(
                at_compression,
                format!("chunk compression \"{compression}\" is not supported (only uncompressed chunks)"),
            );
        }
        if size != len {
            return err(records_at, format!("chunk: uncompressed_size {size} differs from the records' length {len}"));
        }
        if crc != 0 {
            let actual = crc32(records);
            if actual != crc {
                return err(
                    records_at,
                    format!("chunk CRC mismatch: the chunk says {crc:08x}, its records give {actual:08x}"),
                );
            }
        }
        let mut inner = Cursor::new(records, records_at, "record");
        while inner.left() > 0 {
            let (at, opcode, content) = inner.record()?;
            if !matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                return err(at, format!("a {} record (0x{opcode:02x}) inside a chunk", record_name(opcode)));
            }
            let mut rc = Cursor::new(content, at + 9, record_name(opcode));
            self.data_record(at, opcode, &mut rc, false)?;
        }
        self.chunk_count += 1;
        Ok(())
    }

    fn check_statistics(&self, at: u64) -> Result<(), McapError> {
        let Some(s) = &self.statistics else { return Ok(()) };
        let mismatch = |what: &str, said: u64, found: u64| {
            err(at, format!("Statistics say {said} {what}, the file holds {found}"))
        };
        if s.message_count != self.messages.len() as u64 {
            return mismatch("messages", s.message_count, self.messages.len() as u64);
        }
        if s.channel_count as usize != self.channels.len() {
            return mismatch("channels", s.channel_count as u64, self.channels.len() as u64);
        }
        if s.schema_count as usize != self.schemas.len() {
            return mismatch("schemas", s.schema_count as u64, self.schemas.len() as u64);
        }
        let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
        for m in &self.messages {
            *counts.entry(m.channel_id).or_default() += 1;
        }
        for (id, n) in &s.channel_message_counts {
            let found = counts.get(id).copied().unwrap_or(0);
            if found != *n {
                return mismatch(&format!("messages on channel {id}"), *n, found);
            }
        }
        Ok(())
    }

    /// The channel of `topic`.
    pub fn channel(&self, topic: &str) -> Option<&Channel> {
        self.channels.values().find(|c| c.topic == topic)
    }

    /// The messages of `topic`, in file order.
    pub fn messages_on<'a>(&'a self, topic: &str) -> impl Iterator<Item = &'a Message> + 'a {
        let id = self.channel(topic).map(|c| c.id);
        self.messages.iter().filter(move |m| Some(m.channel_id) == id)
    }
}

fn statistics(c: &mut Cursor<'_>) -> Result<Statistics, McapError> {
    let mut s = Statistics {
        message_count: c.u64("message_count")?,
        schema_count: c.u16("schema_count")?,
        channel_count: c.u32("channel_count")?,
        attachment_count: c.u32("attachment_count")?,
        metadata_count: c.u32("metadata_count")?,
        chunk_count: c.u32("chunk_count")?,
        message_start_time: c.u64("message_start_time")?,
        message_end_time: c.u64("message_end_time")?,
        channel_message_counts: BTreeMap::new(),
    };
    let at = c.at();
    let mut inner = Cursor::new(c.bytes32("channel_message_counts")?, at + 4, "Statistics");
    while inner.left() > 0 {
        let id = inner.u16("channel_message_counts")?;
        let n = inner.u64("channel_message_counts")?;
        s.channel_message_counts.insert(id, n);
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap::Writer;

    fn meta(pairs: &[(&str, &str)]) -> BTreeMap<String, String> {
        pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect()
    }

    /// Two channels, enough messages for several chunks, metadata between.
    fn sample_file() -> Vec<u8> {
        let mut w = Writer::new(Vec::new(), "robel", "robel-test").unwrap();
        let s1 = w.add_schema("A", "jsonschema", b"{}").unwrap();
        let s2 = w.add_schema("B", "jsonschema", b"{\"type\":\"object\"}").unwrap();
        let a = w.add_channel(s1, "a", "json", &meta(&[("k", "v")])).unwrap();
        let b = w.add_channel(s2, "b", "json", &BTreeMap::new()).unwrap();
        let big = vec![b'x'; 300_000];
        for i in 0..10u32 {
            let (ch, data) = if i % 3 == 0 { (b, big.clone()) } else { (a, format!("{{\"i\":{i}}}").into_bytes()) };
            w.write_message(ch, i, 1000 + i as u64 * 10, 900 + i as u64, &data).unwrap();
            if i == 4 {
                w.write_metadata("run", &meta(&[("seed", "7")])).unwrap();
            }
        }
        w.finish().unwrap()
    }

    #[test]
    fn every_record_comes_back_in_order() {
        let bytes = sample_file();
        let f = McapFile::parse(&bytes).unwrap();
        assert_eq!(f.header, Header { profile: "robel".into(), library: "robel-test".into() });
        assert_eq!(f.schemas.len(), 2);
        assert_eq!(f.schemas[&2].data, b"{\"type\":\"object\"}");
        assert_eq!(f.channels[&0].metadata, meta(&[("k", "v")]));
        assert_eq!(f.channel("b").unwrap().schema_id, 2);
        assert_eq!(f.messages.len(), 10);
        for (i, m) in f.messages.iter().enumerate() {
            assert_eq!((m.sequence, m.log_time, m.publish_time), (i as u32, 1000 + i as u64 * 10, 900 + i as u64));
            assert_eq!(m.channel_id, if i % 3 == 0 { 1 } else { 0 });
            if i % 3 != 0 {
                assert_eq!(m.data, format!("{{\"i\":{i}}}").into_bytes());
            } else {
                assert_eq!(m.data.len(), 300_000);
            }
        }
        assert_eq!(f.metadata, vec![Metadata { name: "run".into(), entries: meta(&[("seed", "7")]) }]);
        let s = f.statistics.as_ref().unwrap();
        assert_eq!((s.message_count, s.schema_count, s.channel_count, s.metadata_count), (10, 2, 2, 1));
        assert_eq!((s.message_start_time, s.message_end_time), (1000, 1090));
        assert_eq!(s.channel_message_counts, BTreeMap::from([(0, 6), (1, 4)]));
        assert!(f.chunk_count >= 2 && s.chunk_count == f.chunk_count, "{} chunks", f.chunk_count);
        assert!(f.data_crc_checked && f.summary_crc_checked);
        assert_eq!(f.messages_on("a").count(), 6);
    }

    #[test]
    fn an_empty_recording_is_valid() {
        let bytes = Writer::new(Vec::new(), "", "").unwrap().finish().unwrap();
        let f = McapFile::parse(&bytes).unwrap();
        assert!(f.messages.is_empty() && f.channels.is_empty());
        assert_eq!(f.statistics.unwrap().message_count, 0);
    }

    fn error_of(bytes: &[u8]) -> McapError {
        McapFile::parse(bytes).unwrap_err()
    }

    #[test]
    fn a_flipped_byte_in_a_chunk_is_a_crc_error_at_that_chunk() {
        let mut bytes = sample_file();
        let at = bytes.windows(7).position(|w| w == b"{\"i\":1}").unwrap();
        bytes[at + 5] = b'2';
        let e = error_of(&bytes);
        assert!(e.message.contains("chunk CRC mismatch"), "{e}");
        assert!(e.offset < at as u64 && e.offset > 8, "{e}");
    }

    #[test]
    fn a_flipped_byte_in_the_summary_is_a_summary_crc_error() {
        let mut bytes = sample_file();
        let n = bytes.len();
        // The Statistics' message_start_time, well inside the summary.
        let at = (0..n - 8).rev().find(|&i| bytes[i..i + 8] == 1000u64.to_le_bytes()).unwrap();
        bytes[at] ^= 1;
        let e = error_of(&bytes);
        assert!(e.message.contains("summary CRC mismatch"), "{e}");
    }

    #[test]
    fn truncated_and_foreign_files_name_the_offset() {
        let bytes = sample_file();
        let e = error_of(&bytes[..bytes.len() / 2]);
        assert!(e.message.contains("truncated") && e.offset > 0, "{e}");
        let e = error_of(&bytes[..bytes.len() - 3]);
        assert!(e.message.contains("closing magic") || e.message.contains("truncated"), "{e}");
        let e = error_of(b"PK\x03\x04 not mcap at all");
        assert_eq!(e.offset, 0);
        assert!(e.message.contains("magic"), "{e}");
        let e = error_of(&bytes[..8]);
        assert!(e.message.contains("without a Footer"), "{e}");
    }

    #[test]
    fn records_that_refer_to_nothing_are_errors() {
        // A message on channel 5, written by hand after a valid header.
        let mut w = Writer::new(Vec::new(), "", "").unwrap();
        w.flush_chunk().unwrap();
        let mut bytes = w.finish().unwrap();
        let header_end = 8 + 9 + 8;
        let mut rec = vec![op::MESSAGE];
        rec.extend_from_slice(&22u64.to_le_bytes());
        rec.extend_from_slice(&5u16.to_le_bytes());
        rec.extend_from_slice(&[0; 20]);
        bytes.splice(header_end..header_end, rec);
        let e = error_of(&bytes);
        assert_eq!(e.offset, header_end as u64);
        assert!(e.message.contains("Channel 5"), "{e}");
        let mut w = Writer::new(Vec::new(), "", "").unwrap();
        assert!(w.write_message(0, 0, 0, 0, b"").is_err());
        assert!(w.add_channel(3, "x", "json", &BTreeMap::new()).is_err());
    }

    #[test]
    fn compressed_chunks_are_refused_by_name() {
        let mut bytes = Writer::new(Vec::new(), "", "").unwrap().finish().unwrap();
        let at = 8 + 9 + 8;
        let mut c = Vec::new();
        for v in [0u64, 0, 4] {
            c.extend_from_slice(&v.to_le_bytes());
        }
        c.extend_from_slice(&0u32.to_le_bytes());
        c.extend_from_slice(&4u32.to_le_bytes());
        c.extend_from_slice(b"zstd");
        c.extend_from_slice(&4u64.to_le_bytes());
        c.extend_from_slice(b"\x28\xb5\x2f\xfd");
        let mut rec = vec![op::CHUNK];
        rec.extend_from_slice(&(c.len() as u64).to_le_bytes());
        rec.extend_from_slice(&c);
        bytes.splice(at..at, rec);
        let e = error_of(&bytes);
        assert_eq!(e.offset, (at + 9 + 28) as u64, "{e}");
        assert!(e.message.contains("\"zstd\" is not supported"), "{e}");
    }
}
