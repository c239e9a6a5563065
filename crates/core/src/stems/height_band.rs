//! The kept points of the stem pipeline's height band, with their heights.
//!
//! Of a [`BandCloud`]'s points, the slices and the occlusion test use only those
//! between `min_height_m` and `max_height_m` above the ground model (on a plot, a
//! seventh of them: the rest is ground and the band's top). Once the ground model is
//! built, one pass takes each point's height above it and keeps those in the band, cell
//! by cell, with their heights; the occlusion test and every tile then read these
//! instead of decoding, placing on the ground and sorting every kept point again. The
//! points, their order and their heights are those the whole cloud gives.

use super::band::{BandCloud, Cell};
use super::band_blocks::BandBlocks;
use super::detect::{detect_multiview_from, ViewEvidence};
use super::dtm::Dtm;
use super::params::StemParams;
use crate::Result;
use rayon::prelude::*;
use std::sync::Arc;

/// The points of a [`BandCloud`] in the height band, with their heights (see the module
/// notes).
#[derive(Debug, Clone)]
pub struct HeightBand {
    pub(super) cloud: BandCloud,
    /// Height above the ground model of each point, cell by cell, metres.
    pub(super) heights_m: Vec<f64>,
    /// Where each cell's heights start in `heights_m` (one more entry at the end).
    pub(super) starts: Vec<usize>,
    /// The band written out block by block ([`Self::new_spilled`]); the cells are then
    /// empty.
    pub(super) blocks: Option<Arc<BandBlocks>>,
}

impl HeightBand {
    /// The points of `cloud` at least `min_height_m` and less than `max_height_m` above
    /// `dtm` (a spilled cloud read block by block, blocks in parallel).
    ///
    /// Errors: the store of a spilled cloud fails.
    pub fn new(cloud: &BandCloud, dtm: &Dtm, p: &StemParams) -> Result<HeightBand> {
        if !cloud.is_spilled() {
            return Ok(HeightBand::in_memory(cloud, dtm, p));
        }
        let parts: Vec<HeightBand> = cloud
            .block_groups()
            .into_par_iter()
            .map(|(block, cells)| {
                let b = cloud.load_block(block, &cells)?;
                Ok(HeightBand::in_memory(&b, dtm, p))
            })
            .collect::<Result<_>>()?;
        // The blocks' cells (moved) and heights, in the order of the whole cloud's cells.
        let mut order: Vec<(i32, i32, usize, usize)> = parts
            .iter()
            .enumerate()
            .flat_map(|(j, b)| {
                let cells = b.cloud.cells.iter().enumerate();
                cells.map(move |(k, c)| (c.iy, c.ix, j, k))
            })
            .collect();
        order.sort_unstable();
        let mut parts = parts;
        let mut taken: Vec<Vec<Option<Cell>>> = parts
            .iter_mut()
            .map(|b| {
                std::mem::take(&mut b.cloud.cells)
                    .into_iter()
                    .map(Some)
                    .collect()
            })
            .collect();
        let mut heights_m = Vec::with_capacity(parts.iter().map(|b| b.len()).sum());
        let mut starts = Vec::with_capacity(order.len() + 1);
        starts.push(0);
        let mut cells = Vec::with_capacity(order.len());
        for (_, _, j, k) in order {
            let b = &parts[j];
            heights_m.extend_from_slice(&b.heights_m[b.starts[k]..b.starts[k + 1]]);
            starts.push(heights_m.len());
            cells.extend(taken[j][k].take());
        }
        drop(parts);
        let kept = heights_m.len() as u64;
        let cloud = BandCloud {
            cells,
            kept,
            spill: None,
            ..cloud.clone_empty()
        };
        Ok(HeightBand {
            cloud,
            heights_m,
            starts,
            blocks: None,
        })
    }

    /// [`Self::new`] on a cloud in memory.
    pub(super) fn in_memory(cloud: &BandCloud, dtm: &Dtm, p: &StemParams) -> HeightBand {
        /// Allowance for the rounding of a height, metres.
        const ROUNDING_M: f64 = 1e-6;
        let mut heights_m = Vec::new();
        // Points below or above the band wherever the ground lies under their cell are
        // refused without interpolating it.
        let window = |rect_m: [f64; 4]| {
            let [lo, hi] = dtm.height_bounds(rect_m);
            [
                lo + p.min_height_m - ROUNDING_M,
                hi + p.max_height_m + ROUNDING_M,
            ]
        };
        let cloud = cloud.retain(window, |q| {
            let h = q[2] - dtm.height_at(q[0], q[1]);
            let keep = p.in_height_band(h);
            if keep {
                heights_m.push(h);
            }
            keep
        });
        let mut starts = vec![0];
        for n in cloud.cell_lengths() {
            starts.push(starts.last().unwrap_or(&0) + n);
        }
        HeightBand {
            cloud,
            heights_m,
            starts,
            blocks: None,
        }
    }

