//! ROS 2 `sensor_msgs/msg/PointCloud2` in CDR: a hand-written decoder and encoder
//! ([`cdr`]), and the conversion of clouds to and from scans ([`scan`])
//! (docs/pipeline.md, input model, MCAP conventions; CRATES.md "CDR").
//!
//! Wire format (XCDR1, "plain CDR"): a 4-byte encapsulation header (`00 00` big-endian,
//! `00 01` little-endian, then two option bytes), then the fields of
//!
//! ```text
//! std_msgs/Header header      int32 sec, uint32 nanosec, string frame_id
//! uint32 height, uint32 width
//! PointField[] fields         each: string name, uint32 offset, uint8 datatype, uint32 count
//! bool is_bigendian, uint32 point_step, uint32 row_step
//! uint8[] data, bool is_dense
//! ```
//!
//! each primitive aligned to its own size counted from after the encapsulation header;
//! strings carry a `uint32` length that includes the terminating NUL. The header byte
//! gives the message's endianness, `is_bigendian` the point data's.
//!
//! Rows ([`cloud_to_scan`]): an organised cloud (`height > 1`) has one row per height
//! index and its column is the width index; an unorganised one (`height == 1`) with an
//! integer `ring` field goes through [`crate::scan::rows_from_rings`] (rings ordered by elevation,
//! columns by azimuth, which also untangles Ouster's staggered columns); without `ring`,
//! virtual rows are built from the origin. NaN, infinite and all-zero points are missing
//! returns (a break in their row).
//!
//! Every size is checked against the bytes actually present before anything is
//! allocated: a message announcing billions of points costs no more than its length.

use std::borrow::Cow;

pub mod cdr;
pub mod scan;

pub use cdr::{decode_pointcloud2, encode_pointcloud2, Endianness};
pub use scan::{
    cloud_to_scan, pointcloud2_from_scan, CloudEncoding, CloudLayout, CloudScan, FieldAccess,
};

/// The schema record of PointCloud2 channels in the MCAP files trunkline writes: name,
/// encoding and text.
pub fn mcap_schema() -> (&'static str, &'static str, &'static [u8]) {
    (SCHEMA_NAME, "ros2msg", SCHEMA_TEXT.as_bytes())
}

/// Schema name of the message in MCAP files (`ros2msg` encoding).
pub const SCHEMA_NAME: &str = "sensor_msgs/msg/PointCloud2";

/// The `ros2msg` schema text written with PointCloud2 channels.
pub const SCHEMA_TEXT: &str = "std_msgs/Header header
uint32 height
uint32 width
PointField[] fields
bool is_bigendian
uint32 point_step
uint32 row_step
uint8[] data
bool is_dense
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: sensor_msgs/PointField
uint8 INT8    = 1
uint8 UINT8   = 2
uint8 INT16   = 3
uint8 UINT16  = 4
uint8 INT32   = 5
uint8 UINT32  = 6
uint8 FLOAT32 = 7
uint8 FLOAT64 = 8
string name
uint32 offset
uint8  datatype
uint32 count
";

/// `sensor_msgs/PointField` datatypes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Datatype {
    /// INT8 = 1.
    Int8,
    /// UINT8 = 2.
    Uint8,
    /// INT16 = 3.
    Int16,
    /// UINT16 = 4.
    Uint16,
    /// INT32 = 5.
    Int32,
    /// UINT32 = 6.
    Uint32,
    /// FLOAT32 = 7.
    Float32,
    /// FLOAT64 = 8.
    Float64,
}

impl Datatype {
    /// The datatype of a wire code, `None` for unknown codes.
    pub fn from_code(code: u8) -> Option<Self> {
        use Datatype::*;
        Some(match code {
            1 => Int8,
            2 => Uint8,
            3 => Int16,
            4 => Uint16,
            5 => Int32,
            6 => Uint32,
            7 => Float32,
            8 => Float64,
            _ => return None,
        })
    }

    /// The wire code.
    pub fn code(self) -> u8 {
        self as u8 + 1
    }

    /// Size of one element, bytes.
    pub fn size(self) -> usize {
        use Datatype::*;
        match self {
            Int8 | Uint8 => 1,
            Int16 | Uint16 => 2,
            Int32 | Uint32 | Float32 => 4,
            Float64 => 8,
        }
    }

    /// True for the integer types.
    pub fn is_integer(self) -> bool {
        !matches!(self, Datatype::Float32 | Datatype::Float64)
    }

