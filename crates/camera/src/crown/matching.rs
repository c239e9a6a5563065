//! Stage 3 — region matching by the local area correlation coefficient (Xu et al.
//! §3.1.2–3.1.3 and eqs. 5–7; Sun et al. §2 eq. 4).
//!
//! For each feature region of image 1 the window is the region's bounding box (its size,
//! centred on the rounded centroid). The window slides in image 2 only along the flight
//! direction `ê = (fu·Tx, fv·Ty)/‖·‖`, over the disparities `d ∈ [d_min, d_max]` (and
//! `±slack` pixels across it). The score of a position is
//!
//! ```text
//! c = Rc + Gc + Bc                                     (eq. 5)
//! Rc = Σ (R₁ − R̄₁)(R₂ − R̄₂) / (n √(δ²(R₁) δ²(R₂)))     (eq. 6, δ² of eq. 7)
//! ```
//!
//! so `c ∈ [−3, 3]`; a channel that is flat in either window contributes 0. The best
//! position is the match; `K = c₂ / c₁` compares the second-best *peak* (the best local
//! maximum of the score profile other than the winning one — the raw second-best value is
//! just the winner's neighbour) with the best, and the match is rejected when
//! `K > ratio_max`. With no other peak `K = 0`; a negative second peak counts as 0.
//! Regions whose best score is ≤ 0 get no match at all.

use super::correlation::{score_at, template, Planes};
use super::params::MatchParams;
use super::regions::FeatureRegion;
use crate::{Error, Result};
use image::RgbImage;
use rayon::prelude::*;

/// A region of image 1 and its best position in image 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionMatch {
    /// Id of the region of image 1.
    pub region_id: u32,
    /// Feature point in image 1 (the region centroid), column, pixels.
    pub u1: f64,
    /// Feature point in image 1, row, pixels.
    pub v1: f64,
    /// Matched point in image 2, column, pixels.
    pub u2: f64,
    /// Matched point in image 2, row, pixels.
    pub v2: f64,
    /// Displacement along the flight direction, `(p₂ − p₁) · ê`, pixels (> 0).
    pub disparity_px: f64,
    /// Best correlation `c` of eq. 5, in [−3, 3].
    pub score: f64,
    /// `K` = second-best peak / best (0 ..= 1).
    pub ratio: f64,
}

/// Every region's best match, accepted or not: [`MatchSet::accepted`] applies the ratio
/// test, so one search serves any threshold.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MatchSet {
    /// One entry per region that found a positive best score, in region order.
    pub candidates: Vec<RegionMatch>,
}

impl MatchSet {
    /// The candidates that pass the ratio test `K ≤ ratio_max`.
    pub fn accepted(&self, ratio_max: f64) -> Vec<RegionMatch> {
        self.candidates
            .iter()
            .filter(|m| m.ratio <= ratio_max)
            .copied()
            .collect()
    }
}

/// Per-thread scratch space.
#[derive(Default)]
struct Scratch {
    template: Vec<f32>,
    scores: Vec<f32>,
}

/// The flight direction `ê` and the cross-track direction `n̂` (unit vectors, pixels).
fn directions(flight: [f64; 2]) -> Result<([f64; 2], [f64; 2])> {
    let len = flight[0].hypot(flight[1]);
    if !(len.is_finite() && len > 0.0) {
        return Err(Error::Input(format!(
            "flight direction {flight:?} is zero or not finite"
        )));
    }
    let e = [flight[0] / len, flight[1] / len];
    Ok((e, [-e[1], e[0]]))
}

/// Matches every region of image 1 in image 2 (in parallel over regions).
///
/// Parameters: `image1`, `image2` — the pair (same size); `regions` — image 1's feature
/// regions; `flight` — image displacement direction, `(fu·Tx, fv·Ty)` of the rig
/// (only its direction matters); `params` — search range, window limits.
///
/// Returns the best match of each region with its ratio `K`; errors on images of
/// different sizes or a zero flight direction.
pub fn match_regions(
    image1: &RgbImage,
    image2: &RgbImage,
    regions: &[FeatureRegion],
    flight: [f64; 2],
    params: &MatchParams,
) -> Result<MatchSet> {
    if image1.dimensions() != image2.dimensions() {
        return Err(Error::Input("the two images differ in size".into()));
    }
    let (e, n) = directions(flight)?;
    let (p1, p2) = (Planes::new(image1), Planes::new(image2));
    let candidates = regions
        .par_iter()
        .map_init(Scratch::default, |s, r| {
            match_one(&p1, &p2, r, e, n, params, s)
        })
        .filter_map(|m| m)
        .collect();
    Ok(MatchSet { candidates })
}

