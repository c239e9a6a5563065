//! Window matching scores for every disparity of a row, in O(1) per pixel and disparity
//! (the stereo fruit-tree paper §3, eqs. 1–3).
//!
//! The per-window means and deviations come from integral images; the cross term of each
//! disparity (Σ L·R, Σ |L − R| or Σ (L − R)²) from running sums: a column sum over the
//! window's rows, updated by one row in and one row out per image row, then a prefix sum
//! along the row. All sums are exact integers (`u32`, wrapping arithmetic whose window
//! differences are exact because every window sum fits 32 bits for windows up to 181²).

use super::params::MatchMeasure;
use crate::imaging::IntegralImage;

/// Per-pixel statistics of the `(2n+1)²` window centred on each pixel (zero where the window
/// leaves the image).
pub(crate) struct WindowStats {
    /// Σ (I − offset) over the window.
    pub sum: Vec<f32>,
    /// `1 / sqrt(N·ΣI² − (ΣI)²)`, 0 for a flat window (N = window pixels).
    pub inv_norm: Vec<f32>,
    /// Grey-level standard deviation of the window.
    pub std: Vec<f32>,
}

impl WindowStats {
    /// Statistics of `pixels` (`width × height`), sums taken of `I − offset`.
    pub(crate) fn new(pixels: &[u8], width: usize, height: usize, half: usize, offset: u8) -> Self {
        let n = width * height;
        let (mut sum, mut inv_norm, mut std) = (vec![0f32; n], vec![0f32; n], vec![0f32; n]);
        let side = 2 * half + 1;
        let Some(ii) = IntegralImage::new(pixels, width, height) else {
            return WindowStats { sum, inv_norm, std };
        };
        if side > width || side > height {
            return WindowStats { sum, inv_norm, std };
        }
        let count = (side * side) as i64;
        let (t, tq) = ii.tables();
        let stride = width + 1;
        for y in half..height - half {
            // Rows y − n .. y + n of the tables: corners at (y0, y1) × (x0, x1).
            let (r0, r1) = ((y - half) * stride, (y + half + 1) * stride);
            for x in half..width - half {
                let (c0, c1) = (x - half, x + half + 1);
                let s = (t[r1 + c1] + t[r0 + c0] - t[r0 + c1] - t[r1 + c0]) as i64;
                let q = (tq[r1 + c1] + tq[r0 + c0] - tq[r0 + c1] - tq[r1 + c0]) as i64;
                let i = y * width + x;
                sum[i] = (s - count * offset as i64) as f32;
                // N·ΣI² − (ΣI)², exact in i64 for windows up to 181².
                let nvar = (count * q - s * s).max(0) as f64;
                let root = nvar.sqrt();
                inv_norm[i] = if nvar > 0.0 { (1.0 / root) as f32 } else { 0.0 };
                std[i] = (root / count as f64) as f32;
            }
        }
        WindowStats { sum, inv_norm, std }
    }
}

/// The images and window statistics a band of rows is scored from.
pub(crate) struct Matcher<'a> {
    pub left: &'a [u8],
    pub right: &'a [u8],
    pub width: usize,
    pub height: usize,
    pub half: usize,
    pub d_min: usize,
    /// Number of disparities `d_max − d_min + 1`.
    pub count: usize,
    pub measure: MatchMeasure,
    /// Grey level subtracted from both images in the NCC cross term (zero-mean NCC does
    /// not change; the sums stay small enough to be exact in `f32`).
    pub offset: u8,
    /// Left statistics (always: texture validation needs them).
    pub left_stats: &'a WindowStats,
    /// Right statistics (NCC only).
    pub right_stats: Option<&'a WindowStats>,
}

trait Term {
    /// Pixel term of grey values `a`, `b` (`off` = [`Matcher::offset`]); signed results
    /// are stored two's-complement and summed wrapping.
    fn term(a: u8, b: u8, off: i32) -> u32;
}
struct Product;
struct AbsDiff;
struct SqDiff;
impl Term for Product {
    #[inline(always)]
    fn term(a: u8, b: u8, off: i32) -> u32 {
        ((a as i32 - off) * (b as i32 - off)) as u32
    }
}
impl Term for AbsDiff {
    #[inline(always)]
    fn term(a: u8, b: u8, _off: i32) -> u32 {
        (a as i32 - b as i32).unsigned_abs()
    }
}
impl Term for SqDiff {
    #[inline(always)]
    fn term(a: u8, b: u8, _off: i32) -> u32 {
        let d = a as i32 - b as i32;
        (d * d) as u32
    }
}

