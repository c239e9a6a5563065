//! Large clouds in bounded memory: of the points read once, in any order, only those the
//! stem pipeline can use are kept, compactly.
//!
//! The pipeline uses the points within `max_height_m` of the ground (slices, the
//! occlusion test) and each ground cell's lowest points (the ground model). Per ground
//! cell of `ground_cell_m` the collector keeps the running lowest point and the points
//! less than [`keep_above_lowest_m`] above it; a cell's list is filtered again each time
//! it doubles, so points left out of the band by a lower point arriving later go then.
//! A point is stored as 16 bytes (three i32 coordinates in steps of a [`Quantum`] and
//! its place in the input), against 24 for `[f64; 3]`; with the quantum of a LAS file
//! (its scale and offset) the points come back bit for bit, and a tile's points come
//! back in input order, so the stages after it compute what the untiled pipeline does. The kept cloud gives the same ground model as the whole cloud
//! ([`BandCloud::dtm`]: each cell's lowest points are kept, and the grid is that of the
//! whole cloud's extent) and the same points in the height band, so the stages after it
//! see what they would see on the whole cloud.

pub(crate) use super::cells::{CellSlots, IntMap};
use super::detect::{detect_multiview_from, ViewEvidence};
use super::dtm::Dtm;
use super::ground::build_dtm_from;
use super::params::StemParams;
pub use super::quantum::Quantum;
use crate::geometry::floor_i64;
use crate::Result;

/// Half-height of the band of ground points a DTM cell's plane is fitted to, metres (the
/// ground model's).
const PLANE_BAND_M: f64 = 0.1;

/// Rounding allowance on top of the bound of [`keep_above_lowest_m`], metres.
const KEEP_ALLOWANCE_M: f64 = 0.25;

/// Height above the lowest point of its ground cell below which a point is kept, metres.
///
/// A point is used when it lies less than `max_height_m` above the ground model, or is
/// one of its cell's ground points. A cell's model height lies at most `PLANE_BAND_M +
/// 2·s·c` above its lowest point (the plane's clamp; s = tan of `ground_max_slope_rad`,
/// c = `ground_cell_m`), and the bilinear interpolation reaches the neighbouring cells,
/// whose lowest points lie at most about `1.5·s·c` higher on ground within the slope
/// limit; a cell grid shifted against the model's (a header whose bounds are not the
/// points') adds up to `1.5·s·c` more. Hence `max_height_m + PLANE_BAND_M + 5·s·c` plus a
/// rounding allowance: 6.1 m at the defaults (4 m band, 0.5 m cells, 35°). Points are
/// lost only beside a drop steeper than the slope limit, or where a point lies more than
/// this below the ground (a multipath return): there the ground model, which takes the
/// cell's lowest point, sits low too.
pub fn keep_above_lowest_m(p: &StemParams) -> f64 {
    p.max_height_m
        + PLANE_BAND_M
        + 5.0 * p.ground_max_slope_rad.tan() * p.ground_cell_m
        + KEEP_ALLOWANCE_M
}

/// Height above its cell's lowest point above which a point takes no part in the cell's
/// ground model, metres: its plane is fitted to the points within `PLANE_BAND_M` of the
/// lowest after levelling by a gradient of at most s = tan `ground_max_slope_rad`, which
/// moves a point of the cell by at most `s·c/2` along each axis (c = `ground_cell_m`);
/// so `2·s·c + PLANE_BAND_M`, and a centimetre for rounding.
pub fn ground_candidates_m(p: &StemParams) -> f64 {
    2.0 * p.ground_max_slope_rad.tan() * p.ground_cell_m + PLANE_BAND_M + 0.01
}

/// Cells farthest from the anchor, either way ([`cell_key`]).
const CELL_EDGE: i64 = 2_000_000_000;

/// The cell column (or row) of coordinate `v` on a grid of `cell_m` from `anchor_m`:
/// ⌊(v − anchor) / cell⌋. Cells beyond ±2·10⁹ (clouds over 10⁹ cells across) share the
/// edge cells.
#[inline]
fn cell_key(v: f64, anchor_m: f64, cell_m: f64) -> i32 {
    floor_i64((v - anchor_m) / cell_m).clamp(-CELL_EDGE, CELL_EDGE) as i32
}

