//! MCAP input: ROS 2 `sensor_msgs/msg/PointCloud2` messages, one scan each (docs/pipeline.md, input model).
//!
//! The file is streamed record by record through the `mcap` crate's sans-io
//! [`LinearReader`] over a `BufReader<File>`: memory scales with the largest chunk, never
//! with the file. Chunks are taken whole from the reader and decompressed here (zstd,
//! lz4 or none), with their length and CRC checked before any of their messages is
//! used, so that a damaged chunk is skipped as a unit and reading goes on after it.
//!
//! Errors name the file, the topic, the message index (0-based, counting the selected
//! messages in file order) and the cause. Per-message and per-chunk errors are yielded
//! and reading continues; a file-level error (truncated file, bad magic, a record longer
//! than the file) is the last item. [`McapScanReader::stats`] counts what was skipped.
//!
//! Every allocation is bounded by bytes present in the file: records by the file's
//! length, a chunk's decompressed buffer grows with the output actually produced (and
//! is capped by [`McapReadOptions::max_chunk_bytes`]), and point clouds are checked by
//! [`super::pointcloud2`].

use super::las::ReadOptions;
use super::pointcloud2::{cloud_to_scan, decode_pointcloud2, CloudScan};
use crate::{Error, Result};
use mcap::read::ChannelAccumulator;
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

mod write;
pub use write::PointCloudMcapWriter;

/// What to read from an MCAP file.
#[derive(Debug, Clone, PartialEq)]
pub struct McapReadOptions {
    /// Topics to read; empty = every topic whose schema is a PointCloud2.
    pub topics: Vec<String>,
    /// Origin and virtual-row settings applied to each cloud.
    pub scan: ReadOptions,
    /// Largest decompressed chunk accepted, bytes (default [`DEFAULT_MAX_CHUNK_BYTES`]).
    pub max_chunk_bytes: u64,
}

/// Default budget of one decompressed chunk, bytes (128 MiB: 8 million points of 16
/// bytes). Reading a chunk takes about 6.5 times its decompressed size at the peak
/// (the chunk, the decoded clouds, their scans), so the default keeps a hostile 25 kB
/// zstd chunk under 1 GB.
pub const DEFAULT_MAX_CHUNK_BYTES: u64 = 128 << 20;

impl Default for McapReadOptions {
    fn default() -> Self {
        McapReadOptions {
            topics: Vec::new(),
            scan: ReadOptions::default(),
            max_chunk_bytes: DEFAULT_MAX_CHUNK_BYTES,
        }
    }
}

/// One PointCloud2 message turned into a scan.
#[derive(Debug, Clone)]
pub struct McapScan {
    /// Topic of the message.
    pub topic: String,
    /// Index among the selected messages of the file, 0-based, file order.
    pub index: usize,
    /// MCAP log time, nanoseconds.
    pub log_time_ns: u64,
    /// MCAP publish time, nanoseconds.
    pub publish_time_ns: u64,
    /// MCAP sequence number.
    pub sequence: u32,
    /// The decoded cloud and its scan (stamped with the header time).
    pub cloud: CloudScan,
    /// The channel (topic, schema, encoding), for pass-through.
    pub channel: Arc<mcap::Channel<'static>>,
    /// The raw CDR message, for pass-through.
    pub data: Vec<u8>,
}

impl McapScan {
    /// The message as it came, to pass through into a Foxglove output beside its
    /// landmarks.
    pub fn pass_through(&self) -> super::foxglove::PassThrough<'_> {
        let schema = self.channel.schema.as_ref();
        super::foxglove::PassThrough {
            topic: &self.topic,
            schema: (
                schema.map_or("", |x| x.name.as_str()),
                schema.map_or("", |x| x.encoding.as_str()),
                schema.map_or(&[][..], |x| &x.data[..]),
            ),
            message_encoding: &self.channel.message_encoding,
            data: &self.data,
        }
    }
}

/// Counts kept while reading.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct McapReadStats {
    /// Messages seen on any topic.
    pub messages_total: u64,
    /// Messages on the selected topics.
    pub messages_selected: u64,
    /// Scans yielded.
    pub scans: u64,
    /// Selected messages that could not be decoded (each yielded as an error).
    pub messages_skipped: u64,
    /// Chunks skipped for a bad CRC, length or compression.
    pub chunks_skipped: u64,
    /// Selected messages lost in skipped chunks (from the chunks' message indexes).
    pub messages_in_skipped_chunks: u64,
    /// Reading stopped early at a file-level error (truncation, bad magic, bad length).
    pub stopped_early: bool,
    /// Topics seen with their schema names.
    pub topics: BTreeMap<String, String>,
}

