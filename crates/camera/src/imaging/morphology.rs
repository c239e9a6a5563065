//! Grey-level morphology: erosion, dilation, opening and closing (Xu et al. eq. 3).
//!
//! ```text
//! open(src, element)  = dilate(erode(src, element))
//! close(src, element) = erode(dilate(src, element))
//! ```
//!
//! The crown module smooths the Sobel gradient by an opening followed by a closing before
//! the watershed (Xu et al. §3.1.1 (ii), Sun et al. §2). Pixels outside the image are
//! ignored (as if padded with the operation's neutral value), so erosion never brightens,
//! dilation never darkens, opening ≤ src ≤ closing, and both are idempotent.
//!
//! The structuring element is flat and symmetric: a square or a digital disk, both given
//! by their radius (a radius-`r` element spans `2r + 1` pixels). Each is a stack of
//! horizontal runs; erosion is a 1D minimum along rows per run width followed by a
//! minimum over the element's rows — O(pixels · (2r + 1)) per distinct run width.

use image::{ImageBuffer, Luma, Primitive};

/// A flat, symmetric structuring element. In parameter files:
/// `{ shape = "square", radius = 1 }` or `{ shape = "disk", radius = 2 }`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum StructuringElement {
    /// `(2r + 1) × (2r + 1)` square; radius 0 is the identity.
    Square {
        /// Half side in pixels.
        radius: u32,
    },
    /// Digital disk `{(dx, dy) : dx² + dy² ≤ r²}`; radius 1 is the 4-neighbour cross.
    Disk {
        /// Radius in pixels.
        radius: u32,
    },
}

impl StructuringElement {
    /// Radius in pixels.
    pub fn radius(&self) -> u32 {
        match *self {
            StructuringElement::Square { radius } | StructuringElement::Disk { radius } => radius,
        }
    }

    /// Half width of the element's row at vertical offset `dy` (|dy| ≤ radius).
    fn half_width(&self, dy: i64) -> usize {
        match *self {
            StructuringElement::Square { radius } => radius as usize,
            StructuringElement::Disk { radius } => {
                let r2 = i64::from(radius) * i64::from(radius);
                let mut w = ((r2 - dy * dy) as f64).sqrt() as i64;
                while (w + 1) * (w + 1) + dy * dy <= r2 {
                    w += 1;
                }
                while w > 0 && w * w + dy * dy > r2 {
                    w -= 1;
                }
                w as usize
            }
        }
    }

    /// True when the offset `(dx, dy)` belongs to the element.
    pub fn contains(&self, dx: i64, dy: i64) -> bool {
        let r = i64::from(self.radius());
        dy.abs() <= r && dx.unsigned_abs() as usize <= self.half_width(dy)
    }
}

#[derive(Clone, Copy)]
enum Op {
    Min,
    Max,
}

impl Op {
    #[inline]
    fn pick<T: Ord>(self, a: T, b: T) -> T {
        match self {
            Op::Min => a.min(b),
            Op::Max => a.max(b),
        }
    }
}

/// 1D running extremum of `src` over `[x − w, x + w]` (clipped to the row) into `dst`.
fn run_1d<T: Copy + Ord>(src: &[T], dst: &mut [T], w: usize, op: Op) {
    let n = src.len();
    for (x, d) in dst.iter_mut().enumerate().take(n) {
        let lo = x.saturating_sub(w);
        let hi = (x + w).min(n - 1);
        *d = src[lo + 1..=hi].iter().fold(src[lo], |v, &s| op.pick(v, s));
    }
}

fn filter<T>(
    img: &ImageBuffer<Luma<T>, Vec<T>>,
    se: StructuringElement,
    op: Op,
) -> ImageBuffer<Luma<T>, Vec<T>>
where
    T: Primitive + Ord,
{
    let (w, h) = img.dimensions();
    let (wu, hu) = (w as usize, h as usize);
    if wu == 0 || hu == 0 || se.radius() == 0 {
        return img.clone();
    }
    let r = se.radius() as i64;
    let src = img.as_raw();
    // One row-filtered copy of the image per distinct run width.
    let mut widths: Vec<usize> = (-r..=r).map(|dy| se.half_width(dy)).collect();
    widths.sort_unstable();
    widths.dedup();
    let mut rowfilt: Vec<Vec<T>> = Vec::with_capacity(widths.len());
    for &hw in &widths {
        let mut out = src.clone();
        for (s, d) in src.chunks_exact(wu).zip(out.chunks_exact_mut(wu)) {
            run_1d(s, d, hw, op);
        }
        rowfilt.push(out);
    }
    let which: Vec<usize> = (-r..=r)
        .map(|dy| widths.binary_search(&se.half_width(dy)).unwrap_or(0))
        .collect();
    let mut out = src.clone();
    for y in 0..hu as i64 {
        let dst = &mut out[y as usize * wu..][..wu];
        let mut first = true;
        for dy in -r..=r {
            let yy = y + dy;
            if yy < 0 || yy >= hu as i64 {
                continue;
            }
            let row = &rowfilt[which[(dy + r) as usize]][yy as usize * wu..][..wu];
            if first {
                dst.copy_from_slice(row);
                first = false;
            } else {
                for (d, &s) in dst.iter_mut().zip(row) {
                    *d = op.pick(*d, s);
                }
            }
        }
    }
    ImageBuffer::from_raw(w, h, out).expect("buffer has width × height pixels")
}