/// Running state of one band: the column sums of every disparity and the score rows.
pub(crate) struct RowScorer<'m, 'a> {
    m: &'m Matcher<'a>,
    /// `colsum[k·W + x]`: Σ over the window's rows of the pixel term at disparity
    /// `d_min + k`, for `x ≥ d`.
    colsum: Vec<u32>,
    prefix: Vec<u32>,
    window: Vec<u32>,
    /// Row whose window the column sums currently hold.
    row: Option<usize>,
}

impl<'m, 'a> RowScorer<'m, 'a> {
    pub(crate) fn new(m: &'m Matcher<'a>) -> Self {
        RowScorer {
            m,
            colsum: vec![0; m.count * m.width],
            prefix: vec![0; m.width + 1],
            window: vec![0; m.width],
            row: None,
        }
    }

    /// Writes the scores of image row `y` (`half ≤ y < height − half`) into `scores`
    /// (`count · W`, disparity-major: `scores[k·W + x]` is the similarity, higher is
    /// better, of left pixel `x` at disparity `d_min + k`). Entries where a window leaves
    /// either image are not written: callers fill them with `−∞` once. Consecutive rows
    /// cost O(W) per disparity; any other row restarts the column sums.
    pub(crate) fn score_row(&mut self, y: usize, scores: &mut [f32]) {
        match self.m.measure {
            MatchMeasure::Ncc => self.score_row_with::<Product>(y, scores),
            MatchMeasure::Sad => self.score_row_with::<AbsDiff>(y, scores),
            MatchMeasure::Ssd => self.score_row_with::<SqDiff>(y, scores),
        }
    }

    fn score_row_with<T: Term>(&mut self, y: usize, scores: &mut [f32]) {
        let m = self.m;
        let (w, h) = (m.width, m.half);
        debug_assert!(y >= h && y + h < m.height && scores.len() == m.count * w);
        let row = |img: &'a [u8], y: usize| &img[y * w..(y + 1) * w];
        let off = m.offset as i32;
        if self.row.is_some_and(|r| r + 1 == y) {
            let (yin, yout) = (y + h, y - h - 1);
            for k in 0..m.count {
                let d = m.d_min + k;
                if d >= w {
                    break;
                }
                let col = &mut self.colsum[k * w + d..(k + 1) * w];
                let (la, ra) = (&row(m.left, yin)[d..], &row(m.right, yin)[..w - d]);
                let (lo, ro) = (&row(m.left, yout)[d..], &row(m.right, yout)[..w - d]);
                for ((((c, &a), &b), &e), &f) in col.iter_mut().zip(la).zip(ra).zip(lo).zip(ro) {
                    *c = c
                        .wrapping_add(T::term(a, b, off))
                        .wrapping_sub(T::term(e, f, off));
                }
            }
        } else {
            self.colsum.fill(0);
            for yy in y - h..=y + h {
                for k in 0..m.count {
                    let d = m.d_min + k;
                    if d >= w {
                        break;
                    }
                    let col = &mut self.colsum[k * w + d..(k + 1) * w];
                    let (la, ra) = (&row(m.left, yy)[d..], &row(m.right, yy)[..w - d]);
                    for ((c, &a), &b) in col.iter_mut().zip(la).zip(ra) {
                        *c = c.wrapping_add(T::term(a, b, off));
                    }
                }
            }
        }
        self.row = Some(y);
        let n_px = ((2 * h + 1) * (2 * h + 1)) as f32;
        for k in 0..m.count {
            let d = m.d_min + k;
            // Left pixels whose window and matching right window both lie inside.
            let (x0, x1) = (d + h, w.saturating_sub(h));
            if x0 >= x1 {
                continue;
            }
            let col = &self.colsum[k * w + d..(k + 1) * w];
            // prefix[j] = Σ col[0..j], col[j] belonging to left pixel x = d + j.
            self.prefix[0] = 0;
            let mut acc = 0u32;
            for (p, &c) in self.prefix[1..].iter_mut().zip(col) {
                acc = acc.wrapping_add(c);
                *p = acc;
            }
            // Window of x covers col indices x − h − d ..= x + h − d.
            let span = x1 - x0;
            let win = &mut self.window[..span];
            let (hi, lo) = (&self.prefix[x0 + h + 1 - d..], &self.prefix[x0 - h - d..]);
            for ((o, &a), &b) in win.iter_mut().zip(hi).zip(lo) {
                *o = a.wrapping_sub(b);
            }
            let out = &mut scores[k * w + x0..k * w + x1];
            match (m.measure, m.right_stats) {
                (MatchMeasure::Ncc, Some(rs)) => {
                    let ls = m.left_stats;
                    let (il, ir) = (y * w + x0, y * w + x0 - d);
                    let (sl, nl) = (&ls.sum[il..il + span], &ls.inv_norm[il..il + span]);
                    let (sr, nr) = (&rs.sum[ir..ir + span], &rs.inv_norm[ir..ir + span]);
                    for (((((o, &s), &a), &b), &ia), &ib) in out
                        .iter_mut()
                        .zip(win.iter())
                        .zip(sl)
                        .zip(sr)
                        .zip(nl)
                        .zip(nr)
                    {
                        // Exact for prefiltered images (|I − offset| ≤ cap): every
                        // product stays below 2²⁴.
                        let num = n_px * s as i32 as f32 - a * b;
                        *o = num * ia * ib;
                    }
                }
                _ => {
                    let scale = -1.0 / n_px;
                    for (o, &s) in out.iter_mut().zip(win.iter()) {
                        *o = s as f32 * scale;
                    }
                }
            }
        }
    }
}

