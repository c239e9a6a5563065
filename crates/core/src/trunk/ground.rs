//! The ground under a single scan's trunks, for their DBH ([`super::dbh`]): the rows'
//! lowest points per ground cell are kept as they stream in, and at the end of the scan
//! the stem pipeline's ground model ([`crate::stems::ground`], the progressive
//! morphological filter of Zhang et al.) is built from them on a small patch around each
//! trunk's foot.
//!
//! The model of a cell uses its lowest point and the points less than `PLANE_BAND_M`
//! above the lowest once levelled by the local gradient, which is bounded by the slope
//! parameter s = tan(`ground_max_slope_rad`): less than `PLANE_BAND_M + 2·s·c` above the
//! lowest point, c = `ground_cell_m`. The collector keeps those points of every cell of
//! the model's grid (cells counted from the scan origin). A cell near the scanner gets
//! thousands of ground returns, and its plane needs a few dozen: once a cell holds
//! `CELL_CAP` candidates it keeps every other one (and its lowest point), and from then
//! on every 2nd, 4th … candidate that arrives. A patch's model is then the one
//! [`crate::stems::build_dtm_from`] gives with every point of the scan in the patch
//! where the cells are sparse, and its plane through an even sample of them where they
//! are dense (the lowest point, which the morphological filter uses, is always kept).
//! Per point the work is its cell key and a comparison: a row's keys are computed in
//! one pass, and each run of consecutive returns in one cell (most are) costs one cell
//! look-up.

use crate::geometry::{Line3, Vec3};
use crate::scan::Row;
use crate::stems::band::CellSlots;
use crate::stems::ground::ground_points_above_lowest_m;
use crate::stems::{build_dtm_from, Dtm, StemParams};
use smallvec::SmallVec;

/// Allowance for the rounding of f32 coordinates on top of the bound of the module notes,
/// metres.
const ROUNDING_M: f32 = 0.01;

/// Candidates a cell holds before it thins them (a plane through 16–32 points of a
/// 0.5 m cell: its height to a tenth of the range noise).
const CELL_CAP: usize = 32;

/// Points a cell holds without a heap allocation (a far cell gets one to four).
const INLINE_POINTS: usize = 4;

/// The kept points of one ground cell.
#[derive(Debug, Clone)]
struct GroundCell {
    /// Lowest z so far, metres.
    lowest_m: f32,
    /// Candidates seen (points below the lowest plus the allowance when they arrived).
    seen: u32,
    /// log2 of the share of candidates kept: every 2^`thin`-th.
    thin: u32,
    /// Points held, at most `CELL_CAP`. The first `INLINE_POINTS` sit in the cell
    /// itself, so a far cell, holding one to four, allocates nothing; a cell that gets
    /// more allocates room for `CELL_CAP` at once (the list would otherwise grow three
    /// times on its way there, which cost a sixth of the collector's time).
    points: SmallVec<[[f32; 3]; INLINE_POINTS]>,
}

impl GroundCell {
    /// Takes point `q` when it is a candidate: below the lowest plus the allowance
    /// `keep_m`.
    #[inline]
    fn offer(&mut self, q: [f32; 3], keep_m: f32) {
        if q[2] < self.lowest_m + keep_m {
            self.take(q, keep_m);
        }
    }

    /// Takes a candidate `q` (z below the lowest plus the allowance `keep_m`).
    #[inline]
    fn take(&mut self, q: [f32; 3], keep_m: f32) {
        let lowest = q[2] < self.lowest_m;
        let kept = lowest || self.seen & ((1u32 << self.thin) - 1) == 0;
        self.seen = self.seen.wrapping_add(1);
        if kept {
            self.lowest_m = self.lowest_m.min(q[2]);
            if self.points.len() == INLINE_POINTS {
                // Leaving the cell itself: one allocation for all a dense cell holds.
                self.points.reserve_exact(CELL_CAP - INLINE_POINTS);
            }
            self.points.push(q);
            if self.points.len() >= CELL_CAP {
                self.filter(keep_m);
            }
        }
    }

