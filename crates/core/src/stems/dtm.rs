//! The ground model as the later stages read it: a grid of ground heights, their
//! bilinear interpolation, bounds of it over a rectangle, and whether the ground was
//! measured round a stem. [`super::ground`] builds it.

use crate::geometry::round_i64;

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

    /// Bounds `[lo, hi]` of [`Self::height_at`] over the rectangle `[x_min, y_min, x_max,
    /// y_max]`, metres: every height it gives there lies within them, rounding included
    /// (infinite for a rectangle or heights that are not finite). Inside the grid of
    /// cell centres the interpolation is a weighted mean of four heights, hence within
    /// their range R; over the outer half cells it extrapolates, weights summing to at
    /// most 4 in absolute value, which widens the bounds by 1.5·R.
    pub fn height_bounds(&self, rect_m: [f64; 4]) -> [f64; 2] {
        const UNBOUNDED: [f64; 2] = [f64::NEG_INFINITY, f64::INFINITY];
        /// Allowance for the rounding of the interpolation, metres.
        const ROUNDING_M: f64 = 1e-6;
        if !rect_m.iter().all(|v| v.is_finite()) || self.z_m.is_empty() {
            return UNBOUNDED;
        }
        // The nodes the interpolation reads for positions from `a` to `b`, and whether
        // it extrapolates there.
        let span = |a: f64, b: f64, origin: f64, n: usize| -> (usize, usize, bool) {
            if n < 2 {
                return (0, 0, false);
            }
            let top = n as f64 - 0.5;
            let fa = ((a - origin) / self.cell_m).clamp(-0.5, top);
            let fb = ((b - origin) / self.cell_m).clamp(-0.5, top);
            let first = (fa.max(0.0) as usize).min(n - 2);
            let last = (fb.max(0.0) as usize).min(n - 2) + 1;
            (first, last, fa < 0.0 || fb > (n - 1) as f64)
        };
        let (x0, x1, ex) = span(rect_m[0], rect_m[2], self.x0_m, self.nx);
        let (y0, y1, ey) = span(rect_m[1], rect_m[3], self.y0_m, self.ny);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for iy in y0..=y1 {
            for &z in &self.z_m[self.index(x0, iy)..=self.index(x1, iy)] {
                if !z.is_finite() {
                    return UNBOUNDED;
                }
                lo = lo.min(z);
                hi = hi.max(z);
            }
        }
        let widen = if ex || ey { 1.5 * (hi - lo) } else { 0.0 };
        [lo - widen - ROUNDING_M, hi + widen + ROUNDING_M]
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
    use rand::{Rng, SeedableRng};

    /// The bounds hold every interpolated height in the rectangle, inside the grid and
    /// over its outer half cells; a cell inside gets its four nodes' range.
    #[test]
    fn height_bounds_hold_every_height_in_the_rectangle() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let (nx, ny) = (7, 5);
        let dtm = Dtm {
            x0_m: -1.25,
            y0_m: 3.25,
            cell_m: 0.5,
            nx,
            ny,
            z_m: (0..nx * ny).map(|_| rng.random_range(-2.0..2.0)).collect(),
            ground_points: vec![1; nx * ny],
        };
        let mut widened = 0;
        for _ in 0..2000 {
            let x = rng.random_range(-2.5..3.0);
            let y = rng.random_range(2.0..6.5);
            let (w, h) = (rng.random_range(0.0..1.5), rng.random_range(0.0..1.5));
            let [lo, hi] = dtm.height_bounds([x, y, x + w, y + h]);
            for i in 0..=20 {
                for j in 0..=20 {
                    let z = dtm.height_at(x + w * i as f64 / 20.0, y + h * j as f64 / 20.0);
                    assert!(z >= lo && z <= hi, "{z} outside [{lo}, {hi}]");
                }
            }
            let inside = x >= -1.25 && x + w <= 1.75 && y >= 3.25 && y + h <= 5.25;
            widened += usize::from(!inside);
        }
        assert!(widened > 100 && widened < 1900, "{widened}");
        // One cell's rectangle inside the grid: the range of its four nodes.
        let [lo, hi] = dtm.height_bounds([-1.0, 3.5, -0.9, 3.6]);
        let nodes = [dtm.z_m[0], dtm.z_m[1], dtm.z_m[nx], dtm.z_m[nx + 1]];
        let want = nodes
            .iter()
            .fold([f64::INFINITY, f64::NEG_INFINITY], |b, &z| {
                [b[0].min(z), b[1].max(z)]
            });
        assert!((lo - want[0]).abs() < 1e-5 && (hi - want[1]).abs() < 1e-5);
        assert_eq!(
            dtm.height_bounds([f64::NAN, 0.0, 1.0, 1.0]),
            [f64::NEG_INFINITY, f64::INFINITY]
        );
    }
}
