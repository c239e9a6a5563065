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

/// Cells per side of a page of the cell index (32: a 4 KiB page of slots).
const PAGE_BITS: u32 = 5;
const PAGE_SIDE: i32 = 1 << PAGE_BITS;

/// No cell in this slot of a page.
const EMPTY: u32 = u32::MAX;

/// Grid cells keyed by their (ix, iy), stored in order of first arrival, with the last
/// cell used remembered (consecutive points of a scan mostly share a cell, so most
/// points cost no look-up). Serves the band collector and the row pipeline's ground
/// collector ([`crate::trunk::ground`]).
///
/// The index is paged: squares of 32 × 32 cells, each a flat array of slots, found by
/// a hash look-up of the page only when a point leaves the last page used (a cell's
/// neighbours mostly share its page, so a look-up is one array read).
#[derive(Debug, Clone)]
pub(crate) struct CellSlots<C> {
    pages: IntMap<u32>,
    slots: Vec<Box<[u32; (PAGE_SIDE * PAGE_SIDE) as usize]>>,
    /// The cells, in order of first arrival.
    pub(crate) cells: Vec<C>,
    last: Option<((i32, i32), u32)>,
    last_page: Option<((i32, i32), u32)>,
}

impl<C> Default for CellSlots<C> {
    fn default() -> Self {
        CellSlots {
            pages: IntMap::default(),
            slots: Vec::new(),
            cells: Vec::new(),
            last: None,
            last_page: None,
        }
    }
}

/// The page of `key` and the key's place in it.
#[inline]
fn page_of(key: (i32, i32)) -> ((i32, i32), usize) {
    let page = (key.0 >> PAGE_BITS, key.1 >> PAGE_BITS);
    let within = (key.0 & (PAGE_SIDE - 1)) + PAGE_SIDE * (key.1 & (PAGE_SIDE - 1));
    (page, within as usize)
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
        if let Some((k, s)) = self.last {
            if k == key {
                return s as usize;
            }
        }
        let (page, within) = page_of(key);
        let p = match self.last_page {
            Some((k, p)) if k == page => p,
            _ => {
                let next = self.slots.len() as u32;
                let p = *self.pages.entry(page).or_insert(next);
                if p == next {
                    self.slots
                        .push(Box::new([EMPTY; (PAGE_SIDE * PAGE_SIDE) as usize]));
                }
                self.last_page = Some((page, p));
                p
            }
        };
        let slot = &mut self.slots[p as usize][within];
        if *slot == EMPTY {
            *slot = self.cells.len() as u32;
            self.cells.push(make());
        }
        let s = *slot;
        self.last = Some((key, s));
        s as usize
    }

    /// The index in `cells` of the cell of `key`, if it has one.
    pub(crate) fn slot(&self, key: (i32, i32)) -> Option<usize> {
        let (page, within) = page_of(key);
        let p = *self.pages.get(&page)?;
        let s = self.slots[p as usize][within];
        (s != EMPTY).then_some(s as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Keys on both sides of page edges and of zero, revisited in a scrambled order, get
    /// the slots a plain map of first arrivals gives, and unknown keys get none.
    #[test]
    fn paged_slots_match_a_map_of_first_arrivals() {
        let mut slots: CellSlots<(i32, i32)> = CellSlots::default();
        let mut want: HashMap<(i32, i32), usize> = HashMap::new();
        let coords = [
            -65, -64, -33, -32, -31, -1, 0, 1, 31, 32, 33, 63, 64, 1000, -1000,
        ];
        let mut rng = crate::test_rng::Lcg(3);
        for _ in 0..2000 {
            let seed = rng.next_u64();
            let a = coords[(seed >> 33) as usize % coords.len()];
            let b = coords[(seed >> 45) as usize % coords.len()];
            let next = want.len();
            let expected = *want.entry((a, b)).or_insert(next);
            assert_eq!(slots.slot_or_insert((a, b), || (a, b)), expected);
            assert_eq!(slots.cells[expected], (a, b));
        }
        assert_eq!(slots.cells.len(), want.len());
        for (&k, &s) in &want {
            assert_eq!(slots.slot(k), Some(s));
        }
        assert_eq!(slots.slot((5, 7)), None);
        assert_eq!(slots.slot((i32::MIN, i32::MAX)), None);
    }
}
