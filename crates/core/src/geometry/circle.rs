//! Circle fits in a 2D frame.
//!
//! - [`fit_circle_fixed_radius`]: centre by least squares with a fixed radius (Song et al.
//!   eq. 7), for the row pipeline's silhouette segments.
//! - [`fit_circle_kasa`]: the algebraic fit of Kåsa ("A circle fitting procedure and its
//!   error analysis", 1976), closed form, a start for the geometric fit.
//! - [`fit_circle_geometric`]: geometric least squares Σ(|pᵢ − c| − R)² over centre and
//!   radius, Gauss–Newton with Huber weights (iteratively reweighted).
//! - [`super::fit_circle_robust`] ([`super::circle_robust`]): RANSAC consensus over
//!   3-point circles, Kåsa on the consensus, then the Huber geometric fit, for slices of
//!   registered point clouds.

use super::Vec2;

/// Gauss–Newton stops when the centre moves less than this, metres.
const STEP_TOLERANCE_M: f64 = 1e-7;
/// Gauss–Newton iteration cap.
const MAX_ITERATIONS: u32 = 30;

/// A fitted circle in a 2D frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleFit {
    /// Centre, metres.
    pub center_m: Vec2,
    /// Radius, metres.
    pub radius_m: f64,
    /// Root-mean-square of `|p − c| − R` over the points, metres, evaluated at the last
    /// iterate before the final step (which moved the centre less than the step
    /// tolerance, 1e-7 m, so the value is exact to that amount; saves a pass).
    pub rms_m: f64,
    /// Gauss–Newton iterations used.
    pub iterations: u32,
}

/// Minimises Σ(|pᵢ − c| − R)² over the centre `c` with `R = radius_m` fixed (eq. 7),
/// by Gauss–Newton from `start_m`.
///
/// Returns `None` when fewer than two points are given, the radius is not positive or
/// the normal equations are singular.
///
/// # Examples
/// ```
/// use trunkline_core::geometry::{fit_circle_fixed_radius, Vec2};
/// let c = Vec2::new(5.0, 0.3);
/// let pts: Vec<Vec2> = (0..9)
///     .map(|i| { let a = 2.6 + i as f64 * 0.12; c + Vec2::new(a.cos(), a.sin()) * 0.2 })
///     .collect();
/// let fit = fit_circle_fixed_radius(&pts, 0.2, Vec2::new(5.3, 0.3)).unwrap();
/// assert!((fit.center_m - c).norm() < 1e-9);
/// ```
pub fn fit_circle_fixed_radius(points: &[Vec2], radius_m: f64, start_m: Vec2) -> Option<CircleFit> {
    if points.len() < 2 || !(radius_m.is_finite() && radius_m > 0.0) {
        return None;
    }
    let mut c = start_m;
    let mut iterations = 0;
    let mut ss = 0.0;
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        // Residual r_i = |p_i − c| − R; Jacobian row j_i = −(p_i − c)/|p_i − c|.
        let (mut a, mut b, mut d, mut gx, mut gy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        ss = 0.0;
        for p in points {
            let (dx, dy) = (p.x - c.x, p.y - c.y);
            let n = (dx * dx + dy * dy).sqrt();
            if n < 1e-12 {
                ss += radius_m * radius_m;
                continue;
            }
            let inv = 1.0 / n;
            let (jx, jy) = (-dx * inv, -dy * inv);
            let r = n - radius_m;
            a += jx * jx;
            b += jx * jy;
            d += jy * jy;
            gx += jx * r;
            gy += jy * r;
            ss += r * r;
        }
        // Solve [a b; b d] · step = −g.
        let det = a * d - b * b;
        if !(det.is_finite() && det.abs() > 1e-18) {
            return None;
        }
        let step = Vec2::new(-(d * gx - b * gy) / det, -(a * gy - b * gx) / det);
        c += step;
        if !(c.x.is_finite() && c.y.is_finite()) {
            return None;
        }
        if step.norm() < STEP_TOLERANCE_M {
            break;
        }
    }
    Some(CircleFit {
        center_m: c,
        radius_m,
        rms_m: (ss / points.len() as f64).sqrt(),
        iterations,
    })
}

