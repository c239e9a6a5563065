//! The robust circle fit of the stem pipeline's slices (Fischler & Bolles, "Random
//! sample consensus", 1981): RANSAC over circles through three points, Kåsa on the
//! consensus, then the Huber geometric fit of [`super::circle`]; and the arc coverage of
//! the inliers.

use super::circle::{fit_circle_geometric, fit_circle_kasa, rms_of, CircleFit};
use super::Vec2;

/// The circle through three points, `None` when they are (nearly) collinear.
pub fn circle_through_3(a: Vec2, b: Vec2, c: Vec2) -> Option<(Vec2, f64)> {
    let (bx, by) = (b.x - a.x, b.y - a.y);
    let (cx, cy) = (c.x - a.x, c.y - a.y);
    let d = 2.0 * (bx * cy - by * cx);
    let scale = (bx * bx + by * by).max(cx * cx + cy * cy);
    if d.is_nan() || d.abs() <= 1e-12 * scale.max(1e-300) {
        return None;
    }
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    let ux = (cy * b2 - by * c2) / d;
    let uy = (bx * c2 - cx * b2) / d;
    let center = Vec2::new(a.x + ux, a.y + uy);
    Some((center, (ux * ux + uy * uy).sqrt()))
}

/// Arc of the circle around `center_m` that the points cover, radians in [0, 2π]: the
/// full turn minus the largest gap between consecutive bearings (ITSMe's `arc_coverage`
/// and 3DFin's sector test measure the same; a gap measure does not saturate at the
/// point count as sector counting does on sparse slices). 0 for fewer than two points.
pub fn arc_coverage_rad(points: &[Vec2], center_m: Vec2) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    let mut a: Vec<f64> = points
        .iter()
        .map(|p| (p.y - center_m.y).atan2(p.x - center_m.x))
        .collect();
    a.sort_by(f64::total_cmp);
    let wrap = a[0] + std::f64::consts::TAU - a[a.len() - 1];
    let gap = a.windows(2).map(|w| w[1] - w[0]).fold(wrap, f64::max);
    std::f64::consts::TAU - gap
}

/// Settings of [`fit_circle_robust`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustCircleOptions {
    /// A point is an inlier within this distance of the circle, metres.
    pub inlier_m: f64,
    /// RANSAC samples (3-point circles) drawn, at most.
    pub samples: u32,
    /// Sampling stops once no sample whose three points all lie within `inlier_m` of a
    /// circle with more of them than the best so far has been missed with this
    /// probability: after N = ln(1 − c) / ln(1 − w³) samples for an inlier share w of
    /// the best (the adaptive trial count of Fischler & Bolles, "Random sample
    /// consensus", 1981, in Hartley & Zisserman's form). 1 draws every sample.
    pub confidence: f64,
    /// Samples drawn before `confidence` may stop the drawing.
    pub min_samples: u32,
    /// Radii accepted, metres.
    pub min_radius_m: f64,
    /// Radii accepted, metres.
    pub max_radius_m: f64,
    /// RNG seed (the fit is deterministic for a seed).
    pub seed: u64,
}

/// Result of [`fit_circle_robust`].
#[derive(Debug, Clone, PartialEq)]
pub struct RobustCircle {
    /// The geometric fit over the inliers.
    pub fit: CircleFit,
    /// Indices of the inliers in the input.
    pub inliers: Vec<usize>,
    /// Arc coverage of the inliers, radians.
    pub arc_coverage_rad: f64,
    /// RANSAC samples drawn.
    pub samples: u32,
}

/// Whether `p` lies within `tol` of the circle (c, r).
#[inline]
fn on_circle(p: Vec2, c: Vec2, r: f64, tol: f64) -> bool {
    ((p - c).norm() - r).abs() <= tol
}

