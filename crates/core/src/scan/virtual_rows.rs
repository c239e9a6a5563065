//! Virtual rows for unorganised clouds (docs/pipeline.md, input model).
//!
//! Seen from a known sensor origin, each point gets a row from its vertical angle and a
//! column from its horizontal angle, both binned with fixed steps; where several points
//! fall in one cell the nearest is kept, so surfaces hidden from that origin drop out.
//! Empty cells are missing beams: a column gap is a break for stage 1.
//!
//! Two projections:
//! - [`Projection::Spinning`]: row = elevation bin (ascending), column = azimuth bin;
//!   the natural choice for rings and for registered TLS plots;
//! - [`Projection::Nodding`]: row = nod angle φ = atan2(z, x) bin (descending, as the
//!   paper's rows), column = in-plane beam angle; reproduces a nodding scanner's rows.

use super::{Point, RowSource, Scan};
use crate::{Error, Result};

/// How angles are taken for the grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Projection {
    /// Elevation × azimuth (spinning LiDAR, TLS).
    Spinning,
    /// Nod angle × in-plane angle (nodding 2D scanner).
    Nodding,
}

/// Grid used to build virtual rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualGrid {
    /// Angle convention.
    pub projection: Projection,
    /// Sensor origin in the cloud's coordinates, metres; points are shifted by −origin.
    pub origin_m: [f64; 3],
    /// Angular height of a row, radians.
    pub row_step_rad: f64,
    /// Angular width of a column, radians.
    pub col_step_rad: f64,
}

/// (row angle, column angle) of a point relative to the origin, radians.
#[inline]
fn angles(projection: Projection, x: f64, y: f64, z: f64) -> (f64, f64) {
    match projection {
        Projection::Spinning => (z.atan2(x.hypot(y)), y.atan2(x)),
        Projection::Nodding => {
            let h = x.hypot(z);
            if x >= 0.0 {
                (z.atan2(x), y.atan2(h))
            } else {
                ((-z).atan2(-x), y.atan2(-h))
            }
        }
    }
}

/// Builds a scan of virtual rows from points in any order (their `row`/`column` are
/// ignored). Coordinates of the result are relative to `grid.origin_m`.
///
/// Rows are numbered from the extreme angle seen in the cloud: ascending elevation for
/// [`Projection::Spinning`], descending φ for [`Projection::Nodding`]; bins are centred
/// on that extreme so a cloud with exactly `row_step_rad` spacing keeps one row per bin.
///
/// Errors: non-positive or non-finite steps, a non-finite origin or point.
pub fn build_virtual_rows(points: &[[f64; 3]], grid: &VirtualGrid) -> Result<Scan> {
    let pts = bin_cells(points, grid)?
        .into_iter()
        .map(|c| {
            let [x, y, z] = c.xyz;
            Point::new(x as f32, y as f32, z as f32, c.row, c.column)
        })
        .collect();
    let mut scan = Scan::from_points(pts, RowSource::Virtual)?;
    scan.origin_m = grid.origin_m;
    Ok(scan)
}

/// A point placed on a virtual-row grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Cell {
    /// Row index.
    pub row: u32,
    /// Column index.
    pub column: u32,
    /// The point relative to the grid's origin, metres.
    pub xyz: [f64; 3],
}

/// Each point's cell on `grid`, as [`build_virtual_rows`] places it (points at the origin
/// are skipped; several points may share a cell).
pub(crate) fn bin_cells(points: &[[f64; 3]], grid: &VirtualGrid) -> Result<Vec<Cell>> {
    for (name, v) in [
        ("row_step_rad", grid.row_step_rad),
        ("col_step_rad", grid.col_step_rad),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(Error::param(
                name,
                format!("must be a positive angle, got {v}"),
            ));
        }
    }
    if !grid.origin_m.iter().all(|v| v.is_finite()) {
        return Err(Error::param("origin", "must be finite"));
    }
    let [ox, oy, oz] = grid.origin_m;
    let mut rel = Vec::with_capacity(points.len());
    let mut row_extreme = f64::NEG_INFINITY;
    let mut col_min = f64::INFINITY;
    for (i, p) in points.iter().enumerate() {
        let (x, y, z) = (p[0] - ox, p[1] - oy, p[2] - oz);
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return Err(Error::Input(format!(
                "point {i} has a non-finite coordinate"
            )));
        }
        if x == 0.0 && y == 0.0 && z == 0.0 {
            continue; // at the origin: no direction
        }
        let (ra, ca) = angles(grid.projection, x, y, z);
        let key = match grid.projection {
            Projection::Spinning => -ra,
            Projection::Nodding => ra,
        };
        row_extreme = row_extreme.max(key);
        col_min = col_min.min(ca);
        rel.push((x, y, z, key, ca));
    }
    Ok(rel
        .into_iter()
        .map(|(x, y, z, key, ca)| Cell {
            row: ((row_extreme - key) / grid.row_step_rad).round() as u32,
            column: ((ca - col_min) / grid.col_step_rad).round() as u32,
            xyz: [x, y, z],
        })
        .collect())
}

