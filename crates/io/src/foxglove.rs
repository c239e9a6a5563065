//! Landmark MCAP output for robots: per scan a `foxglove.SceneUpdate` with one
//! `CylinderPrimitive` per trunk, a `trunkline.TrunkArray` message with the full landmark
//! records (JSON), and the input cloud passed through, so one file shows both.
//!
//! Messages use the `foxglove` crate's protobuf types (built without default features)
//! written through our own `mcap::Writer` (zstd chunks). The file is written to a
//! temporary file beside the target and renamed by [`LandmarkMcapWriter::finish`];
//! dropped unfinished, nothing is left behind.

use super::landmarks::TrunkRecord;
use super::pointcloud2;
use crate::geometry::Vec3;
use crate::trunk::{Label, Trunk};
use crate::{Error, Result};
use foxglove::messages::{
    Color, CylinderPrimitive, KeyValuePair, Pose, Quaternion, SceneEntity, SceneUpdate, Timestamp,
    Vector3,
};
use foxglove::Encode;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Topic of the scene updates of scans without an input cloud topic.
pub const SCENE_TOPIC: &str = "/trunkline/scene";
/// Topic of the landmark arrays of scans without an input cloud topic.
pub const TRUNKS_TOPIC: &str = "/trunkline/trunks";

/// The landmark topics' prefix for scans of the input cloud topic `topic`: the topic
/// under `/trunkline` (`/os_cloud_node/points` → `/trunkline/os_cloud_node/points`; a
/// topic already under `/trunkline` stays), or `/trunkline` without one. The scene updates
/// go to `PREFIX/scene`, the landmark arrays to `PREFIX/trunks`, and the scene entity is
/// `trunks:PREFIX`: one landmark topic per input topic, ids free of file paths.
pub fn landmark_prefix(topic: Option<&str>) -> String {
    match topic {
        None => "/trunkline".to_string(),
        Some(t) if t == "/trunkline" || t.starts_with("/trunkline/") => t.to_string(),
        Some(t) if t.starts_with('/') => format!("/trunkline{t}"),
        Some(t) => format!("/trunkline/{t}"),
    }
}
/// Schema name of the landmark arrays.
pub const TRUNK_ARRAY_SCHEMA: &str = "trunkline.TrunkArray";

/// JSON schema of a [`TrunkArray`] message.
pub const TRUNK_ARRAY_JSON_SCHEMA: &str = r#"{
  "title": "trunkline.TrunkArray",
  "description": "Tree-trunk landmarks of one scan (Song et al.): axis segment, radius, fitting error e_k. Metres, in frame_id.",
  "type": "object",
  "properties": {
    "timestamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}},
    "frame_id": {"type": "string"},
    "source": {"type": "string"},
    "scan": {"type": "integer"},
    "trunks": {"type": "array", "items": {"type": "object", "properties": {
      "id": {"type": "integer"},
      "bottom_m": {"type": "array", "items": {"type": "number"}},
      "top_m": {"type": "array", "items": {"type": "number"}},
      "direction": {"type": "array", "items": {"type": "number"}},
      "tilt_deg": {"type": "number"},
      "radius_m": {"type": "number"},
      "length_m": {"type": "number"},
      "range_m": {"type": "number"},
      "fitting_error_m": {"type": "number"},
      "label": {"type": "string", "enum": ["WHOLE", "NON_BRANCHED", "BRANCHED"]},
      "sections": {"type": "integer"},
      "circles": {"type": "integer"},
      "points": {"type": "integer"}
    }}}
  }
}"#;

/// The JSON body of a `trunkline.TrunkArray` message.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrunkArray {
    /// Scan time.
    pub timestamp: StampRecord,
    /// Frame of the coordinates.
    pub frame_id: String,
    /// Input file (and topic).
    pub source: String,
    /// Scan index within the source.
    pub scan: usize,
    /// The landmarks.
    pub trunks: Vec<TrunkRecord>,
}

/// A `{sec, nsec}` time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct StampRecord {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds.
    pub nsec: u32,
}

