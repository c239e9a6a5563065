//! Writing PointCloud2 messages into a new MCAP file.

use crate::{Error, Result};
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

/// Writes PointCloud2 messages into a new MCAP file (tests, benches, conversions):
/// `ros2msg` schema, `cdr` encoding, one channel per topic. Not atomic.
pub struct PointCloudMcapWriter {
    path: PathBuf,
    writer: mcap::Writer<std::io::BufWriter<File>>,
    channels: BTreeMap<String, u16>,
    schema_id: u16,
    sequence: u32,
}

impl PointCloudMcapWriter {
    /// Creates `path`; `compression` as in `mcap` (`None` = uncompressed chunks),
    /// `chunk_size` bytes per chunk (`None` = the crate's default, 1 MiB).
    pub fn create(
        path: &Path,
        compression: Option<mcap::Compression>,
        chunk_size: Option<u64>,
    ) -> Result<Self> {
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        let err = |e: mcap::McapError| Error::format(path, format!("MCAP write: {e}"));
        let mut opts = mcap::WriteOptions::new()
            .compression(compression)
            .profile("ros2")
            .compression_threads(0);
        if chunk_size.is_some() {
            opts = opts.chunk_size(chunk_size);
        }
        let mut writer = opts.create(std::io::BufWriter::new(file)).map_err(err)?;
        let (name, encoding, text) = crate::pointcloud2::mcap_schema();
        let schema_id = writer.add_schema(name, encoding, text).map_err(err)?;
        Ok(PointCloudMcapWriter {
            path: path.to_path_buf(),
            writer,
            channels: BTreeMap::new(),
            schema_id,
            sequence: 0,
        })
    }

    /// Writes one encoded message on `topic` under `schema` (`None` = PointCloud2).
    pub fn write_raw(
        &mut self,
        topic: &str,
        schema: Option<(&str, &str, &[u8])>,
        data: &[u8],
        log_time_ns: u64,
    ) -> Result<()> {
        let err = |e: mcap::McapError| Error::format(&self.path, format!("MCAP write: {e}"));
        let id = match self.channels.get(topic) {
            Some(&id) => id,
            None => {
                let sid = match schema {
                    None => self.schema_id,
                    Some((n, e, d)) => self.writer.add_schema(n, e, d).map_err(err)?,
                };
                let enc = if schema.is_some() { "json" } else { "cdr" };
                let id = self
                    .writer
                    .add_channel(sid, topic, enc, &BTreeMap::new())
                    .map_err(err)?;
                self.channels.insert(topic.to_string(), id);
                id
            }
        };
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: self.sequence,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(err)
    }

    /// Encodes and writes `cloud` on `topic`, stamped with its header time.
    pub fn write_cloud(
        &mut self,
        topic: &str,
        cloud: &crate::pointcloud2::PointCloud2<'_>,
        cdr_big_endian: bool,
    ) -> Result<()> {
        let data = crate::pointcloud2::encode_pointcloud2(cloud, cdr_big_endian);
        let t = cloud.stamp_sec.max(0) as u64 * 1_000_000_000 + cloud.stamp_nanosec as u64;
        self.write_raw(topic, None, &data, t)
    }

    /// Finishes the file.
    pub fn finish(mut self) -> Result<()> {
        let err = |e: mcap::McapError| Error::format(&self.path, format!("MCAP write: {e}"));
        self.writer.finish().map_err(err)?;
        let mut w = self.writer.into_inner();
        std::io::Write::flush(&mut w).map_err(|e| Error::io(&self.path, e))
    }
}