    /// Reads one element from the start of `b` (at least [`Self::size`] bytes).
    #[inline]
    fn read(self, b: &[u8], big_endian: bool) -> f64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if big_endian {
                    <$t>::from_be_bytes(a) as f64
                } else {
                    <$t>::from_le_bytes(a) as f64
                }
            }};
        }
        use Datatype::*;
        match self {
            Int8 => b[0] as i8 as f64,
            Uint8 => b[0] as f64,
            Int16 => rd!(i16, 2),
            Uint16 => rd!(u16, 2),
            Int32 => rd!(i32, 4),
            Uint32 => rd!(u32, 4),
            Float32 => rd!(f32, 4),
            Float64 => rd!(f64, 8),
        }
    }

    fn name(self) -> &'static str {
        use Datatype::*;
        match self {
            Int8 => "int8",
            Uint8 => "uint8",
            Int16 => "int16",
            Uint16 => "uint16",
            Int32 => "int32",
            Uint32 => "uint32",
            Float32 => "float32",
            Float64 => "float64",
        }
    }
}

/// One `sensor_msgs/PointField`, as on the wire.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointField {
    /// Field name (`x`, `y`, `z`, `ring`, `intensity`, …).
    pub name: String,
    /// Byte offset within a point.
    pub offset: u32,
    /// Datatype code (see [`Datatype`]); unknown codes are kept as they are.
    pub datatype: u8,
    /// Elements per point (arrays when > 1; only the first is used).
    pub count: u32,
}

/// A decoded `sensor_msgs/msg/PointCloud2`; `data` borrows from the message when decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloud2<'a> {
    /// `header.stamp.sec`.
    pub stamp_sec: i32,
    /// `header.stamp.nanosec`.
    pub stamp_nanosec: u32,
    /// `header.frame_id`.
    pub frame_id: String,
    /// Rows of an organised cloud, 1 when unorganised.
    pub height: u32,
    /// Points per row.
    pub width: u32,
    /// Point layout.
    pub fields: Vec<PointField>,
    /// Endianness of `data`.
    pub is_bigendian: bool,
    /// Bytes per point.
    pub point_step: u32,
    /// Bytes per row.
    pub row_step: u32,
    /// Point bytes.
    pub data: Cow<'a, [u8]>,
    /// True when no point is invalid.
    pub is_dense: bool,
}

