//! ROS 2 `sensor_msgs/msg/PointCloud2` in CDR: a hand-written decoder and encoder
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

use crate::scan::{Point, RowSource, Scan};
use crate::{Error, Result};
use std::borrow::Cow;

use super::rows::{
    assemble_rings, assemble_virtual, check_point, ReadOptions, RowPlan, RowProvenance,
};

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

/// Little CDR cursor; `pos` counts from after the encapsulation header.
struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
    big_endian: bool,
}

impl<'a> CdrReader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        let Some(end) = end else {
            return Err(Error::Input(format!(
                "message ends inside {what} (needs {n} bytes at offset {}, has {})",
                self.pos + 4,
                self.buf.len() + 4
            )));
        };
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn align(&mut self, n: usize) {
        self.pos = self.pos.div_ceil(n) * n;
    }

    fn u8(&mut self, what: &str) -> Result<u8> {
        Ok(self.take(1, what)?[0])
    }

    fn u32(&mut self, what: &str) -> Result<u32> {
        self.align(4);
        let b: [u8; 4] = self
            .take(4, what)?
            .try_into()
            .map_err(|_| Error::Input(format!("{what}: short read")))?;
        Ok(if self.big_endian {
            u32::from_be_bytes(b)
        } else {
            u32::from_le_bytes(b)
        })
    }

    fn string(&mut self, what: &str) -> Result<String> {
        let n = self.u32(what)? as usize;
        let b = self.take(n, what)?;
        let b = b.strip_suffix(&[0]).unwrap_or(b);
        Ok(String::from_utf8_lossy(b).into_owned())
    }

    fn remaining(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }
}

/// Decodes a CDR-encoded `sensor_msgs/msg/PointCloud2`.
///
/// Checks the wire structure only (lengths within the message); [`CloudLayout::new`]
/// checks that the fields, steps and data agree.
///
/// Errors ([`Error::Input`], saying what and where): an unknown encapsulation, a
/// message that ends inside a field, a sequence longer than the bytes left.
pub fn decode_pointcloud2(msg: &[u8]) -> Result<PointCloud2<'_>> {
    if msg.len() < 4 {
        return Err(Error::Input(format!(
            "message has {} bytes, too short for a CDR encapsulation header",
            msg.len()
        )));
    }
    let big_endian = match (msg[0], msg[1]) {
        (0, 0) => true,
        (0, 1) => false,
        (a, b) => {
            return Err(Error::Input(format!(
                "unsupported CDR encapsulation {a:02x} {b:02x} (expected 00 00 or 00 01, plain CDR)"
            )))
        }
    };
    let mut r = CdrReader {
        buf: &msg[4..],
        pos: 0,
        big_endian,
    };
    let stamp_sec = r.u32("header.stamp.sec")? as i32;
    let stamp_nanosec = r.u32("header.stamp.nanosec")?;
    let frame_id = r.string("header.frame_id")?;
    let height = r.u32("height")?;
    let width = r.u32("width")?;
    let n_fields = r.u32("fields")? as usize;
    // A field takes at least 4 (name length) + 1 (NUL) + 3 (align) + 4 + 1 + 3 + 4 bytes.
    if n_fields > r.remaining() / 13 {
        return Err(Error::Input(format!(
            "fields: {n_fields} announced, the message has room for at most {}",
            r.remaining() / 13
        )));
    }
    let mut fields = Vec::with_capacity(n_fields);
    for _ in 0..n_fields {
        let name = r.string("fields.name")?;
        let offset = r.u32("fields.offset")?;
        let datatype = r.u8("fields.datatype")?;
        let count = r.u32("fields.count")?;
        fields.push(PointField {
            name,
            offset,
            datatype,
            count,
        });
    }
    let is_bigendian = r.u8("is_bigendian")? != 0;
    let point_step = r.u32("point_step")?;
    let row_step = r.u32("row_step")?;
    let n_data = r.u32("data")? as usize;
    let data = r.take(n_data, "data").map_err(|_| {
        Error::Input(format!(
            "data: {n_data} bytes announced, the message has {} left",
            r.remaining()
        ))
    })?;
    // `is_dense` is informational; a message cut right after `data` is accepted.
    let is_dense = r.u8("is_dense").map(|b| b != 0).unwrap_or(false);
    Ok(PointCloud2 {
        stamp_sec,
        stamp_nanosec,
        frame_id,
        height,
        width,
        fields,
        is_bigendian,
        point_step,
        row_step,
        data: Cow::Borrowed(data),
        is_dense,
    })
}

