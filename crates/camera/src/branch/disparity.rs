//! Disparity map by window matching with validation (the stereo fruit-tree paper §3).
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
pub fn compute_disparity(
    left: &GrayImage,
    right: &GrayImage,
    p: &DisparityParams,
) -> Result<DisparityMap> {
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
    // Prefiltered grey levels centre on the cap, raw ones on mid-grey.
    let offset = p.prefilter_cap.filter(|&c| c > 0).unwrap_or(128);
    let ls = WindowStats::new(left.as_raw(), w, h, half, offset);
    let rs = (p.measure == MatchMeasure::Ncc)
        .then(|| WindowStats::new(right.as_raw(), w, h, half, offset));
    let m = Matcher {
        left: left.as_raw(),
        right: right.as_raw(),
        width: w,
        height: h,
        half,
        d_min: p.d_min as usize,
        count: (p.d_max - p.d_min + 1) as usize,
        measure: p.measure,
        offset,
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
    let specks = filter_speckles(
        &mut disparity_px,
        w,
        h,
        p.speckle_min_region_px,
        p.speckle_max_step_px,
    );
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
            for r in [
                y.checked_sub(s).filter(|&r| r >= half),
                Some(y + s).filter(|&r| r + half < h),
            ]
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
                // f32::max keeps LLVM from turning the select into predicated stores.
                *bk = if s > *b { kk } else { *bk };
                *b = b.max(s);
            }
        }
        // Second-best peak: the best local maximum more than 1 px from the winner (a
        // broad winning peak is not ambiguous; a distinct rival peak is).
        for k in 0..count {
            let (prev, next) = (row(k.saturating_sub(1)), row((k + 1).min(count - 1)));
            let kk = k as u32;
            for ((((s2, &bk), &s), &a), &c) in self
                .second
                .iter_mut()
                .zip(&self.best_k)
                .zip(row(k))
                .zip(prev)
                .zip(next)
            {
                let peak = (s >= a) & (s >= c) & (kk.abs_diff(bk) > 1);
                let cand = if peak { s } else { f32::NEG_INFINITY };
                *s2 = s2.max(cand);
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
                for ((b, bk), &s) in self
                    .right_best
                    .iter_mut()
                    .zip(self.right_k.iter_mut())
                    .zip(shifted)
                {
                    // f32::max keeps LLVM from turning the select into predicated stores.
                    *bk = if s > *b { kk } else { *bk };
                    *b = b.max(s);
                }
            }
        }
        let ncc = m.measure == MatchMeasure::Ncc;
        #[allow(clippy::needless_range_loop)] // x indexes six per-row arrays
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
            // Near the left border the range is cut at x − n; a best at the cut may stand
            // for a true disparity beyond it.
            if k + 1 < count && d + 1 + m.half > x {
                st.border += 1;
                continue;
            }
            if let Some(max_diff) = p.left_right_max_diff {
                let kr = self.right_k[x - d] as i64;
                if self.right_best[x - d] == f32::NEG_INFINITY
                    || (kr - k as i64).unsigned_abs() > max_diff as u64
                {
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

#[cfg(test)]
pub(crate) mod tests {
    use super::super::synthetic::{cylinder_pair, texture, SyntheticPair};
    use super::*;

    #[test]
    fn cylinder_disparity_is_within_half_a_pixel_on_valid_pixels() {
        let SyntheticPair {
            left: l,
            right: r,
            disparity_px: truth,
            mask,
        } = cylinder_pair(200, 120, [(60.0, 10.0), (190.0, 110.0)], 9.0, 70, 52);
        // Wall pixels hidden from the right camera by the branch.
        let occluded = |x: usize, y: usize| {
            let xs = x as i64 - 52 + 70;
            truth[y * 200 + x] == 52.0
                && (0..200).contains(&xs)
                && mask.get_pixel(xs as u32, y as u32).0[0] > 0
        };
        for measure in [MatchMeasure::Ncc, MatchMeasure::Sad, MatchMeasure::Ssd] {
            let p = DisparityParams {
                measure,
                ..Default::default()
            };
            let map = compute_disparity(&l, &r, &p).unwrap();
            let s = map.stats;
            assert_eq!(
                s.valid
                    + s.border
                    + s.low_texture
                    + s.low_similarity
                    + s.ambiguous
                    + s.inconsistent
                    + s.speckle,
                200 * 120
            );
            // Windows that straddle the silhouette or hold occluded wall can lock onto the
            // other surface (the paper's method has no remedy for that); everywhere else
            // every valid pixel is within 0.5 px.
            let (w, h, half) = (200usize, 120usize, p.half_window());
            let straddles = |x: usize, y: usize| {
                let t = truth[y * w + x];
                (y.saturating_sub(half)..(y + half + 1).min(h)).any(|yy| {
                    (x.saturating_sub(half)..(x + half + 1).min(w))
                        .any(|xx| truth[yy * w + xx] != t || occluded(xx, yy))
                })
            };
            let (mut valid, mut off, mut off_inside) = (0, 0, 0);
            for (i, (d, t)) in map.disparity_px.iter().zip(&truth).enumerate() {
                if d.is_finite() {
                    valid += 1;
                    let bad = (d - t).abs() > 0.5;
                    off += bad as usize;
                    off_inside += (bad && !straddles(i % w, i / w)) as usize;
                }
            }
            assert!(valid > w * h / 2, "{measure:?}: only {valid} valid");
            assert_eq!(
                off_inside, 0,
                "{measure:?}: {off_inside} valid pixels off by > 0.5 px"
            );
            assert!(
                off * 100 < valid * 4,
                "{measure:?}: {off} of {valid} off near the silhouette"
            );
        }
    }

    #[test]
    fn subpixel_recovers_a_fractional_shift() {
        // Right image = left shifted by 60.4 px (linear interpolation of smooth texture).
        let (w, h) = (160u32, 40u32);
        let l = GrayImage::from_fn(w, h, |x, y| {
            image::Luma([texture(5, x as i64, y as i64) as u8])
        });
        let r = GrayImage::from_fn(w, h, |x, y| {
            let xs = x as f64 + 60.4;
            let (x0, f) = (xs.floor() as i64, xs.fract());
            let v = texture(5, x0, y as i64) * (1.0 - f) + texture(5, x0 + 1, y as i64) * f;
            image::Luma([v.round() as u8])
        });
        let p = DisparityParams {
            d_min: 48,
            d_max: 72,
            prefilter_cap: None,
            ..Default::default()
        };
        let map = compute_disparity(&l, &r, &p).unwrap();
        let valid: Vec<f32> = map
            .disparity_px
            .iter()
            .copied()
            .filter(|d| d.is_finite())
            .collect();
        assert!(valid.len() > 1000);
        let mean = valid.iter().sum::<f32>() / valid.len() as f32;
        assert!((mean - 60.4).abs() < 0.15, "{mean}");
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let a = GrayImage::new(100, 50);
        let b = GrayImage::new(101, 50);
        let p = DisparityParams::default();
        let err = |l: &GrayImage, r: &GrayImage, p: &DisparityParams| {
            compute_disparity(l, r, p)
                .map(|_| ())
                .unwrap_err()
                .to_string()
        };
        let e = err(&a, &b, &p);
        assert!(e.contains("100×50") && e.contains("101×50"), "{e}");
        for (d_min, d_max) in [(96, 96), (97, 96)] {
            let e = err(
                &a,
                &a,
                &DisparityParams {
                    d_min,
                    d_max,
                    ..p.clone()
                },
            );
            assert!(e.contains("d_min"), "{e}");
        }
        for window in [0, 1, 14] {
            let e = err(
                &a,
                &a,
                &DisparityParams {
                    window,
                    ..p.clone()
                },
            );
            assert!(e.contains("window"), "{e}");
        }
        let small = GrayImage::new(120, 11);
        let e = err(&small, &small, &p);
        assert!(e.contains("larger than"), "{e}");
        // Range beyond the image width, and a 1×1 image.
        let narrow = GrayImage::new(60, 50);
        let e = err(&narrow, &narrow, &p);
        assert!(e.contains("no pixel to match"), "{e}");
        let tiny = GrayImage::new(1, 1);
        assert!(compute_disparity(&tiny, &tiny, &p).is_err());
        // A flat pair is valid input: every pixel is rejected, none matched.
        let flat = GrayImage::from_pixel(200, 40, image::Luma([90]));
        let m = compute_disparity(&flat, &flat, &p).unwrap();
        assert_eq!(m.stats.valid, 0);
    }
}