/// Grey erosion: each pixel becomes the minimum over the element centred on it.
pub fn erode<T: Primitive + Ord>(
    img: &ImageBuffer<Luma<T>, Vec<T>>,
    se: StructuringElement,
) -> ImageBuffer<Luma<T>, Vec<T>> {
    filter(img, se, Op::Min)
}

/// Grey dilation: each pixel becomes the maximum over the element centred on it.
pub fn dilate<T: Primitive + Ord>(
    img: &ImageBuffer<Luma<T>, Vec<T>>,
    se: StructuringElement,
) -> ImageBuffer<Luma<T>, Vec<T>> {
    filter(img, se, Op::Max)
}

/// Opening `dilate(erode(src))` (eq. 3): removes bright details smaller than the element.
///
/// # Examples
/// ```
/// use trunkline_camera::imaging::morphology::{open, StructuringElement};
/// let mut img = image::GrayImage::from_pixel(5, 5, image::Luma([10]));
/// img.put_pixel(2, 2, image::Luma([99])); // a one-pixel bright spike
/// let o = open(&img, StructuringElement::Square { radius: 1 });
/// assert!(o.pixels().all(|p| p.0[0] == 10));
/// ```
pub fn open<T: Primitive + Ord>(
    img: &ImageBuffer<Luma<T>, Vec<T>>,
    se: StructuringElement,
) -> ImageBuffer<Luma<T>, Vec<T>> {
    dilate(&erode(img, se), se)
}

/// Closing `erode(dilate(src))` (eq. 3): fills dark details smaller than the element.
pub fn close<T: Primitive + Ord>(
    img: &ImageBuffer<Luma<T>, Vec<T>>,
    se: StructuringElement,
) -> ImageBuffer<Luma<T>, Vec<T>> {
    erode(&dilate(img, se), se)
}

