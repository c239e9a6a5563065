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

use super::detect::{detect_multiview_from, ViewEvidence};
use super::ground::{build_dtm_from, Dtm};
use super::params::StemParams;
use crate::geometry::{floor_i64, round_div_i64};
use crate::Result;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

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

/// Multiplicative hash of a cell key (the keys are small integers; SipHash's DoS
/// resistance buys nothing here and costs a third of the collector's time).
#[derive(Default)]
pub(crate) struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(26) ^ v).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }
}

/// A map keyed by small integer pairs, with [`KeyHasher`].
pub(crate) type IntMap<V> = HashMap<(i32, i32), V, BuildHasherDefault<KeyHasher>>;

/// Grid cells keyed by their (ix, iy), stored in order of first arrival, with the last
/// cell used remembered (consecutive points of a scan mostly share a cell, so most
/// points cost no hash look-up). Serves the band collector and the row pipeline's
/// ground collector ([`crate::trunk::ground`]).
#[derive(Debug, Clone)]
pub(crate) struct CellSlots<C> {
    index: IntMap<u32>,
    /// The cells, in order of first arrival.
    pub(crate) cells: Vec<C>,
    last: Option<((i32, i32), u32)>,
}

impl<C> Default for CellSlots<C> {
    fn default() -> Self {
        CellSlots {
            index: IntMap::default(),
            cells: Vec::new(),
            last: None,
        }
    }
}

impl<C> CellSlots<C> {
    /// The cell of `key`, made by `make` when `key` is new.
    #[inline]
    pub(crate) fn get_or_insert(&mut self, key: (i32, i32), make: impl FnOnce() -> C) -> &mut C {
        let slot = self.slot_or_insert(key, make);
        &mut self.cells[slot]
    }

    /// The index in `cells` of the cell of `key`, made by `make` when `key` is new.
    #[inline]
    pub(crate) fn slot_or_insert(&mut self, key: (i32, i32), make: impl FnOnce() -> C) -> usize {
        let slot = match self.last {
            Some((k, s)) if k == key => s,
            _ => {
                let next = self.cells.len() as u32;
                let s = *self.index.entry(key).or_insert(next);
                if s == next {
                    self.cells.push(make());
                }
                self.last = Some((key, s));
                s
            }
        };
        slot as usize
    }

    /// The index in `cells` of the cell of `key`, if it has one.
    pub(crate) fn slot(&self, key: (i32, i32)) -> Option<usize> {
        self.index.get(&key).map(|&s| s as usize)
    }
}

/// How the collector stores coordinates: coordinate k of a point is `(scale_m[k] · n +
/// offset_m[k]) − shift_m[k]` for an i32 `n` (LAS: the header's scale and offset, and the
/// origin the points are taken relative to; the points are then stored exactly).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantum {
    /// Step per axis, metres (positive).
    pub scale_m: [f64; 3],
    /// Offset per axis, metres.
    pub offset_m: [f64; 3],
    /// Subtracted after scaling, metres.
    pub shift_m: [f64; 3],
}

impl Quantum {
    /// Steps of 10 µm from `anchor_m` (points within ±21 km of it): for clouds that come
    /// as floating point.
    pub fn around(anchor_m: [f64; 3]) -> Quantum {
        Quantum {
            scale_m: [1e-5; 3],
            offset_m: anchor_m.map(|v| if v.is_finite() { v } else { 0.0 }),
            shift_m: [0.0; 3],
        }
    }

    fn usable(&self) -> bool {
        (0..3).all(|k| {
            self.scale_m[k].is_finite()
                && self.scale_m[k] > 0.0
                && self.offset_m[k].is_finite()
                && self.shift_m[k].is_finite()
        })
    }

    #[cfg(test)]
    fn encode(&self, k: usize, v: f64) -> i32 {
        self.encode_by(k, v, 1.0 / self.scale_m[k])
    }