/// Half window sizes for region `r` centred at `(cx, cy)`, shrunk to fit the image.
fn window(
    r: &FeatureRegion,
    cx: i64,
    cy: i64,
    w: i64,
    h: i64,
    m: &MatchParams,
) -> Option<(i64, i64)> {
    let clamp_half =
        |size: u32| i64::from((size / 2).clamp(m.window_half_min_px, m.window_half_max_px));
    let hw = clamp_half(r.bbox.width()).min(cx).min(w - 1 - cx);
    let hh = clamp_half(r.bbox.height()).min(cy).min(h - 1 - cy);
    (hw >= 1 && hh >= 1).then_some((hw, hh))
}

/// The search grid: disparities `d_min..=d_max` along `e`, offsets `−slack..=slack` along
/// `n`; returns the integer displacement of cell `(di, ei)`.
#[derive(Clone, Copy)]
struct Grid {
    d0: i64,
    nd: usize,
    slack: i64,
    ne: usize,
    e: [f64; 2],
    n: [f64; 2],
}

impl Grid {
    fn new(m: &MatchParams, e: [f64; 2], n: [f64; 2]) -> Self {
        let slack = i64::from(m.cross_track_slack_px);
        Grid {
            d0: i64::from(m.disparity_min_px),
            nd: (m.disparity_max_px - m.disparity_min_px + 1) as usize,
            slack,
            ne: (2 * slack + 1) as usize,
            e,
            n,
        }
    }
    fn reversed(self) -> Self {
        Grid {
            e: [-self.e[0], -self.e[1]],
            n: [-self.n[0], -self.n[1]],
            ..self
        }
    }
    fn offset(&self, di: usize, ei: usize) -> (i64, i64) {
        let d = (self.d0 + di as i64) as f64;
        let q = (ei as i64 - self.slack) as f64;
        (
            (d * self.e[0] + q * self.n[0]).round() as i64,
            (d * self.e[1] + q * self.n[1]).round() as i64,
        )
    }
}

/// Scores of every grid cell around `(cx, cy)` in `target` into `scores`
/// (`−∞` where the window leaves the image).
#[allow(clippy::too_many_arguments)]
fn search(
    target: &Planes,
    t: &[f32],
    tn: &[f32; 3],
    cx: i64,
    cy: i64,
    hw: i64,
    hh: i64,
    g: &Grid,
    scores: &mut Vec<f32>,
) {
    let (w, h) = (target.w as i64, target.h as i64);
    scores.clear();
    scores.resize(g.nd * g.ne, f32::NEG_INFINITY);
    for di in 0..g.nd {
        for ei in 0..g.ne {
            let (ox, oy) = g.offset(di, ei);
            let (x, y) = (cx + ox, cy + oy);
            if x - hw < 0 || y - hh < 0 || x + hw >= w || y + hh >= h {
                continue;
            }
            scores[di * g.ne + ei] = score_at(
                target,
                t,
                tn,
                x as usize,
                y as usize,
                hw as usize,
                hh as usize,
            );
        }
    }
}

/// Best cell, its score and the second-best peak (local maximum, ≥ 0) of a score grid.
struct Peaks {
    best: usize,
    best_score: f32,
    second_score: f32,
}

fn peaks(scores: &[f32], nd: usize, ne: usize) -> Option<Peaks> {
    let at = |di: i64, ei: i64| -> f32 {
        if di < 0 || ei < 0 || di >= nd as i64 || ei >= ne as i64 {
            f32::NEG_INFINITY
        } else {
            scores[di as usize * ne + ei as usize]
        }
    };
    let (mut best_score, mut best) = (f32::NEG_INFINITY, 0usize);
    for (i, &v) in scores.iter().enumerate() {
        if v > best_score {
            best_score = v;
            best = i;
        }
    }
    if best_score <= 0.0 {
        return None;
    }
    let mut second_score = 0.0f32;
    for di in 0..nd as i64 {
        for ei in 0..ne as i64 {
            let v = at(di, ei);
            if di as usize * ne + ei as usize == best || v <= second_score {
                continue;
            }
            let peak = (-1..=1)
                .all(|dd| (-1..=1).all(|de| (dd, de) == (0, 0) || at(di + dd, ei + de) <= v));
            if peak {
                second_score = v;
            }
        }
    }
    Some(Peaks {
        best,
        best_score,
        second_score,
    })
}