/// Angular steps estimated from a cloud's own spacing, radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngularSteps {
    /// Row step: ring spacing when the vertical angles cluster into rings, else the
    /// column step.
    pub row_step_rad: f64,
    /// Column step: median angular distance between neighbours along a row.
    pub col_step_rad: f64,
}

/// Estimates grid steps from the cloud: column gaps from whole row bands holding about
/// 20,000 points (so the point order does not matter), rings from a uniform sample.
///
/// The column step is the median gap between sorted column angles of points in the same
/// fine row band; the row step is the median spacing of ring centres when the vertical
/// angles form rings (gaps of empty histogram bins between them), else the column step.
/// Returns `None` for fewer than 10 usable points.
pub fn estimate_angular_step(
    points: &[[f64; 3]],
    origin_m: [f64; 3],
    projection: Projection,
) -> Option<AngularSteps> {
    let all: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| {
            let (x, y, z) = (p[0] - origin_m[0], p[1] - origin_m[1], p[2] - origin_m[2]);
            let ok =
                x.is_finite() && y.is_finite() && z.is_finite() && (x, y, z) != (0.0, 0.0, 0.0);
            ok.then(|| angles(projection, x, y, z))
        })
        .collect();
    if all.len() < 10 {
        return None;
    }
    // Column step: the median neighbour gap within fine row bands. The sample keeps
    // whole bands (chosen by a hash of the band index), so the gaps are the cloud's own
    // whatever the point order; a uniform thinning would widen them.
    let band = 1e-3;
    let band_of = |a: &(f64, f64)| (a.0 / band).floor() as i64;
    let keep_one_in = (all.len() / 20_000).max(1) as u64;
    let mut sample: Vec<(f64, f64)> = all
        .iter()
        .copied()
        .filter(|a| {
            let h = (band_of(a) as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
            h % keep_one_in == 0
        })
        .collect();
    if sample.len() < 10 {
        sample = all.clone();
    }
    sample.sort_by(|a, b| band_of(a).cmp(&band_of(b)).then(a.1.total_cmp(&b.1)));
    let mut gaps: Vec<f64> = sample
        .windows(2)
        .filter(|w| band_of(&w[0]) == band_of(&w[1]))
        .map(|w| w[1].1 - w[0].1)
        .filter(|g| *g > 1e-9)
        .collect();
    let col_step = if gaps.is_empty() {
        0.25f64.to_radians()
    } else {
        let m = gaps.len() / 2;
        *gaps.select_nth_unstable_by(m, f64::total_cmp).1
    };
    let stride = (all.len() / 20_000).max(1);
    let ang: Vec<(f64, f64)> = all.iter().step_by(stride).copied().collect();
    // Row step: histogram of row angles with bins of a quarter column step.
    let (lo, hi) = ang
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), a| {
            (l.min(a.0), h.max(a.0))
        });
    let bin = col_step / 4.0;
    let nbins = (((hi - lo) / bin) as usize + 1).min(1_000_000);
    let mut hist = vec![0u32; nbins];
    for a in &ang {
        hist[(((a.0 - lo) / bin) as usize).min(nbins - 1)] += 1;
    }
    // Runs of occupied bins: (centre, samples).
    let mut runs: Vec<(f64, u32)> = Vec::new();
    let mut empty = 0usize;
    let mut run: Option<(usize, usize, u32)> = None;
    for (i, &c) in hist.iter().enumerate() {
        match (c > 0, run) {
            (true, None) => run = Some((i, i, c)),
            (true, Some((s, _, n))) => run = Some((s, i, n + c)),
            (false, Some((s, e, n))) => {
                runs.push(((s + e) as f64 / 2.0 * bin, n));
                run = None;
                empty += 1;
            }
            (false, None) => empty += 1,
        }
    }
    if let Some((s, e, n)) = run {
        runs.push(((s + e) as f64 / 2.0 * bin, n));
    }
    // A ring holds many samples; a few stray returns between rings (angles poorly
    // defined near the projection's pole, mixed pixels) make runs of their own that
    // would halve the gaps: keep runs holding at least a tenth of the median run.
    let mut counts: Vec<u32> = runs.iter().map(|r| r.1).collect();
    let median_count = if counts.is_empty() {
        0
    } else {
        let m = counts.len() / 2;
        *counts.select_nth_unstable(m).1
    };
    let centres: Vec<f64> = runs
        .iter()
        .filter(|r| r.1 as f64 >= 0.1 * median_count as f64)
        .map(|r| r.0)
        .collect();
    let ringed = centres.len() >= 2 && empty as f64 > 0.5 * nbins as f64;
    let row_step = if ringed {
        let mut d: Vec<f64> = centres.windows(2).map(|w| w[1] - w[0]).collect();
        let m = d.len() / 2;
        let median = *d.select_nth_unstable_by(m, f64::total_cmp).1;
        // The histogram quantises each centre to a bin; over many rings that error would
        // accumulate into skipped row indices: average the single-ring gaps, then refine
        // over the whole span.
        let single: Vec<f64> = d
            .iter()
            .copied()
            .filter(|g| (g / median - 1.0).abs() < 0.25)
            .collect();
        let coarse = single.iter().sum::<f64>() / single.len().max(1) as f64;
        let span = centres[centres.len() - 1] - centres[0];
        let steps = (span / coarse).round();
        if steps >= 1.0 {
            span / steps
        } else {
            coarse
        }
    } else {
        col_step
    };
    Some(AngularSteps {
        row_step_rad: row_step,
        col_step_rad: col_step,
    })
}