/// RANSAC's votes for the circle (c, r): the points within `inlier_m` of it, when they
/// are more than `to_beat` (any count without one; `None` otherwise). The count stops
/// once the points left cannot lift it above `to_beat`: a sample only matters when it
/// beats the best so far.
fn votes_beating(
    points: &[Vec2],
    c: Vec2,
    r: f64,
    inlier_m: f64,
    to_beat: Option<usize>,
) -> Option<usize> {
    const CHUNK: usize = 32;
    let mut votes = 0usize;
    for (k, chunk) in points.chunks(CHUNK).enumerate() {
        votes += chunk
            .iter()
            .filter(|&&p| on_circle(p, c, r, inlier_m))
            .count();
        let left = points.len().saturating_sub((k + 1) * CHUNK);
        if to_beat.is_some_and(|b| votes + left <= b) {
            return None;
        }
    }
    // (No points: no chunk was counted.)
    (to_beat.is_none_or(|b| votes > b)).then_some(votes)
}

/// RANSAC samples needed to draw, with probability `confidence`, at least one sample of
/// three inliers when a share `inlier_share` of the points are inliers: ln(1 − c) /
/// ln(1 − w³); infinite for a confidence of 1 (or more), or no inliers.
fn samples_needed(inlier_share: f64, confidence: f64) -> f64 {
    if confidence.is_nan() || confidence >= 1.0 {
        return f64::INFINITY;
    }
    let all_three = inlier_share.clamp(0.0, 1.0).powi(3);
    if all_three >= 1.0 {
        return 1.0;
    }
    let miss = (1.0 - all_three).ln();
    if miss == 0.0 {
        return f64::INFINITY;
    }
    ((1.0 - confidence.max(0.0)).ln() / miss).ceil().max(1.0)
}