/// Kåsa's algebraic circle: minimises Σ(x² + y² + D x + E y + F)² in closed form
/// (coordinates centred on the mean for conditioning). Biased towards small radii on
/// short noisy arcs, so it is a start for [`fit_circle_geometric`]; `rms_m` is the
/// geometric residual of the result and `iterations` is 0.
///
/// Returns `None` for fewer than three points, non-finite input or collinear points.
///
/// # Examples
/// ```
/// use trunkline_core::geometry::{fit_circle_kasa, Vec2};
/// let pts: Vec<Vec2> = (0..8).map(|i| { let a = i as f64; Vec2::new(1.0 + 0.3 * a.cos(), 2.0 + 0.3 * a.sin()) }).collect();
/// let fit = fit_circle_kasa(&pts).unwrap();
/// assert!((fit.radius_m - 0.3).abs() < 1e-9);
/// ```
pub fn fit_circle_kasa(points: &[Vec2]) -> Option<CircleFit> {
    if points.len() < 3 || points.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().fold(Vec2::zeros(), |a, p| a + p) / n;
    // Normal equations of [x y 1]·[D E F]ᵀ = −(x² + y²) in centred coordinates.
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Vector3::<f64>::zeros();
    for p in points {
        let (x, y) = (p.x - mean.x, p.y - mean.y);
        let row = nalgebra::Vector3::new(x, y, 1.0);
        m += row * row.transpose();
        b -= row * (x * x + y * y);
    }
    let sol = m.lu().solve(&b)?;
    let c = Vec2::new(-0.5 * sol[0], -0.5 * sol[1]);
    let r2 = c.norm_squared() - sol[2];
    if !(r2.is_finite() && r2 > 0.0) {
        return None;
    }
    let center_m = c + mean;
    let radius_m = r2.sqrt();
    Some(CircleFit {
        center_m,
        radius_m,
        rms_m: rms_of(points, center_m, radius_m),
        iterations: 0,
    })
}

/// Root-mean-square of `|p − c| − R`, metres.
pub(super) fn rms_of(points: &[Vec2], c: Vec2, r: f64) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let ss: f64 = points.iter().map(|p| ((p - c).norm() - r).powi(2)).sum();
    (ss / points.len() as f64).sqrt()
}

/// Geometric circle fit: minimises Σ ρ(|pᵢ − c| − R) over centre and radius by
/// Gauss–Newton from `start`, with ρ the Huber loss of threshold `huber_m` (residuals
/// beyond it weigh `huber_m / |r|`, iteratively reweighted); `huber_m = ∞` is plain
/// least squares. `rms_m` is the unweighted residual over all points.
///
/// Returns `None` for fewer than three points, a non-positive threshold, a singular
/// system or a diverging radius.
///
/// # Examples
/// ```
/// use trunkline_core::geometry::{fit_circle_geometric, fit_circle_kasa, Vec2};
/// let pts: Vec<Vec2> = (0..10).map(|i| { let a = 0.2 * i as f64; Vec2::new(0.25 * a.cos(), 0.25 * a.sin()) }).collect();
/// let start = fit_circle_kasa(&pts).unwrap();
/// let fit = fit_circle_geometric(&pts, &start, f64::INFINITY).unwrap();
/// assert!((fit.radius_m - 0.25).abs() < 1e-9 && fit.center_m.norm() < 1e-9);
/// ```
pub fn fit_circle_geometric(points: &[Vec2], start: &CircleFit, huber_m: f64) -> Option<CircleFit> {
    if points.len() < 3 || huber_m.is_nan() || huber_m <= 0.0 {
        return None;
    }
    let (mut c, mut r) = (start.center_m, start.radius_m);
    let mut iterations = 0;
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        // JᵀWJ (symmetric: six sums) and JᵀWr, for the Jacobian row (−dx/n, −dy/n, −1)
        // of a point's residual n − r, each product formed as the full outer product
        // forms it.
        let [mut xx, mut xy, mut x1, mut yy, mut y1, mut w1] = [0.0f64; 6];
        let [mut rx, mut ry, mut r1] = [0.0f64; 3];
        for p in points {
            let d = p - c;
            let n = d.norm();
            if n < 1e-12 {
                continue;
            }
            let res = n - r;
            let w = if res.abs() <= huber_m {
                1.0
            } else {
                huber_m / res.abs()
            };
            let (jx, jy) = (-d.x / n, -d.y / n);
            xx += jx * jx * w;
            xy += jx * jy * w;
            x1 += -jx * w;
            yy += jy * jy * w;
            y1 += -jy * w;
            w1 += w;
            let rw = res * w;
            rx += jx * rw;
            ry += jy * rw;
            r1 += -rw;
        }
        let jtj = nalgebra::Matrix3::new(xx, xy, x1, xy, yy, y1, x1, y1, w1);
        let jtr = nalgebra::Vector3::new(rx, ry, r1);
        let step = jtj.lu().solve(&(-jtr))?;
        c += Vec2::new(step[0], step[1]);
        r += step[2];
        if !(c.x.is_finite() && c.y.is_finite() && r.is_finite() && r > 0.0) {
            return None;
        }
        if step.norm() < STEP_TOLERANCE_M {
            break;
        }
    }
    Some(CircleFit {
        center_m: c,
        radius_m: r,
        rms_m: rms_of(points, c, r),
        iterations,
    })
}