fn match_one(
    p1: &Planes,
    p2: &Planes,
    r: &FeatureRegion,
    e: [f64; 2],
    nrm: [f64; 2],
    m: &MatchParams,
    s: &mut Scratch,
) -> Option<RegionMatch> {
    let (w, h) = (p1.w as i64, p1.h as i64);
    let cx = (r.centroid_px[0].round() as i64).clamp(0, w - 1);
    let cy = (r.centroid_px[1].round() as i64).clamp(0, h - 1);
    let (hw, hh) = window(r, cx, cy, w, h, m)?;
    let tn = template(
        p1,
        cx as usize,
        cy as usize,
        hw as usize,
        hh as usize,
        &mut s.template,
    )?;
    let g = Grid::new(m, e, nrm);
    search(p2, &s.template, &tn, cx, cy, hw, hh, &g, &mut s.scores);
    let pk = peaks(&s.scores, g.nd, g.ne)?;
    if f64::from(pk.best_score) < m.score_min {
        return None;
    }
    let (bd, be) = (pk.best / g.ne, pk.best % g.ne);
    let (ox, oy) = g.offset(bd, be);
    let at = |di: i64, ei: i64| -> f32 {
        if di < 0 || ei < 0 || di >= g.nd as i64 || ei >= g.ne as i64 {
            f32::NEG_INFINITY
        } else {
            s.scores[di as usize * g.ne + ei as usize]
        }
    };
    // Sub-pixel refinement by a parabola through the neighbours.
    let refine = |a: f32, b: f32, c: f32| -> f64 {
        if !m.subpixel || !a.is_finite() || !c.is_finite() {
            return 0.0;
        }
        let den = f64::from(a) - 2.0 * f64::from(b) + f64::from(c);
        if den >= 0.0 {
            return 0.0;
        }
        (0.5 * (f64::from(a) - f64::from(c)) / den).clamp(-0.5, 0.5)
    };
    let (bdi, bei) = (bd as i64, be as i64);
    let dd = refine(at(bdi - 1, bei), pk.best_score, at(bdi + 1, bei));
    let de = refine(at(bdi, bei - 1), pk.best_score, at(bdi, bei + 1));
    let ratio = f64::from(pk.second_score.max(0.0) / pk.best_score);
    if let Some(tol) = m.cross_check_px {
        // Left–right consistency: the window at the match, searched back in image 1, must
        // land within `tol` of the region's centre.
        let (x2, y2) = (cx + ox, cy + oy);
        let tn2 = template(
            p2,
            x2 as usize,
            y2 as usize,
            hw as usize,
            hh as usize,
            &mut s.template,
        )?;
        let back = g.reversed();
        search(p1, &s.template, &tn2, x2, y2, hw, hh, &back, &mut s.scores);
        let bp = peaks(&s.scores, g.nd, g.ne)?;
        let (bx, by) = back.offset(bp.best / g.ne, bp.best % g.ne);
        let miss = ((x2 + bx - cx) as f64).hypot((y2 + by - cy) as f64);
        if miss > tol {
            return None;
        }
    }
    let ix = ox as f64 + dd * e[0] + de * nrm[0];
    let iy = oy as f64 + dd * e[1] + de * nrm[1];
    let (u1, v1) = (r.centroid_px[0], r.centroid_px[1]);
    Some(RegionMatch {
        region_id: r.id,
        u1,
        v1,
        u2: u1 + ix,
        v2: v1 + iy,
        disparity_px: ix * e[0] + iy * e[1],
        score: f64::from(pk.best_score),
        ratio,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::crown::regions::PixelBox;

    fn texture(w: u32, h: u32, shift: i64) -> RgbImage {
        RgbImage::from_fn(w, h, |x, y| {
            let xs = x as i64 + shift;
            let v = |a: i64, b: i64| {
                (((xs * a + y as i64 * b) ^ (xs * 7 + y as i64 * 13)).rem_euclid(251)) as u8
            };
            image::Rgb([v(31, 17), v(11, 29), v(23, 5)])
        })
    }

    fn region(u: f64, v: f64) -> FeatureRegion {
        FeatureRegion {
            id: 7,
            centroid_px: [u, v],
            pixel_count: 50,
            bbox: PixelBox {
                u_min: 0,
                v_min: 0,
                u_max: 8,
                v_max: 8,
            },
        }
    }

    #[test]
    fn finds_a_pure_shift_along_the_flight_direction() {
        // Image 2 is image 1 moved 9 px to the left (x₂ = x₁ − 9): flight direction −u.
        let (a, b) = (texture(80, 40, 0), texture(80, 40, 9));
        let m = MatchParams {
            disparity_max_px: 20,
            ..MatchParams::default()
        };
        let set = match_regions(&a, &b, &[region(40.0, 20.0)], [-1.0, 0.0], &m).unwrap();
        let r = set.candidates[0];
        assert_eq!(r.region_id, 7);
        assert!(
            (r.u2 - 31.0).abs() < 0.05 && (r.v2 - 20.0).abs() < 1e-9,
            "{r:?}"
        );
        assert!((r.disparity_px - 9.0).abs() < 0.05);
        assert!(
            (r.score - 3.0).abs() < 1e-3,
            "identical windows score 3: {}",
            r.score
        );
        assert!(
            r.ratio < 0.9,
            "a random texture has no second peak near 3: {}",
            r.ratio
        );
        assert_eq!(set.accepted(0.91).len(), 1);
        assert!(set.accepted(r.ratio * 0.5).is_empty());
    }

    #[test]
    fn periodic_texture_is_ambiguous_and_flat_windows_are_skipped() {
        // Period 6 along u: peaks every 6 px → K ≈ 1.
        let a = RgbImage::from_fn(80, 30, |x, y| {
            let v =
                (128.0 + 100.0 * (x as f64 * std::f64::consts::TAU / 6.0).sin() + y as f64) as u8;
            image::Rgb([v, v, v])
        });
        let m = MatchParams {
            disparity_max_px: 20,
            ..MatchParams::default()
        };
        let set = match_regions(&a, &a.clone(), &[region(40.0, 15.0)], [-1.0, 0.0], &m).unwrap();
        assert!(set.candidates[0].ratio > 0.95, "{:?}", set.candidates[0]);
        let flat = RgbImage::from_pixel(60, 30, image::Rgb([9, 9, 9]));
        let none = match_regions(&flat, &flat, &[region(30.0, 15.0)], [-1.0, 0.0], &m).unwrap();
        assert!(none.candidates.is_empty());
        assert!(match_regions(&a, &flat, &[], [-1.0, 0.0], &m).is_err());
        assert!(match_regions(&a, &a, &[], [0.0, 0.0], &m).is_err());
    }

    #[test]
    fn score_is_the_sum_of_channel_ncc_against_brute_force() {
        let (a, b) = (texture(40, 30, 0), texture(40, 30, 3));
        let (p1, p2) = (Planes::new(&a), Planes::new(&b));
        let (cx, cy, hw, hh, x2) = (20usize, 15usize, 4usize, 3usize, 14usize);
        let mut t = Vec::new();
        let mut tn = [0f32; 3];
        let mut brute = 0.0;
        for (k, norm) in tn.iter_mut().enumerate() {
            let w1: Vec<f64> = (cy - hh..=cy + hh)
                .flat_map(|y| (cx - hw..=cx + hw).map(move |x| (y, x)))
                .map(|(y, x)| f64::from(a.get_pixel(x as u32, y as u32).0[k]))
                .collect();
            let w2: Vec<f64> = (cy - hh..=cy + hh)
                .flat_map(|y| (x2 - hw..=x2 + hw).map(move |x| (y, x)))
                .map(|(y, x)| f64::from(b.get_pixel(x as u32, y as u32).0[k]))
                .collect();
            let n = w1.len() as f64;
            let (m1, m2) = (w1.iter().sum::<f64>() / n, w2.iter().sum::<f64>() / n);
            let d1 = (w1.iter().map(|v| v * v - m1 * m1).sum::<f64>() / n).sqrt(); // eq. 7
            let d2 = (w2.iter().map(|v| v * v - m2 * m2).sum::<f64>() / n).sqrt();
            let cov: f64 = w1.iter().zip(&w2).map(|(x, y)| (x - m1) * (y - m2)).sum();
            brute += cov / (n * d1 * d2); // eq. 6
            t.extend(w1.iter().map(|v| (v - 128.0 - (m1 - 128.0)) as f32));
            *norm = (w1.iter().map(|v| (v - m1).powi(2)).sum::<f64>()).sqrt() as f32;
        }
        let fast = score_at(&p2, &t, &tn, x2, cy, hw, hh);
        assert!((f64::from(fast) - brute).abs() < 1e-4, "{fast} vs {brute}");
        let _ = p1;
    }
}