struct ChunkCursor {
    buf: Vec<u8>,
    pos: usize,
    index: u64,
}

/// Streams the PointCloud2 scans of an MCAP file; see the module docs for error
/// behaviour.
pub struct McapScanReader {
    file: BufReader<File>,
    reader: LinearReader,
    st: State,
}

/// Everything but the byte source, so records borrowed from the reader can be handled.
struct State {
    path: PathBuf,
    channels: ChannelAccumulator<'static>,
    opts: McapReadOptions,
    stats: McapReadStats,
    chunk: Option<ChunkCursor>,
    chunks_seen: u64,
    last_chunk_bad: bool,
    past_data_end: bool,
    done: bool,
    tail_errors: Vec<Error>,
    last_selected: Option<(String, usize)>,
}

impl McapScanReader {
    /// Opens `path` for streaming.
    pub fn open(path: &Path, opts: &McapReadOptions) -> Result<Self> {
        super::regular::require_regular_file(path)?;
        let file = File::open(path).map_err(|e| Error::io(path, e))?;
        let file_len = file.metadata().map_err(|e| Error::io(path, e))?.len();
        let limit = usize::try_from(file_len).unwrap_or(usize::MAX).max(64);
        let options = LinearReaderOptions::default()
            .with_emit_chunks(true)
            .with_record_length_limit(limit);
        Ok(McapScanReader {
            file: BufReader::with_capacity(1 << 20, file),
            reader: LinearReader::new_with_options(options),
            st: State {
                path: path.to_path_buf(),
                channels: ChannelAccumulator::default(),
                opts: opts.clone(),
                stats: McapReadStats::default(),
                chunk: None,
                chunks_seen: 0,
                last_chunk_bad: false,
                past_data_end: false,
                done: false,
                tail_errors: Vec::new(),
                last_selected: None,
            },
        })
    }

    /// Counts so far (final once the iterator is exhausted).
    pub fn stats(&self) -> &McapReadStats {
        &self.st.stats
    }
}

impl State {
    fn err(&self, message: impl Into<String>) -> Error {
        Error::format(&self.path, message)
    }

    fn selected(&self, channel: &mcap::Channel<'_>) -> bool {
        if self.opts.topics.is_empty() {
            channel
                .schema
                .as_ref()
                .is_some_and(|s| s.name.ends_with("PointCloud2"))
        } else {
            self.opts.topics.contains(&channel.topic)
        }
    }

