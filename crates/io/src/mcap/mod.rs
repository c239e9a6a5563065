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
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

mod chunk;
mod stats;
mod write;
use chunk::ChunkCursor;
pub use stats::McapReadStats;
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
