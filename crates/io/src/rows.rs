//! How every reader turns decoded points into the rows the pipeline scans: the choice
//! between recorded rows, rings and virtual rows, the far-point check, and the assembly
//! of ring and virtual rows. LAS/LAZ and PointCloud2 both go through here, so a scan's
//! rows mean the same whatever file it came from (see `docs/pipeline.md`, "Input").

use crate::scan::{
    build_virtual_rows, choose_grid, rows_from_rings, GridChoice, GridRequest, Point, Scan,
    VirtualGrid,
};
use crate::{Error, Result};

/// Largest coordinate accepted relative to the origin, metres: beyond it f32 sensor-frame
/// coordinates lose millimetre precision (and no LiDAR sees that far).
pub(crate) const MAX_OFFSET_M: f64 = 10_000.0;

/// How to get rows from a file without row/column dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReadOptions {
    /// Sensor origin in file coordinates, metres; points are returned relative to it.
    pub origin_m: [f64; 3],
    /// Projection for virtual rows; `None` = the more coherent one for the cloud
    /// ([`crate::scan::choose_grid`]).
    pub projection: Option<crate::scan::Projection>,
    /// Row step for virtual rows, radians; `None` = estimated from the cloud.
    pub row_step_rad: Option<f64>,
    /// Column step for virtual rows, radians; `None` = estimated from the cloud.
    pub col_step_rad: Option<f64>,
    /// Build virtual rows even when the file has row/column dimensions.
    pub force_virtual: bool,
}

/// Where the rows of a scan read from a file come from, the same for every format.
#[derive(Debug, Clone, PartialEq)]
pub enum RowProvenance {
    /// The file records each point's row and column: LAS `row`/`column` dimensions, or
    /// an organised PointCloud2 (row = height index, column = width index).
    Recorded,
    /// Rows from a recorded ring number (spinning sensors), renumbered by elevation;
    /// columns are azimuth bins.
    Rings {
        /// Column step used, radians.
        col_step_rad: f64,
        /// The step was estimated from the cloud (not given).
        col_step_from_cloud: bool,
    },
    /// Virtual rows binned from the origin (no row information, or forced).
    Virtual(GridChoice),
}

impl RowProvenance {
    /// The grid of virtual rows, when the rows are virtual.
    pub fn virtual_choice(&self) -> Option<&GridChoice> {
        match self {
            RowProvenance::Virtual(c) => Some(c),
            _ => None,
        }
    }

    /// The angular grid behind the rows, when there is one: the virtual grid, or for
    /// rings a spinning grid with the column step used (row step 0: rows are rings).
    pub fn grid(&self, origin_m: [f64; 3]) -> Option<VirtualGrid> {
        match self {
            RowProvenance::Recorded => None,
            RowProvenance::Rings { col_step_rad, .. } => Some(VirtualGrid {
                projection: crate::scan::Projection::Spinning,
                origin_m,
                row_step_rad: 0.0,
                col_step_rad: *col_step_rad,
            }),
            RowProvenance::Virtual(c) => Some(c.chosen.grid),
        }
    }
}

/// Which assembly a file's points take.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RowPlan {
    /// Points carry row and column.
    Recorded,
    /// Points carry a ring; columns are rebuilt.
    Rings,
    /// Points carry nothing; rows are binned from the origin.
    Virtual,
}

impl RowPlan {
    /// The plan for a file that records rows and columns (`recorded`), or only a ring
    /// number (`ring`); `force_virtual` overrides both.
    pub(crate) fn new(recorded: bool, ring: bool, force_virtual: bool) -> RowPlan {
        if force_virtual {
            RowPlan::Virtual
        } else if recorded {
            RowPlan::Recorded
        } else if ring {
            RowPlan::Rings
        } else {
            RowPlan::Virtual
        }
    }
}

/// Whether a point relative to the origin passes [`check_point`]: finite, and within
/// [`MAX_OFFSET_M`] of it along every axis (NaN fails the comparison).
#[inline]
pub(crate) fn near_origin(q: &[f64; 3]) -> bool {
    q.iter().all(|v| v.abs() <= MAX_OFFSET_M)
}

