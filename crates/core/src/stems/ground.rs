//! Stage 1 — ground model: a grid DTM by a progressive morphological filter (Zhang et
//! al., "A progressive morphological filter for removing nonground measurements from
//! airborne LIDAR data", 2003), and the height of each point above it.
//!
//! Per cell the lowest point; empty cells filled from their neighbours; openings
//! (erosion then dilation, square windows 3, 5, 9, 17 … cells, each opening the last) flag
//! cells whose lowest point rises above the opened surface by more than
//! dh_k = dh₀ + s·(w_k − w_{k−1})·cell (capped at dh_max), s the slope parameter. The
//! lowest points, not the previous opening, are compared, so a wide patch of low
//! vegetation lowered step by step is still caught by the last window. Openings keep
//! planar slopes of any steepness. Ground cells then get the height at their centre of a
//! least-squares plane through their lowest points (the cell minimum alone sits low on a
//! slope; points along one scan line fix only the height, with the local gradient), and
//! the others are filled from the ground cells around them.

use super::dtm::Dtm;
use super::morphology::{fill_gaps, window_extreme, Scratch};
use super::params::StemParams;
use crate::{Error, Result};

/// A cell's ground points give its plane's tilt only when their standard deviation
/// across their main direction is at least this share of the cell (points spread
/// uniformly over a cell: 0.29).
const MIN_SPREAD: f64 = 0.1;

/// Largest grid the model builds, cells (tiles beyond it).
const MAX_CELLS: usize = 40_000_000;

/// Half-height of the band of ground points around a cell's plane, metres.
pub(crate) const PLANE_BAND_M: f64 = 0.1;

/// Height above a cell's lowest point beyond which no point of the cell is one of its
/// ground points, metres: the plane is fitted to the points within `PLANE_BAND_M` of the
/// lowest after levelling by a gradient of at most s = tan `ground_max_slope_rad`, which
/// moves a point of the cell by at most `s·c/2` along each axis (c = `ground_cell_m`);
/// hence `PLANE_BAND_M + 2·s·c` (0.80 m at the defaults). Collectors that keep a cell's
/// ground candidates add their own rounding allowance.
pub(crate) fn ground_points_above_lowest_m(p: &StemParams) -> f64 {
    PLANE_BAND_M + 2.0 * p.ground_max_slope_rad.tan() * p.ground_cell_m
}

/// Builds the DTM of `points` (metres, any frame with Z up).
///
/// Errors: no finite point, or a grid larger than 40 M cells (tile the cloud).
pub fn build_dtm(points: &[[f64; 3]], p: &StemParams) -> Result<Dtm> {
    build_dtm_from(|| points.iter().copied(), None, p)
}

