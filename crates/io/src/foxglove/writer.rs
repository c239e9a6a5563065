//! The landmark MCAP file: schemas and channels registered as scans bring new topics,
//! each scan's scene, trunk array and cloud written in turn, the file renamed into place
//! when finished.

use super::{
    landmark_prefix, scene_update, SceneScan, StampRecord, TrunkArray, TRUNK_ARRAY_JSON_SCHEMA,
    TRUNK_ARRAY_SCHEMA,
};
use crate::landmarks::TrunkRecord;
use crate::{Error, Result};
use foxglove::messages::SceneUpdate;
use foxglove::Encode;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Streams landmark scenes into an MCAP file; atomic (see the module docs).
pub struct LandmarkMcapWriter {
    path: PathBuf,
    tmp: crate::atomic::PendingFile,
    writer: mcap::Writer<BufWriter<File>>,
    scene_schema: u16,
    trunk_schema: u16,
    /// Scene and trunk-array channels per landmark prefix.
    landmarks: HashMap<String, (u16, u16)>,
    clouds: HashMap<String, u16>,
    sequence: u32,
}

impl LandmarkMcapWriter {
    /// Starts `path` (written to a temporary file until [`Self::finish`]).
    pub fn create(path: &Path) -> Result<Self> {
        let err = |e: mcap::McapError| Error::format(path, format!("MCAP write: {e}"));
        let tmp = crate::atomic::temp_beside(path)?;
        let file = tmp.reopen().map_err(|e| Error::io(path, e))?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("ros2")
            .library(concat!("trunkline/", env!("CARGO_PKG_VERSION")))
            .compression_threads(0);
        let mut writer = options.create(BufWriter::new(file)).map_err(err)?;
        let scene_schema = SceneUpdate::get_schema()
            .ok_or_else(|| Error::Input("foxglove SceneUpdate has no schema".into()))?;
        let sid = writer
            .add_schema(
                &scene_schema.name,
                &scene_schema.encoding,
                &scene_schema.data,
            )
            .map_err(err)?;
        let tid = writer
            .add_schema(
                TRUNK_ARRAY_SCHEMA,
                "jsonschema",
                TRUNK_ARRAY_JSON_SCHEMA.as_bytes(),
            )
            .map_err(err)?;
        Ok(LandmarkMcapWriter {
            path: path.to_path_buf(),
            tmp,
            writer,
            scene_schema: sid,
            trunk_schema: tid,
            landmarks: HashMap::new(),
            clouds: HashMap::new(),
            sequence: 0,
        })
    }

    fn err(&self, e: impl std::fmt::Display) -> Error {
        Error::format(&self.path, format!("MCAP write: {e}"))
    }

    fn put(
        &mut self,
        channel_id: u16,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> Result<()> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .map_err(|e| self.err(e))
    }

    /// Writes one scan: the cloud (if given), the scene update and the trunk array, all
    /// at `log_time_ns`.
    pub fn write_scan(&mut self, s: &SceneScan<'_>) -> Result<()> {
        if let Some(c) = s.cloud {
            let id = match self.clouds.get(c.topic) {
                Some(&id) => id,
                None => {
                    let (name, enc, data) = c.schema;
                    let sid = self
                        .writer
                        .add_schema(name, enc, data)
                        .map_err(|e| self.err(e))?;
                    let id = self
                        .writer
                        .add_channel(sid, c.topic, c.message_encoding, &BTreeMap::new())
                        .map_err(|e| self.err(e))?;
                    self.clouds.insert(c.topic.to_string(), id);
                    id
                }
            };
            self.put(id, s.log_time_ns, s.stamp_ns, c.data)?;
        }
        let prefix = landmark_prefix(s.cloud.map(|c| c.topic));
        let (scene_channel, trunk_channel) = match self.landmarks.get(&prefix) {
            Some(&ids) => ids,
            None => {
                let none = BTreeMap::new();
                let scene = self
                    .writer
                    .add_channel(
                        self.scene_schema,
                        &format!("{prefix}/scene"),
                        &SceneUpdate::get_message_encoding(),
                        &none,
                    )
                    .map_err(|e| self.err(e))?;
                let trunks = self
                    .writer
                    .add_channel(
                        self.trunk_schema,
                        &format!("{prefix}/trunks"),
                        "json",
                        &none,
                    )
                    .map_err(|e| self.err(e))?;
                self.landmarks.insert(prefix, (scene, trunks));
                (scene, trunks)
            }
        };
        let update = scene_update(s);
        let mut buf = Vec::with_capacity(update.encoded_len().unwrap_or(256));
        update.encode(&mut buf).map_err(|e| self.err(e))?;
        self.put(scene_channel, s.log_time_ns, s.stamp_ns, &buf)?;
        let array = TrunkArray {
            timestamp: StampRecord::from_ns(s.stamp_ns),
            frame_id: s.frame_id.to_string(),
            source: s.source.to_string(),
            scan: s.scan,
            trunks: s
                .trunks
                .iter()
                .map(|t| TrunkRecord::new(t, s.origin_m))
                .collect(),
        };
        let json = serde_json::to_vec(&array).map_err(|e| self.err(e))?;
        self.put(trunk_channel, s.log_time_ns, s.stamp_ns, &json)
    }

    /// Finishes the file (summary, indexes) and renames it onto the target.
    pub fn finish(self) -> Result<()> {
        self.finish_staged()?.publish()
    }

    /// Finishes the file (summary, indexes) and keeps it staged, to publish with the
    /// other outputs of a command.
    pub fn finish_staged(self) -> Result<crate::atomic::Staged> {
        let LandmarkMcapWriter {
            path,
            tmp,
            mut writer,
            ..
        } = self;
        let err = |e: &dyn std::fmt::Display| Error::format(&path, format!("MCAP write: {e}"));
        writer.finish().map_err(|e| err(&e))?;
        let mut out = writer.into_inner();
        out.flush().map_err(|e| Error::io(&path, e))?;
        drop(out);
        Ok(crate::atomic::Staged::new(tmp, &path))
    }
}
