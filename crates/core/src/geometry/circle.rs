//! Circle centre by least squares with a fixed radius (paper 003 eq. 7).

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

#[cfg(test)]
mod tests {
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
}