    /// The band's points as a cloud in memory (the collector's frame and counts);
    /// `None` when the band was written out ([`Self::new_spilled`]).
    pub fn cloud(&self) -> Option<&BandCloud> {
        self.blocks.is_none().then_some(&self.cloud)
    }

    /// Points in the band.
    pub fn len(&self) -> usize {
        self.blocks
            .as_ref()
            .map_or(self.heights_m.len(), |b| b.points)
    }

    /// Whether no point is in the band.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every point pushed into the collector of the cloud, in the band or not.
    pub fn seen(&self) -> u64 {
        self.cloud.seen()
    }

    /// Horizontal extent of the whole cloud ([`BandCloud::extent_m`]).
    pub fn extent_m(&self) -> [f64; 4] {
        self.cloud.extent_m()
    }

    /// Bytes the points and heights take.
    pub fn bytes(&self) -> u64 {
        self.cloud.bytes() + 8 * self.heights_m.len() as u64
    }

    /// The occlusion test ([`super::detect_multiview`]) on the points of the band.
    ///
    /// Errors: the store of a band written out fails.
    pub fn detect_multiview(&self, p: &StemParams) -> Result<ViewEvidence> {
        match &self.blocks {
            Some(b) => b.detect_multiview(p),
            None => Ok(detect_multiview_from(
                self.cloud.points().zip(self.heights_m.iter().copied()),
                p,
            )),
        }
    }

    /// The points within `[x_min, y_min, x_max, y_max]` (closed) and their heights, in
    /// input order.
    ///
    /// Errors: the store of a band written out fails.
    pub fn points_in(&self, rect_m: [f64; 4]) -> Result<(Vec<[f64; 3]>, Vec<f64>)> {
        let mut out: Vec<([f64; 3], f64, u32)> = Vec::new();
        match &self.blocks {
            Some(b) => b.gather(rect_m, &mut out)?,
            None => self.gather(rect_m, &mut out),
        }
        // Stable radix sort by the input index (unique below 2³² points).
        radsort::sort_by_key(&mut out, |&(_, _, seq)| seq);
        Ok(out.into_iter().map(|(q, h, _)| (q, h)).unzip())
    }

    /// Appends the points within `rect_m` with their heights and input indices, cell
    /// by cell (of a band in memory).
    pub(super) fn gather(&self, rect_m: [f64; 4], out: &mut Vec<([f64; 3], f64, u32)>) {
        let [x0, y0, x1, y1] = rect_m;
        self.cloud.visit_cells(rect_m, |k| {
            let h = &self.heights_m[self.starts[k]..self.starts[k + 1]];
            out.extend(
                self.cloud
                    .points_of_cell(k)
                    .zip(h)
                    .filter(|((q, _), _)| q[0] >= x0 && q[0] <= x1 && q[1] >= y0 && q[1] <= y1)
                    .map(|((q, seq), &h)| (q, h, seq)),
            );
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The band's points of a tile are those of the whole kept cloud in that tile whose
    /// heights lie in the band, in the same order and with the same heights.
    #[test]
    fn a_tile_of_the_band_is_the_kept_cloud_filtered_by_height() {
        let p = StemParams::default();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let pts: Vec<[f64; 3]> = (0..40_000)
            .map(|_| {
                let (x, y) = (rng.random_range(0.0..20.0), rng.random_range(0.0..20.0));
                let ground = 0.2 * x - 0.1 * y;
                let z = match rng.random_range(0..3) {
                    0 => ground + rng.random_range(-0.02..0.02),
                    1 => ground + rng.random_range(0.0..5.0),
                    _ => ground + rng.random_range(6.0..20.0),
                };
                [x, y, z]
            })
            .collect();
        let cloud = BandCloud::from_points(&pts, &p).unwrap();
        let dtm = cloud.dtm(&p).unwrap();
        let band = HeightBand::new(&cloud, &dtm, &p).unwrap();
        assert_eq!(band.seen(), pts.len() as u64);
        let rect = [3.1, 2.2, 11.9, 16.05];
        let (got, got_h) = band.points_in(rect).unwrap();
        let mut want = Vec::new();
        let mut want_h = Vec::new();
        for q in cloud.points_in(rect) {
            let h = q[2] - dtm.height_at(q[0], q[1]);
            if p.in_height_band(h) {
                want.push(q);
                want_h.push(h);
            }
        }
        assert!(want.len() > 2000, "{}", want.len());
        assert_eq!(got, want);
        assert_eq!(got_h, want_h);
        // The whole band: every kept point in the band, none outside.
        let all = band.points_in([-1e9, -1e9, 1e9, 1e9]).unwrap().0.len();
        let in_band = cloud
            .points()
            .filter(|q| p.in_height_band(q[2] - dtm.height_at(q[0], q[1])))
            .count();
        assert_eq!((all, band.len()), (in_band, in_band));
        // The occlusion test sees the same points as on the kept cloud.
        assert_eq!(
            band.detect_multiview(&p).unwrap(),
            cloud.detect_multiview(&dtm, &p)
        );
    }
}
