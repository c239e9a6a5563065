//! Yokoi thinning with 8-connectivity (the stereo fruit-tree paper §2.1): border pixels are peeled while
//! they are simple (Yokoi's 8-connectivity number is 1) and not end points, alternating a
//! forward raster scan that removes upper/lower surface pixels with a reverse scan that
//! removes left/right surface pixels, until nothing changes. The result is 1 pixel wide,
//! keeps the connectivity (and holes) of the region and its end points.

use super::mask::BinaryImage;

/// Neighbour bits of a pixel: bit k is neighbour `x_{k+1}` in Yokoi's order
/// E, NE, N, NW, W, SW, S, SE.
pub(crate) const OFFSETS: [(i64, i64); 8] = [
    (1, 0),
    (1, -1),
    (0, -1),
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Yokoi's 8-connectivity number of a neighbourhood code:
/// `Σ_{k∈{1,3,5,7}} x̄_k − x̄_k·x̄_{k+1}·x̄_{k+2}` with `x̄ = 1 − x` and `x₉ = x₁`.
pub fn connectivity_number_8(code: u8) -> u8 {
    let xb = |k: usize| 1 - ((code >> ((k - 1) % 8)) & 1);
    [1, 3, 5, 7]
        .iter()
        .map(|&k| xb(k) - xb(k) * xb(k + 1) * xb(k + 2))
        .sum()
}

/// `DELETABLE[code]`: simple (connectivity number 1) and not an end point (≥ 2 neighbours).
fn deletable_table() -> [bool; 256] {
    let mut t = [false; 256];
    for (code, d) in t.iter_mut().enumerate() {
        *d = connectivity_number_8(code as u8) == 1 && (code as u8).count_ones() >= 2;
    }
    t
}

/// Padded working copy: one background pixel of margin, so neighbour reads never leave it.
struct Padded {
    w: usize,
    px: Vec<u8>,
    off: [isize; 8],
}

impl Padded {
    fn new(img: &BinaryImage) -> Self {
        let w = img.width + 2;
        let mut px = vec![0u8; w * (img.height + 2)];
        for y in 0..img.height {
            for x in 0..img.width {
                px[(y + 1) * w + x + 1] = img.pixels[y * img.width + x] as u8;
            }
        }
        let off = OFFSETS.map(|(dx, dy)| dy as isize * w as isize + dx as isize);
        Padded { w, px, off }
    }

    #[inline]
    fn code(&self, i: usize) -> u8 {
        let mut c = 0u8;
        for (k, &o) in self.off.iter().enumerate() {
            c |= self.px[(i as isize + o) as usize] << k;
        }
        c
    }
}

/// Thins `mask` to a 1-pixel-wide 8-connected skeleton (Yokoi's method, see the module).
///
/// O(foreground pixels × iterations); the iterations are about half the widest stroke.
pub fn yokoi_thin(mask: &BinaryImage) -> BinaryImage {
    let table = deletable_table();
    let mut p = Padded::new(mask);
    let w = p.w;
    // Live foreground pixels in raster order (padded indices).
    let mut live: Vec<usize> = (0..mask.height)
        .flat_map(|y| (0..mask.width).map(move |x| (y + 1) * w + x + 1))
        .filter(|&i| p.px[i] != 0)
        .collect();
    let mut candidates = Vec::with_capacity(live.len());
    loop {
        let mut changed = false;
        // Forward scan: upper/lower surface pixels (N or S is background); then reverse
        // scan: left/right surface pixels (W or E is background).
        for (vertical, forward) in [(true, true), (false, false)] {
            let (a, b) = if vertical {
                (p.off[2], p.off[6])
            } else {
                (p.off[4], p.off[0])
            };
            candidates.clear();
            let surface = |i: usize| {
                p.px[(i as isize + a) as usize] == 0 || p.px[(i as isize + b) as usize] == 0
            };
            if forward {
                candidates.extend(live.iter().copied().filter(|&i| surface(i)));
            } else {
                candidates.extend(live.iter().rev().copied().filter(|&i| surface(i)));
            }
            for &i in &candidates {
                if table[p.code(i) as usize] {
                    p.px[i] = 0;
                    changed = true;
                }
            }
        }
        live.retain(|&i| p.px[i] != 0);
        if !changed {
            break;
        }
    }
    let mut out = BinaryImage::new(mask.width, mask.height);
    for i in live {
        let (x, y) = (i % w - 1, i / w - 1);
        out.pixels[y * mask.width + x] = true;
    }
    out
}

/// Number of foreground 8-neighbours of `(x, y)` (`N₈` of paper §2.2).
pub fn neighbour_count(img: &BinaryImage, x: usize, y: usize) -> u32 {
    OFFSETS
        .iter()
        .filter(|(dx, dy)| img.get(x as i64 + dx, y as i64 + dy))
        .count() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn components(img: &BinaryImage) -> usize {
        let mut seen = vec![false; img.pixels.len()];
        let mut n = 0;
        for s in 0..img.pixels.len() {
            if !img.pixels[s] || seen[s] {
                continue;
            }
            n += 1;
            let mut stack = vec![s];
            seen[s] = true;
            while let Some(i) = stack.pop() {
                let (x, y) = ((i % img.width) as i64, (i / img.width) as i64);
                for (dx, dy) in OFFSETS {
                    if img.get(x + dx, y + dy) {
                        let j = (y + dy) as usize * img.width + (x + dx) as usize;
                        if !seen[j] {
                            seen[j] = true;
                            stack.push(j);
                        }
                    }
                }
            }
        }
        n
    }

    #[test]
    fn connectivity_number_examples() {
        assert_eq!(connectivity_number_8(0), 0); // isolated
        assert_eq!(connectivity_number_8(0b0000_0001), 1); // end point
        assert_eq!(connectivity_number_8(0b0001_0001), 2); // E and W: a line pixel
        assert_eq!(connectivity_number_8(0xff), 0); // interior
        assert_eq!(connectivity_number_8(0b0000_0111), 1); // E, NE, N: corner of a blob
    }

    #[test]
    fn thick_shapes_thin_to_one_pixel_keeping_topology() {
        // A thick ring and a thick bar.
        let (w, h) = (60, 40);
        let mut m = BinaryImage::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f64 - 18.0, y as f64 - 20.0);
                let r = (dx * dx + dy * dy).sqrt();
                let ring = (8.0..14.0).contains(&r);
                let bar = (36..56).contains(&x) && (15..22).contains(&y);
                m.pixels[y * w + x] = ring || bar;
            }
        }
        let s = yokoi_thin(&m);
        assert_eq!(components(&s), 2);
        // No 2×2 block survives, nothing is deletable any more.
        for y in 0..h - 1 {
            for x in 0..w - 1 {
                let block = [(0, 0), (1, 0), (0, 1), (1, 1)]
                    .iter()
                    .all(|(a, b)| s.pixels[(y + b) * w + x + a]);
                assert!(!block, "2×2 block at {x},{y}");
            }
        }
        assert_eq!(yokoi_thin(&s), s);
        // The ring keeps its hole: background inside the ring stays separate from outside.
        assert!(!s.get(18, 20));
        let ring_px = (0..w * h).filter(|&i| s.pixels[i] && i % w < 33).count();
        assert!(ring_px > 40, "{ring_px}");
        // The bar thins to a horizontal line at its middle row, ends kept near the bar ends.
        let bar: Vec<usize> = (0..w * h).filter(|&i| s.pixels[i] && i % w >= 34).collect();
        let xs: Vec<usize> = bar.iter().map(|i| i % w).collect();
        assert!(
            *xs.iter().min().unwrap() <= 39 && *xs.iter().max().unwrap() >= 52,
            "{xs:?}"
        );
        assert!(bar.iter().all(|i| (16..=20).contains(&(i / w))));
    }
}
