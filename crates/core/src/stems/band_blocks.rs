//! The height band of a spilled cloud, written out as well ([`HeightBand::new_spilled`]):
//! each block's band points and heights go to a store as the block is read back, and
//! the tiles and the occlusion test read them block by block. Beyond the reading, a run
//! then holds the ground model and the blocks in flight, whatever the plot's size.

use super::band::{cell_key, BandCloud, Cell, Kept};
use super::cells::IntMap;
use super::detect::{detect_multiview_twice, ViewEvidence};
use super::dtm::Dtm;
use super::height_band::HeightBand;
use super::params::StemParams;
use super::spill::block_of;
use super::spill_read::FirstFailure;
use super::spill_store::{decode_chunk, encode_cell, Chunk, SpillStore};
use crate::{Error, Result};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

/// The band's blocks in a store.
#[derive(Debug)]
pub(super) struct BandBlocks {
    store: Mutex<Box<dyn SpillStore>>,
    /// Per block, in block order: its cells, and their points' heights.
    blocks: Vec<((i32, i32), Chunk, Chunk)>,
    /// The collector's frame (anchor, cells, quantum), without cells.
    frame: BandCloud,
    /// Points in the band.
    pub(super) points: usize,
}

impl HeightBand {
    /// [`HeightBand::new`], written out block by block to `store` when `cloud` is
    /// spilled (blocks in parallel); the band of a cloud in memory stays in memory.
    ///
    /// Errors: a store fails.
    pub fn new_spilled(
        cloud: &BandCloud,
        dtm: &Dtm,
        p: &StemParams,
        store: Box<dyn SpillStore>,
    ) -> Result<HeightBand> {
        if !cloud.is_spilled() {
            return HeightBand::new(cloud, dtm, p);
        }
        let store = Mutex::new(store);
        let written: Vec<((i32, i32), Chunk, Chunk, usize)> = cloud
            .block_groups()
            .into_par_iter()
            .map(|(block, cells)| {
                let b = HeightBand::in_memory(&cloud.load_block(block, &cells)?, dtm, p);
                let mut points = Vec::new();
                for c in &b.cloud.cells {
                    encode_cell(&mut points, c);
                }
                let heights: Vec<u8> = b.heights_m.iter().flat_map(|h| h.to_le_bytes()).collect();
                let mut s = store.lock().unwrap_or_else(|e| e.into_inner());
                let at = s.append(&points)?;
                let h_at = s.append(&heights)?;
                let chunk = |offset, bytes| Chunk { offset, bytes };
                Ok((
                    block,
                    chunk(at, points.len()),
                    chunk(h_at, heights.len()),
                    b.heights_m.len(),
                ))
            })
            .collect::<Result<_>>()?;
        let points = written.iter().map(|w| w.3).sum();
        let frame = BandCloud {
            spill: None,
            ..cloud.clone_empty()
        };
        Ok(HeightBand {
            cloud: BandCloud {
                kept: points as u64,
                ..frame.clone_empty()
            },
            heights_m: Vec::new(),
            starts: vec![0],
            blocks: Some(Arc::new(BandBlocks {
                store,
                blocks: written.into_iter().map(|(b, c, h, _)| (b, c, h)).collect(),
                frame,
                points,
            })),
        })
    }
}

impl BandBlocks {
    /// Block `k` of `blocks`, read back: a band in memory.
    fn load(&self, k: usize) -> Result<HeightBand> {
        let (_, cells, heights) = self.blocks[k];
        let corrupt =
            || Error::Input("spill store: a band block read back is not one written".into());
        let mut bytes = vec![0; cells.bytes];
        let mut h_bytes = vec![0; heights.bytes];
        {
            let mut s = self.store.lock().unwrap_or_else(|e| e.into_inner());
            s.read_at(cells.offset, &mut bytes)?;
            s.read_at(heights.offset, &mut h_bytes)?;
        }
        let mut read: IntMap<Vec<Kept>> = IntMap::default();
        decode_chunk(&bytes, &mut read)?;
        // Written in cell order (iy, ix), the heights too.
        let mut cells: Vec<Cell> = read
            .into_iter()
            .map(|((ix, iy), points)| Cell {
                ix,
                iy,
                lowest: 0,
                next_filter: 0,
                points,
            })
            .collect();
        cells.sort_by_key(|c| (c.iy, c.ix));
        let heights_m: Vec<f64> = h_bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
            .collect();
        let mut starts = vec![0];
        for c in &cells {
            starts.push(starts[starts.len() - 1] + c.points.len());
        }
        if starts.last() != Some(&heights_m.len()) {
            return Err(corrupt());
        }
        Ok(HeightBand {
            cloud: BandCloud {
                kept: heights_m.len() as u64,
                cells,
                ..self.frame.clone_empty()
            },
            heights_m,
            starts,
            blocks: None,
        })
    }

    /// Appends the band's points within `rect_m`, with their heights and input indices,
    /// reading the blocks that meet it.
    pub(super) fn gather(
        &self,
        rect_m: [f64; 4],
        out: &mut Vec<([f64; 3], f64, u32)>,
    ) -> Result<()> {
        let f = &self.frame;
        let corner = |x: f64, y: f64| {
            let key = |v: f64, a: usize| cell_key(v, f.anchor_m[a], f.cell_m);
            block_of(key(x, 0), key(y, 1))
        };
        let (lo, hi) = (corner(rect_m[0], rect_m[1]), corner(rect_m[2], rect_m[3]));
        for (k, &(b, _, _)) in self.blocks.iter().enumerate() {
            if (lo.0..=hi.0).contains(&b.0) && (lo.1..=hi.1).contains(&b.1) {
                self.load(k)?.gather(rect_m, out);
            }
        }
        Ok(())
    }

    /// The occlusion test on the band, reading the blocks twice.
    pub(super) fn detect_multiview(&self, p: &StemParams) -> Result<ViewEvidence> {
        let failed = FirstFailure::default();
        let e = detect_multiview_twice(
            || {
                (0..self.blocks.len()).flat_map(|k| {
                    failed.keep(|| {
                        let b = self.load(k)?;
                        Ok(b.cloud
                            .points()
                            .zip(b.heights_m.iter().copied())
                            .collect::<Vec<_>>())
                    })
                })
            },
            p,
        );
        failed.result(e)
    }
}
