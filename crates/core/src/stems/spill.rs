//! The band collector beyond a memory budget: its kept points move to a store (a
//! temporary file, given by the caller: the core does no I/O) and come back one block of
//! ground cells at a time, so a plot of any size is read in bounded memory.
//!
//! When the collector's point lists hold more than the budget
//! ([`BandCollector::check_budget`]), each cell's list is filtered by its lowest point so
//! far and written out, block by block ([`BLOCK_CELLS`] × [`BLOCK_CELLS`] cells: 32 m
//! squares at the default 0.5 m cells), and its memory freed; the cells keep their lowest
//! point. A block read back ([`BandCloud::blocks`]) holds, per cell, the points written
//! out (in the order they came) and then those still in memory, filtered by the cell's
//! final lowest point: what the collector keeps when it never writes out, point for
//! point and in the same order. The ground model and the height band are built from the
//! blocks one at a time ([`BandCloud::dtm`], [`super::HeightBand::new`]).

use super::band::BandCollector;
#[cfg(doc)]
use super::band_cloud::BandCloud;
use super::cells::IntMap;
use super::spill_store::{encode_cell, Chunk, POINT_BYTES};
pub use super::spill_store::{MemoryStore, SpillStore};
use crate::Result;
use std::sync::{Arc, Mutex};

/// Cells per side of a block.
pub const BLOCK_CELLS: i32 = 64;

/// The block of cell (ix, iy).
pub(super) fn block_of(ix: i32, iy: i32) -> (i32, i32) {
    (ix.div_euclid(BLOCK_CELLS), iy.div_euclid(BLOCK_CELLS))
}

/// The points written out, by block.
#[derive(Debug)]
pub(super) struct SpillSet {
    pub(super) store: Mutex<Box<dyn SpillStore>>,
    pub(super) chunks: IntMap<Vec<Chunk>>,
}

/// The collector's spilling state.
#[derive(Debug)]
pub(super) struct Spill {
    budget_bytes: u64,
    set: SpillSet,
    /// Points written out.
    pub(super) points: u64,
}

impl Spill {
    pub(super) fn into_set(self) -> Option<Arc<SpillSet>> {
        (!self.set.chunks.is_empty()).then(|| Arc::new(self.set))
    }
}

impl BandCollector {
    /// The collector writing its kept points to `store` whenever they take more than
    /// `budget_bytes` ([`Self::check_budget`]).
    pub fn with_spill(mut self, budget_bytes: u64, store: Box<dyn SpillStore>) -> BandCollector {
        self.spill = Some(Spill {
            budget_bytes,
            set: SpillSet {
                store: Mutex::new(store),
                chunks: IntMap::default(),
            },
            points: 0,
        });
        self
    }

    /// Bytes the kept points' lists take now (their capacity).
    pub fn held_bytes(&self) -> u64 {
        self.capacity * POINT_BYTES as u64
    }

    /// Points written to the store so far.
    pub fn spilled(&self) -> u64 {
        self.spill.as_ref().map_or(0, |s| s.points)
    }

    /// Writes every cell's kept points to the store, block by block, when they take
    /// more than the budget (a collector without a store keeps them). Call it between
    /// batches.
    ///
    /// Errors: the store fails.
    pub fn check_budget(&mut self) -> Result<()> {
        match &self.spill {
            Some(s) if self.held_bytes() > s.budget_bytes => self.spill_all(),
            _ => Ok(()),
        }
    }

