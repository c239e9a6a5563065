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

pub use super::band_cloud::{ground_candidates_m, BandCloud};
pub(crate) use super::cells::{CellSlots, IntMap};
use super::ground::PLANE_BAND_M;
use super::params::StemParams;
pub use super::quantum::Quantum;
use super::spill::Spill;
use crate::geometry::floor_i64;
use crate::Result;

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

/// Cells farthest from the anchor, either way ([`cell_key`]).
pub(super) const CELL_EDGE: i64 = 2_000_000_000;

/// The cell column (or row) of coordinate `v` on a grid of `cell_m` from `anchor_m`:
/// ⌊(v − anchor) / cell⌋. Cells beyond ±2·10⁹ (clouds over 10⁹ cells across) share the
/// edge cells.
#[inline]
pub(super) fn cell_key(v: f64, anchor_m: f64, cell_m: f64) -> i32 {
    floor_i64((v - anchor_m) / cell_m).clamp(-CELL_EDGE, CELL_EDGE) as i32
}

/// The kept points of one ground cell.
#[derive(Debug, Clone)]
pub(super) struct Cell {
    pub(super) ix: i32,
    pub(super) iy: i32,
    /// Lowest z so far, in steps of the quantum.
    pub(super) lowest: i64,
    /// Length at which the list is filtered next.
    pub(super) next_filter: usize,
    pub(super) points: Vec<Kept>,
}

/// A kept point: its coordinates in steps of the quantum and its index in the input
/// (saturating at 2³² − 1).
#[derive(Debug, Clone, Copy)]
pub(super) struct Kept {
    pub(super) q: [i32; 3],
    pub(super) seq: u32,
}

impl Cell {
    /// The cell without its points.
    pub(super) fn clone_empty(&self) -> Cell {
        Cell {
            points: Vec::new(),
            ..*self
        }
    }

    pub(super) fn filter(&mut self, keep: i64) {
        let top = self.lowest + keep;
        self.points.retain(|k| i64::from(k.q[2]) < top);
        self.next_filter = (2 * self.points.len()).max(16);
    }
}

/// Keeps, of points pushed in any order, those the stem pipeline can use (see the
/// module notes).
#[derive(Debug)]
pub struct BandCollector {
    cell_m: f64,
    /// [`keep_above_lowest_m`] in steps of the quantum.
    pub(super) keep: i64,
    anchor_m: [f64; 3],
    quantum: Quantum,
    /// 1 / the quantum's scales.
    inv_scale: [f64; 3],
    pub(super) slots: CellSlots<Cell>,
    /// Points the cells' lists have room for.
    pub(super) capacity: u64,
    /// Where the points go beyond a memory budget ([`Self::with_spill`]).
    pub(super) spill: Option<Spill>,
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
            capacity: 0,
            spill: None,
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
            let room = cell.points.capacity();
            cell.points.push(Kept {
                q: [nx, ny, z],
                seq,
            });
            if cell.points.capacity() != room {
                self.capacity += (cell.points.capacity() - room) as u64;
            }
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

    /// The kept cloud: every cell filtered by its lowest point, in row order (with the
    /// points written out, if any: [`BandCloud::is_spilled`]).
    pub fn finish(self) -> BandCloud {
        let keep = self.keep;
        let mut cells = self.slots.cells;
        for c in &mut cells {
            c.filter(keep);
            c.points.shrink_to_fit();
        }
        cells.sort_by_key(|c| (c.iy, c.ix));
        let spilled = self.spill.as_ref().map_or(0, |s| s.points);
        let kept = cells.iter().map(|c| c.points.len() as u64).sum::<u64>();
        let spill = self.spill.and_then(Spill::into_set);
        let kept = kept + spilled;
        BandCloud {
            cell_m: self.cell_m,
            anchor_m: self.anchor_m,
            quantum: self.quantum,
            cells,
            extent_m: [self.lo[0], self.lo[1], self.hi[0], self.hi[1]],
            seen: self.seen,
            kept,
            keys_exact: self.keys_exact,
            keep,
            spill,
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::collections::HashMap;

    /// A sloped floor, low points and a canopy, in random order; with `multipath`, a
    /// point far below the ground.
    pub(in crate::stems) fn cloud(seed: u64, multipath: bool) -> Vec<[f64; 3]> {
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
