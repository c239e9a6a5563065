//! Grid cells keyed by integer pairs, for the collectors that file points by ground
//! cell as they stream in (the stem pipeline's band collector, the row pipeline's ground
//! collector) and the occlusion test's angular cells.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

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