/// Byte order of an encoded message and of its point data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Endianness {
    /// CDR encapsulation big-endian (`00 00`), else little-endian (`00 01`).
    pub cdr_big_endian: bool,
    /// Point data big-endian (`is_bigendian`).
    pub data_big_endian: bool,
}

struct CdrWriter {
    out: Vec<u8>,
    big_endian: bool,
}

impl CdrWriter {
    fn align(&mut self, n: usize) {
        while (self.out.len() - 4) % n != 0 {
            self.out.push(0);
        }
    }
    fn u32(&mut self, v: u32) {
        self.align(4);
        let b = if self.big_endian {
            v.to_be_bytes()
        } else {
            v.to_le_bytes()
        };
        self.out.extend_from_slice(&b);
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }
}

/// Encodes `cloud` as CDR (big-endian encapsulation when `cdr_big_endian`); the point
/// data is written as it is (its byte order is `cloud.is_bigendian`).
pub fn encode_pointcloud2(cloud: &PointCloud2<'_>, cdr_big_endian: bool) -> Vec<u8> {
    let mut w = CdrWriter {
        out: Vec::with_capacity(cloud.data.len() + 256),
        big_endian: cdr_big_endian,
    };
    w.out
        .extend_from_slice(&[0, if cdr_big_endian { 0 } else { 1 }, 0, 0]);
    w.u32(cloud.stamp_sec as u32);
    w.u32(cloud.stamp_nanosec);
    w.string(&cloud.frame_id);
    w.u32(cloud.height);
    w.u32(cloud.width);
    w.u32(cloud.fields.len() as u32);
    for f in &cloud.fields {
        w.string(&f.name);
        w.u32(f.offset);
        w.out.push(f.datatype);
        w.u32(f.count);
    }
    w.out.push(cloud.is_bigendian as u8);
    w.u32(cloud.point_step);
    w.u32(cloud.row_step);
    w.u32(cloud.data.len() as u32);
    w.out.extend_from_slice(&cloud.data);
    w.out.push(cloud.is_dense as u8);
    w.out
}

/// How [`pointcloud2_from_scan`] lays out a cloud.
#[derive(Debug, Clone, PartialEq)]
pub struct CloudEncoding {
    /// Organised (`height` = rows, `width` = columns, NaN for missing beams), else one row
    /// of valid points.
    pub organised: bool,
    /// Write a `ring` (uint16) field with the row index.
    pub ring: bool,
    /// x/y/z as float64 instead of float32.
    pub float64: bool,
    /// Point data big-endian.
    pub data_big_endian: bool,
    /// `header.frame_id`.
    pub frame_id: String,
    /// `header.stamp`, seconds.
    pub stamp_s: f64,
}

impl Default for CloudEncoding {
    fn default() -> Self {
        CloudEncoding {
            organised: true,
            ring: true,
            float64: false,
            data_big_endian: false,
            frame_id: "lidar".into(),
            stamp_s: 0.0,
        }
    }
}

