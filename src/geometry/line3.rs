//! Least-squares 3D line (principal axis) and point/line distances.
//!
//! Used for the section axis (paper 003 §IV-B), the trunk re-fit (§V-B), the axis
//! distances of eqs. 8–10 and the fitting error of eq. 13.

use super::Vec3;

/// An infinite line `point + t · direction`, `direction` a unit vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line3 {
    /// A point on the line (the centroid for a fitted line), metres.
    pub point_m: Vec3,
    /// Unit direction; fitted lines point up (z ≥ 0).
    pub direction: Vec3,
}

/// Result of [`fit_line3`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineFit {
    /// The fitted line through the centroid.
    pub line: Line3,
    /// Root-mean-square distance of the points to the line, metres.
    pub rms_m: f64,
    /// Ratio of the second to the largest eigenvalue of the scatter (0 = perfectly linear).
    pub flatness: f64,
}

impl Line3 {
    /// Line through `point_m` along `direction` (normalised here).
    ///
    /// Returns `None` when `direction` is zero or not finite.
    pub fn new(point_m: Vec3, direction: Vec3) -> Option<Self> {
        let n = direction.norm();
        if !(n.is_finite() && n > 0.0 && point_m.iter().all(|v| v.is_finite())) {
            return None;
        }
        Some(Line3 {
            point_m,
            direction: direction / n,
        })
    }

    /// Parameter `t` of the orthogonal projection of `p` on the line.
    #[inline]
    pub fn param_of(&self, p: &Vec3) -> f64 {
        (p - self.point_m).dot(&self.direction)
    }

    /// Point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f64) -> Vec3 {
        self.point_m + self.direction * t
    }

    /// Distance from `p` to the line: |a × (p − p0)| (eq. 13's distance).
    #[inline]
    pub fn distance_to(&self, p: &Vec3) -> f64 {
        self.direction.cross(&(p - self.point_m)).norm()
    }

    /// The point of the line at height `z_m`, if the line is not horizontal.
    pub fn at_height(&self, z_m: f64) -> Option<Vec3> {
        if self.direction.z.abs() < 1e-12 {
            return None;
        }
        Some(self.at((z_m - self.point_m.z) / self.direction.z))
    }

    /// Parameters `(s, t)` of the feet of the common perpendicular of `self` and `other`
    /// (`self.at(s)`, `other.at(t)`); `None` for parallel lines.
    pub fn common_perpendicular(&self, other: &Line3) -> Option<(f64, f64)> {
        let w0 = self.point_m - other.point_m;
        let b = self.direction.dot(&other.direction);
        let denom = 1.0 - b * b;
        if denom < 1e-12 {
            return None;
        }
        let d = self.direction.dot(&w0);
        let e = other.direction.dot(&w0);
        let s = (b * e - d) / denom;
        let t = (e - b * d) / denom;
        Some((s, t))
    }

    /// Shortest distance between two infinite lines.
    pub fn distance_to_line(&self, other: &Line3) -> f64 {
        match self.common_perpendicular(other) {
            Some((s, t)) => (self.at(s) - other.at(t)).norm(),
            None => other.distance_to(&self.point_m),
        }
    }
}

/// Fits a 3D line to `points` by principal component analysis (total least squares).
///
/// Returns `None` for fewer than two points, non-finite input or coincident points.
/// The direction is oriented so that z ≥ 0.
///
/// # Examples
/// ```
/// use trunkline::geometry::{fit_line3, Vec3};
/// let pts: Vec<Vec3> = (0..5).map(|i| Vec3::new(1.0, 2.0, i as f64)).collect();
/// let fit = fit_line3(&pts).unwrap();
/// assert!((fit.line.direction.z - 1.0).abs() < 1e-12);
/// ```
pub fn fit_line3(points: &[Vec3]) -> Option<LineFit> {
    fit_line3_iter(points.iter().copied())
}

/// [`fit_line3`] over an iterator, without collecting the points.
pub fn fit_line3_iter<I>(points: I) -> Option<LineFit>
where
    I: Iterator<Item = Vec3> + Clone,
{
    let mut n = 0usize;
    let mut sum = Vec3::zeros();
    for p in points.clone() {
        if !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        n += 1;
        sum += p;
    }
    if n < 2 {
        return None;
    }
    let centroid = sum / n as f64;
    let mut cov = nalgebra::Matrix3::<f64>::zeros();
    for p in points.clone() {
        let d = p - centroid;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let imax = eig.eigenvalues.imax();
    let lmax = eig.eigenvalues[imax];
    if lmax.is_nan() || lmax <= 0.0 {
        return None;
    }
    let mut dir: Vec3 = eig.eigenvectors.column(imax).into_owned();
    if dir.z < 0.0 {
        dir = -dir;
    }
    let second = (0..3)
        .filter(|&i| i != imax)
        .map(|i| eig.eigenvalues[i])
        .fold(0.0f64, f64::max);
    let line = Line3 {
        point_m: centroid,
        direction: dir.normalize(),
    };
    // Residual from the distances themselves: the small eigenvalues lose precision.
    let ss: f64 = points.map(|p| line.distance_to(&p).powi(2)).sum();
    Some(LineFit {
        line,
        rms_m: (ss / n as f64).sqrt(),
        flatness: second / lmax,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn fits_tilted_line_and_orients_up() {
        let d = Vec3::new(0.3, -0.2, -1.0).normalize();
        let p0 = Vec3::new(4.0, 1.0, 0.5);
        let pts: Vec<Vec3> = (0..20).map(|i| p0 + d * (i as f64 * 0.1)).collect();
        let fit = fit_line3(&pts).unwrap();
        assert_relative_eq!(fit.line.direction, -d, epsilon = 1e-9);
        assert!(fit.rms_m < 1e-9);
        assert!(fit.line.distance_to(&p0) < 1e-9);
    }

    #[test]
    fn rejects_degenerate_input() {
        assert!(fit_line3(&[Vec3::zeros()]).is_none());
        assert!(fit_line3(&[Vec3::zeros(), Vec3::zeros()]).is_none());
        assert!(fit_line3(&[Vec3::zeros(), Vec3::new(f64::NAN, 0.0, 0.0)]).is_none());
    }

    #[test]
    fn line_line_distance_matches_brute_force() {
        let a = Line3::new(Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.2)).unwrap();
        let b = Line3::new(Vec3::new(0.0, 1.0, 3.0), Vec3::new(0.1, 1.0, -0.3)).unwrap();
        let mut best = f64::INFINITY;
        for i in -400..400 {
            for j in -400..400 {
                let d = (a.at(i as f64 * 0.02) - b.at(j as f64 * 0.02)).norm();
                best = best.min(d);
            }
        }
        assert!((a.distance_to_line(&b) - best).abs() < 2e-3);
        assert!(a.distance_to_line(&b) <= best + 1e-12);
    }
}