#[cfg(test)]
pub(in crate::geometry) mod tests {
    use super::*;

    #[test]
    fn recovers_centre_of_noiseless_arc_from_far_start() {
        let c = Vec2::new(-3.0, 7.0);
        let pts: Vec<Vec2> = (0..15)
            .map(|i| {
                let a = -1.2 + i as f64 * 0.08;
                c + Vec2::new(a.cos(), a.sin()) * 0.35
            })
            .collect();
        let fit = fit_circle_fixed_radius(&pts, 0.35, c + Vec2::new(0.2, -0.1)).unwrap();
        assert!((fit.center_m - c).norm() < 1e-9, "{:?}", fit);
        assert!(fit.rms_m < 1e-7, "{fit:?}");
    }

    #[test]
    fn rms_matches_the_residuals_at_the_returned_centre() {
        let c = Vec2::new(8.0, -2.0);
        let pts: Vec<Vec2> = (0..12)
            .map(|i| {
                let a = 2.0 + i as f64 * 0.1;
                let noise = if i % 2 == 0 { 0.004 } else { -0.003 };
                c + Vec2::new(a.cos(), a.sin()) * (0.3 + noise)
            })
            .collect();
        let fit = fit_circle_fixed_radius(&pts, 0.3, c + Vec2::new(-0.1, 0.1)).unwrap();
        let ss: f64 = pts
            .iter()
            .map(|p| ((p - fit.center_m).norm() - 0.3).powi(2))
            .sum();
        let rms = (ss / pts.len() as f64).sqrt();
        assert!(rms > 1e-3, "noisy arc: {rms}");
        assert!((fit.rms_m - rms).abs() < 1e-7, "{} vs {rms}", fit.rms_m);
    }

    #[test]
    fn rejects_bad_input() {
        let p = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)];
        assert!(fit_circle_fixed_radius(&p[..1], 1.0, Vec2::zeros()).is_none());
        assert!(fit_circle_fixed_radius(&p, -1.0, Vec2::zeros()).is_none());
        assert!(fit_circle_fixed_radius(&p, f64::NAN, Vec2::zeros()).is_none());
    }

    /// `n` points on the arc `a0`..`a1` (radians) of the circle (`c`, `r`), with a
    /// deterministic ± `noise_m` on the radius.
    pub(in crate::geometry) fn arc(
        c: Vec2,
        r: f64,
        a0: f64,
        a1: f64,
        n: usize,
        noise_m: f64,
    ) -> Vec<Vec2> {
        (0..n)
            .map(|i| {
                let a = a0 + (a1 - a0) * i as f64 / (n - 1) as f64;
                // Deterministic ± noise.
                let e = noise_m * ((i * 7919 % 13) as f64 / 6.0 - 1.0);
                c + Vec2::new(a.cos(), a.sin()) * (r + e)
            })
            .collect()
    }

    #[test]
    fn kasa_is_exact_on_noiseless_arcs() {
        let c = Vec2::new(3.0, -2.0);
        for (a0, a1) in [(0.0, 6.0), (1.0, 2.2)] {
            let f = fit_circle_kasa(&arc(c, 0.2, a0, a1, 12, 0.0)).unwrap();
            assert!((f.center_m - c).norm() < 1e-9 && (f.radius_m - 0.2).abs() < 1e-9);
        }
        let line: Vec<Vec2> = (0..5).map(|i| Vec2::new(i as f64, 1.0)).collect();
        assert!(fit_circle_kasa(&line).is_none());
        assert!(fit_circle_kasa(&line[..2]).is_none());
    }

    #[test]
    fn geometric_fit_matches_a_brute_force_minimum() {
        // Noisy 100° arc: for a centre c the best radius is the mean |p − c|, so the
        // cost over a fine grid of centres gives the least-squares optimum.
        let pts = arc(Vec2::new(1.0, 1.0), 0.15, 0.3, 2.05, 20, 0.003);
        let start = fit_circle_kasa(&pts).unwrap();
        let f = fit_circle_geometric(&pts, &start, f64::INFINITY).unwrap();
        let cost = |c: Vec2| {
            let r = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / pts.len() as f64;
            pts.iter()
                .map(|p| ((p - c).norm() - r).powi(2))
                .sum::<f64>()
        };
        let mut best = (f64::INFINITY, Vec2::zeros());
        for i in -200..=200 {
            for j in -200..=200 {
                let c = f.center_m + Vec2::new(i as f64, j as f64) * 2e-4;
                let v = cost(c);
                if v < best.0 {
                    best = (v, c);
                }
            }
        }
        assert!(
            (best.1 - f.center_m).norm() < 3e-4,
            "{:?} vs {:?}",
            best.1,
            f.center_m
        );
        assert!(cost(f.center_m) <= best.0 + 1e-12);
    }
}
