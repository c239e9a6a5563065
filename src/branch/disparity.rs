//! Disparity map by window matching with validation (paper 002 §3).
//!
//! For each left pixel the best disparity in `[d_min, d_max]` maximises the window score
//! ([`super::cost`]); the match is then validated — texture (window σ), similarity
//! threshold (NCC), uniqueness (second-best peak more than 1 px away), optional
//! left–right consistency — and refined to sub-pixel by a parabola. Rows are processed in
//! bands, one per rayon thread; each band keeps its running sums from row to row.

use super::cost::{Matcher, RowScorer, WindowStats};
use super::params::{DisparityParams, MatchMeasure};
use super::prefilter::xsobel_clipped;
use super::speckle::filter_speckles;
use crate::{Error, Result};
use image::GrayImage;
use rayon::prelude::*;

/// A disparity map in pixels of the left image; invalid pixels are `+∞`.
#[derive(Debug, Clone, PartialEq)]
pub struct DisparityMap {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major disparities (left pixel `x` matches right pixel `x − d`), pixels.
    pub disparity_px: Vec<f32>,
    /// Why pixels were rejected.
    pub stats: DisparityStats,
}

impl DisparityMap {
    /// Disparity at `(x, y)`, `None` when invalid or outside.
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        Some(self.disparity_px[y * self.width + x]).filter(|d| d.is_finite())
    }

    /// Fraction of pixels with a valid disparity.
    pub fn density(&self) -> f64 {
        self.stats.valid as f64 / (self.width * self.height).max(1) as f64
    }
}

/// Pixel counts by outcome; they add up to `width · height`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct DisparityStats {
    /// Valid matches.
    pub valid: usize,
    /// No disparity of the range fits the window inside both images.
    pub border: usize,
    /// Texture validation failed (left window σ too low).
    pub low_texture: usize,
    /// Best NCC below the similarity threshold.
    pub low_similarity: usize,
    /// Uniqueness validation failed.
    pub ambiguous: usize,
    /// Left–right consistency failed.
    pub inconsistent: usize,
    /// Removed by the speckle filter.
    pub speckle: usize,
}

impl DisparityStats {
    fn add(&mut self, o: &DisparityStats) {
        self.valid += o.valid;
        self.border += o.border;
        self.low_texture += o.low_texture;
        self.low_similarity += o.low_similarity;
        self.ambiguous += o.ambiguous;
        self.inconsistent += o.inconsistent;
        self.speckle += o.speckle;
    }
}

/// Computes the disparity map of a rectified grey pair, left image as reference.
///
/// Errors when the images differ in size, the parameters are invalid
/// ([`DisparityParams::validate`]), or the window or disparity range leave no pixel to
/// match.
pub fn compute_disparity(left: &GrayImage, right: &GrayImage, p: &DisparityParams) -> Result<DisparityMap> {
    p.validate()?;
    if left.dimensions() != right.dimensions() {
        return Err(Error::Input(format!(
            "left image is {}×{} but right image is {}×{}",
            left.width(),
            left.height(),
            right.width(),
            right.height()
        )));
    }
    let (w, h) = (left.width() as usize, left.height() as usize);
    let half = p.half_window();
    if p.window > w || p.window > h {
        return Err(Error::Input(format!(
            "matching window {} px is larger than the {w}×{h} image",
            p.window
        )));
    }
    if p.d_min as usize + p.window > w {
        return Err(Error::Input(format!(
            "disparity range from {} with a {} px window leaves no pixel to match in a {w} px wide image",
            p.d_min, p.window
        )));
    }
    let filtered = p
        .prefilter_cap
        .map(|cap| (xsobel_clipped(left, cap), xsobel_clipped(right, cap)));
    let (left, right) = match &filtered {
        Some((l, r)) => (l, r),
        None => (left, right),
    };
    let ls = WindowStats::new(left.as_raw(), w, h, half);
    let rs = (p.measure == MatchMeasure::Ncc).then(|| WindowStats::new(right.as_raw(), w, h, half));
    let m = Matcher {
        left: left.as_raw(),
        right: right.as_raw(),
        width: w,
        height: h,
        half,
        d_min: p.d_min as usize,
        count: (p.d_max - p.d_min + 1) as usize,
        measure: p.measure,
        left_stats: &ls,
        right_stats: rs.as_ref(),
    };
    let mut disparity_px = vec![f32::INFINITY; w * h];
    let bands = rayon::current_num_threads().max(1);
    let band_rows = h.div_ceil(bands).max(1);
    let mut stats = disparity_px
        .par_chunks_mut(band_rows * w)
        .enumerate()
        .map(|(b, out)| match_band(&m, p, b * band_rows, out))
        .reduce(DisparityStats::default, |mut a, b| {
            a.add(&b);
            a
        });
    let specks = filter_speckles(&mut disparity_px, w, h, p.speckle_min_region_px, p.speckle_max_step_px);
    stats.valid -= specks;
    stats.speckle = specks;
    Ok(DisparityMap {
        width: w,
        height: h,
        disparity_px,
        stats,
    })
}