    /// Drops the points no longer within `keep_m` of the lowest, and when the cell is
    /// still full, every other point but the lowest (the later candidates are thinned
    /// alike).
    fn filter(&mut self, keep_m: f32) {
        let top = self.lowest_m + keep_m;
        self.points.retain(|q| q[2] < top);
        if self.points.len() >= CELL_CAP / 2 {
            let lowest = self.lowest_m;
            let first_lowest = self.points.iter().position(|q| q[2] == lowest);
            let mut k = 0usize;
            self.points.retain(|_| {
                k += 1;
                k % 2 == 1 || Some(k - 1) == first_lowest
            });
            self.thin = (self.thin + 1).min(24);
        }
    }
}

/// ⌊v⌋ for finite |v| < 2³¹ without a library call.
#[inline]
fn floor_i32(v: f32) -> i32 {
    let i = v as i32;
    i - (v < i as f32) as i32
}

/// The points within `within_m` of `axis` (a trunk's own returns, left out of the ground
/// under it).
#[derive(Debug, Clone, Copy)]
pub struct NearAxis {
    /// The trunk's axis.
    pub axis: Line3,
    /// Distance from the axis within which a point is left out, metres.
    pub within_m: f64,
}

impl NearAxis {
    /// Whether point `q` is within `within_m` of the axis.
    #[inline]
    pub fn holds(&self, q: &[f64; 3]) -> bool {
        self.axis.distance_to(&Vec3::new(q[0], q[1], q[2])) < self.within_m
    }

    /// Whether a point of ground cell (`ix`, `iy`) of side `cell_m` with z in
    /// [`z0_m`, `z1_m`] may be within `within_m` of the axis: the distance of the box's
    /// centre, less its half-diagonal (the distance to a line changes no faster than
    /// the point moves) and a margin for the rounding of the cell keys (a millimetre and
    /// a millionth of the coordinates, far above the f32 rounding of the keys).
    fn may_reach(&self, ix: i32, iy: i32, cell_m: f64, z0_m: f64, z1_m: f64) -> bool {
        let centre = Vec3::new(
            (ix as f64 + 0.5) * cell_m,
            (iy as f64 + 0.5) * cell_m,
            0.5 * (z0_m + z1_m),
        );
        let half_diagonal = (0.5 * cell_m.powi(2) + 0.25 * (z1_m - z0_m).powi(2)).sqrt();
        let margin = 1e-3 + 1e-6 * (centre.x.abs() + centre.y.abs());
        self.axis.distance_to(&centre) - half_diagonal - margin < self.within_m
    }
}

/// Ground candidates of a scan (see the module notes).
#[derive(Debug, Clone)]
pub struct GroundCollector {
    cell_m: f32,
    inv_cell: f32,
    keep_m: f32,
    slots: CellSlots<GroundCell>,
    /// The cell keys of the row being taken (a buffer kept between rows).
    keys: Vec<(i32, i32)>,
}

impl GroundCollector {
    /// A collector for the ground model of `p` (`ground_cell_m`, `ground_max_slope_rad`;
    /// `p` is assumed valid).
    pub fn new(p: &StemParams) -> Self {
        let keep = ground_points_above_lowest_m(p);
        GroundCollector {
            cell_m: p.ground_cell_m as f32,
            inv_cell: (1.0 / p.ground_cell_m) as f32,
            keep_m: keep as f32 + ROUNDING_M,
            slots: CellSlots::default(),
            keys: Vec::new(),
        }
    }

    /// Cell key of (x, y); cells beyond ±2³¹ share the edge cells.
    #[inline]
    fn key(&self, x: f32, y: f32) -> (i32, i32) {
        let f = |v: f32| floor_i32((v * self.inv_cell).clamp(-2e9, 2e9));
        (f(x), f(y))
    }

    /// Index of the cell of `key`, made when new.
    #[inline]
    fn slot(&mut self, key: (i32, i32)) -> usize {
        self.slots.slot_or_insert(key, || GroundCell {
            lowest_m: f32::INFINITY,
            seen: 0,
            thin: 0,
            points: SmallVec::new(),
        })
    }

