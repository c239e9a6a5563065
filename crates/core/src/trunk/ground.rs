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
//! the model's grid (cells counted from the scan origin), so a patch's model is the one
//! [`crate::stems::build_dtm_from`] gives with every point of the scan in the patch.
//! Per point the work is one cell look-up (the last cell is remembered: consecutive
//! returns of a row mostly share a cell) and a comparison.

use crate::geometry::Vec3;
use crate::scan::Row;
use crate::stems::band::CellSlots;
use crate::stems::ground::PLANE_BAND_M;
use crate::stems::{build_dtm_from, Dtm, StemParams};

/// Allowance for the rounding of f32 coordinates on top of the bound of the module notes,
/// metres.
const ROUNDING_M: f32 = 0.01;

/// The kept points of one ground cell.
#[derive(Debug, Clone)]
struct GroundCell {
    /// Lowest z so far, metres.
    lowest_m: f32,
    /// Length at which the list is filtered next.
    next_filter: usize,
    points: Vec<[f32; 3]>,
}

impl GroundCell {
    fn filter(&mut self, keep_m: f32) {
        let top = self.lowest_m + keep_m;
        self.points.retain(|q| q[2] < top);
        self.next_filter = (2 * self.points.len()).max(16);
    }
}

/// Ground candidates of a scan (see the module notes).
#[derive(Debug, Clone)]
pub struct GroundCollector {
    cell_m: f64,
    inv_cell: f32,
    keep_m: f32,
    slots: CellSlots<GroundCell>,
}

impl GroundCollector {
    /// A collector for the ground model of `p` (`ground_cell_m`, `ground_max_slope_rad`;
    /// `p` is assumed valid).
    pub fn new(p: &StemParams) -> Self {
        let keep = PLANE_BAND_M + 2.0 * p.ground_max_slope_rad.tan() * p.ground_cell_m;
        GroundCollector {
            cell_m: p.ground_cell_m,
            inv_cell: (1.0 / p.ground_cell_m) as f32,
            keep_m: keep as f32 + ROUNDING_M,
            slots: CellSlots::default(),
        }
    }

    /// Cell key of (x, y); cells beyond ±2³¹ share the edge cells.
    #[inline]
    fn key(&self, x: f32, y: f32) -> (i32, i32) {
        let f = |v: f32| (v * self.inv_cell).floor().clamp(-2e9, 2e9) as i32;
        (f(x), f(y))
    }

    /// Takes one point (metres, finite).
    #[inline]
    pub fn push(&mut self, x: f32, y: f32, z: f32) {
        let key = self.key(x, y);
        let keep_m = self.keep_m;
        let cell = self.slots.get_or_insert(key, || GroundCell {
            lowest_m: f32::INFINITY,
            next_filter: 16,
            points: Vec::new(),
        });
        if z < cell.lowest_m + keep_m {
            cell.lowest_m = cell.lowest_m.min(z);
            cell.points.push([x, y, z]);
            if cell.points.len() >= cell.next_filter {
                cell.filter(keep_m);
            }
        }
    }

    /// Takes the points of a row (finite, as [`super::Extractor::push_row`] passes them).
    pub fn push_row(&mut self, row: &Row) {
        for p in &row.points {
            self.push(p.x, p.y, p.z);
        }
    }

    /// Points held (some may go at the next filtering).
    pub fn held(&self) -> usize {
        self.slots.cells.iter().map(|c| c.points.len()).sum()
    }

    /// The ground model of the square of half-side `half_m` around `centre_m` (x, y), on
    /// the cells that square touches, without the points `exclude` names (a trunk's own
    /// returns); `None` without a point there, or when the model fails (see
    /// [`build_dtm_from`]).
    pub fn dtm_near(
        &self,
        centre_m: &Vec3,
        half_m: f64,
        p: &StemParams,
        exclude: impl Fn(&[f64; 3]) -> bool,
    ) -> Option<Dtm> {
        let (x0, y0) = self.key((centre_m.x - half_m) as f32, (centre_m.y - half_m) as f32);
        let (x1, y1) = self.key((centre_m.x + half_m) as f32, (centre_m.y + half_m) as f32);
        let mut points: Vec<[f64; 3]> = Vec::new();
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                if let Some(c) = self.slots.get((ix, iy)) {
                    let top = c.lowest_m + self.keep_m;
                    points.extend(
                        c.points
                            .iter()
                            .filter(|q| q[2] < top)
                            .map(|q| [q[0] as f64, q[1] as f64, q[2] as f64])
                            .filter(|q| !exclude(q)),
                    );
                }
            }
        }
        if points.is_empty() {
            return None;
        }
        let c = self.cell_m;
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

    /// A sloped plane of ground points with a trunk and a low box on it, in shuffled
    /// order, pushed one by one: the patch model equals the one built from every point
    /// in the patch.
    #[test]
    fn patch_model_equals_the_model_of_every_point() {
        let p = StemParams::default();
        let (gx, gy) = (0.35, -0.2);
        let mut pts: Vec<[f32; 3]> = Vec::new();
        for i in 0..200 {
            for j in 0..200 {
                let (x, y) = (-5.0 + i as f64 * 0.05, -5.0 + j as f64 * 0.05);
                let e = 0.01 * (((i * 31 + j * 17) % 7) as f64 - 3.0) / 3.0;
                pts.push([x as f32, y as f32, (gx * x + gy * y + e) as f32]);
            }
        }
        for k in 0..3000 {
            let (a, z) = (k as f64 * 0.37, (k % 100) as f64 * 0.05);
            let (x, y) = (1.0 + 0.2 * a.cos(), 0.5 + 0.2 * a.sin());
            pts.push([x as f32, y as f32, (gx + gy * 0.5 + z) as f32]);
        }
        for i in 0..10 {
            for j in 0..10 {
                let (x, y) = (-2.0 + i as f64 * 0.06, 2.0 + j as f64 * 0.06);
                pts.push([x as f32, y as f32, (gx * x + gy * y + 0.5) as f32]);
            }
        }
        // A deterministic shuffle: lower points arriving late exercise the filtering.
        let n = pts.len();
        let order: Vec<usize> = (0..n).map(|i| (i * 7919) % n).collect();
        let mut c = GroundCollector::new(&p);
        for &i in &order {
            let q = pts[i];
            c.push(q[0], q[1], q[2]);
        }
        // The trunk's points more than 0.8 m above its cell's ground go.
        assert!(c.held() <= n - 2400, "{} of {n}", c.held());
        let centre = Vec3::new(0.9, 0.4, 0.0);
        let half = 3.0;
        let got = c.dtm_near(&centre, half, &p, |_| false).unwrap();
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
        // The same cells and heights, up to the order of the points in the sums.
        assert_eq!(
            (got.x0_m, got.y0_m, &got.measured),
            (want.x0_m, want.y0_m, &want.measured)
        );
        let worst = got
            .z_m
            .iter()
            .zip(&want.z_m)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "{worst}");
        // And it is the plane (the trunk and the box are not ground).
        for (x, y) in [(1.0, 0.5), (-1.8, 2.2), (0.0, 0.0), (2.5, -1.5)] {
            let z = got.height_at(x, y);
            assert!((z - (gx * x + gy * y)).abs() < 0.03, "({x}, {y}): {z}");
        }
        assert!(c
            .dtm_near(&Vec3::new(50.0, 50.0, 0.0), 1.0, &p, |_| false)
            .is_none());
    }
}