/// Matches the rows `y0 .. y0 + out.len() / W` into `out`.
///
/// Raw score rows go into a ring of `2s + 1` rows (`s` = window shift) so that each is
/// computed once; with `s > 0` the score of a pixel is the best of the nine windows shifted
/// by `{−s, 0, s}` in x and y (a window beside an occluding edge beats the centred one that
/// straddles it).
fn match_band(m: &Matcher, p: &DisparityParams, y0: usize, out: &mut [f32]) -> DisparityStats {
    let (w, h, half, count) = (m.width, m.height, m.half, m.count);
    let mut st = DisparityStats::default();
    let rows = out.len() / w;
    let (first, last) = (y0.max(half), (y0 + rows).min(h - half)); // valid rows [first, last)
    st.border += (rows - last.saturating_sub(first)) * w;
    if first >= last {
        return st;
    }
    let s = p.shift_px.min(half);
    let ring_len = 2 * s + 1;
    let plane = count * w;
    let mut ring = vec![f32::NEG_INFINITY; ring_len * plane];
    let mut agg = vec![f32::NEG_INFINITY; if s > 0 { plane } else { 0 }];
    let mut tmp = vec![f32::NEG_INFINITY; w];
    let mut scorer = RowScorer::new(m);
    let mut sel = Selector::new(w);
    let mut next_raw = first.saturating_sub(s).max(half);
    for y in first..last {
        let need = (y + s).min(h - half - 1);
        while next_raw <= need {
            let slot = next_raw % ring_len;
            scorer.score_row(next_raw, &mut ring[slot * plane..(slot + 1) * plane]);
            next_raw += 1;
        }
        let at = |r: usize| &ring[(r % ring_len) * plane..(r % ring_len + 1) * plane];
        let scores: &[f32] = if s == 0 {
            at(y)
        } else {
            agg.copy_from_slice(at(y));
            for r in [y.checked_sub(s).filter(|&r| r >= half), Some(y + s).filter(|&r| r + half < h)]
                .into_iter()
                .flatten()
            {
                for (a, &v) in agg.iter_mut().zip(at(r)) {
                    *a = if v > *a { v } else { *a };
                }
            }
            for row in agg.chunks_exact_mut(w) {
                tmp.copy_from_slice(row);
                let (c, l, r) = (&mut row[s..w - s], &tmp[..w - 2 * s], &tmp[2 * s..]);
                for ((o, &a), &b) in c.iter_mut().zip(l).zip(r) {
                    let m = if a > b { a } else { b };
                    *o = if m > *o { m } else { *o };
                }
                for x in (0..s).chain(w - s..w) {
                    let v = [x.checked_sub(s), Some(x + s).filter(|&i| i < w)]
                        .into_iter()
                        .flatten()
                        .fold(tmp[x], |m, i| m.max(tmp[i]));
                    row[x] = v;
                }
            }
            &agg
        };
        let r = y - y0;
        sel.select_row(m, p, scores, y, &mut out[r * w..(r + 1) * w], &mut st);
    }
    st
}

/// Per-row scratch of the winner-take-all search.
struct Selector {
    best: Vec<f32>,
    best_k: Vec<u32>,
    second: Vec<f32>,
    right_best: Vec<f32>,
    right_k: Vec<u32>,
}

