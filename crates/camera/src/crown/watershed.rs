//! Vincent–Soille watershed by sorting and FIFO flooding (Xu et al. §3.1.1, Sun et al. §2,
//! after L. Vincent and P. Soille, *Watersheds in digital spaces*, IEEE PAMI 13(6), 1991).
//!
//! Two steps, as the papers describe them:
//! 1. **Sorting**: the pixels are sorted by grey level (a counting sort, O(N + levels)).
//! 2. **Flooding**, level by level from low to high. The pixels of level `h` are masked;
//!    those touching an already labelled basin (or a watershed pixel) enter a FIFO queue and
//!    the level is flooded breadth-first, so that a plateau is shared between basins by
//!    geodesic distance; a pixel reached from two different basins becomes a watershed
//!    pixel. Masked pixels that no basin reached are new minima: each connected group gets a
//!    new label.
//!
//! The pixel update follows the corrected form given by Roerdink & Meijster (*The watershed
//! transform: definitions, algorithms and parallelization strategies*, 2000, Alg. 4.1): a
//! pixel first marked as watershed only because it touched a watershed pixel may still be
//! taken by a basin reached later at the same distance.
//!
//! No markers and no merging: every regional minimum yields a region. The papers want this
//! over-segmentation — it separates the bright and dark patches of a crown.

use crate::imaging::gradient::Gray16Image;
use crate::{Error, Result};
use image::GrayImage;

/// Label of a watershed (dam) pixel in [`Watershed::labels`].
pub const WATERSHED_LINE: u32 = 0;
/// Label of a pixel outside the mask in [`Watershed::labels`].
pub const OUTSIDE_MASK: u32 = u32::MAX;

/// Pixel neighbourhood used for flooding.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Connectivity {
    /// The 4 edge neighbours (scikit-image's default, `connectivity=1`).
    #[default]
    Four,
    /// The 8 edge and corner neighbours.
    Eight,
}

/// Result of [`watershed`]: one label per pixel, row-major.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Watershed {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// `1..=region_count` for basin pixels, [`WATERSHED_LINE`] for dams,
    /// [`OUTSIDE_MASK`] for pixels the mask excluded.
    pub labels: Vec<u32>,
    /// Number of catchment basins (regions).
    pub region_count: u32,
}

impl Watershed {
    /// Label of pixel `(x, y)`.
    pub fn label(&self, x: u32, y: u32) -> u32 {
        self.labels[y as usize * self.width as usize + x as usize]
    }
}

const INIT: i32 = -1;
const MASK: i32 = -2;
const WSHED: i32 = 0;
/// Label and distance of one pixel, side by side for cache locality.
#[derive(Clone, Copy)]
struct Cell {
    lab: i32,
    dist: u32,
}

/// Padding and out-of-mask pixels: never labelled, never queued.
const BORDER: i32 = i32::MIN;