    /// Writes every cell's kept points to the store now (a collector with one), block
    /// by block, and frees their memory; once the last batch is in, this leaves the
    /// memory to the stages after it.
    ///
    /// Errors: the store fails.
    pub fn spill_all(&mut self) -> Result<()> {
        let Some(spill) = self.spill.as_mut() else {
            return Ok(());
        };
        let keep = self.keep;
        let cells = &mut self.slots.cells;
        let mut order: Vec<((i32, i32), usize)> = cells
            .iter()
            .enumerate()
            .filter(|(_, c)| !c.points.is_empty())
            .map(|(k, c)| (block_of(c.ix, c.iy), k))
            .collect();
        order.sort_unstable();
        let mut buf = Vec::new();
        let mut k = 0;
        while k < order.len() {
            let block = order[k].0;
            buf.clear();
            while k < order.len() && order[k].0 == block {
                let c = &mut cells[order[k].1];
                c.filter(keep);
                if !c.points.is_empty() {
                    encode_cell(&mut buf, c);
                    spill.points += c.points.len() as u64;
                }
                c.points = Vec::new();
                c.next_filter = 16;
                k += 1;
            }
            if !buf.is_empty() {
                let store = spill.set.store.get_mut().unwrap_or_else(|e| e.into_inner());
                let offset = store.append(&buf)?;
                let chunk = Chunk {
                    offset,
                    bytes: buf.len(),
                };
                spill.set.chunks.entry(block).or_default().push(chunk);
            }
        }
        self.capacity = 0;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::band::tests::cloud;
    use super::super::height_band::HeightBand;
    use super::super::params::StemParams;
    use super::*;
    use crate::Error;

    /// A store that fails its reads.
    #[derive(Debug, Default)]
    struct Broken(MemoryStore);

    impl SpillStore for Broken {
        fn append(&mut self, bytes: &[u8]) -> Result<u64> {
            self.0.append(bytes)
        }
        fn read_at(&mut self, _: u64, _: &mut [u8]) -> Result<()> {
            Err(Error::Input("the disk went away".into()))
        }
    }

    /// A plot three blocks wide, read with a budget a fraction of its kept points: the
    /// same ground model and height band as in memory, to the bit.
    #[test]
    fn a_cloud_written_out_gives_the_model_and_band_of_one_kept_in_memory() {
        let p = StemParams::default();
        let pts: Vec<[f64; 3]> = cloud(6, true)
            .into_iter()
            .map(|q| [q[0] * 4.5, q[1] * 0.05, q[2]])
            .collect();
        let anchor = [-14.0, 13.0, -2.0];
        let mut mem = BandCollector::new(&p, anchor, None).unwrap();
        mem.extend(&pts);
        let mem = mem.finish();
        let mut out = BandCollector::new(&p, anchor, None)
            .unwrap()
            .with_spill(64 * 1024, Box::<MemoryStore>::default());
        for batch in pts.chunks(5_000) {
            out.extend(batch);
            // The budget, the batch (lists grow by doubling), and a list's first room.
            assert!(out.held_bytes() <= 64 * 1024 + 5_000 * 32 + 360 * 64);
            out.check_budget().unwrap();
            assert!(out.held_bytes() <= 64 * 1024);
        }
        assert!(out.spilled() > mem.kept() / 2, "{}", out.spilled());
        let out = out.finish();
        assert!(out.is_spilled() && !mem.is_spilled());
        assert_eq!(out.seen(), mem.seen());
        // Counted before the final filtering of the points written out.
        assert!(out.kept() >= mem.kept() && out.kept() < mem.kept() + mem.kept() / 10);
        assert!(out.block_groups().len() >= 3);
        assert_eq!(out.dtm(&p).unwrap(), mem.dtm(&p).unwrap());
        let dtm = mem.dtm(&p).unwrap();
        let a = HeightBand::new(&mem, &dtm, &p).unwrap();
        let b = HeightBand::new(&out, &dtm, &p).unwrap();
        assert!(a.len() > 5_000);
        let all = [-1e9, -1e9, 1e9, 1e9];
        assert_eq!(a.points_in(all).unwrap(), b.points_in(all).unwrap());
        let e = a.detect_multiview(&p).unwrap();
        assert_eq!(e, b.detect_multiview(&p).unwrap());
        // The band written out too: the same points of a tile, in the same order, with
        // the same heights, and the same occlusion test; nothing of it in memory.
        let c = HeightBand::new_spilled(&out, &dtm, &p, Box::<MemoryStore>::default()).unwrap();
        assert!(c.cloud().is_none() && c.bytes() == 0 && c.len() == a.len());
        let tile = [-9.3, 0.5, 30.2, 1.2];
        let (tile_a, tile_c) = (a.points_in(tile).unwrap(), c.points_in(tile).unwrap());
        assert!(tile_a.0.len() > 1_000 && tile_a.0.len() < a.len() / 2);
        assert_eq!(tile_a, tile_c);
        assert_eq!(a.points_in(all).unwrap(), c.points_in(all).unwrap());
        assert!(e.points > 0 && e.hidden_share > 0.0);
        assert_eq!(e, c.detect_multiview(&p).unwrap());
        // Every block read back is the in-memory cloud's cells of that block.
        let whole: Vec<[f64; 3]> = out
            .blocks()
            .flat_map(|b| b.unwrap().points().collect::<Vec<_>>())
            .collect();
        let mut want: Vec<[f64; 3]> = mem.points().collect();
        let mut got = whole;
        let key = |q: &[f64; 3]| (q[0].to_bits(), q[1].to_bits(), q[2].to_bits());
        want.sort_by_key(key);
        got.sort_by_key(key);
        assert_eq!(got, want);
    }

    /// Points in steps of the quantum, anchored at the lowest corner (the ground model
    /// then reads each cell's candidates only): the same model written out or not.
    #[test]
    fn the_ground_candidates_read_back_give_the_same_model() {
        let p = StemParams::default();
        let u = super::super::Quantum {
            scale_m: [0.001; 3],
            offset_m: [0.0; 3],
            shift_m: [0.0; 3],
        };
        let ints: Vec<[i32; 3]> = cloud(8, false)
            .into_iter()
            .map(|q| [q[0] * 4.0, q[1], q[2] + 0.2 * q[0]].map(|v| (v / 0.001).round() as i32))
            .collect();
        let low = |a: usize| {
            ints.iter()
                .map(|n| f64::from(n[a]) * 0.001)
                .fold(f64::INFINITY, f64::min)
        };
        let anchor = [low(0), low(1), low(2)];
        let mut mem = BandCollector::new(&p, anchor, Some(u)).unwrap();
        mem.extend_quantized(&ints);
        let mem = mem.finish();
        let mut out = BandCollector::new(&p, anchor, Some(u))
            .unwrap()
            .with_spill(32 * 1024, Box::<MemoryStore>::default());
        for batch in ints.chunks(4_000) {
            out.extend_quantized(batch);
            out.check_budget().unwrap();
        }
        out.spill_all().unwrap();
        let out = out.finish();
        assert!(out.is_spilled() && out.keys_exact && out.block_groups().len() >= 3);
        assert!(
            out.dtm(&p).unwrap() == mem.dtm(&p).unwrap(),
            "the models differ"
        );
    }

    #[test]
    fn a_store_that_fails_gives_an_error_not_a_model() {
        let p = StemParams::default();
        let mut c = BandCollector::new(&p, [-3.0, 7.0, -1.0], None)
            .unwrap()
            .with_spill(1024, Box::<Broken>::default());
        c.extend(&cloud(7, false));
        c.check_budget().unwrap();
        let band = c.finish();
        let e = band.dtm(&p).unwrap_err().to_string();
        assert!(e.contains("the disk went away"), "{e}");
    }
}
