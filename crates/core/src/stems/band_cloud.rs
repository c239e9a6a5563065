//! The kept cloud of the band collector ([`super::band`]): its points by ground cell,
//! rectangle queries in input order, and the ground model of the whole cloud from each
//! cell's ground candidates.

use super::band::{cell_key, BandCollector, Cell, Kept, CELL_EDGE};
use super::detect::{detect_multiview_from, ViewEvidence};
use super::dtm::Dtm;
use super::ground::{build_dtm_from, ground_points_above_lowest_m};
use super::params::StemParams;
use super::quantum::Quantum;
use super::spill::SpillSet;
use crate::Result;
use std::sync::Arc;

/// Height above its cell's lowest point above which a point takes no part in the cell's
/// ground model, metres: the bound of the ground model's ground points
/// (`PLANE_BAND_M + 2·tan(slope)·cell`), and a centimetre for rounding.
pub fn ground_candidates_m(p: &StemParams) -> f64 {
    ground_points_above_lowest_m(p) + 0.01
}

/// The points of cell `c` at most `above` steps above its lowest, in metres.
pub(super) fn ground_candidates(
    c: &Cell,
    above: i64,
    u: Quantum,
) -> impl Iterator<Item = [f64; 3]> + '_ {
    let top = c.lowest.saturating_add(above);
    c.points
        .iter()
        .filter(move |k| i64::from(k.q[2]) <= top)
        .map(move |k| [0, 1, 2].map(|a| u.decode(a, k.q[a])))
}

/// The points of a cloud the stem pipeline can use ([`BandCollector::finish`]), by
/// ground cell.
#[derive(Debug, Clone)]
pub struct BandCloud {
    pub(super) cell_m: f64,
    pub(super) anchor_m: [f64; 3],
    pub(super) quantum: Quantum,
    /// Sorted by (iy, ix).
    pub(super) cells: Vec<Cell>,
    pub(super) extent_m: [f64; 4],
    pub(super) seen: u64,
    pub(super) kept: u64,
    /// Every point came in steps of the quantum (its cell is that of its stored
    /// coordinates).
    pub(super) keys_exact: bool,
    /// The collector's keep height ([`super::band::keep_above_lowest_m`]), in steps of
    /// the quantum.
    pub(super) keep: i64,
    /// The points written out beyond the collector's budget ([`super::spill`]); the
    /// cells then hold only the rest.
    pub(super) spill: Option<Arc<SpillSet>>,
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

    /// Points kept (of a spilled cloud, counted before the final filtering of the
    /// points written out by their cells' lowest points, which may drop a few).
    pub fn kept(&self) -> u64 {
        self.kept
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

    /// Every kept point, metres, cell by cell (of a cloud in memory: a spilled cloud's
    /// points are read with [`Self::blocks`]).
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

    /// The kept points within `[x_min, y_min, x_max, y_max]` (closed), in input order
    /// (of a cloud in memory).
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
            ..self.clone_empty()
        }
    }

    /// The ground model of the whole cloud, from the kept points on the grid of the
    /// whole cloud's extent.
    ///
    /// When the cells are the model's (the collector anchored at the cloud's lowest
    /// corner, points given in steps of the quantum), only each cell's points within
    /// [`ground_candidates_m`] of its lowest are read: the others can neither be its
    /// lowest levelled point nor within the plane's band of it, so the model is the same.
    /// A spilled cloud is read block by block, once for each pass of the model.
    ///
    /// Errors: as [`super::build_dtm`]; the store of a spilled cloud fails.
    pub fn dtm(&self, p: &StemParams) -> Result<Dtm> {
        let e = self.extent_m;
        let extent = e.iter().all(|v| v.is_finite()).then_some(e);
        let model_cells = self.keys_exact
            && extent.is_some()
            && self.anchor_m[0] == e[0]
            && self.anchor_m[1] == e[1]
            && self.cell_m == p.ground_cell_m;
        // Above each cell's lowest point by more than this, a point takes no part.
        let above = if model_cells {
            (ground_candidates_m(p) / self.quantum.scale_m[2])
                .ceil()
                .min(1e15) as i64
        } else {
            i64::MAX
        };
        match self.spill {
            None => build_dtm_from(
                || {
                    self.cells
                        .iter()
                        .flat_map(|c| ground_candidates(c, above, self.quantum))
                },
                extent,
                p,
            ),
            Some(_) => self.spilled_dtm(extent, above, model_cells, p),
        }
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
    use super::super::band::tests::cloud;
    use super::super::band::{keep_above_lowest_m, BandCollector};
    use super::*;
    use rand::{Rng, SeedableRng};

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
            .filter(|q| p.in_height_band(q[2] - whole.height_at(q[0], q[1])))
            .count();
        let kept_band = band
            .points()
            .filter(|q| p.in_height_band(q[2] - whole.height_at(q[0], q[1])))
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
}