    /// Takes one point (metres, finite).
    #[inline]
    pub fn push(&mut self, x: f32, y: f32, z: f32) {
        let s = self.slot(self.key(x, y));
        self.slots.cells[s].offer([x, y, z], self.keep_m);
    }

    /// Takes the points of a row (finite, as [`super::Extractor::push_row`] passes them):
    /// their cell keys first, in one pass, then each run of consecutive points in one
    /// cell against that cell (consecutive returns of a row mostly share a cell).
    pub fn push_row(&mut self, row: &Row) {
        let mut keys = std::mem::take(&mut self.keys);
        keys.clear();
        keys.extend(row.points.iter().map(|p| self.key(p.x, p.y)));
        let keep_m = self.keep_m;
        let mut rest = &row.points[..];
        let mut rest_keys = &keys[..];
        while let Some(&key) = rest_keys.first() {
            let run = rest_keys
                .iter()
                .position(|&k| k != key)
                .unwrap_or(rest_keys.len());
            let s = self.slot(key);
            let cell = &mut self.slots.cells[s];
            for p in &rest[..run] {
                cell.offer([p.x, p.y, p.z], keep_m);
            }
            rest = &rest[run..];
            rest_keys = &rest_keys[run..];
        }
        self.keys = keys;
    }

    /// Points held (some may go at the next filtering).
    pub fn held(&self) -> usize {
        self.slots.cells.iter().map(|c| c.points.len()).sum()
    }