impl Selector {
    fn new(w: usize) -> Self {
        Selector {
            best: vec![0.0; w],
            best_k: vec![0; w],
            second: vec![0.0; w],
            right_best: vec![0.0; w],
            right_k: vec![0; w],
        }
    }

    /// Picks, validates and refines the disparity of every pixel of row `y` from the
    /// disparity-major `scores`, writing `out` (one image row).
    fn select_row(
        &mut self,
        m: &Matcher,
        p: &DisparityParams,
        scores: &[f32],
        y: usize,
        out: &mut [f32],
        st: &mut DisparityStats,
    ) {
        let (w, count) = (m.width, m.count);
        let row = |k: usize| &scores[k * w..(k + 1) * w];
        self.best.fill(f32::NEG_INFINITY);
        self.second.fill(f32::NEG_INFINITY);
        for k in 0..count {
            let kk = k as u32;
            for ((b, bk), &s) in self.best.iter_mut().zip(self.best_k.iter_mut()).zip(row(k)) {
                let gt = s > *b;
                *b = if gt { s } else { *b };
                *bk = if gt { kk } else { *bk };
            }
        }
        // Second-best peak: the best local maximum more than 1 px from the winner (a
        // broad winning peak is not ambiguous; a distinct rival peak is).
        for k in 0..count {
            let (prev, next) = (row(k.saturating_sub(1)), row((k + 1).min(count - 1)));
            let kk = k as u32;
            for ((((s2, &bk), &s), &a), &c) in self.second.iter_mut().zip(&self.best_k).zip(row(k)).zip(prev).zip(next) {
                let take = (s >= a) & (s >= c) & (kk.abs_diff(bk) > 1) & (s > *s2);
                *s2 = if take { s } else { *s2 };
            }
        }
        if p.left_right_max_diff.is_some() {
            // Right-reference winner of right pixel xr: max over k of scores[k][xr + d].
            self.right_best.fill(f32::NEG_INFINITY);
            for k in 0..count {
                let d = m.d_min + k;
                if d >= w {
                    break;
                }
                let kk = k as u32;
                let shifted = &row(k)[d..];
                for ((b, bk), &s) in self.right_best.iter_mut().zip(self.right_k.iter_mut()).zip(shifted) {
                    let gt = s > *b;
                    *b = if gt { s } else { *b };
                    *bk = if gt { kk } else { *bk };
                }
            }
        }
        let ncc = m.measure == MatchMeasure::Ncc;
        for x in 0..w {
            let best = self.best[x];
            if best == f32::NEG_INFINITY {
                st.border += 1;
                continue;
            }
            if m.left_stats.std[y * w + x] < p.min_texture_std {
                st.low_texture += 1;
                continue;
            }
            if ncc && best < p.min_ncc {
                st.low_similarity += 1;
                continue;
            }
            // Costs: 1 − NCC, or mean |ΔI| / ΔI² (scores are their negatives).
            let cost = |s: f32| if ncc { 1.0 - s } else { -s };
            let second = self.second[x];
            if second > f32::NEG_INFINITY && cost(second) < cost(best) * (1.0 + p.uniqueness) {
                st.ambiguous += 1;
                continue;
            }
            let k = self.best_k[x] as usize;
            let d = m.d_min + k;
            if let Some(max_diff) = p.left_right_max_diff {
                let kr = self.right_k[x - d] as i64;
                if self.right_best[x - d] == f32::NEG_INFINITY || (kr - k as i64).unsigned_abs() > max_diff as u64 {
                    st.inconsistent += 1;
                    continue;
                }
            }
            let mut disp = d as f32;
            if p.subpixel && k > 0 && k + 1 < count {
                let (a, c) = (row(k - 1)[x], row(k + 1)[x]);
                let denom = a - 2.0 * best + c;
                if a.is_finite() && c.is_finite() && denom < 0.0 {
                    disp += (0.5 * (a - c) / denom).clamp(-0.5, 0.5);
                }
            }
            out[x] = disp;
            st.valid += 1;
        }
    }
}
