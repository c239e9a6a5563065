//! Reading back a spilled band cloud ([`super::spill`]): block by block, each block a
//! cloud in memory with every kept point of its cells, for the ground model and the
//! height band.

use super::band::{Cell, Kept};
use super::band_cloud::{ground_candidates, BandCloud};
use super::cells::IntMap;
use super::dtm::Dtm;
use super::ground::build_dtm_from;
use super::params::StemParams;
use super::spill::block_of;
use super::spill_store::decode_chunk;
use crate::{Error, Result};
use rayon::prelude::*;

impl BandCloud {
    /// This cloud's frame, counts and spill, without its cells.
    pub(super) fn clone_empty(&self) -> BandCloud {
        BandCloud {
            cell_m: self.cell_m,
            anchor_m: self.anchor_m,
            quantum: self.quantum,
            cells: Vec::new(),
            extent_m: self.extent_m,
            seen: self.seen,
            kept: 0,
            keys_exact: self.keys_exact,
            keep: self.keep,
            spill: self.spill.clone(),
        }
    }

    /// Bytes the kept points in memory take (16 a point, plus the cells).
    pub fn bytes(&self) -> u64 {
        self.cell_lengths().sum::<usize>() as u64 * std::mem::size_of::<Kept>() as u64
            + self.cells.len() as u64 * std::mem::size_of::<Cell>() as u64
    }

    /// [`BandCloud::dtm`] of a spilled cloud: with `model_cells`, each cell's points
    /// within `above` steps of its lowest read once (blocks in parallel) and held for
    /// the model's passes while they fit `read_memory_mib`; otherwise (every point when
    /// the cells are not the model's) the blocks are read again at each pass.
    pub(super) fn spilled_dtm(
        &self,
        extent: Option<[f64; 4]>,
        above: i64,
        model_cells: bool,
        p: &StemParams,
    ) -> Result<Dtm> {
        let u = self.quantum;
        let groups = self.block_groups();
        if model_cells {
            // Each cell's candidates (a sixth of the kept points on a plot) read once, the
            // blocks in parallel, and held for the model's passes while they fit the
            // memory budget; beyond it, the passes read the blocks each time.
            let budget = u64::from(p.read_memory_mib) << 20;
            let mut blocks: Vec<Vec<Cell>> = Vec::new();
            let mut bytes = 0u64;
            for batch in groups.chunks(8) {
                let read: Vec<Vec<Cell>> = batch
                    .par_iter()
                    .map(|(block, cells)| {
                        let mut b = self.load_block(*block, cells)?;
                        for c in &mut b.cells {
                            let top = c.lowest.saturating_add(above);
                            c.points.retain(|k| i64::from(k.q[2]) <= top);
                            c.points.shrink_to_fit();
                        }
                        Ok(b.cells)
                    })
                    .collect::<Result<_>>()?;
                bytes += read
                    .iter()
                    .flatten()
                    .map(|c| 16 * c.points.len() as u64)
                    .sum::<u64>();
                blocks.extend(read);
                if bytes > budget {
                    break;
                }
            }
            if bytes <= budget {
                let cells = || blocks.iter().flatten();
                return build_dtm_from(
                    || cells().flat_map(|c| ground_candidates(c, above, u)),
                    extent,
                    p,
                );
            }
        }
        // Block by block, each pass of the model reading the blocks again (every point
        // when the cells are not the model's); the first failure to read one ends it.
        let failed = FirstFailure::default();
        let dtm = build_dtm_from(
            || {
                groups.iter().flat_map(|(block, cells)| {
                    let cells = failed.keep(|| self.load_block(*block, cells).map(|b| b.cells));
                    let points: Vec<[f64; 3]> = cells
                        .iter()
                        .flat_map(|c| ground_candidates(c, above, u))
                        .collect();
                    points
                })
            },
            extent,
            p,
        );
        failed.result(dtm)?
    }

    /// Whether some of the kept points were written to a store: then they are read
    /// with [`Self::blocks`] (the ground model and the height band do).
    pub fn is_spilled(&self) -> bool {
        self.spill.is_some()
    }