/// Builds a PointCloud2 from a scan (coordinates as stored, relative to `scan.origin_m`).
///
/// Layout: x, y, z at 0/4/8 (float32) or 0/8/16 (float64), padding, `intensity`
/// (float32) at 16 or 24, `ring` (uint16) after it when asked, padded to 24 or 32 bytes —
/// so decoders meet padding and non-packed offsets. Organised clouds span the scan's
/// rows and columns from index 0 to the largest.
pub fn pointcloud2_from_scan(scan: &Scan, enc: &CloudEncoding) -> PointCloud2<'static> {
    let (xyz, sz) = if enc.float64 {
        (Datatype::Float64, 8u32)
    } else {
        (Datatype::Float32, 4u32)
    };
    let intensity_at = if enc.float64 { 24 } else { 16 };
    let point_step = if enc.float64 { 32 } else { 24 };
    let mut fields = vec![
        PointField {
            name: "x".into(),
            offset: 0,
            datatype: xyz.code(),
            count: 1,
        },
        PointField {
            name: "y".into(),
            offset: sz,
            datatype: xyz.code(),
            count: 1,
        },
        PointField {
            name: "z".into(),
            offset: 2 * sz,
            datatype: xyz.code(),
            count: 1,
        },
        PointField {
            name: "intensity".into(),
            offset: intensity_at,
            datatype: Datatype::Float32.code(),
            count: 1,
        },
    ];
    if enc.ring {
        fields.push(PointField {
            name: "ring".into(),
            offset: intensity_at + 4,
            datatype: Datatype::Uint16.code(),
            count: 1,
        });
    }
    let be = enc.data_big_endian;
    let put = |rec: &mut [u8], p: Option<&Point>, ring: u32| {
        let nan = Point::new(f32::NAN, f32::NAN, f32::NAN, 0, 0);
        let q = p.unwrap_or(&nan);
        for (k, v) in [q.x, q.y, q.z].into_iter().enumerate() {
            let at = k * sz as usize;
            if enc.float64 {
                let v = v as f64;
                let b = if be { v.to_be_bytes() } else { v.to_le_bytes() };
                rec[at..at + 8].copy_from_slice(&b);
            } else {
                let b = if be { v.to_be_bytes() } else { v.to_le_bytes() };
                rec[at..at + 4].copy_from_slice(&b);
            }
        }
        let i = q.intensity().unwrap_or(0.0);
        let ib = if be { i.to_be_bytes() } else { i.to_le_bytes() };
        let ia = intensity_at as usize;
        rec[ia..ia + 4].copy_from_slice(&ib);
        if enc.ring {
            let r = ring.min(u16::MAX as u32) as u16;
            let rb = if be { r.to_be_bytes() } else { r.to_le_bytes() };
            rec[ia + 4..ia + 6].copy_from_slice(&rb);
        }
    };
    let ps = point_step as usize;
    let (height, width, data) = if enc.organised && scan.point_count() > 0 {
        let (r0, c0) = (0, 0);
        let r1 = scan.rows.last().map_or(0, |r| r.index);
        let c1 = scan.points().map(|p| p.column).max().unwrap_or(0);
        let (h, w) = ((r1 - r0 + 1) as usize, (c1 - c0 + 1) as usize);
        let mut data = vec![0u8; h * w * ps];
        for v in 0..h {
            for u in 0..w {
                let at = (v * w + u) * ps;
                put(&mut data[at..at + ps], None, (r0 as usize + v) as u32);
            }
        }
        for p in scan.points() {
            let at = (((p.row - r0) as usize) * w + (p.column - c0) as usize) * ps;
            put(&mut data[at..at + ps], Some(p), p.row);
        }
        (h as u32, w as u32, data)
    } else {
        let n = scan.point_count();
        let mut data = vec![0u8; n * ps];
        for (k, p) in scan.points().enumerate() {
            put(&mut data[k * ps..(k + 1) * ps], Some(p), p.row);
        }
        (1, n as u32, data)
    };
    let stamp = enc.stamp_s.max(0.0);
    let sec = stamp.floor();
    PointCloud2 {
        stamp_sec: sec.min(i32::MAX as f64) as i32,
        stamp_nanosec: (((stamp - sec) * 1e9).round() as u32).min(999_999_999),
        frame_id: enc.frame_id.clone(),
        height,
        width,
        fields,
        is_bigendian: be,
        point_step,
        row_step: point_step * width,
        data: Cow::Owned(data),
        is_dense: !enc.organised,
    }
}

/// Where a field's first element sits in a point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldAccess {
    /// Byte offset within the point.
    pub offset: usize,
    /// Element type.
    pub datatype: Datatype,
}

impl FieldAccess {
    #[inline]
    fn read(&self, rec: &[u8], big_endian: bool) -> f64 {
        self.datatype.read(&rec[self.offset..], big_endian)
    }
}