    /// [`Self::encode`] given `inv_scale` = 1 / `scale_m[k]` (the same integer).
    #[inline]
    fn encode_by(&self, k: usize, v: f64, inv_scale: f64) -> i32 {
        let x = v + self.shift_m[k] - self.offset_m[k];
        round_div_i64(x, self.scale_m[k], inv_scale).clamp(i32::MIN.into(), i32::MAX.into()) as i32
    }

    fn decode(&self, k: usize, n: i32) -> f64 {
        (self.scale_m[k] * f64::from(n) + self.offset_m[k]) - self.shift_m[k]
    }
}

/// The cell column (or row) of coordinate `v` on a grid of `cell_m` from `anchor_m`:
/// ⌊(v − anchor) / cell⌋. Cells beyond ±2·10⁹ (clouds over 10⁹ cells across) share the
/// edge cells.
#[inline]
fn cell_key(v: f64, anchor_m: f64, cell_m: f64) -> i32 {
    const EDGE: i64 = 2_000_000_000;
    floor_i64((v - anchor_m) / cell_m).clamp(-EDGE, EDGE) as i32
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
        })
    }

    /// Takes one point (metres, the frame of the pipeline); non-finite points are counted
    /// and dropped, as the pipeline drops them.
    pub fn push(&mut self, q: [f64; 3]) {
        let seq = self.seen.min(u64::from(u32::MAX)) as u32;
        self.seen += 1;
        if !q.iter().all(|v| v.is_finite()) {
            return;
        }
        self.lo = [self.lo[0].min(q[0]), self.lo[1].min(q[1])];
        self.hi = [self.hi[0].max(q[0]), self.hi[1].max(q[1])];
        let key = (
            cell_key(q[0], self.anchor_m[0], self.cell_m),
            cell_key(q[1], self.anchor_m[1], self.cell_m),
        );
        let (u, inv) = (&self.quantum, self.inv_scale);
        let z = u.encode_by(2, q[2], inv[2]);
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
            let n = [
                u.encode_by(0, q[0], inv[0]),
                u.encode_by(1, q[1], inv[1]),
                z,
            ];
            cell.points.push(Kept { q: n, seq });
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
    pub(super) fn retain(&self, mut keep: impl FnMut(&[f64; 3]) -> bool) -> BandCloud {
        let u = &self.quantum;
        let mut kept = 0u64;
        let cells = self
            .cells
            .iter()
            .filter_map(|c| {
                let points: Vec<Kept> = c
                    .points
                    .iter()
                    .filter(|k| keep(&[0, 1, 2].map(|a| u.decode(a, k.q[a]))))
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
    /// Errors: as [`super::build_dtm`].
    pub fn dtm(&self, p: &StemParams) -> Result<Dtm> {
        let e = self.extent_m;
        let extent = e.iter().all(|v| v.is_finite()).then_some(e);
        build_dtm_from(|| self.points(), extent, p)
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

    #[test]
    fn a_las_quantum_gives_the_points_back_bit_for_bit() {
        let u = Quantum {
            scale_m: [0.001, 0.00025, 0.01],
            offset_m: [431_250.5, 5_120_007.25, -12.0],
            shift_m: [431_260.125, 5_120_011.0, 3.7],
        };
        assert!(u.usable());
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for _ in 0..10_000 {
            let n: [i32; 3] = [0, 1, 2].map(|_| rng.random_range(-2_000_000..2_000_000));
            for (k, &nk) in n.iter().enumerate() {
                // What a LAS reader gives relative to the origin.
                let v = (u.scale_m[k] * f64::from(nk) + u.offset_m[k]) - u.shift_m[k];
                assert_eq!(u.encode(k, v), nk);
                assert_eq!(u.decode(k, nk).to_bits(), v.to_bits());
            }
        }
        let a = Quantum::around([5.0, -3.0, 1.0]);
        assert!((a.decode(0, a.encode(0, 123.456_789_1)) - 123.456_789_1).abs() <= 5e-6);
        assert!(!Quantum {
            scale_m: [0.0; 3],
            ..a
        }
        .usable());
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