/// The papers' smoothing: an opening followed by a closing (Xu et al. §3.1.1 (ii)).
pub fn open_close<T: Primitive + Ord>(
    img: &ImageBuffer<Luma<T>, Vec<T>>,
    se: StructuringElement,
) -> ImageBuffer<Luma<T>, Vec<T>> {
    close(&open(img, se), se)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::GrayImage;

    fn img(rows: &[&[u8]]) -> GrayImage {
        let (w, h) = (rows[0].len() as u32, rows.len() as u32);
        GrayImage::from_fn(w, h, |x, y| Luma([rows[y as usize][x as usize]]))
    }

    fn rows(i: &GrayImage) -> Vec<Vec<u8>> {
        i.as_raw()
            .chunks(i.width() as usize)
            .map(|r| r.to_vec())
            .collect()
    }

    /// Brute-force extremum over the element, outside pixels ignored.
    fn brute(i: &GrayImage, se: StructuringElement, min: bool) -> GrayImage {
        let r = i64::from(se.radius());
        let (w, h) = (i.width() as i64, i.height() as i64);
        GrayImage::from_fn(i.width(), i.height(), |x, y| {
            let mut best: Option<u8> = None;
            for dy in -r..=r {
                for dx in -r..=r {
                    let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                    if !se.contains(dx, dy) || xx < 0 || yy < 0 || xx >= w || yy >= h {
                        continue;
                    }
                    let v = i.get_pixel(xx as u32, yy as u32).0[0];
                    best = Some(match best {
                        None => v,
                        Some(b) if min => b.min(v),
                        Some(b) => b.max(v),
                    });
                }
            }
            Luma([best.unwrap()])
        })
    }

    #[test]
    fn hand_worked_square_erosion_and_dilation() {
        let a = img(&[&[5, 5, 5, 5], &[5, 1, 5, 5], &[5, 5, 5, 9]]);
        let sq = StructuringElement::Square { radius: 1 };
        assert_eq!(
            rows(&erode(&a, sq)),
            vec![vec![1, 1, 1, 5], vec![1, 1, 1, 5], vec![1, 1, 1, 5]]
        );
        assert_eq!(
            rows(&dilate(&a, sq)),
            vec![vec![5, 5, 5, 5], vec![5, 5, 9, 9], vec![5, 5, 9, 9]]
        );
        // Opening removes the bright corner spike; closing fills the dark pit.
        // (Every 3 × 3 window holding column 0 or 1 also holds the pit, so the opening
        // spreads the pit over them.)
        assert_eq!(rows(&open(&a, sq)), vec![vec![1, 1, 5, 5]; 3]);
        assert_eq!(
            rows(&close(&a, sq)),
            vec![vec![5, 5, 5, 5], vec![5, 5, 5, 5], vec![5, 5, 5, 9]]
        );
        assert_eq!(rows(&open_close(&a, sq)), vec![vec![1, 1, 5, 5]; 3]);
        // On a wider image the pit stays a pit and the spike goes.
        let b = img(&[
            &[5, 5, 5, 5, 5, 5, 5],
            &[5, 5, 5, 5, 5, 5, 5],
            &[5, 5, 5, 5, 5, 9, 5],
            &[5, 5, 5, 5, 5, 5, 5],
        ]);
        let ob = open(&b, sq);
        assert!(ob.pixels().all(|p| p.0[0] == 5));
        let mut c = b.clone();
        c.put_pixel(1, 1, Luma([0]));
        assert_eq!(close(&c, sq).get_pixel(1, 1).0[0], 5);
    }

    #[test]
    fn disk_one_is_the_cross_and_plateaus_survive() {
        let d1 = StructuringElement::Disk { radius: 1 };
        let cross: Vec<(i64, i64)> = (-1..=1)
            .flat_map(|dy| (-1..=1).map(move |dx| (dx, dy)))
            .filter(|&(dx, dy)| d1.contains(dx, dy))
            .collect();
        assert_eq!(cross, vec![(0, -1), (-1, 0), (0, 0), (1, 0), (0, 1)]);
        // A diagonal neighbour does not reach the centre through the cross.
        let a = img(&[&[0, 9, 9], &[9, 9, 9], &[9, 9, 9]]);
        assert_eq!(erode(&a, d1).get_pixel(1, 1).0[0], 9);
        assert_eq!(
            erode(&a, StructuringElement::Square { radius: 1 })
                .get_pixel(1, 1)
                .0[0],
            0
        );
        // A 3 × 3 plateau is an opening's fixed point under the 3 × 3 square.
        let p = img(&[
            &[0, 0, 0, 0, 0],
            &[0, 7, 7, 7, 0],
            &[0, 7, 7, 7, 0],
            &[0, 7, 7, 7, 0],
            &[0, 0, 0, 0, 0],
        ]);
        assert_eq!(open(&p, StructuringElement::Square { radius: 1 }), p);
        // Under the cross only the centre survives erosion, so the opening is a cross: the
        // plateau's corners are details smaller than the element.
        let o = open(&p, d1);
        let want = img(&[
            &[0, 0, 0, 0, 0],
            &[0, 0, 7, 0, 0],
            &[0, 7, 7, 7, 0],
            &[0, 0, 7, 0, 0],
            &[0, 0, 0, 0, 0],
        ]);
        assert_eq!(o, want);
    }

    #[test]
    fn matches_brute_force_and_laws_hold() {
        let a = GrayImage::from_fn(13, 9, |x, y| {
            Luma([((x * 53 + y * 29 + x * y * 7) % 251) as u8])
        });
        for se in [
            StructuringElement::Square { radius: 2 },
            StructuringElement::Disk { radius: 2 },
            StructuringElement::Disk { radius: 3 },
        ] {
            assert_eq!(erode(&a, se), brute(&a, se, true), "{se:?}");
            assert_eq!(dilate(&a, se), brute(&a, se, false), "{se:?}");
            let (o, c) = (open(&a, se), close(&a, se));
            for ((&ov, &av), &cv) in o.as_raw().iter().zip(a.as_raw()).zip(c.as_raw()) {
                assert!(ov <= av && av <= cv);
            }
            assert_eq!(open(&o, se), o, "opening is idempotent");
            assert_eq!(close(&c, se), c, "closing is idempotent");
        }
        let z = StructuringElement::Square { radius: 0 };
        assert_eq!(open_close(&a, z), a);
    }
}