/// [`build_dtm`] over the points `points()` yields (it is called four times, or three
/// with `extent`), on the grid of the horizontal extent `[x_min, y_min, x_max, y_max]`
/// when given (else the points' own): the same model from a cloud held in any form,
/// and, with the extent of the whole cloud, from the part of it that holds each cell's
/// lowest points (see [`super::band`]).
///
/// Errors: as [`build_dtm`].
pub fn build_dtm_from<F, I>(points: F, extent: Option<[f64; 4]>, p: &StemParams) -> Result<Dtm>
where
    F: Fn() -> I,
    I: Iterator<Item = [f64; 3]>,
{
    let finite = || points().filter(|q| q.iter().all(|v| v.is_finite()));
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    if let Some([x0, y0, x1, y1]) = extent {
        (lo, hi) = ([x0, y0], [x1, y1]);
    } else {
        for q in finite() {
            for a in 0..2 {
                lo[a] = lo[a].min(q[a]);
                hi[a] = hi[a].max(q[a]);
            }
        }
    }
    if lo[0] > hi[0] || lo[0].is_nan() {
        return Err(Error::Input("ground model: no finite point".into()));
    }
    let cell = p.ground_cell_m;
    let nx = ((hi[0] - lo[0]) / cell).floor() as usize + 1;
    let ny = ((hi[1] - lo[1]) / cell).floor() as usize + 1;
    if nx.saturating_mul(ny) > MAX_CELLS {
        return Err(Error::Input(format!(
            "ground model: {nx} × {ny} cells of {cell} m exceed {MAX_CELLS}; split the cloud into tiles"
        )));
    }
    let mut dtm = Dtm {
        x0_m: lo[0] + 0.5 * cell,
        y0_m: lo[1] + 0.5 * cell,
        cell_m: cell,
        nx,
        ny,
        z_m: vec![f64::NAN; nx * ny],
        ground_points: vec![0; nx * ny],
    };
    let cell_xy = |q: &[f64; 3]| -> (usize, usize) {
        let ix = (((q[0] - lo[0]) / cell) as usize).min(nx - 1);
        let iy = (((q[1] - lo[1]) / cell) as usize).min(ny - 1);
        (ix, iy)
    };
    let cell_index = |q: &[f64; 3]| -> usize {
        let (ix, iy) = cell_xy(q);
        iy * nx + ix
    };
    let mut min_z = vec![f64::NAN; nx * ny];
    for q in finite() {
        let i = cell_index(&q);
        if min_z[i].is_nan() || min_z[i] > q[2] {
            min_z[i] = q[2];
        }
    }
    let occupied: Vec<bool> = min_z.iter().map(|v| !v.is_nan()).collect();
    let mut surface = min_z.clone();
    fill_gaps(&mut surface, nx, ny);
    let lowest_surface = surface.clone();
    // Progressive openings.
    let slope = p.ground_max_slope_rad.tan();
    let mut flagged = vec![false; nx * ny];
    let (mut k, mut prev_w) = (1usize, 1usize);
    let (mut scratch, mut eroded, mut opened) = (Scratch::default(), Vec::new(), Vec::new());
    while ((2 * k + 1) as f64) * cell <= p.ground_max_window_m.max(3.0 * cell) {
        let w = 2 * k + 1;
        window_extreme(&surface, nx, k, false, &mut scratch, &mut eroded);
        window_extreme(&eroded, nx, k, true, &mut scratch, &mut opened);
        let dh = if w <= 3 {
            p.ground_initial_dh_m
        } else {
            (p.ground_initial_dh_m + slope * (w - prev_w) as f64 * cell).min(p.ground_max_dh_m)
        };
        for i in 0..nx * ny {
            if lowest_surface[i] - opened[i] > dh {
                flagged[i] = true;
            }
        }
        std::mem::swap(&mut surface, &mut opened);
        prev_w = w;
        k *= 2;
    }
    // Plane through each ground cell's lowest points. The local gradient (central
    // differences of the neighbouring ground minima, bounded by the slope parameter)
    // levels the cell; its points within `PLANE_BAND_M` of the lowest levelled one are
    // the ground points the plane is fitted to.
    let ground = |ix: i64, iy: i64| -> Option<f64> {
        if ix < 0 || iy < 0 || ix as usize >= nx || iy as usize >= ny {
            return None;
        }
        let j = iy as usize * nx + ix as usize;
        (occupied[j] && !flagged[j]).then_some(min_z[j])
    };
    let mut gradient = vec![[0.0f64; 2]; nx * ny];
    for iy in 0..ny as i64 {
        for ix in 0..nx as i64 {
            let Some(z0) = ground(ix, iy) else { continue };
            let diff = |a: Option<f64>, b: Option<f64>| match (a, b) {
                (Some(a), Some(b)) => (a - b) / (2.0 * cell),
                (Some(a), None) => (a - z0) / cell,
                (None, Some(b)) => (z0 - b) / cell,
                (None, None) => 0.0,
            };
            let gx = diff(ground(ix + 1, iy), ground(ix - 1, iy)).clamp(-slope, slope);
            let gy = diff(ground(ix, iy + 1), ground(ix, iy - 1)).clamp(-slope, slope);
            gradient[iy as usize * nx + ix as usize] = [gx, gy];
        }
    }
    let local = |q: &[f64; 3]| -> (usize, f64, f64) {
        let (ix, iy) = cell_xy(q);
        let i = iy * nx + ix;
        (
            i,
            q[0] - (dtm.x0_m + ix as f64 * cell),
            q[1] - (dtm.y0_m + iy as f64 * cell),
        )
    };
    let mut lowest = vec![f64::INFINITY; nx * ny];
    for q in finite() {
        let (i, x, y) = local(&q);
        let g = gradient[i];
        lowest[i] = lowest[i].min(q[2] - g[0] * x - g[1] * y);
    }
    let mut sums = vec![[0.0f64; 9]; nx * ny]; // n, x, y, z, xx, xy, yy, xz, yz
    for q in finite() {
        let (i, x, y) = local(&q);
        let g = gradient[i];
        if flagged[i] || q[2] - g[0] * x - g[1] * y > lowest[i] + PLANE_BAND_M {
            continue;
        }
        let z = q[2];
        for (v, a) in sums[i]
            .iter_mut()
            .zip([1.0, x, y, z, x * x, x * y, y * y, x * z, y * z])
        {
            *v += a;
        }
    }
    let mut planes: Vec<Option<[f64; 3]>> = vec![None; nx * ny];
    for i in 0..nx * ny {
        let s = sums[i];
        if !occupied[i] || flagged[i] || s[0] == 0.0 {
            continue;
        }
        // Points that do not spread over the cell in both directions (a single scan's
        // far ground: one or two scan lines) leave the plane's tilt across them free;
        // the cell then keeps the local gradient and fits its height alone.
        let n = s[0];
        let (mx, my) = (s[1] / n, s[2] / n);
        let (cxx, cxy, cyy) = (s[4] / n - mx * mx, s[5] / n - mx * my, s[6] / n - my * my);
        let minor = 0.5 * (cxx + cyy) - (0.25 * (cxx - cyy).powi(2) + cxy * cxy).sqrt();
        let spread = n >= 6.0 && minor >= (MIN_SPREAD * cell).powi(2);
        let solved = spread
            .then(|| {
                let m =
                    nalgebra::Matrix3::new(s[0], s[1], s[2], s[1], s[4], s[5], s[2], s[5], s[6]);
                m.lu().solve(&nalgebra::Vector3::new(s[3], s[7], s[8]))
            })
            .flatten()
            .filter(|c| c.iter().all(|v| v.is_finite()));
        let g = gradient[i];
        planes[i] = Some(match solved {
            Some(c) => [c[0], c[1], c[2]],
            None => [(s[3] - g[0] * s[1] - g[1] * s[2]) / n, g[0], g[1]],
        });
    }
    let tol: Vec<f64> = (0..nx * ny)
        .map(|i| PLANE_BAND_M + (gradient[i][0].abs() + gradient[i][1].abs()) * cell)
        .collect();
    for i in 0..nx * ny {
        if let Some(c) = planes[i] {
            // A plane extrapolated from a corner can leave the cell's range of points.
            dtm.z_m[i] = c[0].clamp(min_z[i], min_z[i] + tol[i]);
            dtm.ground_points[i] = sums[i][0] as u32;
        }
    }
    if dtm.ground_points.iter().all(|&n| n == 0) {
        dtm.z_m.copy_from_slice(&min_z);
    }
    fill_gaps(&mut dtm.z_m, nx, ny);
    Ok(dtm)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stems::dtm::{heights_above, GroundRing};

    /// Ground on a plane of slope `deg` with a 0.4 m box (a stump) and a 6 m tall,
    /// 0.3 m wide trunk column standing on it.
    fn sloped_cloud(deg: f64) -> (Vec<[f64; 3]>, f64) {
        let g = deg.to_radians().tan();
        let mut pts = Vec::new();
        for i in 0..100 {
            for j in 0..100 {
                let (x, y) = (i as f64 * 0.1 + 0.013 * (j % 3) as f64, j as f64 * 0.1);
                pts.push([x, y, g * x]);
            }
        }
        for k in 0..300 {
            let (a, z) = (k as f64 * 0.7, (k % 60) as f64 * 0.1);
            pts.push([5.0 + 0.15 * a.cos(), 5.0 + 0.15 * a.sin(), g * 5.0 + z]);
        }
        for i in 0..8 {
            for j in 0..8 {
                pts.push([2.0 + i as f64 * 0.05, 7.0 + j as f64 * 0.05, g * 2.0 + 0.4]);
            }
        }
        (pts, g)
    }

    /// Windows clipped at the grid's uphill edge cut a slope's top off over half the
    /// largest window, so this 10 m plot uses windows up to 4.5 m; see
    /// `wide_slope_keeps_its_interior_with_the_default_windows` for the defaults.
    #[test]
    fn slope_of_30_degrees_survives_and_objects_do_not() {
        let p = StemParams {
            ground_max_window_m: 4.5,
            ..StemParams::default()
        };
        for deg in [0.0, 15.0, 30.0] {
            let (pts, g) = sloped_cloud(deg);
            let dtm = build_dtm(&pts, &p).unwrap();
            let mut worst = 0.0f64;
            for i in 1..19 {
                for j in 1..19 {
                    let (x, y) = (i as f64 * 0.5, j as f64 * 0.5);
                    worst = worst.max((dtm.height_at(x, y) - g * x).abs());
                }
            }
            assert!(worst < 0.06, "slope {deg}°: DTM off by {worst} m");
            // Trunk and box are not ground.
            assert!((dtm.height_at(5.0, 5.0) - g * 5.0).abs() < 0.06);
            assert!((dtm.height_at(2.2, 7.2) - g * 2.2).abs() < 0.06);
            let h = heights_above(&pts, &dtm);
            assert!(h[..10_000].iter().all(|v| v.abs() < 0.08), "slope {deg}°");
        }
    }

    #[test]
    fn wide_slope_keeps_its_interior_with_the_default_windows() {
        let g = 30f64.to_radians().tan();
        let mut pts = Vec::new();
        for i in 0..240 {
            for j in 0..240 {
                let (x, y) = (i as f64 * 0.1, j as f64 * 0.1);
                pts.push([x, y, g * x]);
            }
        }
        let dtm = build_dtm(&pts, &StemParams::default()).unwrap();
        // Within 8.5 m of the uphill edge (x = 24) the top is cut.
        for x in [1.0, 5.0, 10.0, 15.0] {
            assert!((dtm.height_at(x, 12.0) - g * x).abs() < 0.06, "x {x}");
        }
    }

    #[test]
    fn cells_seen_along_one_line_keep_the_slope() {
        // A far slope seen by a single scan: each 0.5 m cell holds one line of points,
        // along y, 0.2 m off its centre, on z = 0.3·x + 0.1·y. The model at the centres
        // is the plane (before: the line's lowest point plus 5 cm, or a plane free to
        // tilt about the line).
        let (gx, gy) = (0.3, 0.1);
        let mut pts = Vec::new();
        for i in 0..24 {
            for j in 0..240 {
                let (x, y) = (i as f64 * 0.5 + 0.45, j as f64 * 0.05);
                pts.push([x, y, gx * x + gy * y]);
            }
        }
        let dtm = build_dtm(&pts, &StemParams::default()).unwrap();
        let mut worst = 0.0f64;
        for iy in 2..dtm.ny - 2 {
            for ix in 2..dtm.nx - 2 {
                let (x, y) = (dtm.x0_m + ix as f64 * 0.5, dtm.y0_m + iy as f64 * 0.5);
                worst = worst.max((dtm.height_at(x, y) - (gx * x + gy * y)).abs());
            }
        }
        assert!(worst < 1e-9, "{worst}");
    }

    #[test]
    fn a_stem_standing_on_nothing_has_not_seen_the_ground() {
        // Only a trunk of radius 0.2 m (no ground): its own lowest points make the model,
        // but they lie in the cells the ring test leaves out.
        let mut pts = Vec::new();
        for k in 0..2000 {
            let a = k as f64 * 0.41;
            pts.push([
                2.0 + 0.2 * a.cos(),
                2.0 + 0.2 * a.sin(),
                0.5 + k as f64 * 1e-3,
            ]);
        }
        let dtm = build_dtm(&pts, &StemParams::default()).unwrap();
        assert!(!dtm.seen_around(2.0, 2.0, 0.2, 0.5, &GroundRing::MULTI_VIEW));
        assert!(!dtm.seen_around(2.0, 2.0, 0.2, 0.5, &GroundRing::SINGLE_VIEW));
        // With ground round it, it has.
        for i in 0..40 {
            for j in 0..40 {
                pts.push([i as f64 * 0.1, j as f64 * 0.1, 0.0]);
            }
        }
        let dtm = build_dtm(&pts, &StemParams::default()).unwrap();
        assert!(dtm.seen_around(2.0, 2.0, 0.2, 0.5, &GroundRing::MULTI_VIEW));
    }

    #[test]
    fn gaps_are_filled_and_measured_cells_flagged() {
        let mut pts = Vec::new();
        for i in 0..40 {
            for j in 0..40 {
                if !(15..25).contains(&i) {
                    pts.push([i as f64 * 0.1, j as f64 * 0.1, 1.0]);
                }
            }
        }
        let dtm = build_dtm(&pts, &StemParams::default()).unwrap();
        assert!((dtm.height_at(2.0, 2.0) - 1.0).abs() < 1e-9);
        // Cells with centres at x <= 1.5 and x >= 2.5 are measured. A stem at x = 2 of
        // radius 0.1 has the row x = 1 and x = 3 1 m away, in its ring 0.6-1.6 m; in a
        // ring 0.8-0.85 m there is no cell centre.
        let ring = |width_m| GroundRing {
            width_m,
            ..GroundRing::MULTI_VIEW
        };
        assert!(dtm.seen_around(2.0, 2.0, 0.1, 1.0, &ring(1.0)));
        assert!(!dtm.seen_around(2.0, 2.0, 0.3, 1.0, &ring(0.05)));
        assert!(dtm.seen_around(0.5, 0.5, 0.1, 1.0, &ring(0.3)));
        // Ground 1 m above the stem's lowest point, 1 m away, is still ground rising at
        // 45°; 2 m above it is something else.
        assert!(dtm.seen_around(2.0, 2.0, 0.1, 0.0, &ring(1.0)));
        assert!(!dtm.seen_around(2.0, 2.0, 0.1, -1.0, &ring(1.0)));
        assert!(dtm.measured_at(1.4, 2.0) && !dtm.measured_at(2.1, 2.0));
        assert!(build_dtm(&[], &StemParams::default()).is_err());
    }
}