impl StampRecord {
    /// From nanoseconds since the epoch.
    pub fn from_ns(ns: u64) -> Self {
        StampRecord {
            sec: (ns / 1_000_000_000).min(u32::MAX as u64) as u32,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// Nanoseconds of a time in seconds (negative and non-finite → 0).
pub fn seconds_to_ns(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 {
        (t_s * 1e9).round().min(u64::MAX as f64) as u64
    } else {
        0
    }
}

/// A cloud to pass through: its channel and raw message.
#[derive(Debug, Clone, Copy)]
pub struct PassThrough<'a> {
    /// Topic.
    pub topic: &'a str,
    /// Schema name, encoding and data.
    pub schema: (&'a str, &'a str, &'a [u8]),
    /// Message encoding.
    pub message_encoding: &'a str,
    /// Raw message.
    pub data: &'a [u8],
}

/// One scan's landmarks to write.
#[derive(Debug, Clone)]
pub struct SceneScan<'a> {
    /// Scan time, nanoseconds (header stamp).
    pub stamp_ns: u64,
    /// MCAP log time, nanoseconds.
    pub log_time_ns: u64,
    /// Frame of the scan.
    pub frame_id: &'a str,
    /// Input file (and topic).
    pub source: &'a str,
    /// Scan index within the source.
    pub scan: usize,
    /// Sensor origin added back to trunk coordinates, metres.
    pub origin_m: [f64; 3],
    /// The trunks.
    pub trunks: &'a [Trunk],
    /// The input cloud, if passed through.
    pub cloud: Option<PassThrough<'a>>,
}

/// Colour per cluster label (RGBA 0..1): WHOLE green, NON_BRANCHED blue, BRANCHED orange.
pub fn label_color(label: Label) -> Color {
    let (r, g, b) = match label {
        Label::Whole => (0.20, 0.80, 0.30),
        Label::NonBranched => (0.20, 0.50, 0.95),
        Label::Branched => (0.95, 0.55, 0.10),
    };
    Color { r, g, b, a: 0.8 }
}

/// Quaternion turning +Z onto the unit vector `d`.
fn z_to(d: Vec3) -> Quaternion {
    let q = nalgebra::UnitQuaternion::rotation_between(&Vec3::z(), &d).unwrap_or_else(|| {
        // d = −Z: half turn about X.
        nalgebra::UnitQuaternion::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI)
    });
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

/// The cylinder of a trunk: centred on the axis midpoint, +Z along the axis, size
/// (2R, 2R, length), coordinates shifted by `origin_m`.
pub fn trunk_cylinder(t: &Trunk, origin_m: [f64; 3]) -> CylinderPrimitive {
    let o = Vec3::new(origin_m[0], origin_m[1], origin_m[2]);
    let mid = (t.bottom_m + t.top_m) / 2.0 + o;
    let axis = t.top_m - t.bottom_m;
    let length = axis.norm();
    let dir = if length > 0.0 {
        axis / length
    } else {
        t.direction
    };
    CylinderPrimitive {
        pose: Some(Pose {
            position: Some(Vector3 {
                x: mid.x,
                y: mid.y,
                z: mid.z,
            }),
            orientation: Some(z_to(dir)),
        }),
        size: Some(Vector3 {
            x: 2.0 * t.radius_m,
            y: 2.0 * t.radius_m,
            z: length,
        }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(label_color(t.label)),
    }
}

/// The scene update of one scan: one entity (id `trunks:PREFIX`, [`landmark_prefix`] of
/// its cloud topic; replaced by the next scan of that topic) holding a cylinder per trunk.
pub fn scene_update(s: &SceneScan<'_>) -> SceneUpdate {
    let st = StampRecord::from_ns(s.stamp_ns);
    let metadata = s
        .trunks
        .iter()
        .map(|t| KeyValuePair {
            key: format!("trunk {}", t.id),
            value: format!(
                "r = {:.3} m, e_k = {:.1} mm, {}",
                t.radius_m,
                t.fitting_error_m * 1e3,
                t.label.as_str()
            ),
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(Timestamp::new(st.sec, st.nsec)),
            frame_id: s.frame_id.to_string(),
            id: format!("trunks:{}", landmark_prefix(s.cloud.map(|c| c.topic))),
            lifetime: None,
            frame_locked: false,
            metadata,
            cylinders: s
                .trunks
                .iter()
                .map(|t| trunk_cylinder(t, s.origin_m))
                .collect(),
            ..Default::default()
        }],
    }
}

/// Streams landmark scenes into an MCAP file; atomic (see the module docs).
pub struct LandmarkMcapWriter {
    path: PathBuf,
    tmp: super::atomic::PendingFile,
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
        let tmp = super::atomic::temp_beside(path)?;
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
    pub fn finish_staged(self) -> Result<super::atomic::Staged> {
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
        Ok(super::atomic::Staged::new(tmp, &path))
    }
}

/// The schema of passed-through PointCloud2 messages written by trunkline itself.
pub fn pointcloud2_schema() -> (&'static str, &'static str, &'static [u8]) {
    (
        pointcloud2::SCHEMA_NAME,
        "ros2msg",
        pointcloud2::SCHEMA_TEXT.as_bytes(),
    )
}