/// A validated point layout: where x, y, z (and `ring`, `intensity`) are, and sizes that
/// the data backs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CloudLayout {
    /// x coordinate (float32 or float64).
    pub x: FieldAccess,
    /// y coordinate.
    pub y: FieldAccess,
    /// z coordinate.
    pub z: FieldAccess,
    /// Ring (laser) number, any integer type.
    pub ring: Option<FieldAccess>,
    /// Intensity, any numeric type.
    pub intensity: Option<FieldAccess>,
    /// Bytes per point.
    pub point_step: usize,
    /// Bytes per row.
    pub row_step: usize,
    /// Rows.
    pub height: usize,
    /// Points per row.
    pub width: usize,
    /// Point data big-endian.
    pub big_endian: bool,
}

impl CloudLayout {
    /// Checks `cloud`'s fields and sizes.
    ///
    /// Errors: no `x`, `y` or `z` field or one that is not float32/float64; a `ring`
    /// that is not an integer; a field reaching past `point_step`; `row_step` smaller
    /// than `width × point_step`; data shorter than `row_step × height`.
    pub fn new(cloud: &PointCloud2<'_>) -> Result<Self> {
        let ps = cloud.point_step as u64;
        let mut found: [Option<FieldAccess>; 5] = [None; 5];
        const NAMES: [&str; 5] = ["x", "y", "z", "ring", "intensity"];
        for f in &cloud.fields {
            let Some(dt) = Datatype::from_code(f.datatype) else {
                if NAMES.contains(&f.name.as_str()) {
                    return Err(Error::Input(format!(
                        "field `{}` has unknown datatype {}",
                        f.name, f.datatype
                    )));
                }
                continue;
            };
            let end = f.offset as u64 + dt.size() as u64 * f.count.max(1) as u64;
            if end > ps {
                return Err(Error::Input(format!(
                    "point_step {} is smaller than the fields: `{}` ({} × {}) at offset {} ends at byte {end}",
                    cloud.point_step,
                    f.name,
                    f.count.max(1),
                    dt.name(),
                    f.offset
                )));
            }
            if let Some(k) = NAMES.iter().position(|n| *n == f.name) {
                if found[k].is_none() {
                    found[k] = Some(FieldAccess {
                        offset: f.offset as usize,
                        datatype: dt,
                    });
                }
            }
        }
        let names: Vec<&str> = cloud.fields.iter().map(|f| f.name.as_str()).collect();
        let coord = |k: usize| -> Result<FieldAccess> {
            let a = found[k].ok_or_else(|| {
                Error::Input(format!(
                    "fields lack `{}` (fields: [{}])",
                    NAMES[k],
                    names.join(", ")
                ))
            })?;
            if a.datatype.is_integer() {
                return Err(Error::Input(format!(
                    "field `{}` is {}, expected float32 or float64",
                    NAMES[k],
                    a.datatype.name()
                )));
            }
            Ok(a)
        };
        let (x, y, z) = (coord(0)?, coord(1)?, coord(2)?);
        let ring = found[3];
        if let Some(r) = ring {
            if !r.datatype.is_integer() {
                return Err(Error::Input(format!(
                    "field `ring` is {}, expected an integer type",
                    r.datatype.name()
                )));
            }
        }
        let (w, h) = (cloud.width as u64, cloud.height as u64);
        let row_bytes = w * ps;
        if (cloud.row_step as u64) < row_bytes {
            return Err(Error::Input(format!(
                "row_step {} is smaller than width × point_step = {w} × {ps} = {row_bytes}",
                cloud.row_step
            )));
        }
        let need = cloud.row_step as u64 * h;
        if (cloud.data.len() as u64) < need {
            return Err(Error::Input(format!(
                "data has {} bytes, shorter than row_step × height = {} × {h} = {need}",
                cloud.data.len(),
                cloud.row_step
            )));
        }
        Ok(CloudLayout {
            x,
            y,
            z,
            ring,
            intensity: found[4],
            point_step: ps as usize,
            row_step: cloud.row_step as usize,
            height: h as usize,
            width: w as usize,
            big_endian: cloud.is_bigendian,
        })
    }

    /// Points announced (`width × height`); never more than `data.len() / point_step`
    /// for a layout that [`Self::new`] accepted.
    pub fn points(&self) -> usize {
        self.width * self.height
    }
}