/// Robust circle: RANSAC over 3-point circles with radius in range keeps the largest
/// consensus (within `inlier_m`; drawing stops early as `confidence` allows), Kåsa on it starts a Huber geometric fit (threshold
/// `inlier_m`) over the points within 2 × `inlier_m` of the consensus circle, and the
/// inliers of that fit are returned with their arc coverage.
///
/// Returns `None` for fewer than three points, bad options, or when no sample gives a
/// circle in the radius range with at least three inliers.
pub fn fit_circle_robust(points: &[Vec2], opts: &RobustCircleOptions) -> Option<RobustCircle> {
    use rand::{Rng, SeedableRng};
    let n = points.len();
    if n < 3
        || !(opts.inlier_m > 0.0
            && opts.min_radius_m >= 0.0
            && opts.max_radius_m > opts.min_radius_m)
    {
        return None;
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(opts.seed ^ n as u64);
    let inliers_of = |c: Vec2, r: f64, tol: f64| -> Vec<usize> {
        (0..n)
            .filter(|&i| on_circle(points[i], c, r, tol))
            .collect()
    };
    let mut best: Option<(usize, Vec2, f64)> = None;
    // Samples needed for the confidence, given the best so far.
    let mut needed = f64::INFINITY;
    let mut drawn = 0u32;
    while drawn < opts.samples.max(1) && f64::from(drawn) < needed {
        drawn += 1;
        let i = rng.random_range(0..n);
        let j = rng.random_range(0..n);
        let k = rng.random_range(0..n);
        if i == j || j == k || i == k {
            continue;
        }
        let Some((c, r)) = circle_through_3(points[i], points[j], points[k]) else {
            continue;
        };
        if !(r >= opts.min_radius_m && r <= opts.max_radius_m) {
            continue;
        }
        if let Some(votes) = votes_beating(points, c, r, opts.inlier_m, best.map(|b| b.0)) {
            best = Some((votes, c, r));
            needed = samples_needed(votes as f64 / n as f64, opts.confidence)
                .max(f64::from(opts.min_samples));
        }
    }
    let (votes, c, r) = best?;
    if votes < 3 {
        return None;
    }
    let near: Vec<Vec2> = inliers_of(c, r, 2.0 * opts.inlier_m)
        .into_iter()
        .map(|i| points[i])
        .collect();
    let start = fit_circle_kasa(&near).unwrap_or(CircleFit {
        center_m: c,
        radius_m: r,
        rms_m: 0.0,
        iterations: 0,
    });
    let fit = fit_circle_geometric(&near, &start, opts.inlier_m)
        .filter(|f| f.radius_m >= opts.min_radius_m && f.radius_m <= opts.max_radius_m)
        .unwrap_or(CircleFit {
            center_m: c,
            radius_m: r,
            rms_m: 0.0,
            iterations: 0,
        });
    let inliers = inliers_of(fit.center_m, fit.radius_m, opts.inlier_m);
    if inliers.len() < 3 {
        return None;
    }
    let kept: Vec<Vec2> = inliers.iter().map(|&i| points[i]).collect();
    let fit = CircleFit {
        rms_m: rms_of(&kept, fit.center_m, fit.radius_m),
        ..fit
    };
    let arc = arc_coverage_rad(&kept, fit.center_m);
    Some(RobustCircle {
        fit,
        inliers,
        arc_coverage_rad: arc,
        samples: drawn,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::circle::tests::arc;

    /// The early-stopping vote count is the full count whenever it beats the bar, and
    /// `None` exactly when the full count does not.
    #[test]
    fn votes_beating_is_the_full_count_above_the_bar() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        for _ in 0..300 {
            let n = rng.random_range(0..200);
            let c = Vec2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let r = rng.random_range(0.05..0.5);
            let pts: Vec<Vec2> = (0..n)
                .map(|_| {
                    let a: f64 = rng.random_range(0.0..6.3);
                    let d = if rng.random_bool(0.6) {
                        r
                    } else {
                        rng.random_range(0.0..1.0)
                    };
                    c + Vec2::new(a.cos(), a.sin()) * d
                })
                .collect();
            let full = pts
                .iter()
                .filter(|p| ((*p - c).norm() - r).abs() <= 0.01)
                .count();
            assert_eq!(votes_beating(&pts, c, r, 0.01, None), Some(full));
            for bar in [0, full.saturating_sub(1), full, full + 1, n] {
                let want = (full > bar).then_some(full);
                assert_eq!(
                    votes_beating(&pts, c, r, 0.01, Some(bar)),
                    want,
                    "{n} {bar}"
                );
            }
        }
    }

    /// The adaptive trial count: ln(1 − c) / ln(1 − w³), analytic cases and limits.
    #[test]
    fn samples_needed_is_the_trial_count_of_the_confidence() {
        assert_eq!(samples_needed(0.8, 0.99), 7.0);
        assert_eq!(samples_needed(0.5, 0.99), 35.0);
        assert_eq!(samples_needed(0.5, 0.999), 52.0);
        assert_eq!(samples_needed(1.0, 0.99), 1.0);
        assert_eq!(samples_needed(0.9, 1.0), f64::INFINITY);
        assert_eq!(samples_needed(0.0, 0.99), f64::INFINITY);
        assert_eq!(samples_needed(0.5, 0.0), 1.0);
        // Brute force: the chance of no all-inlier sample in N draws falls below 1 − c
        // at N and not before.
        for w in [0.3f64, 0.55, 0.72, 0.9] {
            let n = samples_needed(w, 0.99);
            let miss = |k: f64| (1.0 - w.powi(3)).powf(k);
            assert!(miss(n) <= 0.01 && miss(n - 1.0) > 0.01, "{w}: {n}");
        }
    }

    /// With a confidence below 1, drawing stops once the best consensus makes a better
    /// sample unlikely, after the floor; the circle is the exhaustive search's.
    #[test]
    fn robust_fit_stops_early_on_a_clear_consensus() {
        let c = Vec2::new(1.0, -2.0);
        let mut pts = arc(c, 0.2, 0.0, 4.0, 60, 0.002);
        // A third of the points off the circle.
        pts.extend((0..30).map(|i| c + Vec2::new(0.3 + 0.01 * i as f64, 0.05 * (i % 4) as f64)));
        let all = RobustCircleOptions {
            inlier_m: 0.01,
            samples: 150,
            confidence: 1.0,
            min_samples: 0,
            min_radius_m: 0.02,
            max_radius_m: 0.5,
            seed: 7,
        };
        let full = fit_circle_robust(&pts, &all).unwrap();
        assert_eq!(full.samples, 150);
        let adaptive = RobustCircleOptions {
            confidence: 0.99,
            ..all
        };
        let early = fit_circle_robust(&pts, &adaptive).unwrap();
        // About 2/3 inliers: 15 samples at 99 % once a full consensus is drawn.
        assert!(
            early.samples >= 10 && early.samples <= 40,
            "{}",
            early.samples
        );
        assert!((early.fit.center_m - full.fit.center_m).norm() < 1e-3);
        assert!((early.fit.radius_m - full.fit.radius_m).abs() < 1e-3);
        assert_eq!(early.inliers.len(), full.inliers.len());
        let floored = fit_circle_robust(
            &pts,
            &RobustCircleOptions {
                min_samples: 50,
                ..adaptive
            },
        )
        .unwrap();
        assert_eq!(floored.samples, 50);
    }

    #[test]
    fn robust_fit_ignores_outliers_and_reports_coverage() {
        let c = Vec2::new(-4.0, 2.5);
        let mut pts = arc(c, 0.12, -1.0, 2.0, 40, 0.002);
        // A branch stub: 15 points on a line leaving the stem.
        pts.extend((0..15).map(|i| c + Vec2::new(0.13 + 0.01 * i as f64, 0.02)));
        let opts = RobustCircleOptions {
            inlier_m: 0.01,
            samples: 200,
            confidence: 1.0,
            min_samples: 200,
            min_radius_m: 0.02,
            max_radius_m: 0.5,
            seed: 3,
        };
        let r = fit_circle_robust(&pts, &opts).unwrap();
        assert!((r.fit.center_m - c).norm() < 3e-3, "{:?}", r.fit);
        assert!((r.fit.radius_m - 0.12).abs() < 2e-3);
        assert!(
            r.inliers.len() >= 40 && r.inliers.len() <= 42,
            "{}",
            r.inliers.len()
        );
        assert!(
            (r.arc_coverage_rad - 3.0).abs() < 0.05,
            "{}",
            r.arc_coverage_rad
        );
        // Huber alone (from Kåsa over all points) is pulled about 1 cm by the stub: the
        // reason RANSAC runs first.
        let start = fit_circle_kasa(&pts).unwrap();
        let h = fit_circle_geometric(&pts, &start, 0.01).unwrap();
        assert!((h.center_m - c).norm() < 0.015, "{h:?}");
        assert!(fit_circle_robust(&pts[..2], &opts).is_none());
    }

    #[test]
    fn circle_through_three_points_and_arc_coverage() {
        let (c, r) = circle_through_3(
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(-1.0, 0.0),
        )
        .unwrap();
        assert!(c.norm() < 1e-12 && (r - 1.0).abs() < 1e-12);
        assert!(circle_through_3(Vec2::zeros(), Vec2::x(), Vec2::x() * 2.0).is_none());
        let half = arc(Vec2::zeros(), 1.0, 0.0, std::f64::consts::PI, 50, 0.0);
        assert!((arc_coverage_rad(&half, Vec2::zeros()) - std::f64::consts::PI).abs() < 1e-9);
        let full = arc(Vec2::zeros(), 1.0, 0.0, 6.2, 63, 0.0);
        // The largest gap is one step, 0.1 rad.
        assert!(
            (arc_coverage_rad(&full, Vec2::zeros()) - (std::f64::consts::TAU - 0.1)).abs() < 1e-9
        );
        assert_eq!(arc_coverage_rad(&full[..1], Vec2::zeros()), 0.0);
    }
}