    /// Handles one record; `Some` when it yields an item.
    fn on_record(&mut self, opcode: u8, body: &[u8], in_chunk: bool) -> Option<Result<McapScan>> {
        // Parse only the records used: the others are skipped unread, so a malformed one
        // cannot stop the scan (`mcap` 0.26 panics on an attachment shorter than its
        // header, for one).
        use mcap::records::op;
        if !matches!(
            opcode,
            op::SCHEMA | op::CHANNEL | op::MESSAGE | op::CHUNK | op::MESSAGE_INDEX | op::DATA_END
        ) {
            return None;
        }
        let record = match mcap::parse_record(opcode, body) {
            Ok(r) => r,
            Err(e) => {
                return Some(Err(self.err(format!(
                    "unreadable record (opcode {opcode:#04x}, {} bytes): {e}",
                    body.len()
                ))))
            }
        };
        match record {
            Record::DataEnd(_) if !in_chunk => self.past_data_end = true,
            _ if self.past_data_end => {} // the summary repeats schemas and channels
            Record::Schema { header, data } => {
                let name = header.name.clone();
                if let Err(e) = self
                    .channels
                    .add_schema(header, Cow::Owned(data.into_owned()))
                {
                    return Some(Err(self.err(format!("schema `{name}`: {e}"))));
                }
            }
            Record::Channel(c) => {
                let (topic, id) = (c.topic.clone(), c.id);
                if let Err(e) = self.channels.add_channel(c) {
                    return Some(Err(self.err(format!("channel `{topic}`: {e}"))));
                }
                if let Some(ch) = self.channels.get(id) {
                    let schema = ch
                        .schema
                        .as_ref()
                        .map_or("(none)".into(), |s| s.name.clone());
                    self.stats.topics.insert(topic, schema);
                }
            }
            Record::Chunk { header, data } => {
                self.chunks_seen += 1;
                match self.decompress_chunk(&header, &data) {
                    Ok(buf) => {
                        self.last_chunk_bad = false;
                        self.chunk = Some(ChunkCursor {
                            buf,
                            pos: 0,
                            index: self.chunks_seen - 1,
                        });
                    }
                    Err(cause) => {
                        self.last_chunk_bad = true;
                        self.stats.chunks_skipped += 1;
                        return Some(Err(self.err(format!(
                            "chunk {} ({} compression, {} bytes): {cause}; its messages are skipped",
                            self.chunks_seen - 1,
                            if header.compression.is_empty() {
                                "no"
                            } else {
                                &header.compression
                            },
                            header.compressed_size
                        ))));
                    }
                }
            }
            Record::MessageIndex(ix) if self.last_chunk_bad => {
                if let Some(ch) = self.channels.get(ix.channel_id) {
                    if self.selected(&ch) {
                        self.stats.messages_in_skipped_chunks += ix.records.len() as u64;
                    }
                }
            }
            Record::Message { header, data } => {
                self.stats.messages_total += 1;
                let Some(channel) = self.channels.get(header.channel_id) else {
                    return Some(Err(self.err(format!(
                        "message (sequence {}) on unknown channel {}",
                        header.sequence, header.channel_id
                    ))));
                };
                if !self.selected(&channel) {
                    return None;
                }
                let index = self.stats.messages_selected as usize;
                self.stats.messages_selected += 1;
                self.last_selected = Some((channel.topic.clone(), index));
                let result = decode_message(&channel, &data, &self.opts.scan);
                return Some(match result {
                    Ok(cloud) => {
                        self.stats.scans += 1;
                        Ok(McapScan {
                            topic: channel.topic.clone(),
                            index,
                            log_time_ns: header.log_time,
                            publish_time_ns: header.publish_time,
                            sequence: header.sequence,
                            cloud,
                            channel,
                            data: data.into_owned(),
                        })
                    }
                    Err(cause) => {
                        self.stats.messages_skipped += 1;
                        Err(self.err(format!(
                            "topic {}, message {index} (log time {} ns): {cause}",
                            channel.topic, header.log_time
                        )))
                    }
                });
            }
            _ => {}
        }
        None
    }

    /// Decompresses a chunk and checks its length and CRC.
    fn decompress_chunk(
        &self,
        header: &mcap::records::ChunkHeader,
        data: &[u8],
    ) -> std::result::Result<Vec<u8>, String> {
        let size = header.uncompressed_size;
        if size > self.opts.max_chunk_bytes {
            return Err(format!(
                "announces {size} uncompressed bytes, more than the {} accepted (the memory \
                 budget of a chunk; `extract --max-chunk-mb` raises it)",
                self.opts.max_chunk_bytes
            ));
        }
        // Grow with the output, starting from what the input can plausibly back.
        let start = (size as usize).min(data.len().saturating_mul(16).max(1 << 20));
        let mut out = Vec::with_capacity(start);
        let read = |r: &mut dyn Read, out: &mut Vec<u8>| {
            r.take(size + 1)
                .read_to_end(out)
                .map_err(|e| format!("bad {} data: {e}", header.compression))
        };
        match header.compression.as_str() {
            "" => out.extend_from_slice(data),
            "zstd" => {
                let mut d = zstd::stream::read::Decoder::new(data)
                    .map_err(|e| format!("bad zstd data: {e}"))?;
                read(&mut d, &mut out)?;
            }
            "lz4" => {
                let mut d = lz4::Decoder::new(data).map_err(|e| format!("bad lz4 data: {e}"))?;
                read(&mut d, &mut out)?;
            }
            other => return Err(format!("unsupported compression `{other}`")),
        }
        if out.len() as u64 != size {
            return Err(format!(
                "decompressed to {} bytes, header says {size}",
                out.len()
            ));
        }
        if header.uncompressed_crc != 0 {
            let crc = crc32fast::hash(&out);
            if crc != header.uncompressed_crc {
                return Err(format!(
                    "CRC mismatch (stored {:08x}, computed {crc:08x})",
                    header.uncompressed_crc
                ));
            }
        }
        Ok(out)
    }

