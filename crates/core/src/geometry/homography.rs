//! Plane homography `x₂ = H x₁` (Xu et al. eq. 9) fitted by the normalised direct linear
//! transform (Hartley & Zisserman, *Multiple View Geometry*, Alg. 4.2), and the mean
//! geometric registration error `En` of eq. 10.

use super::Vec2;
use nalgebra::{DMatrix, Matrix3, Vector3};

/// A 3 × 3 homography acting on pixel coordinates, normalised so that `‖H‖_F = 1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography {
    /// The matrix, `x₂ ~ matrix · (x₁, 1)ᵀ`.
    pub matrix: Matrix3<f64>,
}

impl Homography {
    /// Maps a point; `None` when it goes to infinity (third coordinate ≈ 0).
    pub fn apply(&self, p: &Vec2) -> Option<Vec2> {
        let q = self.matrix * Vector3::new(p.x, p.y, 1.0);
        if q.z.abs() < 1e-12 * (q.x.abs() + q.y.abs()).max(1.0) || !q.z.is_finite() {
            return None;
        }
        Some(Vec2::new(q.x / q.z, q.y / q.z))
    }

    /// The inverse map; `None` when the matrix is singular.
    pub fn inverse(&self) -> Option<Homography> {
        let inv = self.matrix.try_inverse()?;
        let norm = inv.norm();
        (norm.is_finite() && norm > 0.0).then(|| Homography { matrix: inv / norm })
    }
}

/// Similarity that moves the centroid of `pts` to the origin and scales their mean
/// distance to it to √2.
fn normaliser(pts: &[Vec2]) -> Option<Matrix3<f64>> {
    let n = pts.len() as f64;
    let c = pts.iter().fold(Vec2::zeros(), |a, p| a + p) / n;
    let mean_d = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / n;
    if !(mean_d.is_finite() && mean_d > 0.0) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / mean_d;
    Some(Matrix3::new(
        s,
        0.0,
        -s * c.x,
        0.0,
        s,
        -s * c.y,
        0.0,
        0.0,
        1.0,
    ))
}

/// Fits `H` with `dst ≈ H src` by the normalised DLT: both point sets are normalised
/// (centroid at 0, mean distance √2), the 2n × 9 system `A h = 0` is solved by SVD (the
/// right singular vector of the smallest singular value), and `H` is denormalised.
///
/// Parameters: `src`, `dst` — corresponding points (pixels), at least 4 pairs.
///
/// Returns `None` with fewer than 4 pairs, mismatched lengths, non-finite input or a
/// degenerate configuration (all points coincident, or a singular fit).
///
/// # Examples
/// ```
/// use trunkline_core::geometry::{fit_homography_dlt, Vec2};
/// let src = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
/// let dst: Vec<Vec2> = src.iter().map(|p| Vec2::new(2.0 * p.x + 3.0, p.y - 1.0)).collect();
/// let h = fit_homography_dlt(&src, &dst).unwrap();
/// let q = h.apply(&Vec2::new(0.5, 0.5)).unwrap();
/// assert!((q - Vec2::new(4.0, -0.5)).norm() < 1e-9);
/// ```
pub fn fit_homography_dlt(src: &[Vec2], dst: &[Vec2]) -> Option<Homography> {
    let n = src.len();
    if n < 4
        || dst.len() != n
        || !src
            .iter()
            .chain(dst)
            .all(|p| p.x.is_finite() && p.y.is_finite())
    {
        return None;
    }
    let t1 = normaliser(src)?;
    let t2 = normaliser(dst)?;
    let norm = |t: &Matrix3<f64>, p: &Vec2| {
        let q = t * Vector3::new(p.x, p.y, 1.0);
        Vec2::new(q.x, q.y)
    };
    // Pad to at least 9 rows so that the SVD returns the full right singular basis.
    let rows = (2 * n).max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for (i, (s, d)) in src.iter().zip(dst).enumerate() {
        let (x, y) = {
            let p = norm(&t1, s);
            (p.x, p.y)
        };
        let (u, v) = {
            let p = norm(&t2, d);
            (p.x, p.y)
        };
        let r0 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        let r1 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        for c in 0..9 {
            a[(2 * i, c)] = r0[c];
            a[(2 * i + 1, c)] = r1[c];
        }
    }
    let svd = a.svd(false, true);
    let v_t = svd.v_t?;
    let k = svd.singular_values.imin();
    // A second (near-)zero singular value: the fit is not unique (e.g. collinear points).
    let mut sv: Vec<f64> = svd.singular_values.iter().copied().collect();
    sv.sort_by(|a, b| b.total_cmp(a));
    if sv[7] <= 1e-9 * sv[0] {
        return None;
    }
    let h = v_t.row(k);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let m = t2.try_inverse()? * hn * t1;
    let f = m.norm();
    if !(f.is_finite() && f > 0.0) || m.determinant().abs() < 1e-12 * f * f * f {
        return None;
    }
    Some(Homography { matrix: m / f })
}

