//! PointCloud2 clouds to and from scans: rows from the height index, the `ring` field or
//! virtual rows from the origin; missing returns as breaks in their row.

use super::{Datatype, PointCloud2};
use crate::rows::{
    assemble_rings, assemble_virtual, check_point, ReadOptions, RowPlan, RowProvenance,
};
use crate::scan::{Point, RowSource, Scan};
use crate::{Error, Result};

mod from_scan;
pub use from_scan::{pointcloud2_from_scan, CloudEncoding};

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
