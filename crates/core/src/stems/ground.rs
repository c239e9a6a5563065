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

use super::morphology::{fill_gaps, window_extreme, Scratch};
use super::params::StemParams;
use crate::geometry::round_i64;
use crate::{Error, Result};

/// A cell's ground points give its plane's tilt only when their standard deviation
/// across their main direction is at least this share of the cell (points spread
/// uniformly over a cell: 0.29).
const MIN_SPREAD: f64 = 0.1;

/// What makes the ground round a stem "seen" ([`Dtm::seen_around`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundRing {
    /// Width of the ring beyond the stem's own cells, metres.
    pub width_m: f64,
    /// Ground points a cell of the ring needs to count (not a branch or leaf crossing it).
    pub min_points: u32,
    /// Share of the ring's cells that must count.
    pub min_share: f64,
}

impl GroundRing {
    /// Multi-view clouds see the ring from all sides, densely: a quarter of its cells with
    /// 3 ground points each. (A simulated plot without shrubs, its ground cut away, kept
    /// at most 14 % so: a neighbour's cut base, a branch.)
    pub const MULTI_VIEW: GroundRing = GroundRing {
        width_m: 1.0,
        min_points: 3,
        min_share: 0.25,
    };
    /// A single scan sees the front of the ring, and far ground on one scan line a metre:
    /// a tenth of its cells with a ground point (the trunk's own returns are already left
    /// out of the ground patch it is measured on).
    pub const SINGLE_VIEW: GroundRing = GroundRing {
        width_m: 1.0,
        min_points: 1,
        min_share: 0.1,
    };
}

/// Largest grid the model builds, cells (tiles beyond it).
const MAX_CELLS: usize = 40_000_000;

/// Half-height of the band of ground points around a cell's plane, metres.
pub(crate) const PLANE_BAND_M: f64 = 0.1;

/// A digital terrain model on a regular grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Dtm {
    /// X of the centre of cell (0, 0), metres.
    pub x0_m: f64,
    /// Y of the centre of cell (0, 0), metres.
    pub y0_m: f64,
    /// Cell size, metres.
    pub cell_m: f64,
    /// Cells along X.
    pub nx: usize,
    /// Cells along Y.
    pub ny: usize,
    /// Ground height per cell (row-major, y then x), metres.
    pub z_m: Vec<f64>,
    /// Ground points of each cell (those its height is fitted to): more than 0 when its
    /// height was measured, 0 when it was filled ([`Dtm::measured`]).
    pub ground_points: Vec<u32>,
}

impl Dtm {
    fn index(&self, ix: usize, iy: usize) -> usize {
        iy * self.nx + ix
    }

    /// Cell coordinates of (x, y), clamped to the grid.
    fn cell_of(&self, x: f64, y: f64) -> (usize, usize) {
        let fx = round_i64((x - self.x0_m) / self.cell_m);
        let fy = round_i64((y - self.y0_m) / self.cell_m);
        (
            fx.clamp(0, self.nx as i64 - 1) as usize,
            fy.clamp(0, self.ny as i64 - 1) as usize,
        )
    }