/// Checks one point, already relative to the origin: finite, and within
/// [`MAX_OFFSET_M`] of it. The error names the point by its index in the file, and the
/// file when `path` is given.
pub(crate) fn check_point(
    path: Option<&std::path::Path>,
    index: u64,
    [x, y, z]: [f64; 3],
    origin_m: [f64; 3],
) -> Result<()> {
    let named = |message: String| match path {
        Some(p) => Error::format(p, message),
        None => Error::Input(message),
    };
    if near_origin(&[x, y, z]) {
        return Ok(());
    }
    if !(x.is_finite() && y.is_finite() && z.is_finite()) {
        return Err(named(format!("point {index} has a non-finite coordinate")));
    }
    let far = x.abs().max(y.abs()).max(z.abs());
    if far > MAX_OFFSET_M {
        return Err(Error::FarFromOrigin {
            path: path.map(std::path::Path::to_path_buf),
            index,
            distance_m: far,
            origin_m,
        });
    }
    Ok(())
}

/// Rows from rings ([`rows_from_rings`]), with the origin set and the provenance.
pub(crate) fn assemble_rings(
    points: Vec<Point>,
    opts: &ReadOptions,
) -> Result<(Scan, RowProvenance)> {
    let (mut scan, col_step_rad) = rows_from_rings(points, opts.col_step_rad)?;
    scan.origin_m = opts.origin_m;
    let provenance = RowProvenance::Rings {
        col_step_rad,
        col_step_from_cloud: opts.col_step_rad.is_none(),
    };
    Ok((scan, provenance))
}

/// Virtual rows of points given relative to the sensor origin, on the grid of `opts` or
/// the one chosen from the cloud. The scan and the grids of the choice carry
/// `opts.origin_m`.
pub(crate) fn assemble_virtual(
    xyz: &[[f64; 3]],
    opts: &ReadOptions,
) -> Result<(Scan, RowProvenance)> {
    let request = GridRequest {
        projection: opts.projection,
        row_step_rad: opts.row_step_rad,
        col_step_rad: opts.col_step_rad,
    };
    let mut choice = choose_grid(xyz, [0.0; 3], &request)?;
    let mut scan = build_virtual_rows(xyz, &choice.chosen.grid)?;
    scan.origin_m = opts.origin_m;
    choice.chosen.grid.origin_m = opts.origin_m;
    if let Some(o) = choice.other.as_mut() {
        o.grid.origin_m = opts.origin_m;
    }
    Ok((scan, RowProvenance::Virtual(choice)))
}

/// Turns an assembly error into a format error naming `what` (the file).
pub(crate) fn named(what: &std::path::Path) -> impl Fn(Error) -> Error + '_ {
    move |e| match e {
        Error::Format { .. } | Error::Io { .. } => e,
        other => Error::format(what, other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans() {
        assert_eq!(RowPlan::new(true, true, false), RowPlan::Recorded);
        assert_eq!(RowPlan::new(false, true, false), RowPlan::Rings);
        assert_eq!(RowPlan::new(false, false, false), RowPlan::Virtual);
        assert_eq!(RowPlan::new(true, true, true), RowPlan::Virtual);
    }

    #[test]
    fn point_checks() {
        let f = std::path::Path::new("f.las");
        assert!(check_point(None, 0, [1.0, 2.0, 3.0], [0.0; 3]).is_ok());
        let e = check_point(Some(f), 7, [f64::NAN, 0.0, 0.0], [0.0; 3]).unwrap_err();
        assert!(matches!(e, Error::Format { .. }), "{e}");
        let e = e.to_string();
        assert!(
            e.contains("f.las: point 7") && e.contains("non-finite"),
            "{e}"
        );
        let e = check_point(None, 3, [0.0, 10_001.0, 0.0], [1.0, 2.0, 3.0]).unwrap_err();
        assert!(
            matches!(
                e,
                Error::FarFromOrigin {
                    index: 3,
                    path: None,
                    ..
                }
            ),
            "{e}"
        );
        let e = e.to_string();
        assert!(
            e.starts_with("point 3 lies 10001 m") && e.contains("[1.0, 2.0, 3.0]"),
            "{e}"
        );
        assert!(check_point(None, 3, [0.0, MAX_OFFSET_M, 0.0], [0.0; 3]).is_ok());
    }

    #[test]
    fn provenance_grids() {
        assert_eq!(RowProvenance::Recorded.grid([0.0; 3]), None);
        let rings = RowProvenance::Rings {
            col_step_rad: 0.01,
            col_step_from_cloud: true,
        };
        let g = rings.grid([1.0, 2.0, 3.0]).unwrap();
        assert_eq!(
            (g.col_step_rad, g.row_step_rad, g.origin_m),
            (0.01, 0.0, [1.0, 2.0, 3.0])
        );
        assert!(rings.virtual_choice().is_none());
    }
}