    /// The cloud block by block ([`super::spill::BLOCK_CELLS`] cells a side), each block a cloud in
    /// memory with every kept point of its cells, in block order; a cloud in memory is
    /// one block.
    pub fn blocks(&self) -> impl Iterator<Item = Result<BandCloud>> + '_ {
        let groups = self.block_groups();
        groups
            .into_iter()
            .map(move |(block, cells)| self.load_block(block, &cells))
    }

    /// Blocks in order, with the indices of their cells in `cells` (one group for a
    /// cloud in memory).
    pub(super) fn block_groups(&self) -> Vec<((i32, i32), Vec<usize>)> {
        if self.spill.is_none() {
            return vec![((0, 0), (0..self.cells.len()).collect())];
        }
        let mut order: Vec<((i32, i32), usize)> = self
            .cells
            .iter()
            .enumerate()
            .map(|(k, c)| (block_of(c.ix, c.iy), k))
            .collect();
        order.sort_unstable();
        let mut groups: Vec<((i32, i32), Vec<usize>)> = Vec::new();
        for (b, k) in order {
            match groups.last_mut() {
                Some((g, ks)) if *g == b => ks.push(k),
                _ => groups.push((b, vec![k])),
            }
        }
        groups
    }

    /// Block `block` with its cells `cells` (indices in `cells`), read back.
    pub(super) fn load_block(&self, block: (i32, i32), cells: &[usize]) -> Result<BandCloud> {
        let mut read: IntMap<Vec<Kept>> = IntMap::default();
        if let Some(set) = &self.spill {
            // Read under the store's lock, decoded outside it (blocks load in parallel).
            let chunks = set.chunks.get(&block).map_or(&[][..], |c| &c[..]);
            let mut bytes = vec![0; chunks.iter().map(|c| c.bytes).sum()];
            {
                let mut store = set.store.lock().unwrap_or_else(|e| e.into_inner());
                let mut at = 0;
                for chunk in chunks {
                    store.read_at(chunk.offset, &mut bytes[at..at + chunk.bytes])?;
                    at += chunk.bytes;
                }
            }
            decode_chunk(&bytes, &mut read)?;
        }
        let mut kept = 0u64;
        let mut out: Vec<Cell> = cells
            .iter()
            .map(|&k| {
                let c = &self.cells[k];
                let mut points = read.remove(&(c.ix, c.iy)).unwrap_or_default();
                points.extend_from_slice(&c.points);
                let mut cell = Cell {
                    points,
                    ..c.clone_empty()
                };
                cell.filter(self.keep);
                kept += cell.points.len() as u64;
                cell
            })
            .filter(|c| !c.points.is_empty())
            .collect();
        if !read.is_empty() {
            return Err(Error::Input(
                "spill store: points read back for a cell the cloud does not have".into(),
            ));
        }
        out.sort_by_key(|c| (c.iy, c.ix));
        Ok(BandCloud {
            cells: out,
            kept,
            spill: None,
            ..self.clone_empty()
        })
    }
}

/// The first failure to read a block, for a consumer that takes the blocks' points as
/// an iterator, pass after pass: once one fails, every later block reads as empty, and
/// [`Self::result`] gives the failure instead of what was built.
#[derive(Default)]
pub(super) struct FirstFailure(std::cell::RefCell<Option<Error>>);

impl FirstFailure {
    /// What `read` gives, or an empty `T` once a read has failed (this one or earlier).
    pub(super) fn keep<T: Default>(&self, read: impl FnOnce() -> Result<T>) -> T {
        if self.0.borrow().is_some() {
            return T::default();
        }
        read().unwrap_or_else(|e| {
            *self.0.borrow_mut() = Some(e);
            T::default()
        })
    }

    /// `built`, unless a read failed.
    pub(super) fn result<T>(self, built: T) -> Result<T> {
        match self.0.into_inner() {
            Some(e) => Err(e),
            None => Ok(built),
        }
    }
}