/// The kept points of one ground cell.
#[derive(Debug, Clone)]
struct Cell {
    ix: i32,
    iy: i32,
    /// Lowest z so far, in steps of the quantum.
    lowest: i64,
    /// Length at which the list is filtered next.
    next_filter: usize,
    points: Vec<Kept>,
}

/// A kept point: its coordinates in steps of the quantum and its index in the input
/// (saturating at 2³² − 1).
#[derive(Debug, Clone, Copy)]
struct Kept {
    q: [i32; 3],
    seq: u32,
}

impl Cell {
    fn filter(&mut self, keep: i64) {
        let top = self.lowest + keep;
        self.points.retain(|k| i64::from(k.q[2]) < top);
        self.next_filter = (2 * self.points.len()).max(16);
    }
}

/// Keeps, of points pushed in any order, those the stem pipeline can use (see the
/// module notes).
#[derive(Debug, Clone)]
pub struct BandCollector {
    cell_m: f64,
    /// [`keep_above_lowest_m`] in steps of the quantum.
    keep: i64,
    anchor_m: [f64; 3],
    quantum: Quantum,
    /// 1 / the quantum's scales.
    inv_scale: [f64; 3],
    slots: CellSlots<Cell>,
    lo: [f64; 2],
    hi: [f64; 2],
    seen: u64,
    /// Every point came in steps of the quantum ([`Self::push_quantized`]): its cell is
    /// that of its stored coordinates.
    keys_exact: bool,
}

impl BandCollector {
    /// A collector for the pipeline of `p`, its ground cells counted from `anchor_m` (the
    /// cloud's lowest x, y and z when known, e.g. a LAS header's bounds: then its cells
    /// are the ground model's; any point near the cloud otherwise), its points stored in
    /// steps of `quantum` ([`Quantum::around`] the anchor when `None` or unusable: a
    /// step not positive and finite).
    ///
    /// Errors: invalid parameters.
    pub fn new(
        p: &StemParams,
        anchor_m: [f64; 3],
        quantum: Option<Quantum>,
    ) -> Result<BandCollector> {
        p.validate()?;
        let anchor_m = anchor_m.map(|v| if v.is_finite() { v } else { 0.0 });
        let quantum = quantum
            .filter(Quantum::usable)
            .unwrap_or_else(|| Quantum::around(anchor_m));
        Ok(BandCollector {
            cell_m: p.ground_cell_m,
            keep: (keep_above_lowest_m(p) / quantum.scale_m[2])
                .ceil()
                .min(1e15) as i64,
            anchor_m,
            inv_scale: quantum.scale_m.map(|s| 1.0 / s),
            quantum,
            slots: CellSlots::default(),
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
            seen: 0,
            keys_exact: true,
        })
    }

    /// Takes one point (metres, the frame of the pipeline); non-finite points are counted
    /// and dropped, as the pipeline drops them.
    pub fn push(&mut self, q: [f64; 3]) {
        let seq = self.next_seq();
        self.keys_exact = false;
        if !q.iter().all(|v| v.is_finite()) {
            return;
        }
        let (u, inv) = (self.quantum, self.inv_scale);
        let z = u.encode_by(2, q[2], inv[2]);
        self.place([q[0], q[1]], z, seq, || {
            [u.encode_by(0, q[0], inv[0]), u.encode_by(1, q[1], inv[1])]
        });
    }

    /// Takes one point given in steps of the collector's quantum (a LAS file's integers
    /// when the quantum is the file's): the point [`Self::push`] takes as metres, stored
    /// without rounding. The caller has checked that its coordinates are finite.
    #[inline]
    pub fn push_quantized(&mut self, n: [i32; 3]) {
        let seq = self.next_seq();
        let u = &self.quantum;
        let xy = [u.decode(0, n[0]), u.decode(1, n[1])];
        self.place(xy, n[2], seq, || [n[0], n[1]]);
    }