    /// Next record inside the current chunk, `None` when it is used up.
    fn next_in_chunk(&mut self) -> Option<Option<Result<McapScan>>> {
        let mut c = self.chunk.take()?;
        let rest = &c.buf[c.pos..];
        if rest.is_empty() {
            return Some(None);
        }
        let parsed = (rest.len() >= 9)
            .then(|| {
                let opcode = rest[0];
                let mut len = [0u8; 8];
                len.copy_from_slice(&rest[1..9]);
                let len = u64::from_le_bytes(len);
                (len <= (rest.len() - 9) as u64).then_some((opcode, len as usize))
            })
            .flatten();
        let Some((opcode, len)) = parsed else {
            self.last_chunk_bad = true;
            self.stats.chunks_skipped += 1;
            return Some(Some(Err(self.err(format!(
                "chunk {}: record at byte {} runs past the chunk's end; the rest of the chunk is skipped",
                c.index, c.pos
            )))));
        };
        let body_at = c.pos + 9;
        c.pos = body_at + len;
        // Borrow the body out of the cursor without copying the chunk.
        let buf = std::mem::take(&mut c.buf);
        let item = self.on_record(opcode, &buf[body_at..body_at + len], true);
        c.buf = buf;
        self.chunk = Some(c);
        Some(item)
    }

    fn finish_errors(&mut self) {
        let listing = || {
            let t: Vec<String> = self
                .stats
                .topics
                .iter()
                .map(|(t, s)| format!("{t} ({s})"))
                .collect();
            if t.is_empty() {
                "none".to_string()
            } else {
                t.join(", ")
            }
        };
        let mut errors = Vec::new();
        if self.opts.topics.is_empty() {
            if !self
                .stats
                .topics
                .values()
                .any(|s| s.ends_with("PointCloud2"))
            {
                errors.push(self.err(format!("no PointCloud2 topic; topics: {}", listing())));
            }
        } else {
            let seen: BTreeSet<&String> = self.stats.topics.keys().collect();
            for t in &self.opts.topics {
                if !seen.contains(t) {
                    errors.push(self.err(format!(
                        "topic `{t}` not in the file; topics: {}",
                        listing()
                    )));
                }
            }
        }
        errors.reverse();
        self.tail_errors = errors;
    }

    fn fatal(&mut self, e: mcap::McapError) -> Error {
        self.done = true;
        self.chunk = None;
        self.stats.stopped_early = true;
        let cause = match e {
            mcap::McapError::UnexpectedEof => "file is truncated (it ends inside a record)".into(),
            mcap::McapError::BadMagic => {
                "not an MCAP file, or its end is damaged (bad magic)".into()
            }
            mcap::McapError::RecordTooLarge { opcode, len } => {
                format!(
                    "record (opcode {opcode:#04x}) announces {len} bytes, more than the file holds"
                )
            }
            other => other.to_string(),
        };
        let after = match &self.last_selected {
            Some((topic, i)) => format!("after topic {topic}, message {i}"),
            None => "before any selected message".to_string(),
        };
        self.err(format!(
            "{cause}, {after} ({} messages read in all)",
            self.stats.messages_total
        ))
    }
}

impl Iterator for McapScanReader {
    type Item = Result<McapScan>;

    fn next(&mut self) -> Option<Self::Item> {
        let st = &mut self.st;
        loop {
            if let Some(e) = st.tail_errors.pop() {
                return Some(Err(e));
            }
            if st.done {
                return None;
            }
            match st.next_in_chunk() {
                Some(Some(item)) => return Some(item),
                Some(None) => continue,
                None => {}
            }
            let event = match self.reader.next_event() {
                None => {
                    st.done = true;
                    st.finish_errors();
                    continue;
                }
                Some(Err(e)) => return Some(Err(st.fatal(e))),
                Some(Ok(ev)) => ev,
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    let n = loop {
                        match self.file.read(self.reader.insert(need)) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                            Err(e) => {
                                st.done = true;
                                return Some(Err(Error::io(&st.path, e)));
                            }
                        }
                    };
                    self.reader.notify_read(n);
                }
                LinearReadEvent::Record { opcode, data } => {
                    if let Some(item) = st.on_record(opcode, data, false) {
                        return Some(item);
                    }
                }
            }
        }
    }
}

/// Decodes one message of `channel` into a scan; the error is the bare cause.
fn decode_message(
    channel: &mcap::Channel<'_>,
    data: &[u8],
    opts: &ReadOptions,
) -> std::result::Result<CloudScan, String> {
    let schema = channel.schema.as_ref().map_or("", |s| s.name.as_str());
    if !schema.ends_with("PointCloud2") || channel.message_encoding != "cdr" {
        return Err(format!(
            "schema `{schema}` in `{}` encoding is not a ROS 2 sensor_msgs/msg/PointCloud2 (cdr)",
            channel.message_encoding
        ));
    }
    let cause = |e: Error| match e {
        Error::Input(m) => m,
        other => other.to_string(),
    };
    let cloud = decode_pointcloud2(data).map_err(cause)?;
    cloud_to_scan(&cloud, opts).map_err(cause)
}