/// Brute-force score of left pixel `(x, y)` at disparity `d` straight from eqs. 1–3, for
/// tests. `None` when a window leaves an image.
#[cfg(test)]
pub(crate) fn brute_force_score(m: &Matcher, x: usize, y: usize, d: usize) -> Option<f64> {
    let (w, h) = (m.width, m.half as i64);
    if x < d + m.half || x + m.half >= w || y < m.half || y + m.half >= m.height {
        return None;
    }
    let mut pairs = Vec::new();
    for j in -h..=h {
        for i in -h..=h {
            let (yy, xl) = ((y as i64 + j) as usize, (x as i64 + i) as usize);
            pairs.push((m.left[yy * w + xl] as f64, m.right[yy * w + xl - d] as f64));
        }
    }
    let n = pairs.len() as f64;
    Some(match m.measure {
        MatchMeasure::Sad => -pairs.iter().map(|(a, b)| (a - b).abs()).sum::<f64>() / n,
        MatchMeasure::Ssd => -pairs.iter().map(|(a, b)| (a - b).powi(2)).sum::<f64>() / n,
        MatchMeasure::Ncc => {
            let ml = pairs.iter().map(|p| p.0).sum::<f64>() / n;
            let mr = pairs.iter().map(|p| p.1).sum::<f64>() / n;
            let sl = (pairs.iter().map(|p| (p.0 - ml).powi(2)).sum::<f64>() / n).sqrt();
            let sr = (pairs.iter().map(|p| (p.1 - mr).powi(2)).sum::<f64>() / n).sqrt();
            if sl == 0.0 || sr == 0.0 {
                0.0
            } else {
                pairs
                    .iter()
                    .map(|(a, b)| (a - ml) / sl * (b - mr) / sr)
                    .sum::<f64>()
                    / n
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn running_sums_match_brute_force_for_every_measure() {
        let (w, h) = (40usize, 19usize);
        let mut s = 99u32;
        let mut rnd = || {
            s = s.wrapping_mul(1103515245).wrapping_add(12345);
            (s >> 16) as u8
        };
        let left: Vec<u8> = (0..w * h).map(|_| rnd()).collect();
        let mut right: Vec<u8> = (0..w * h).map(|_| rnd()).collect();
        // A flat patch in the right image: NCC must give 0 there, not NaN.
        for y in 2..9 {
            for x in 3..12 {
                right[y * w + x] = 77;
            }
        }
        for measure in [MatchMeasure::Ncc, MatchMeasure::Sad, MatchMeasure::Ssd] {
            let half = 2;
            let ls = WindowStats::new(&left, w, h, half, 128);
            let rs = WindowStats::new(&right, w, h, half, 128);
            let m = Matcher {
                left: &left,
                right: &right,
                width: w,
                height: h,
                half,
                d_min: 3,
                count: 9,
                measure,
                offset: 128,
                left_stats: &ls,
                right_stats: Some(&rs),
            };
            let mut scorer = RowScorer::new(&m);
            let mut scores = vec![f32::NEG_INFINITY; m.count * w];
            // Rows in order (running updates) and one jump (restart).
            for y in (half..h - half).chain([5, 6, 3]) {
                scorer.score_row(y, &mut scores);
                for k in 0..m.count {
                    for x in 0..w {
                        let got = scores[k * w + x];
                        match brute_force_score(&m, x, y, m.d_min + k) {
                            None => assert_eq!(got, f32::NEG_INFINITY),
                            Some(want) => assert!(
                                (got as f64 - want).abs() < 1e-4 * want.abs().max(1.0),
                                "{measure:?} y {y} x {x} k {k}: {got} vs {want}"
                            ),
                        }
                    }
                }
            }
        }
    }
}