/// Watershed of the relief `levels`, restricted to the pixels where `mask` is non-zero
/// (all pixels when `mask` is `None`).
///
/// Parameters: `levels` — the relief (the smoothed gradient); `mask` — same size as
/// `levels`; `connectivity` — flooding neighbourhood.
///
/// Returns the labelled image; errors when the mask size differs from the relief's.
///
/// # Examples
/// ```
/// use trunkline_camera::crown::watershed::{watershed, Connectivity, WATERSHED_LINE};
/// use trunkline_camera::imaging::gradient::Gray16Image;
/// // Two valleys separated by a one-pixel ridge.
/// let relief = Gray16Image::from_raw(5, 1, vec![0, 1, 5, 1, 0]).unwrap();
/// let ws = watershed(&relief, None, Connectivity::Four).unwrap();
/// assert_eq!(ws.labels, vec![1, 1, WATERSHED_LINE, 2, 2]);
/// assert_eq!(ws.region_count, 2);
/// ```
pub fn watershed(
    levels: &Gray16Image,
    mask: Option<&GrayImage>,
    connectivity: Connectivity,
) -> Result<Watershed> {
    let (w, h) = levels.dimensions();
    if let Some(m) = mask {
        if m.dimensions() != (w, h) {
            return Err(Error::Input(format!(
                "watershed mask is {}×{} but the relief is {w}×{h}",
                m.width(),
                m.height()
            )));
        }
    }
    let (wu, hu) = (w as usize, h as usize);
    // Work on a copy padded by one pixel of BORDER, so that neighbours are plain offsets.
    let pw = wu + 2;
    let np = pw * (hu + 2);
    let pad = |i: usize| (i / wu + 1) * pw + i % wu + 1;
    let im = levels.as_raw();
    let inside = |i: usize| mask.is_none_or(|m| m.as_raw()[i] != 0);
    let offsets: Vec<isize> = {
        let p = pw as isize;
        let mut o = vec![-p, -1, 1, p];
        if connectivity == Connectivity::Eight {
            o.extend([-p - 1, -p + 1, p - 1, p + 1]);
        }
        o
    };

    // Step 1: counting sort of the in-mask pixels by level.
    let mut hist = vec![0u32; usize::from(u16::MAX) + 2];
    for (i, &v) in im.iter().enumerate() {
        if inside(i) {
            hist[usize::from(v) + 1] += 1;
        }
    }
    for i in 1..hist.len() {
        hist[i] += hist[i - 1];
    }
    let total = hist[hist.len() - 1] as usize;
    let mut sorted = vec![0u32; total];
    let bounds = hist.clone(); // level v occupies sorted[bounds[v]..bounds[v + 1]]
    let mut cells = vec![
        Cell {
            lab: BORDER,
            dist: 0
        };
        np
    ];
    for (i, &v) in im.iter().enumerate() {
        if inside(i) {
            let slot = &mut hist[usize::from(v)];
            let p = pad(i);
            sorted[*slot as usize] = p as u32;
            *slot += 1;
            cells[p].lab = INIT;
        }
    }
    drop(hist);

    // Step 2: flooding. The FIFO of the paper, with its fictitious pixel separating
    // distance layers, is kept as two vectors: the current layer and the next one.
    let mut layer: Vec<u32> = Vec::with_capacity(1024);
    let mut next: Vec<u32> = Vec::with_capacity(1024);
    let mut curlab: i32 = 0;
    let nbr = |p: usize, o: isize| (p as isize + o) as usize;
    for level in 0..=usize::from(u16::MAX) {
        let (start, end) = (bounds[level] as usize, bounds[level + 1] as usize);
        if start == end {
            continue;
        }
        let this_level = &sorted[start..end];

        layer.clear();
        for &p in this_level {
            let p = p as usize;
            cells[p].lab = MASK;
            if offsets.iter().any(|&o| cells[nbr(p, o)].lab >= WSHED) {
                cells[p].dist = 1;
                layer.push(p as u32);
            }
        }
        let mut curdist = 1u32;
        while !layer.is_empty() {
            next.clear();
            for &p in &layer {
                let p = p as usize;
                let mut flag = false;
                for &o in &offsets {
                    let q = nbr(p, o);
                    let lq = cells[q].lab;
                    if cells[q].dist < curdist && lq >= WSHED {
                        // q belongs to a basin or is a watershed pixel.
                        if lq > 0 {
                            if cells[p].lab == MASK || (cells[p].lab == WSHED && flag) {
                                cells[p].lab = lq;
                            } else if cells[p].lab > 0 && cells[p].lab != lq {
                                cells[p].lab = WSHED;
                                flag = false;
                            }
                        } else if cells[p].lab == MASK {
                            cells[p].lab = WSHED;
                            flag = true;
                        }
                    } else if lq == MASK && cells[q].dist == 0 {
                        cells[q].dist = curdist + 1;
                        next.push(q as u32);
                    }
                }
            }
            std::mem::swap(&mut layer, &mut next);
            curdist += 1;
        }

        // New minima at this level.
        for &p in this_level {
            let p = p as usize;
            cells[p].dist = 0;
            if cells[p].lab == MASK {
                curlab += 1;
                cells[p].lab = curlab;
                next.clear();
                next.push(p as u32);
                while let Some(q) = next.pop() {
                    for &o in &offsets {
                        let r = nbr(q as usize, o);
                        if cells[r].lab == MASK {
                            cells[r].lab = curlab;
                            next.push(r as u32);
                        }
                    }
                }
            }
        }
    }

    let labels = (0..wu * hu)
        .map(|i| match cells[pad(i)].lab {
            BORDER | INIT => OUTSIDE_MASK,
            l if l > 0 => l as u32,
            _ => WATERSHED_LINE,
        })
        .collect();
    Ok(Watershed {
        width: w,
        height: h,
        labels,
        region_count: curlab as u32,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Neighbour indices of pixel `p` in a `w × h` grid.
    struct Neighbours {
        w: usize,
        h: usize,
        eight: bool,
    }

    impl Neighbours {
        #[inline]
        fn each(&self, p: usize, mut f: impl FnMut(usize)) {
            let (x, y) = (p % self.w, p / self.w);
            let (left, right, up, down) = (x > 0, x + 1 < self.w, y > 0, y + 1 < self.h);
            if up {
                f(p - self.w);
            }
            if left {
                f(p - 1);
            }
            if right {
                f(p + 1);
            }
            if down {
                f(p + self.w);
            }
            if self.eight {
                if up && left {
                    f(p - self.w - 1);
                }
                if up && right {
                    f(p - self.w + 1);
                }
                if down && left {
                    f(p + self.w - 1);
                }
                if down && right {
                    f(p + self.w + 1);
                }
            }
        }
    }

    fn relief(rows: &[&[u16]]) -> Gray16Image {
        let (w, h) = (rows[0].len() as u32, rows.len() as u32);
        Gray16Image::from_raw(w, h, rows.concat()).unwrap()
    }

    fn ws(rows: &[&[u16]], c: Connectivity) -> Vec<Vec<u32>> {
        let r = relief(rows);
        let out = watershed(&r, None, c).unwrap();
        out.labels
            .chunks(r.width() as usize)
            .map(|c| c.to_vec())
            .collect()
    }

    const L: u32 = WATERSHED_LINE;

    #[test]
    fn one_dimensional_ridges_and_plateaus() {
        // Odd plateau on the ridge: its middle pixel is equidistant → a dam.
        assert_eq!(
            ws(&[&[0, 2, 2, 2, 0]], Connectivity::Four),
            vec![vec![1, 1, L, 2, 2]]
        );
        // Even plateau: split in two halves by geodesic distance, no dam.
        assert_eq!(
            ws(&[&[0, 1, 2, 2, 1, 0]], Connectivity::Four),
            vec![vec![1, 1, 1, 2, 2, 2]]
        );
        // A minimum plateau is one region; labels follow the order of levels, then position.
        assert_eq!(
            ws(&[&[3, 3, 3, 7, 1, 1]], Connectivity::Four),
            vec![vec![2, 2, 2, L, 1, 1]]
        );
        // Ties between two minima at the same level: labelled in raster order.
        assert_eq!(ws(&[&[4, 9, 4]], Connectivity::Four), vec![vec![1, L, 2]]);
        // A flat image is one basin.
        assert_eq!(
            ws(&[&[5, 5], &[5, 5]], Connectivity::Eight),
            vec![vec![1, 1], vec![1, 1]]
        );
    }

    #[test]
    fn two_dimensional_basins_with_both_connectivities() {
        let rows: &[&[u16]] = &[
            &[0, 1, 3, 1, 0],
            &[1, 2, 3, 2, 1],
            &[3, 3, 3, 3, 3],
            &[1, 2, 3, 2, 1],
            &[0, 1, 3, 1, 0],
        ];
        let four = ws(rows, Connectivity::Four);
        assert_eq!(
            four,
            vec![
                vec![1, 1, L, 2, 2],
                vec![1, 1, L, 2, 2],
                vec![L, L, L, L, L],
                vec![3, 3, L, 4, 4],
                vec![3, 3, L, 4, 4],
            ]
        );
        // With 8-connectivity the four basins still split along the cross of 3s.
        let eight = ws(rows, Connectivity::Eight);
        assert_eq!(eight[0], vec![1, 1, L, 2, 2]);
        assert_eq!(eight[2][2], L);
        // Diagonal minima: one basin with 8-connectivity, two with 4.
        let diag: &[&[u16]] = &[&[0, 5], &[5, 0]];
        assert_eq!(
            watershed(&relief(diag), None, Connectivity::Eight)
                .unwrap()
                .region_count,
            1
        );
        assert_eq!(
            watershed(&relief(diag), None, Connectivity::Four)
                .unwrap()
                .region_count,
            2
        );
    }

    #[test]
    fn mask_excludes_pixels_and_size_is_checked() {
        let r = relief(&[&[0, 1, 5, 1, 0]]);
        let m = GrayImage::from_raw(5, 1, vec![255, 255, 255, 0, 255]).unwrap();
        let out = watershed(&r, Some(&m), Connectivity::Four).unwrap();
        assert_eq!(out.labels, vec![1, 1, 1, OUTSIDE_MASK, 2]);
        let bad = GrayImage::new(4, 1);
        assert!(matches!(
            watershed(&r, Some(&bad), Connectivity::Four),
            Err(Error::Input(_))
        ));
        let empty = watershed(&Gray16Image::new(0, 0), None, Connectivity::Four).unwrap();
        assert_eq!(empty.region_count, 0);
    }

    /// One region per regional minimum (a connected plateau with no lower neighbour), and
    /// every region is connected.
    #[test]
    fn invariants_on_a_noisy_relief() {
        let (w, h) = (40usize, 30usize);
        let data: Vec<u16> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64, (i / w) as f64);
                (50.0 + 20.0 * (x / 3.0).sin() * (y / 4.0).cos() + ((i * 7919) % 13) as f64) as u16
            })
            .collect();
        let r = Gray16Image::from_raw(w as u32, h as u32, data.clone()).unwrap();
        let out = watershed(&r, None, Connectivity::Four).unwrap();
        assert!(out.region_count > 5);
        assert!(out.labels.iter().all(|&l| l <= out.region_count));
        let nb = Neighbours { w, h, eight: false };
        // Regional minima by flood fill over equal-level plateaus.
        let mut seen = vec![false; w * h];
        let mut minima = 0;
        for s in 0..w * h {
            if seen[s] {
                continue;
            }
            let (mut stack, mut is_min) = (vec![s], true);
            seen[s] = true;
            while let Some(p) = stack.pop() {
                nb.each(p, |q| {
                    if data[q] < data[p] {
                        is_min = false;
                    } else if data[q] == data[p] && !seen[q] {
                        seen[q] = true;
                        stack.push(q);
                    }
                });
            }
            minima += usize::from(is_min);
        }
        assert_eq!(out.region_count as usize, minima);
        // Each label forms one 4-connected component.
        let mut comp = vec![false; w * h];
        let mut components = 0;
        for s in 0..w * h {
            let l = out.labels[s];
            if l == L || comp[s] {
                continue;
            }
            components += 1;
            let mut stack = vec![s];
            comp[s] = true;
            while let Some(p) = stack.pop() {
                nb.each(p, |q| {
                    if !comp[q] && out.labels[q] == l {
                        comp[q] = true;
                        stack.push(q);
                    }
                });
            }
        }
        assert_eq!(components, out.region_count as usize);
    }
}
