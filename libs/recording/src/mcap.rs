//! A small MCAP writer (format version 0, <https://mcap.dev/spec>): header, schema and channel records
//! in the data section, messages in uncompressed chunks with a message index per channel, then a
//! summary section (schemas, channels, chunk indexes, statistics, summary offsets) and the footer.
//! Enough for `ros2 bag info/play` (rosbag2_storage_mcap), Foxglove, PlotJuggler and `rosbags`.

use std::collections::BTreeMap;
use std::io::{self, Write};

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
const OP_HEADER: u8 = 0x01;
const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
const OP_MESSAGE_INDEX: u8 = 0x07;
const OP_CHUNK_INDEX: u8 = 0x08;
const OP_STATISTICS: u8 = 0x0B;
const OP_SUMMARY_OFFSET: u8 = 0x0E;
const OP_DATA_END: u8 = 0x0F;

/// Chunks are closed when their records reach this size.
pub const CHUNK_TARGET_BYTES: usize = 1 << 20;

#[derive(Default)]
struct Buf(Vec<u8>);

impl Buf {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn bytes_u32(&mut self, b: &[u8]) -> &mut Self {
        self.u32(b.len() as u32);
        self.0.extend_from_slice(b);
        self
    }
    fn string(&mut self, s: &str) -> &mut Self {
        self.bytes_u32(s.as_bytes())
    }
    fn string_map(&mut self, m: &BTreeMap<String, String>) -> &mut Self {
        let mut inner = Buf::default();
        for (k, v) in m {
            inner.string(k).string(v);
        }
        self.bytes_u32(&inner.0)
    }
}

/// Appends one record (opcode, u64 length, content) to `out`.
fn record(out: &mut Vec<u8>, op: u8, content: &[u8]) {
    out.push(op);
    out.extend_from_slice(&(content.len() as u64).to_le_bytes());
    out.extend_from_slice(content);
}

#[derive(Debug, Clone)]
struct Schema {
    id: u16,
    name: String,
    encoding: String,
    data: Vec<u8>,
}

#[derive(Debug, Clone)]
struct Channel {
    id: u16,
    schema_id: u16,
    topic: String,
    message_encoding: String,
    metadata: BTreeMap<String, String>,
}

fn schema_record(s: &Schema) -> Vec<u8> {
    let mut b = Buf::default();
    b.u16(s.id)
        .string(&s.name)
        .string(&s.encoding)
        .bytes_u32(&s.data);
    let mut out = Vec::new();
    record(&mut out, OP_SCHEMA, &b.0);
    out
}

fn channel_record(c: &Channel) -> Vec<u8> {
    let mut b = Buf::default();
    b.u16(c.id)
        .u16(c.schema_id)
        .string(&c.topic)
        .string(&c.message_encoding)
        .string_map(&c.metadata);
    let mut out = Vec::new();
    record(&mut out, OP_CHANNEL, &b.0);
    out
}

#[derive(Default)]
struct OpenChunk {
    records: Vec<u8>,
    start_ns: u64,
    end_ns: u64,
    /// per channel: (log time, offset of the message record in `records`)
    index: BTreeMap<u16, Vec<(u64, u64)>>,
}

/// Writes an MCAP file to `out`. Declare every schema and channel first, then add messages.
pub struct McapWriter<W: Write> {
    out: W,
    position: u64,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    chunk: OpenChunk,
    chunk_indexes: Vec<Vec<u8>>,
    message_counts: BTreeMap<u16, u64>,
    first_ns: Option<u64>,
    last_ns: u64,
    sequence: u32,
}

impl<W: Write> McapWriter<W> {
    /// Writes the magic and the header (`profile` is `ros2` for rosbag2 files).
    pub fn new(mut out: W, profile: &str, library: &str) -> io::Result<Self> {
        let mut head = MAGIC.to_vec();
        let mut b = Buf::default();
        b.string(profile).string(library);
        record(&mut head, OP_HEADER, &b.0);
        out.write_all(&head)?;
        Ok(Self {
            out,
            position: head.len() as u64,
            schemas: Vec::new(),
            channels: Vec::new(),
            chunk: OpenChunk::default(),
            chunk_indexes: Vec::new(),
            message_counts: BTreeMap::new(),
            first_ns: None,
            last_ns: 0,
            sequence: 0,
        })
    }