/// Rows from a recorded ring number, columns rebuilt by azimuth (clouds with a `ring`
/// but no column, and Ouster's staggered columns): rings are renumbered by ascending mean
/// elevation, and within a ring each point's column is its azimuth bin of width
/// `col_step_rad` (estimated from the median azimuth gap in the rings when `None`).
///
/// Returns the scan and the column step used.
pub fn rows_from_rings(mut points: Vec<Point>, col_step_rad: Option<f64>) -> Result<(Scan, f64)> {
    if let Some(s) = col_step_rad {
        if !(s.is_finite() && s > 0.0) {
            return Err(Error::param(
                "col_step_rad",
                format!("must be a positive angle, got {s}"),
            ));
        }
    }
    if points.iter().any(|p| !p.is_finite()) {
        return Err(Error::Input("a point has a non-finite coordinate".into()));
    }
    let azimuth = |p: &Point| (p.y as f64).atan2(p.x as f64);
    points.sort_unstable_by(|a, b| a.row.cmp(&b.row).then(azimuth(a).total_cmp(&azimuth(b))));
    // Per ring: mean elevation, and azimuth gaps for the step.
    let mut rings: Vec<(u32, f64, usize)> = Vec::new(); // (ring, sum elevation, count)
    let mut gaps = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let e = (p.z as f64).atan2((p.x as f64).hypot(p.y as f64));
        match rings.last_mut() {
            Some(r) if r.0 == p.row => {
                r.1 += e;
                r.2 += 1;
                let g = azimuth(p) - azimuth(&points[i - 1]);
                if g > 1e-9 {
                    gaps.push(g);
                }
            }
            _ => rings.push((p.row, e, 1)),
        }
    }
    let step = match col_step_rad {
        Some(s) => s,
        None if !gaps.is_empty() => {
            let m = gaps.len() / 2;
            *gaps.select_nth_unstable_by(m, f64::total_cmp).1
        }
        None => {
            return Err(Error::Input(
                "too few points to estimate the column step".into(),
            ))
        }
    };
    let mut order: Vec<(f64, u32)> = rings.iter().map(|r| (r.1 / r.2 as f64, r.0)).collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    let rank: std::collections::HashMap<u32, u32> = order
        .iter()
        .enumerate()
        .map(|(i, &(_, ring))| (ring, i as u32))
        .collect();
    for p in &mut points {
        p.row = rank[&p.row];
        p.column = ((azimuth(p) + std::f64::consts::PI) / step).round() as u32;
    }
    Ok((Scan::from_points(points, RowSource::Virtual)?, step))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_steps() {
        let g = VirtualGrid {
            projection: Projection::Spinning,
            origin_m: [0.0; 3],
            row_step_rad: 0.0,
            col_step_rad: 0.01,
        };
        assert!(build_virtual_rows(&[[1.0, 0.0, 0.0]], &g).is_err());
    }

    #[test]
    fn rings_on_a_grid_are_recovered() {
        // Two rings 2° apart, columns 0.5° apart, seen from origin (10, 0, 0).
        let mut pts = Vec::new();
        for ring in 0..4 {
            for c in 0..100 {
                let e = (ring as f64 * 2.0f64).to_radians();
                let a = (c as f64 * 0.5f64).to_radians();
                let r = 5.0;
                pts.push([
                    10.0 + r * e.cos() * a.cos(),
                    r * e.cos() * a.sin(),
                    r * e.sin(),
                ]);
            }
        }
        pts.reverse();
        let steps = estimate_angular_step(&pts, [10.0, 0.0, 0.0], Projection::Spinning).unwrap();
        assert!(
            (steps.col_step_rad.to_degrees() - 0.5).abs() < 0.01,
            "{steps:?}"
        );
        assert!(
            (steps.row_step_rad.to_degrees() - 2.0).abs() < 0.05,
            "{steps:?}"
        );
        let g = VirtualGrid {
            projection: Projection::Spinning,
            origin_m: [10.0, 0.0, 0.0],
            row_step_rad: steps.row_step_rad,
            col_step_rad: steps.col_step_rad,
        };
        let s = build_virtual_rows(&pts, &g).unwrap();
        assert_eq!(s.rows.len(), 4);
        assert!(s.rows.iter().all(|r| r.points.len() == 100));
        assert_eq!(s.rows[3].points[99].column, 99);
    }
}