    /// Ground height at (x, y) by bilinear interpolation of the cell centres, extended
    /// linearly over the outer half cells (and clamped beyond), metres.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        let axis = |v: f64, n: usize| -> (usize, usize, f64) {
            if n < 2 {
                return (0, 0, 0.0);
            }
            let f = v.clamp(-0.5, n as f64 - 0.5);
            // f ≥ −0.5 (or NaN): truncating its positive part is ⌊f⌋ floored at 0.
            let i = (f.max(0.0) as usize).min(n - 2);
            (i, i + 1, f - i as f64)
        };
        let (ix, jx, tx) = axis((x - self.x0_m) / self.cell_m, self.nx);
        let (iy, jy, ty) = axis((y - self.y0_m) / self.cell_m, self.ny);
        let z = |a, b| self.z_m[self.index(a, b)];
        (z(ix, iy) * (1.0 - tx) + z(jx, iy) * tx) * (1.0 - ty)
            + (z(ix, jy) * (1.0 - tx) + z(jx, jy) * tx) * ty
    }

    /// Whether cell `i` (row-major, y then x) was measured (ground points in it) or
    /// filled.
    pub fn measured(&self, i: usize) -> bool {
        self.ground_points[i] > 0
    }

    /// Whether each cell was measured ([`Dtm::measured`]), row-major.
    pub fn measured_cells(&self) -> Vec<bool> {
        (0..self.ground_points.len())
            .map(|i| self.measured(i))
            .collect()
    }

    /// Whether the cell holding (x, y) was measured (ground points in it).
    pub fn measured_at(&self, x: f64, y: f64) -> bool {
        let (ix, iy) = self.cell_of(x, y);
        self.measured(self.index(ix, iy))
    }

    /// Whether the ground round a stem of `stem_radius_m` whose axis meets it at (x, y)
    /// was measured. The ring's cells are those whose centres lie between
    /// `stem_radius_m + cell` and that plus `rule.width_m` from the axis; a cell counts
    /// when measured with `rule.min_points` ground points, at most `lowest_z_m` (the
    /// stem's lowest point) plus its distance high (ground rising at 45°, not a branch or
    /// crown taken for ground); `rule.min_share` of the cells must count. The cells the
    /// stem's own surface falls in (centres within `stem_radius_m + 0.71 cell`) are left
    /// out, so a stem standing on nothing has not seen the ground.
    pub fn seen_around(
        &self,
        x: f64,
        y: f64,
        stem_radius_m: f64,
        lowest_z_m: f64,
        rule: &GroundRing,
    ) -> bool {
        let inner = stem_radius_m.max(0.0) + self.cell_m;
        let outer = inner + rule.width_m.max(0.0);
        let k = (outer / self.cell_m).ceil() as isize;
        let (mut ring, mut ground) = (0u32, 0u32);
        let (cx, cy) = ((x - self.x0_m) / self.cell_m, (y - self.y0_m) / self.cell_m);
        let (ci, cj) = (cx.round() as isize, cy.round() as isize);
        for dy in -k..=k {
            for dx in -k..=k {
                let (ix, iy) = (ci + dx, cj + dy);
                if ix < 0 || iy < 0 || ix as usize >= self.nx || iy as usize >= self.ny {
                    continue;
                }
                let d = (ix as f64 - cx).hypot(iy as f64 - cy) * self.cell_m;
                if !(inner..=outer).contains(&d) {
                    continue;
                }
                ring += 1;
                let i = self.index(ix as usize, iy as usize);
                if self.measured(i)
                    && self.ground_points[i] >= rule.min_points
                    && self.z_m[i] <= lowest_z_m + d
                {
                    ground += 1;
                }
            }
        }
        ground > 0 && ground as f64 >= rule.min_share * ring as f64
    }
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
        let m = nalgebra::Matrix3::new(s[0], s[1], s[2], s[1], s[4], s[5], s[2], s[5], s[6]);
        let b = nalgebra::Vector3::new(s[3], s[7], s[8]);
        let g = gradient[i];
        planes[i] = match m.lu().solve(&b) {
            Some(c) if spread && c.iter().all(|v| v.is_finite()) => Some([c[0], c[1], c[2]]),
            _ => Some([(s[3] - g[0] * s[1] - g[1] * s[2]) / n, g[0], g[1]]),
        };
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

/// Height of each point above `dtm`, metres (NaN for a non-finite point).
pub fn heights_above(points: &[[f64; 3]], dtm: &Dtm) -> Vec<f64> {
    points
        .iter()
        .map(|q| {
            if q.iter().all(|v| v.is_finite()) {
                q[2] - dtm.height_at(q[0], q[1])
            } else {
                f64::NAN
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
