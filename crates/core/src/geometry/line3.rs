//! Least-squares 3D line (principal axis) and point/line distances.
//!
//! Used for the section axis (Song et al. §IV-B), the trunk re-fit (§V-B), the axis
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
/// use trunkline_core::geometry::{fit_line3, Vec3};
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

/// First and second moments of 3D points, so that the PCA line of a prefix, or of what
/// lies between two prefixes, follows in O(1) instead of a pass over the points. Points
/// are best given relative to a nearby origin (the moments lose precision far from it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineMoments {
    n: f64,
    sum: Vec3,
    outer: nalgebra::Matrix3<f64>,
}

/// The PCA line of a [`LineMoments`]: direction and residual.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MomentLine {
    /// Unit direction, pointing up (z ≥ 0).
    pub direction: Vec3,
    /// Sum of squared distances of the points to the line, m².
    pub ss_m2: f64,
}

impl Default for LineMoments {
    fn default() -> Self {
        LineMoments {
            n: 0.0,
            sum: Vec3::zeros(),
            outer: nalgebra::Matrix3::zeros(),
        }
    }
}

impl LineMoments {
    /// Adds one point.
    pub fn add(&mut self, p: &Vec3) {
        self.n += 1.0;
        self.sum += p;
        self.outer += p * p.transpose();
    }

    /// The moments of the points in `self` but not in `prefix` (a prefix of them).
    pub fn minus(&self, prefix: &LineMoments) -> LineMoments {
        LineMoments {
            n: self.n - prefix.n,
            sum: self.sum - prefix.sum,
            outer: self.outer - prefix.outer,
        }
    }

    /// The least-squares line (largest eigenvector of the scatter) and its residual, the
    /// scatter's trace minus the largest eigenvalue; `None` for fewer than 2 points.
    pub fn fit(&self) -> Option<MomentLine> {
        if self.n < 2.0 {
            return None;
        }
        let c = self.sum / self.n;
        let cov = self.outer - c * self.sum.transpose();
        let (lmax, mut direction) = largest_eigen_sym3(&cov)?;
        if direction.z < 0.0 {
            direction = -direction;
        }
        Some(MomentLine {
            direction,
            ss_m2: (cov.trace() - lmax).max(0.0),
        })
    }
}

/// Largest eigenvalue and its unit eigenvector of a symmetric 3×3 matrix, in closed
/// form (the trigonometric solution of the characteristic cubic, then the eigenvector
/// as the largest cross product of two rows of A − λI); `None` if it is not positive or
/// not finite. About ten times cheaper than the iterative `symmetric_eigen`.
pub fn largest_eigen_sym3(a: &nalgebra::Matrix3<f64>) -> Option<(f64, Vec3)> {
    let p1 = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let q = a.trace() / 3.0;
    let p2 = (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let lmax = if p <= f64::EPSILON * q.abs().max(f64::MIN_POSITIVE) {
        q // a multiple of the identity
    } else {
        let b = (a - nalgebra::Matrix3::identity() * q) / p;
        let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
        q + 2.0 * p * (r.acos() / 3.0).cos()
    };
    if !(lmax.is_finite() && lmax > 0.0) {
        return None;
    }
    let m = a - nalgebra::Matrix3::identity() * lmax;
    let (r0, r1, r2): (Vec3, Vec3, Vec3) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let v = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)]
        .into_iter()
        .max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))?;
    let n = v.norm();
    if n > 1e-300 && n.is_finite() {
        return Some((lmax, v / n));
    }
    // A repeated largest eigenvalue (every cross product vanishes): any vector of the
    // eigenspace will do; fall back to the iterative solver.
    let eig = a.symmetric_eigen();
    let i = eig.eigenvalues.imax();
    Some((eig.eigenvalues[i], eig.eigenvectors.column(i).into_owned()))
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

    #[test]
    fn moments_give_the_same_line_as_the_point_fit() {
        let pts: Vec<Vec3> = (0..40)
            .map(|i| {
                let t = i as f64 * 0.1;
                let wobble = ((i * 7919) % 13) as f64 * 1e-3;
                Vec3::new(0.1 * t + wobble, -0.05 * t, t) + Vec3::new(0.3, 0.2, 0.0)
            })
            .collect();
        let mut prefix = vec![LineMoments::default()];
        for p in &pts {
            let mut m = *prefix.last().unwrap();
            m.add(p);
            prefix.push(m);
        }
        for k in [2usize, 17, 38] {
            for (part, m) in [
                (&pts[..k], prefix[k]),
                (&pts[k..], prefix[40].minus(&prefix[k])),
            ] {
                let a = fit_line3(part).unwrap();
                let b = m.fit().unwrap();
                assert!((a.line.direction - b.direction).norm() < 1e-9, "k={k}");
                let ss = a.rms_m.powi(2) * part.len() as f64;
                assert!(
                    (ss - b.ss_m2).abs() < 1e-9 * (1.0 + ss),
                    "k={k}: {ss} vs {}",
                    b.ss_m2
                );
            }
        }
        assert!(LineMoments::default().fit().is_none());
    }

    #[test]
    fn closed_form_eigen_matches_the_iterative_solver() {
        let mut rng = crate::test_rng::Lcg(99);
        let mut rnd = || rng.unit() - 0.5;
        for case in 0..2000 {
            // Scatter of points along a random line with random noise (lines, blobs).
            let dir = Vec3::new(rnd(), rnd(), rnd()).normalize();
            let noise = [1e-4, 1e-2, 0.3, 1.0][case % 4];
            let mut m = nalgebra::Matrix3::zeros();
            for _ in 0..20 {
                let p = dir * (4.0 * rnd()) + Vec3::new(rnd(), rnd(), rnd()) * noise;
                m += p * p.transpose();
            }
            let (l, v) = largest_eigen_sym3(&m).unwrap();
            let eig = m.symmetric_eigen();
            let i = eig.eigenvalues.imax();
            let e = eig.eigenvalues[i];
            assert!((l - e).abs() < 1e-9 * e, "case {case}: {l} vs {e}");
            let u = eig.eigenvectors.column(i).into_owned();
            let gap = e
                - (0..3)
                    .filter(|&k| k != i)
                    .map(|k| eig.eigenvalues[k])
                    .fold(f64::MIN, f64::max);
            if gap > 1e-6 * e {
                assert!(v.dot(&u).abs() > 1.0 - 1e-9, "case {case}: {v} vs {u}");
            }
        }
        let id = nalgebra::Matrix3::identity() * 2.0;
        let (l, v) = largest_eigen_sym3(&id).unwrap();
        assert!((l - 2.0).abs() < 1e-12 && (v.norm() - 1.0).abs() < 1e-12);
        assert!(largest_eigen_sym3(&nalgebra::Matrix3::zeros()).is_none());
    }
}
