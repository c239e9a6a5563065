//! A scan as a PointCloud2 cloud: organised (rows by columns, NaN for missing beams) or
//! one row of its points.

use crate::pointcloud2::{Datatype, PointCloud2, PointField};
use crate::scan::{Point, Scan};
use std::borrow::Cow;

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
