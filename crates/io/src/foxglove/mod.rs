//! Landmark MCAP output for robots: per scan a `foxglove.SceneUpdate` with one
//! `CylinderPrimitive` per trunk, a `trunkline.TrunkArray` message with the full landmark
//! records (JSON), and the input cloud passed through, so one file shows both.
//!
//! Messages use the `foxglove` crate's protobuf types (built without default features)
//! written through our own `mcap::Writer` (zstd chunks). The file is written to a
//! temporary file beside the target and renamed by [`LandmarkMcapWriter::finish`];
//! dropped unfinished, nothing is left behind.

use super::landmarks::TrunkRecord;
use crate::geometry::Vec3;
use crate::trunk::{Label, Trunk};
use foxglove::messages::{
    Color, CylinderPrimitive, KeyValuePair, Pose, Quaternion, SceneEntity, SceneUpdate, Timestamp,
    Vector3,
};

mod writer;
pub use writer::LandmarkMcapWriter;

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

/// The schema of passed-through PointCloud2 messages written by trunkline itself.
pub use crate::pointcloud2::mcap_schema as pointcloud2_schema;