/// Mean geometric registration error of eq. 10:
/// `En = 1/(2n) Σ (dist(x'ᵢ, H xᵢ) + dist(xᵢ, H⁻¹ x'ᵢ))`, in the units of the points.
///
/// Returns `None` when `H` is singular, the lists are empty or differ in length, or a point
/// maps to infinity.
pub fn mean_registration_error(h: &Homography, src: &[Vec2], dst: &[Vec2]) -> Option<f64> {
    if src.is_empty() || src.len() != dst.len() {
        return None;
    }
    let inv = h.inverse()?;
    let mut sum = 0.0;
    for (x, xp) in src.iter().zip(dst) {
        sum += (xp - h.apply(x)?).norm() + (x - inv.apply(xp)?).norm();
    }
    Some(sum / (2.0 * src.len() as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth() -> Matrix3<f64> {
        Matrix3::new(1.1, 0.05, 12.0, -0.03, 0.95, -7.0, 1e-4, -2e-4, 1.0)
    }

    fn map(m: &Matrix3<f64>, p: &Vec2) -> Vec2 {
        let q = m * Vector3::new(p.x, p.y, 1.0);
        Vec2::new(q.x / q.z, q.y / q.z)
    }

    #[test]
    fn recovers_an_exact_homography_and_en_is_zero() {
        let src: Vec<Vec2> = (0..12)
            .map(|i| Vec2::new((i * 37 % 400) as f64, (i * 91 % 300) as f64))
            .collect();
        let dst: Vec<Vec2> = src.iter().map(|p| map(&truth(), p)).collect();
        let h = fit_homography_dlt(&src, &dst).unwrap();
        for (s, d) in src.iter().zip(&dst) {
            assert!((h.apply(s).unwrap() - d).norm() < 1e-7);
        }
        assert!(mean_registration_error(&h, &src, &dst).unwrap() < 1e-7);
        // Exactly four points in general position determine it too.
        let four = [src[1], src[4], src[6], src[9]];
        let four_dst: Vec<Vec2> = four.iter().map(|p| map(&truth(), p)).collect();
        let h4 = fit_homography_dlt(&four, &four_dst).unwrap();
        assert!((h4.apply(&src[7]).unwrap() - dst[7]).norm() < 1e-6);
        // Four collinear points do not.
        assert!(fit_homography_dlt(&src[..4], &dst[..4]).is_none());
    }

    #[test]
    fn en_is_the_mean_of_forward_and_backward_distances() {
        // H = identity; one point off by (3, 4): forward and backward distances are 5.
        let h = Homography {
            matrix: Matrix3::identity(),
        };
        let src = [Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0)];
        let dst = [Vec2::new(3.0, 4.0), Vec2::new(10.0, 0.0)];
        assert!((mean_registration_error(&h, &src, &dst).unwrap() - 2.5).abs() < 1e-12);
    }

    #[test]
    fn degenerate_input_gives_none() {
        let p = [Vec2::new(1.0, 1.0); 5];
        assert!(fit_homography_dlt(&p, &p).is_none());
        let q = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
        ];
        assert!(fit_homography_dlt(&q, &q).is_none());
        let nan = [
            Vec2::new(f64::NAN, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
            Vec2::new(1.0, 1.0),
        ];
        assert!(fit_homography_dlt(&nan, &nan).is_none());
        let h = Homography {
            matrix: Matrix3::zeros(),
        };
        assert!(mean_registration_error(&h, &q, &q).is_none());
    }
}