/// A cloud turned into a scan.
#[derive(Debug, Clone)]
pub struct CloudScan {
    /// The scan, stamped with the header time, points relative to `scan.origin_m`.
    pub scan: Scan,
    /// Where its rows come from (for virtual rows: how their grid was chosen and how
    /// much of the cloud it keeps).
    pub rows: RowProvenance,
    /// `header.frame_id`.
    pub frame_id: String,
    /// Points announced (`width × height`).
    pub points_announced: usize,
    /// Missing returns (NaN, infinite or exactly zero) skipped.
    pub points_missing: usize,
}

/// Turns a decoded cloud into a scan (rows as in the module docs), honouring `opts`
/// (origin, forced virtual rows, steps and projection for virtual rows).
pub fn cloud_to_scan(cloud: &PointCloud2<'_>, opts: &ReadOptions) -> Result<CloudScan> {
    let lay = CloudLayout::new(cloud)?;
    let [ox, oy, oz] = opts.origin_m;
    let be = lay.big_endian;
    let plan = RowPlan::new(lay.height > 1, lay.ring.is_some(), opts.force_virtual);
    let mut points = Vec::with_capacity(lay.points());
    let mut xyz: Vec<[f64; 3]> = Vec::new();
    let mut missing = 0usize;
    // A zero-width cloud holds no point whatever its height (row_step 0 lets the size
    // check pass for billions of empty rows): don't walk them.
    let rows = if lay.width == 0 { 0 } else { lay.height };
    for v in 0..rows {
        let row = &cloud.data[v * lay.row_step..v * lay.row_step + lay.width * lay.point_step];
        for (u, rec) in row.chunks_exact(lay.point_step).enumerate() {
            let (x, y, z) = (
                lay.x.read(rec, be),
                lay.y.read(rec, be),
                lay.z.read(rec, be),
            );
            if !(x.is_finite() && y.is_finite() && z.is_finite()) || (x, y, z) == (0.0, 0.0, 0.0) {
                missing += 1;
                continue;
            }
            let (x, y, z) = (x - ox, y - oy, z - oz);
            check_point(None, (v * lay.width + u) as u64, [x, y, z], opts.origin_m)?;
            if plan == RowPlan::Virtual {
                xyz.push([x, y, z]);
                continue;
            }
            let r = if plan == RowPlan::Recorded {
                v as u32
            } else {
                let r = lay.ring.map_or(0.0, |f| f.read(rec, be));
                if !(0.0..=u32::MAX as f64).contains(&r) {
                    return Err(Error::Input(format!(
                        "point {}: ring {r} is out of range",
                        v * lay.width + u
                    )));
                }
                r as u32
            };
            let mut p = Point::new(x as f32, y as f32, z as f32, r, u as u32);
            p.set_intensity(lay.intensity.map(|f| f.read(rec, be) as f32));
            points.push(p);
        }
    }
    let (mut scan, rows) = match plan {
        RowPlan::Recorded => (organised_scan(points), RowProvenance::Recorded),
        RowPlan::Rings => assemble_rings(points, opts)?,
        RowPlan::Virtual => assemble_virtual(&xyz, opts)?,
    };
    scan.origin_m = opts.origin_m;
    scan.timestamp_s = Some(cloud.stamp_s());
    Ok(CloudScan {
        scan,
        rows,
        frame_id: cloud.frame_id.clone(),
        points_announced: lay.points(),
        points_missing: missing,
    })
}

/// Rows of an organised cloud: its points already come in (row, column) order, one per
/// cell, so they are grouped without [`Scan::from_points`]' sort.
fn organised_scan(points: Vec<Point>) -> Scan {
    let mut rows: Vec<crate::scan::Row> = Vec::new();
    for p in points {
        match rows.last_mut() {
            Some(r) if r.index == p.row => r.points.push(p),
            _ => rows.push(crate::scan::Row {
                index: p.row,
                points: vec![p],
            }),
        }
    }
    Scan {
        rows,
        timestamp_s: None,
        row_source: RowSource::Real,
        origin_m: [0.0; 3],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