    /// Takes a batch of points in steps of the quantum ([`Self::push_quantized`] each).
    pub fn extend_quantized(&mut self, points: &[[i32; 3]]) {
        for &n in points {
            self.push_quantized(n);
        }
    }

    /// The input index of the next point (saturating at 2³² − 1).
    #[inline]
    fn next_seq(&mut self) -> u32 {
        let seq = self.seen.min(u64::from(u32::MAX)) as u32;
        self.seen += 1;
        seq
    }

    /// Files a finite point (x, y in metres, z in steps of the quantum) in its ground
    /// cell, and keeps it (its x, y in steps made by `xy`) when it lies within the band
    /// above the cell's lowest point.
    #[inline]
    fn place(&mut self, [x, y]: [f64; 2], z: i32, seq: u32, xy: impl FnOnce() -> [i32; 2]) {
        self.lo = [self.lo[0].min(x), self.lo[1].min(y)];
        self.hi = [self.hi[0].max(x), self.hi[1].max(y)];
        let key = (
            cell_key(x, self.anchor_m[0], self.cell_m),
            cell_key(y, self.anchor_m[1], self.cell_m),
        );
        let keep = self.keep;
        let cell = self.slots.get_or_insert(key, || Cell {
            ix: key.0,
            iy: key.1,
            lowest: i64::MAX,
            next_filter: 16,
            points: Vec::new(),
        });
        cell.lowest = cell.lowest.min(i64::from(z));
        if i64::from(z) < cell.lowest + keep {
            let [nx, ny] = xy();
            cell.points.push(Kept {
                q: [nx, ny, z],
                seq,
            });
            if cell.points.len() >= cell.next_filter {
                cell.filter(keep);
            }
        }
    }

    /// Takes a batch of points ([`Self::push`] each).
    pub fn extend(&mut self, points: &[[f64; 3]]) {
        for &q in points {
            self.push(q);
        }
    }

    /// Points pushed so far.
    pub fn seen(&self) -> u64 {
        self.seen
    }

    /// Points held now (some may go at the next filtering).
    pub fn held(&self) -> u64 {
        self.slots.cells.iter().map(|c| c.points.len() as u64).sum()
    }

    /// The kept cloud: every cell filtered by its lowest point, in row order.
    pub fn finish(self) -> BandCloud {
        let keep = self.keep;
        let mut cells = self.slots.cells;
        for c in &mut cells {
            c.filter(keep);
            c.points.shrink_to_fit();
        }
        cells.sort_by_key(|c| (c.iy, c.ix));
        let kept = cells.iter().map(|c| c.points.len() as u64).sum();
        BandCloud {
            cell_m: self.cell_m,
            anchor_m: self.anchor_m,
            quantum: self.quantum,
            cells,
            extent_m: [self.lo[0], self.lo[1], self.hi[0], self.hi[1]],
            seen: self.seen,
            kept,
            keys_exact: self.keys_exact,
        }
    }
}

/// The points of a cloud the stem pipeline can use ([`BandCollector::finish`]), by
/// ground cell.
#[derive(Debug, Clone)]
pub struct BandCloud {
    cell_m: f64,
    anchor_m: [f64; 3],
    quantum: Quantum,
    /// Sorted by (iy, ix).
    cells: Vec<Cell>,
    extent_m: [f64; 4],
    seen: u64,
    kept: u64,
    /// The collector's [`BandCollector::keys_exact`].
    keys_exact: bool,
}

impl BandCloud {
    /// The kept points of `points` ([`BandCollector`] anchored at their lowest corner).
    ///
    /// Errors: invalid parameters.
    pub fn from_points(points: &[[f64; 3]], p: &StemParams) -> Result<BandCloud> {
        let mut anchor = [f64::INFINITY; 3];
        for q in points.iter().filter(|q| q.iter().all(|v| v.is_finite())) {
            for a in 0..3 {
                anchor[a] = anchor[a].min(q[a]);
            }
        }
        let mut c = BandCollector::new(p, anchor, None)?;
        c.extend(points);
        Ok(c.finish())
    }