    /// The ground model of the square of half-side `half_m` around `centre_m` (x, y), on
    /// the cells that square touches, without the points near the axis `exclude` gives
    /// (a trunk's own returns); `None` without a point there, or when the model fails
    /// (see [`build_dtm_from`]).
    pub fn dtm_near(
        &self,
        centre_m: &Vec3,
        half_m: f64,
        p: &StemParams,
        exclude: Option<&NearAxis>,
    ) -> Option<Dtm> {
        let (x0, y0) = self.key((centre_m.x - half_m) as f32, (centre_m.y - half_m) as f32);
        let (x1, y1) = self.key((centre_m.x + half_m) as f32, (centre_m.y + half_m) as f32);
        let mut points: Vec<[f64; 3]> = Vec::new();
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                if let Some(s) = self.slots.slot((ix, iy)) {
                    let c = &self.slots.cells[s];
                    let top = c.lowest_m + self.keep_m;
                    // Only a cell whose box of kept points comes near the axis needs the
                    // test point by point.
                    let near = exclude.filter(|e| {
                        e.may_reach(ix, iy, self.cell_m as f64, c.lowest_m as f64, top as f64)
                    });
                    points.extend(
                        c.points
                            .iter()
                            .filter(|q| q[2] < top)
                            .map(|q| [q[0] as f64, q[1] as f64, q[2] as f64])
                            .filter(|q| !near.is_some_and(|e| e.holds(q))),
                    );
                }
            }
        }
        if points.is_empty() {
            return None;
        }
        let c = self.cell_m as f64;
        // The model's grid is the collector's: cells (x0, y0) … (x1, y1).
        let (nx, ny) = ((x1 - x0 + 1) as f64, (y1 - y0 + 1) as f64);
        let extent = [
            x0 as f64 * c,
            y0 as f64 * c,
            (x0 as f64 + nx - 0.5) * c,
            (y0 as f64 + ny - 0.5) * c,
        ];
        build_dtm_from(|| points.iter().copied(), Some(extent), p).ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SLOPE: (f64, f64) = (0.35, -0.2);

    /// A sloped plane of ground points `spacing_m` apart with ±1 cm of noise, a trunk of
    /// `trunk_points` returns and a low box (points `box_spacing_m` apart) on it, in a
    /// deterministic shuffle (lower points arriving late exercise the filtering).
    fn scene(spacing_m: f64, trunk_points: usize, box_spacing_m: f64) -> Vec<[f32; 3]> {
        let (gx, gy) = SLOPE;
        let mut pts: Vec<[f32; 3]> = Vec::new();
        let mut rng = crate::test_rng::Lcg(11);
        let n = (10.0 / spacing_m) as usize;
        for i in 0..n {
            for j in 0..n {
                let e = 0.02 * ((rng.next_u64() >> 33) as f64 / (1u64 << 31) as f64 - 0.5);
                let (x, y) = (-5.0 + i as f64 * spacing_m, -5.0 + j as f64 * spacing_m);
                pts.push([x as f32, y as f32, (gx * x + gy * y + e) as f32]);
            }
        }
        for k in 0..trunk_points {
            let (a, z) = (k as f64 * 0.37, (k % 100) as f64 * 0.05);
            let (x, y) = (1.0 + 0.2 * a.cos(), 0.5 + 0.2 * a.sin());
            pts.push([x as f32, y as f32, (gx + gy * 0.5 + z) as f32]);
        }
        let m = (0.6 / box_spacing_m) as usize;
        for i in 0..m {
            for j in 0..m {
                let (x, y) = (
                    -2.0 + i as f64 * box_spacing_m,
                    2.0 + j as f64 * box_spacing_m,
                );
                pts.push([x as f32, y as f32, (gx * x + gy * y + 0.5) as f32]);
            }
        }
        let n = pts.len();
        (0..n).map(|i| pts[(i * 7919) % n]).collect()
    }

    /// The patch model of `pts` pushed one by one, and the model of every point in the
    /// patch on the same grid.
    fn patch_and_full_model(pts: &[[f32; 3]]) -> (Dtm, Dtm, GroundCollector) {
        let p = StemParams::default();
        let mut c = GroundCollector::new(&p);
        for q in pts {
            c.push(q[0], q[1], q[2]);
        }
        let (centre, half) = (Vec3::new(0.9, 0.4, 0.0), 3.0);
        let got = c.dtm_near(&centre, half, &p, None).unwrap();
        let (x0, y0) = ((0.9f64 - half) / 0.5, (0.4f64 - half) / 0.5);
        let (x0, y0) = (x0.floor() * 0.5, y0.floor() * 0.5);
        let extent = [
            x0,
            y0,
            x0 + (got.nx as f64 - 0.5) * 0.5,
            y0 + (got.ny as f64 - 0.5) * 0.5,
        ];
        let inside = |q: &[f64; 3]| {
            q[0] >= x0
                && q[1] >= y0
                && q[0] < x0 + got.nx as f64 * 0.5
                && q[1] < y0 + got.ny as f64 * 0.5
        };
        let all: Vec<[f64; 3]> = pts
            .iter()
            .map(|q| [q[0] as f64, q[1] as f64, q[2] as f64])
            .filter(inside)
            .collect();
        let want = build_dtm_from(|| all.iter().copied(), Some(extent), &p).unwrap();
        assert_eq!((got.nx, got.ny), (13, 13));
        assert_eq!(
            (got.x0_m, got.y0_m, got.measured_cells()),
            (want.x0_m, want.y0_m, want.measured_cells())
        );
        (got, want, c)
    }

    fn worst_difference(a: &Dtm, b: &Dtm) -> f64 {
        a.z_m
            .iter()
            .zip(&b.z_m)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    /// The patch is the plane: the trunk and the box are not ground.
    fn assert_plane(dtm: &Dtm, tolerance_m: f64) {
        let (gx, gy) = SLOPE;
        for (x, y) in [(1.0, 0.5), (-1.8, 2.2), (0.0, 0.0), (2.5, -1.5)] {
            let z = dtm.height_at(x, y);
            assert!(
                (z - (gx * x + gy * y)).abs() < tolerance_m,
                "({x}, {y}): {z}"
            );
        }
    }

    /// Cells that never fill up keep every candidate: the patch model is the model of
    /// every point in the patch, up to the order of the points in the sums.
    #[test]
    fn patch_model_of_sparse_cells_equals_the_model_of_every_point() {
        let pts = scene(0.15, 100, 0.2);
        let (got, want, c) = patch_and_full_model(&pts);
        assert!(
            c.slots.cells.iter().all(|cell| cell.thin == 0),
            "no cell was thinned"
        );
        let worst = worst_difference(&got, &want);
        assert!(worst < 1e-12, "{worst}");
        assert_plane(&got, 0.03);
        let p = StemParams::default();
        assert!(c
            .dtm_near(&Vec3::new(50.0, 50.0, 0.0), 1.0, &p, None)
            .is_none());
    }

    /// Cells of 100 ground returns keep an even sample of 16–32 of them: the patch model
    /// is that of every point to 1.3 mm RMS over the cells (±1 cm of noise), 7 mm at
    /// worst in the trunk's cells, whose own low returns take slots from the ground's.
    #[test]
    fn patch_model_of_dense_cells_is_close_to_the_model_of_every_point() {
        let pts = scene(0.05, 3000, 0.06);
        let n = pts.len();
        let (got, want, c) = patch_and_full_model(&pts);
        assert!(c.held() <= 32 * c.slots.cells.len(), "{} of {n}", c.held());
        assert!(c.slots.cells.iter().any(|cell| cell.thin >= 2));
        let worst = worst_difference(&got, &want);
        let rms = (got
            .z_m
            .iter()
            .zip(&want.z_m)
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>()
            / got.z_m.len() as f64)
            .sqrt();
        assert!(worst < 0.008 && rms < 0.0015, "{worst} {rms}");
        assert_plane(&got, 0.03);
    }

    /// A cell whose box of kept points may reach the axis is never passed over: every
    /// point within the distance of a tilted axis lies in a cell `may_reach` keeps, and
    /// most cells of a patch are passed over (the bound is not trivially true).
    #[test]
    fn cells_passed_over_hold_no_point_near_the_axis() {
        let axis = Line3 {
            point_m: Vec3::new(1.3, -0.7, 0.0),
            direction: Vec3::new(0.3, -0.2, 1.0).normalize(),
        };
        let near = NearAxis {
            axis,
            within_m: 0.25,
        };
        let (cell, keep) = (0.5, 0.8);
        let mut rng = crate::test_rng::Lcg(5);
        let mut next = || rng.unit();
        let (mut held, mut passed, mut cells) = (0, 0, 0);
        for iy in -8..8 {
            for ix in -8..8 {
                let lowest = -0.5 + next();
                let reach = near.may_reach(ix, iy, cell, lowest, lowest + keep);
                cells += 1;
                passed += usize::from(!reach);
                // Random points and the box's corners, where the bound is tightest.
                for k in 0..208 {
                    let t = if k < 8 {
                        [(k & 1) as f64, ((k >> 1) & 1) as f64, (k >> 2) as f64]
                    } else {
                        [next(), next(), next()]
                    };
                    let q = [
                        (ix as f64 + t[0]) * cell,
                        (iy as f64 + t[1]) * cell,
                        lowest + t[2] * keep,
                    ];
                    if near.holds(&q) {
                        held += 1;
                        assert!(reach, "cell ({ix}, {iy}) holds {q:?}");
                    }
                }
            }
        }
        assert!(
            held > 100 && passed > cells / 2,
            "{held} {passed} of {cells}"
        );
    }

    /// Quantised coordinates put many returns at the same lowest height: a cell keeps
    /// one of them as its lowest and thins the rest like any other.
    #[test]
    fn returns_at_one_height_fill_a_cell_without_overflowing_it() {
        let p = StemParams::default();
        let mut c = GroundCollector::new(&p);
        for k in 0..1000 {
            c.push(0.1 + 0.0003 * k as f32, 0.2, 1.25);
        }
        assert!((16..=32).contains(&c.held()), "{}", c.held());
        let dtm = c
            .dtm_near(&Vec3::new(0.2, 0.2, 0.0), 1.0, &p, None)
            .unwrap();
        assert!((dtm.height_at(0.2, 0.2) - 1.25).abs() < 1e-6);
    }
}
