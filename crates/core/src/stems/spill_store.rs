//! The store behind the band collector's spill ([`super::spill`]) and the format of
//! what it holds: per block and spill, one chunk of cells, each its (ix, iy), its count
//! and its points (three i32 coordinates in steps of the quantum and the u32 input
//! index), little-endian.

use super::band::{Cell, Kept};
use super::cells::IntMap;
use crate::{Error, Result};

/// Where the points of a collector beyond its budget go.
pub trait SpillStore: Send + Sync + std::fmt::Debug {
    /// Appends `bytes`; returns the offset they start at.
    fn append(&mut self, bytes: &[u8]) -> Result<u64>;
    /// Fills `out` with the bytes from `offset`.
    fn read_at(&mut self, offset: u64, out: &mut [u8]) -> Result<()>;
}

/// A [`SpillStore`] in memory (for tests, and callers that only want the block order).
#[derive(Debug, Default)]
pub struct MemoryStore {
    bytes: Vec<u8>,
}

impl SpillStore for MemoryStore {
    fn append(&mut self, bytes: &[u8]) -> Result<u64> {
        let at = self.bytes.len() as u64;
        self.bytes.extend_from_slice(bytes);
        Ok(at)
    }

    fn read_at(&mut self, offset: u64, out: &mut [u8]) -> Result<()> {
        let from = usize::try_from(offset).ok();
        let part = from.and_then(|a| self.bytes.get(a..a.checked_add(out.len())?));
        let part = part.ok_or_else(|| Error::Input("spill store: read past its end".into()))?;
        out.copy_from_slice(part);
        Ok(())
    }
}

/// One block's cells as written out at one spill.
#[derive(Debug, Clone, Copy)]
pub(super) struct Chunk {
    pub(super) offset: u64,
    pub(super) bytes: usize,
}

/// Bytes of a cell's header in a chunk (ix, iy, count) and of a point.
const CELL_BYTES: usize = 12;
pub(super) const POINT_BYTES: usize = 16;

fn put_i32(buf: &mut Vec<u8>, v: i32) {
    buf.extend_from_slice(&v.to_le_bytes());
}

fn get_i32(b: &[u8], at: usize) -> i32 {
    i32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

pub(super) fn encode_cell(buf: &mut Vec<u8>, c: &Cell) {
    put_i32(buf, c.ix);
    put_i32(buf, c.iy);
    put_i32(buf, c.points.len() as i32);
    for k in &c.points {
        for v in k.q {
            put_i32(buf, v);
        }
        buf.extend_from_slice(&k.seq.to_le_bytes());
    }
}

/// Appends the points of a chunk to their cells' lists in `into`.
pub(super) fn decode_chunk(b: &[u8], into: &mut IntMap<Vec<Kept>>) -> Result<()> {
    let corrupt = || Error::Input("spill store: a chunk read back is not one written".into());
    let mut at = 0;
    while at < b.len() {
        if at + CELL_BYTES > b.len() {
            return Err(corrupt());
        }
        let (ix, iy, n) = (get_i32(b, at), get_i32(b, at + 4), get_i32(b, at + 8));
        at += CELL_BYTES;
        let n = usize::try_from(n).map_err(|_| corrupt())?;
        if b.len() - at < n * POINT_BYTES {
            return Err(corrupt());
        }
        let list = into.entry((ix, iy)).or_default();
        list.reserve(n);
        for _ in 0..n {
            let q = [get_i32(b, at), get_i32(b, at + 4), get_i32(b, at + 8)];
            let seq = get_i32(b, at + 12) as u32;
            list.push(Kept { q, seq });
            at += POINT_BYTES;
        }
    }
    Ok(())
}