    /// Points pushed into the collector.
    pub fn seen(&self) -> u64 {
        self.seen
    }

    /// Points kept.
    pub fn kept(&self) -> u64 {
        self.kept
    }

    /// Bytes the kept points take (16 a point, plus the cells).
    pub fn bytes(&self) -> u64 {
        self.kept * std::mem::size_of::<Kept>() as u64
            + self.cells.len() as u64 * std::mem::size_of::<Cell>() as u64
    }

    /// Horizontal extent of every finite point pushed, `[x_min, y_min, x_max, y_max]`,
    /// metres (infinite when there was none).
    pub fn extent_m(&self) -> [f64; 4] {
        self.extent_m
    }

    fn cell_points<'a>(&'a self, c: &'a Cell) -> impl Iterator<Item = ([f64; 3], u32)> + 'a {
        let u = &self.quantum;
        c.points
            .iter()
            .map(move |k| ([0, 1, 2].map(|a| u.decode(a, k.q[a])), k.seq))
    }

    /// Every kept point, metres, cell by cell.
    pub fn points(&self) -> impl Iterator<Item = [f64; 3]> + '_ {
        self.cells
            .iter()
            .flat_map(|c| self.cell_points(c).map(|(q, _)| q))
    }

    /// Calls `visit` with the index of every cell that meets `[x_min, y_min, x_max,
    /// y_max]`, in cell order.
    pub(super) fn visit_cells(&self, rect_m: [f64; 4], mut visit: impl FnMut(usize)) {
        let [x0, y0, x1, y1] = rect_m;
        let cell_of = |v: f64, a: usize| cell_key(v, self.anchor_m[a], self.cell_m);
        let (ix0, ix1) = (cell_of(x0, 0), cell_of(x1, 0));
        let (iy0, iy1) = (cell_of(y0, 1), cell_of(y1, 1));
        let mut k = self.cells.partition_point(|c| (c.iy, c.ix) < (iy0, ix0));
        while k < self.cells.len() && self.cells[k].iy <= iy1 {
            let c = &self.cells[k];
            if c.ix < ix0 {
                k += self.cells[k..].partition_point(|d| d.iy == c.iy && d.ix < ix0);
                continue;
            }
            if c.ix > ix1 {
                // Skip to the next row's first column of interest.
                let row = c.iy;
                k += self.cells[k..].partition_point(|d| d.iy == row);
                k += self.cells[k..].partition_point(|d| d.iy == row + 1 && d.ix < ix0);
                continue;
            }
            visit(k);
            k += 1;
        }
    }

    /// The kept points of cell `k` (an index of [`Self::visit_cells`]) with their
    /// places in the input.
    pub(super) fn points_of_cell(&self, k: usize) -> impl Iterator<Item = ([f64; 3], u32)> + '_ {
        self.cell_points(&self.cells[k])
    }

    /// Points held in each cell, in cell order.
    pub(super) fn cell_lengths(&self) -> impl Iterator<Item = usize> + '_ {
        self.cells.iter().map(|c| c.points.len())
    }

    /// The kept points within `[x_min, y_min, x_max, y_max]` (closed), in input order.
    pub fn points_in(&self, rect_m: [f64; 4]) -> Vec<[f64; 3]> {
        let [x0, y0, x1, y1] = rect_m;
        let mut out = Vec::new();
        self.visit_cells(rect_m, |k| {
            out.extend(
                self.points_of_cell(k)
                    .filter(|(q, _)| q[0] >= x0 && q[0] <= x1 && q[1] >= y0 && q[1] <= y1),
            );
        });
        // Stable radix sort by the input index (unique below 2³² points).
        radsort::sort_by_key(&mut out, |&(_, seq)| seq);
        out.into_iter().map(|(q, _)| q).collect()
    }

    /// A copy holding, of each cell, only the points `keep` accepts (cells left empty
    /// go); the extent and the count of points pushed stay those of this cloud.
    /// `z_window` gives, for a cell's rectangle (`[x_min, y_min, x_max, y_max]`,
    /// metres, the cell's points all inside), the heights `[lo, hi]` (z, metres) outside
    /// which `keep` refuses every point of it: those are refused without a call.
    pub(super) fn retain(
        &self,
        mut z_window: impl FnMut([f64; 4]) -> [f64; 2],
        mut keep: impl FnMut(&[f64; 3]) -> bool,
    ) -> BandCloud {
        let u = &self.quantum;
        // The cell's rectangle, widened for the rounding of its points' keys.
        let slack = 0.01 * self.cell_m;
        let mut kept = 0u64;
        let cells = self
            .cells
            .iter()
            .filter_map(|c| {
                let x = self.anchor_m[0] + f64::from(c.ix) * self.cell_m;
                let y = self.anchor_m[1] + f64::from(c.iy) * self.cell_m;
                // (An edge cell also holds the points beyond it.)
                let edge = [c.ix, c.iy]
                    .iter()
                    .any(|&k| i64::from(k).abs() == CELL_EDGE);
                let [lo, hi] = if edge {
                    [f64::NEG_INFINITY, f64::INFINITY]
                } else {
                    z_window([
                        x - slack,
                        y - slack,
                        x + self.cell_m + slack,
                        y + self.cell_m + slack,
                    ])
                };
                let points: Vec<Kept> = c
                    .points
                    .iter()
                    .filter(|k| {
                        let z = u.decode(2, k.q[2]);
                        z >= lo && z <= hi && keep(&[u.decode(0, k.q[0]), u.decode(1, k.q[1]), z])
                    })
                    .copied()
                    .collect();
                kept += points.len() as u64;
                (!points.is_empty()).then_some(Cell {
                    points,
                    next_filter: 0,
                    ..*c
                })
            })
            .collect();
        BandCloud {
            cells,
            kept,
            ..*self
        }
    }

    /// The ground model of the whole cloud, from the kept points on the grid of the
    /// whole cloud's extent.
    ///
    /// When the cells are the model's (the collector anchored at the cloud's lowest
    /// corner, points given in steps of the quantum), only each cell's points within
    /// [`ground_candidates_m`] of its lowest are read: the others can neither be its
    /// lowest levelled point nor within the plane's band of it, so the model is the same.
    ///
    /// Errors: as [`super::build_dtm`].
    pub fn dtm(&self, p: &StemParams) -> Result<Dtm> {
        let e = self.extent_m;
        let extent = e.iter().all(|v| v.is_finite()).then_some(e);
        let model_cells = self.keys_exact
            && extent.is_some()
            && self.anchor_m[0] == e[0]
            && self.anchor_m[1] == e[1]
            && self.cell_m == p.ground_cell_m;
        if !model_cells {
            return build_dtm_from(|| self.points(), extent, p);
        }
        let above = (ground_candidates_m(p) / self.quantum.scale_m[2])
            .ceil()
            .min(1e15) as i64;
        let u = self.quantum;
        build_dtm_from(
            || {
                self.cells.iter().flat_map(move |c| {
                    let top = c.lowest.saturating_add(above);
                    c.points
                        .iter()
                        .filter(move |k| i64::from(k.q[2]) <= top)
                        .map(move |k| [0, 1, 2].map(|a| u.decode(a, k.q[a])))
                })
            },
            extent,
            p,
        )
    }

    /// The occlusion test ([`super::detect_multiview`]) on the kept points, whose
    /// heights are taken above `dtm`.
    pub fn detect_multiview(&self, dtm: &Dtm, p: &StemParams) -> ViewEvidence {
        detect_multiview_from(
            self.points().map(|q| (q, q[2] - dtm.height_at(q[0], q[1]))),
            p,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::collections::HashMap;

    /// A sloped floor, low points and a canopy, in random order; with `multipath`, a
    /// point far below the ground.
    fn cloud(seed: u64, multipath: bool) -> Vec<[f64; 3]> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut pts: Vec<[f64; 3]> = (0..60_000)
            .map(|_| {
                let (x, y) = (rng.random_range(0.0..20.0), rng.random_range(0.0..20.0));
                let ground = 0.3 * x;
                let z = match rng.random_range(0..4) {
                    0 => ground + rng.random_range(-0.02..0.02),
                    1 => ground + rng.random_range(0.0..3.0),
                    _ => ground + rng.random_range(6.0..20.0),
                };
                [x - 3.0, y + 7.0, z - 1.0]
            })
            .collect();
        if multipath {
            pts.push([4.1, 12.3, -9.0]);
        }
        pts
    }

    /// Brute force: per ground cell of the model's grid, the points below its lowest +
    /// the keep height.
    fn brute_kept(pts: &[[f64; 3]], p: &StemParams) -> Vec<[f64; 3]> {
        let (x0, y0) = pts
            .iter()
            .fold((f64::INFINITY, f64::INFINITY), |(a, b), q| {
                (a.min(q[0]), b.min(q[1]))
            });
        let key = |q: &[f64; 3]| {
            (
                ((q[0] - x0) / p.ground_cell_m).floor() as i64,
                ((q[1] - y0) / p.ground_cell_m).floor() as i64,
            )
        };
        let mut lowest: HashMap<(i64, i64), f64> = HashMap::new();
        for q in pts {
            let e = lowest.entry(key(q)).or_insert(f64::INFINITY);
            *e = e.min(q[2]);
        }
        let keep = keep_above_lowest_m(p);
        pts.iter()
            .copied()
            .filter(|q| q[2] < lowest[&key(q)] + keep)
            .collect()
    }

    #[test]
    fn keeps_exactly_the_points_below_their_cells_lowest_plus_the_keep_height() {
        let p = StemParams::default();
        assert!((keep_above_lowest_m(&p) - 6.10).abs() < 0.01);
        let pts = cloud(1, true);
        let band = BandCloud::from_points(&pts, &p).unwrap();
        let mut want = brute_kept(&pts, &p);
        let mut got: Vec<[f64; 3]> = band.points().collect();
        assert_eq!(band.seen(), pts.len() as u64);
        assert_eq!(got.len(), want.len());
        assert_eq!(band.kept(), want.len() as u64);
        // By x alone: the stored points differ from the originals by rounding (µm).
        let order = |a: &[f64; 3], b: &[f64; 3]| a[0].total_cmp(&b[0]);
        want.sort_by(order);
        got.sort_by(order);
        let same = |a: &[f64; 3], b: &[f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() < 1e-5);
        for (i, a) in got.iter().enumerate() {
            let near = &want[i.saturating_sub(3)..(i + 4).min(want.len())];
            assert!(near.iter().any(|b| same(a, b)), "{a:?}");
        }
        // The canopy (half the points, 6–20 m above the ground) goes; the ground and the
        // low points (3 m and under) stay.
        let share = band.kept() as f64 / pts.len() as f64;
        assert!((0.49..0.51).contains(&share), "{share}");
    }

    #[test]
    fn gives_the_ground_model_and_the_points_of_the_whole_cloud() {
        let p = StemParams::default();
        let pts = cloud(2, false);
        let band = BandCloud::from_points(&pts, &p).unwrap();
        let whole = super::super::build_dtm(&pts, &p).unwrap();
        let kept = band.dtm(&p).unwrap();
        assert_eq!((kept.nx, kept.ny), (whole.nx, whole.ny));
        assert_eq!(kept.measured_cells(), whole.measured_cells());
        let worst = kept
            .z_m
            .iter()
            .zip(&whole.z_m)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-4, "{worst}");
        // Every point of the height band is kept.
        let band_pts = pts
            .iter()
            .filter(|q| {
                let h = q[2] - whole.height_at(q[0], q[1]);
                h >= p.min_height_m && h < p.max_height_m
            })
            .count();
        let kept_band = band
            .points()
            .filter(|q| {
                let h = q[2] - whole.height_at(q[0], q[1]);
                h >= p.min_height_m && h < p.max_height_m
            })
            .count();
        assert_eq!(kept_band, band_pts);
        // A rectangle query is the brute-force filter.
        let rect = [1.3, 9.2, 8.7, 15.05];
        let inside = band
            .points()
            .filter(|q| q[0] >= rect[0] && q[0] <= rect[2] && q[1] >= rect[1] && q[1] <= rect[3])
            .count();
        let got = band.points_in(rect);
        assert_eq!(got.len(), inside);
        assert!(inside > 1000);
        // In input order: the points of the whole cloud in the rectangle (all in the
        // band or below it here), as they came.
        let keep = keep_above_lowest_m(&p);
        let want: Vec<&[f64; 3]> = pts
            .iter()
            .filter(|q| q[0] >= rect[0] && q[0] <= rect[2] && q[1] >= rect[1] && q[1] <= rect[3])
            .filter(|q| q[2] - whole.height_at(q[0], q[1]) < keep - 1.5)
            .collect();
        let mut w = want.iter().peekable();
        for q in &got {
            if let Some(b) = w.peek() {
                if (0..3).all(|k| (q[k] - b[k]).abs() < 1e-5) {
                    w.next();
                }
            }
        }
        assert!(w.next().is_none(), "input order");
    }

    /// A cloud given in steps of the quantum, anchored at its lowest corner, builds its
    /// ground model from each cell's candidates only: the model of every kept point, to
    /// the bit, on a slope steep enough that a cell's ground spans more than the plane's
    /// band.
    #[test]
    fn ground_candidates_give_the_model_of_every_kept_point() {
        let p = StemParams::default();
        assert!((ground_candidates_m(&p) - 0.81).abs() < 0.01);
        let u = Quantum {
            scale_m: [0.001; 3],
            offset_m: [0.0; 3],
            shift_m: [0.0; 3],
        };
        let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
        let ints: Vec<[i32; 3]> = cloud(3, false)
            .into_iter()
            .map(|q| {
                // Steeper than `cloud`'s slope, and rougher ground.
                let z = q[2] + 0.3 * q[0] + rng.random_range(0.0..0.08);
                [q[0], q[1], z].map(|v| (v / 0.001).round() as i32)
            })
            .collect();
        let lowest = |a: usize| {
            ints.iter()
                .map(|n| f64::from(n[a]) * 0.001)
                .fold(f64::INFINITY, f64::min)
        };
        let mut c = BandCollector::new(&p, [lowest(0), lowest(1), 0.0], Some(u)).unwrap();
        c.extend_quantized(&ints);
        let cloud = c.finish();
        assert!(cloud.keys_exact);
        let e = cloud.extent_m();
        let every = build_dtm_from(|| cloud.points(), Some(e), &p).unwrap();
        assert!(cloud.dtm(&p).unwrap() == every, "the models differ");
        // The candidates are a fraction of the kept points.
        let above = (ground_candidates_m(&p) / 0.001).ceil() as i64;
        let candidates: usize = cloud
            .cells
            .iter()
            .map(|c| {
                c.points
                    .iter()
                    .filter(|k| i64::from(k.q[2]) <= c.lowest + above)
                    .count()
            })
            .sum();
        assert!(
            candidates * 3 < cloud.kept() as usize * 2,
            "{candidates} of {}",
            cloud.kept()
        );
    }

    #[test]
    fn a_lower_point_arriving_late_drops_what_it_leaves_out_of_the_band() {
        let p = StemParams::default();
        let mut c = BandCollector::new(&p, [0.0; 3], None).unwrap();
        // 100 points 8 m up in one cell, then its ground at 0 m.
        for k in 0..100 {
            c.push([0.1 + 0.001 * k as f64, 0.2, 8.0]);
        }
        assert_eq!(c.held(), 100);
        c.push([0.3, 0.3, 0.0]);
        let band = c.finish();
        assert_eq!((band.seen(), band.kept()), (101, 1));
        assert!(band.bytes() < 200);
    }
}