    fn emit(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.out.write_all(bytes)?;
        self.position += bytes.len() as u64;
        Ok(())
    }

    /// Adds a schema; returns its id (from 1).
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> io::Result<u16> {
        let s = Schema {
            id: self.schemas.len() as u16 + 1,
            name: name.into(),
            encoding: encoding.into(),
            data: data.to_vec(),
        };
        let rec = schema_record(&s);
        self.emit(&rec)?;
        self.schemas.push(s);
        Ok(self.schemas.len() as u16)
    }

    /// Adds a channel on a schema added before; returns its id (from 1).
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        message_encoding: &str,
        metadata: BTreeMap<String, String>,
    ) -> io::Result<u16> {
        if schema_id == 0 || schema_id as usize > self.schemas.len() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("channel {topic}: unknown schema id {schema_id}"),
            ));
        }
        let c = Channel {
            id: self.channels.len() as u16 + 1,
            schema_id,
            topic: topic.into(),
            message_encoding: message_encoding.into(),
            metadata,
        };
        let rec = channel_record(&c);
        self.emit(&rec)?;
        self.channels.push(c);
        Ok(self.channels.len() as u16)
    }

    /// Adds one message (log and publish time in ns). Messages should come in time order.
    pub fn add_message(
        &mut self,
        channel_id: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> io::Result<()> {
        if channel_id == 0 || channel_id as usize > self.channels.len() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("unknown channel id {channel_id}"),
            ));
        }
        let mut b = Buf::default();
        b.u16(channel_id)
            .u32(self.sequence)
            .u64(log_time_ns)
            .u64(publish_time_ns);
        b.0.extend_from_slice(data);
        self.sequence = self.sequence.wrapping_add(1);
        let chunk = &mut self.chunk;
        if chunk.records.is_empty() {
            chunk.start_ns = log_time_ns;
            chunk.end_ns = log_time_ns;
        }
        chunk.start_ns = chunk.start_ns.min(log_time_ns);
        chunk.end_ns = chunk.end_ns.max(log_time_ns);
        chunk
            .index
            .entry(channel_id)
            .or_default()
            .push((log_time_ns, chunk.records.len() as u64));
        record(&mut chunk.records, OP_MESSAGE, &b.0);
        *self.message_counts.entry(channel_id).or_default() += 1;
        self.first_ns = Some(self.first_ns.map_or(log_time_ns, |f| f.min(log_time_ns)));
        self.last_ns = self.last_ns.max(log_time_ns);
        if self.chunk.records.len() >= CHUNK_TARGET_BYTES {
            self.close_chunk()?;
        }
        Ok(())
    }

    fn close_chunk(&mut self) -> io::Result<()> {
        if self.chunk.records.is_empty() {
            return Ok(());
        }
        let chunk = std::mem::take(&mut self.chunk);
        let mut b = Buf::default();
        b.u64(chunk.start_ns)
            .u64(chunk.end_ns)
            .u64(chunk.records.len() as u64)
            .u32(0)
            .string("")
            .u64(chunk.records.len() as u64);
        b.0.extend_from_slice(&chunk.records);
        let mut rec = Vec::new();
        record(&mut rec, OP_CHUNK, &b.0);
        let chunk_start = self.position;
        self.emit(&rec)?;
        let chunk_length = rec.len() as u64;
        let index_start = self.position;
        let mut offsets = Buf::default();
        let mut indexes = Vec::new();
        for (channel, entries) in &chunk.index {
            offsets
                .u16(*channel)
                .u64(index_start + indexes.len() as u64);
            let mut e = Buf::default();
            for (t, o) in entries {
                e.u64(*t).u64(*o);
            }
            let mut m = Buf::default();
            m.u16(*channel).bytes_u32(&e.0);
            record(&mut indexes, OP_MESSAGE_INDEX, &m.0);
        }
        self.emit(&indexes)?;
        let mut ci = Buf::default();
        ci.u64(chunk.start_ns)
            .u64(chunk.end_ns)
            .u64(chunk_start)
            .u64(chunk_length)
            .bytes_u32(&offsets.0)
            .u64(indexes.len() as u64)
            .string("")
            .u64(chunk.records.len() as u64)
            .u64(chunk.records.len() as u64);
        let mut ci_rec = Vec::new();
        record(&mut ci_rec, OP_CHUNK_INDEX, &ci.0);
        self.chunk_indexes.push(ci_rec);
        Ok(())
    }

    /// Closes the last chunk, writes the summary and footer; returns the writer.
    pub fn finish(mut self) -> io::Result<W> {
        self.close_chunk()?;
        let mut data_end = Vec::new();
        record(&mut data_end, OP_DATA_END, &0u32.to_le_bytes());
        self.emit(&data_end)?;

        let summary_start = self.position;
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |w: &mut Self, op: u8, bytes: Vec<u8>| -> io::Result<()> {
            if !bytes.is_empty() {
                groups.push((op, w.position, bytes.len() as u64));
                w.emit(&bytes)?;
            }
            Ok(())
        };
        let schemas: Vec<u8> = self.schemas.iter().flat_map(schema_record).collect();
        group(&mut self, OP_SCHEMA, schemas)?;
        let channels: Vec<u8> = self.channels.iter().flat_map(channel_record).collect();
        group(&mut self, OP_CHANNEL, channels)?;
        let chunk_indexes: Vec<u8> = self.chunk_indexes.concat();
        group(&mut self, OP_CHUNK_INDEX, chunk_indexes)?;
        let mut st = Buf::default();
        let total: u64 = self.message_counts.values().sum();
        st.u64(total)
            .u16(self.schemas.len() as u16)
            .u32(self.channels.len() as u32)
            .u32(0)
            .u32(0)
            .u32(self.chunk_indexes.len() as u32)
            .u64(self.first_ns.unwrap_or(0))
            .u64(self.last_ns);
        let mut counts = Buf::default();
        for (c, n) in &self.message_counts {
            counts.u16(*c).u64(*n);
        }
        st.bytes_u32(&counts.0);
        let mut stats = Vec::new();
        record(&mut stats, OP_STATISTICS, &st.0);
        group(&mut self, OP_STATISTICS, stats)?;

        let summary_offset_start = self.position;
        let mut offsets = Vec::new();
        for (op, start, len) in &groups {
            let mut b = Buf::default();
            b.u8(*op).u64(*start).u64(*len);
            record(&mut offsets, OP_SUMMARY_OFFSET, &b.0);
        }
        self.emit(&offsets)?;
        let mut footer = Vec::new();
        let mut f = Buf::default();
        f.u64(summary_start).u64(summary_offset_start).u32(0);
        record(&mut footer, OP_FOOTER, &f.0);
        footer.extend_from_slice(MAGIC);
        self.emit(&footer)?;
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn u64_at(b: &[u8], at: usize) -> u64 {
        u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
    }

    #[test]
    fn file_has_magic_header_footer_and_consistent_offsets() {
        let mut w = McapWriter::new(Vec::new(), "ros2", "test").unwrap();
        let s = w.add_schema("std_msgs/msg/Empty", "ros2msg", b"").unwrap();
        let c = w.add_channel(s, "/x", "cdr", BTreeMap::new()).unwrap();
        for k in 0..10 {
            w.add_message(c, k * 1000, k * 1000, &[0, 1, 0, 0, 0, 0, 0, 0])
                .unwrap();
        }
        assert!(w.add_message(7, 0, 0, &[]).is_err());
        let bytes = w.finish().unwrap();
        assert_eq!(&bytes[..8], MAGIC);
        assert_eq!(&bytes[bytes.len() - 8..], MAGIC);
        let footer = bytes.len() - 8 - 29;
        assert_eq!(bytes[footer], OP_FOOTER);
        assert_eq!(u64_at(&bytes, footer + 1), 20);
        let summary_start = u64_at(&bytes, footer + 9) as usize;
        // the summary starts with the schema group
        assert_eq!(bytes[summary_start], OP_SCHEMA);
        // walk the summary records: the statistics record holds the message count
        let mut at = summary_start;
        let mut found = false;
        while at < footer {
            let len = u64_at(&bytes, at + 1) as usize;
            if bytes[at] == OP_STATISTICS {
                assert_eq!(u64_at(&bytes, at + 9), 10);
                found = true;
            }
            at += 9 + len;
        }
        assert_eq!(at, footer);
        assert!(found);
        // the first chunk follows the header, schema and channel records
        assert!(bytes.iter().skip(8).any(|b| *b == OP_CHUNK));
    }
}