impl PointCloud2<'_> {
    /// The header stamp, seconds.
    pub fn stamp_s(&self) -> f64 {
        self.stamp_sec as f64 + self.stamp_nanosec as f64 * 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rows::{ReadOptions, RowProvenance};
    use crate::scan::{Point, RowSource, Scan};

    fn grid_scan() -> Scan {
        let mut pts = Vec::new();
        for r in 0..4u32 {
            for c in 0..50u32 {
                if (r + c) % 7 == 0 {
                    continue; // missing beams
                }
                let a = (c as f32 * 0.5 - 12.0).to_radians();
                let e = (r as f32 * 2.0 - 3.0).to_radians();
                let mut p = Point::new(
                    6.0 * e.cos() * a.cos(),
                    6.0 * e.cos() * a.sin(),
                    6.0 * e.sin(),
                    r,
                    c,
                );
                p.set_intensity(Some((r * 100 + c) as f32));
                pts.push(p);
            }
        }
        Scan::from_points(pts, RowSource::Real).unwrap()
    }

    #[test]
    fn round_trip_all_layouts() {
        let scan = grid_scan();
        for organised in [true, false] {
            for float64 in [false, true] {
                for (cdr_be, data_be) in [(false, false), (true, true), (false, true)] {
                    let enc = CloudEncoding {
                        organised,
                        ring: true,
                        float64,
                        data_big_endian: data_be,
                        frame_id: "os_lidar".into(),
                        stamp_s: 12.25,
                    };
                    let msg = encode_pointcloud2(&pointcloud2_from_scan(&scan, &enc), cdr_be);
                    let cloud = decode_pointcloud2(&msg).unwrap();
                    assert_eq!(cloud.frame_id, "os_lidar");
                    let cs = cloud_to_scan(&cloud, &ReadOptions::default()).unwrap();
                    assert_eq!(cs.scan.timestamp_s, Some(12.25));
                    assert_eq!(cs.scan.point_count(), scan.point_count());
                    if organised {
                        assert_eq!(
                            cs.scan,
                            Scan {
                                timestamp_s: Some(12.25),
                                ..scan.clone()
                            }
                        );
                        assert_eq!(cs.points_missing, 4 * 50 - scan.point_count());
                    } else {
                        assert!(matches!(cs.rows, RowProvenance::Rings { .. }));
                        assert_eq!(cs.scan.rows.len(), 4);
                        for (a, b) in cs.scan.rows.iter().zip(&scan.rows) {
                            let xa: Vec<f32> = a.points.iter().map(|p| p.x).collect();
                            let xb: Vec<f32> = b.points.iter().map(|p| p.x).collect();
                            assert_eq!(xa, xb);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn unorganised_without_ring_gets_virtual_rows() {
        let scan = grid_scan();
        let enc = CloudEncoding {
            organised: false,
            ring: false,
            ..Default::default()
        };
        let msg = encode_pointcloud2(&pointcloud2_from_scan(&scan, &enc), false);
        let cs =
            cloud_to_scan(&decode_pointcloud2(&msg).unwrap(), &ReadOptions::default()).unwrap();
        let RowProvenance::Virtual(choice) = &cs.rows else {
            panic!("{:?}", cs.rows)
        };
        let g = choice.chosen.grid;
        assert!((g.col_step_rad.to_degrees() - 0.5).abs() < 0.02, "{g:?}");
        assert_eq!(cs.scan.rows.len(), 4);
    }

    fn base_cloud() -> PointCloud2<'static> {
        pointcloud2_from_scan(&grid_scan(), &CloudEncoding::default())
    }

    fn err_of(c: &PointCloud2<'_>) -> String {
        let msg = encode_pointcloud2(c, false);
        match decode_pointcloud2(&msg).and_then(|c| cloud_to_scan(&c, &ReadOptions::default())) {
            Ok(_) => panic!("accepted"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn bad_layouts_are_errors() {
        let mut c = base_cloud();
        c.fields.retain(|f| f.name != "y");
        assert!(err_of(&c).contains("lack `y`"), "{}", err_of(&c));
        let mut c = base_cloud();
        c.point_step = 8;
        assert!(
            err_of(&c).contains("point_step 8 is smaller"),
            "{}",
            err_of(&c)
        );
        let mut c = base_cloud();
        c.row_step = 10;
        assert!(err_of(&c).contains("row_step 10"), "{}", err_of(&c));
        let mut c = base_cloud();
        let n = c.data.len();
        c.data.to_mut().truncate(n - 1);
        assert!(
            err_of(&c).contains("shorter than row_step"),
            "{}",
            err_of(&c)
        );
        let mut c = base_cloud();
        c.fields[0].datatype = Datatype::Int32.code();
        assert!(err_of(&c).contains("expected float32"), "{}", err_of(&c));
        let mut c = base_cloud();
        c.fields[4].datatype = Datatype::Float32.code();
        assert!(err_of(&c).contains("`ring` is float32"), "{}", err_of(&c));
    }

    #[test]
    fn huge_announcements_allocate_nothing() {
        let mut c = base_cloud();
        c.height = u32::MAX;
        c.width = 1;
        c.row_step = c.point_step;
        assert!(
            err_of(&c).contains("shorter than row_step"),
            "{}",
            err_of(&c)
        );
        let mut c = base_cloud();
        c.width = u32::MAX;
        c.row_step = u32::MAX;
        assert!(
            err_of(&c).contains("row_step 4294967295 is smaller"),
            "{}",
            err_of(&c)
        );
        // A data length beyond the message, and a field count beyond it.
        let mut msg = encode_pointcloud2(&base_cloud(), false);
        let e = decode_pointcloud2(&msg[..msg.len() / 2])
            .unwrap_err()
            .to_string();
        assert!(e.contains("data:"), "{e}");
        // fields count sits after stamp (8), frame_id (4 + 6 = 10 → 12 aligned... ), so
        // overwrite by search: the u32 count 5 right after width.
        let w = base_cloud().width.to_le_bytes();
        let at = msg.windows(4).position(|b| b == w).unwrap() + 4;
        msg[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = decode_pointcloud2(&msg).unwrap_err().to_string();
        assert!(e.contains("fields:"), "{e}");
        for cut in 0..64 {
            let _ = decode_pointcloud2(&msg[..cut.min(msg.len())]);
        }
    }

    #[test]
    fn count_and_unknown_fields_are_tolerated() {
        let mut c = base_cloud();
        c.fields.push(PointField {
            name: "weird".into(),
            offset: 12,
            datatype: 42,
            count: 1,
        });
        c.fields[3].count = 1; // intensity
        c.fields.push(PointField {
            name: "pad".into(),
            offset: 12,
            datatype: Datatype::Uint8.code(),
            count: 4,
        });
        let msg = encode_pointcloud2(&c, true);
        let cs =
            cloud_to_scan(&decode_pointcloud2(&msg).unwrap(), &ReadOptions::default()).unwrap();
        assert_eq!(cs.scan.point_count(), grid_scan().point_count());
    }
}
