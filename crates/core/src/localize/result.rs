//! What a registration returns: the transform in the forms the CLI writes, the inlier
//! matches, the residual, the covariance, and why a result is "not enough structure".

use super::refine::Matrix6;
use nalgebra::Isometry3;

/// A correspondence in the result: landmark `a` of scan A is landmark `b` of scan B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
pub struct Match {
    /// Index in A.
    pub a: usize,
    /// Index in B.
    pub b: usize,
}

/// Why a result carries no confident transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Degeneracy {
    /// One of the sets has fewer landmarks than a transform needs.
    TooFewLandmarks {
        /// Landmarks in A.
        a: usize,
        /// Landmarks in B.
        b: usize,
    },
    /// The consensus or its rigid fit kept fewer inliers than required.
    TooFewMatches {
        /// Inliers found.
        found: usize,
    },
    /// Another transform, supported by correspondences this one rejects, explains
    /// almost as many trunks (symmetric or repetitive layouts).
    Ambiguous {
        /// Inliers of the result.
        inliers: usize,
        /// Inliers of the best rival.
        rival: usize,
    },
    /// All inlier trunks are parallel and stand on one line.
    ParallelCollinear,
    /// Some direction of the 6D transform is barely constrained.
    WeaklyConstrained {
        /// Largest translation standard deviation, metres (∞ when singular).
        translation_std_m: f64,
        /// Largest rotation standard deviation, radians (∞ when singular).
        rotation_std_rad: f64,
    },
}

impl std::fmt::Display for Degeneracy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("not enough structure: ")?;
        match self {
            Degeneracy::TooFewLandmarks { a, b } => {
                write!(f, "{a} and {b} landmarks (3 in each are needed)")
            }
            Degeneracy::TooFewMatches { found } => {
                write!(f, "only {found} trunk(s) found in both scans")
            }
            Degeneracy::Ambiguous { inliers, rival } => write!(
                f,
                "ambiguous: {inliers} trunks fit one transform and {rival} fit another"
            ),
            Degeneracy::ParallelCollinear => {
                f.write_str("the common trunks are parallel and stand on one line")
            }
            Degeneracy::WeaklyConstrained {
                translation_std_m,
                rotation_std_rad,
            } => write!(
                f,
                "weakly constrained (σ translation {:.3} m, σ rotation {:.3}°)",
                translation_std_m,
                rotation_std_rad.to_degrees()
            ),
        }
    }
}

/// Counts from the stages, for reports and tuning.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Diagnostics {
    /// Candidate correspondences (radius-compatible pairs).
    pub candidates: usize,
    /// Size of the maximum clique.
    pub clique: usize,
    /// Whether the clique search finished within its budget.
    pub clique_exact: bool,
    /// Inliers of the best rival hypothesis (0 when none was found).
    pub rival_inliers: usize,
    /// Gauss–Newton iterations of the last refinement.
    pub iterations: usize,
}

/// The result of [`register`](super::register).
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// Maps points of scan B into scan A's frame (identity when nothing was estimated).
    pub a_from_b: Isometry3<f64>,
    /// Inlier correspondences, ascending.
    pub matches: Vec<Match>,
    /// RMS point-to-line distance over the inliers, metres.
    pub rms_m: f64,
    /// Covariance of (rotation, translation) perturbations in A's frame (rad², m²);
    /// `None` when the problem is singular or nothing was estimated.
    pub covariance: Option<Matrix6>,
    /// `None` for a confident result, else why not.
    pub degeneracy: Option<Degeneracy>,
    /// Stage counts.
    pub diagnostics: Diagnostics,
}

impl Registration {
    /// A "not enough structure" result with the identity and no matches.
    pub fn not_enough(why: Degeneracy, diagnostics: Diagnostics) -> Self {
        Registration {
            a_from_b: Isometry3::identity(),
            matches: Vec::new(),
            rms_m: 0.0,
            covariance: None,
            degeneracy: Some(why),
            diagnostics,
        }
    }

    /// True unless the transform is confident.
    pub fn is_degenerate(&self) -> bool {
        self.degeneracy.is_some()
    }

    /// Number of inlier correspondences.
    pub fn inliers(&self) -> usize {
        self.matches.len()
    }

    /// The 4 × 4 homogeneous matrix, row-major.
    pub fn matrix_row_major(&self) -> [f64; 16] {
        let m = self.a_from_b.to_homogeneous();
        let mut out = [0.0; 16];
        for r in 0..4 {
            for c in 0..4 {
                out[r * 4 + c] = m[(r, c)];
            }
        }
        out
    }

    /// Rotation as a unit quaternion (w, x, y, z), w ≥ 0.
    pub fn quaternion_wxyz(&self) -> [f64; 4] {
        let q = self.a_from_b.rotation.coords;
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        [s * q.w, s * q.x, s * q.y, s * q.z]
    }

    /// Translation, metres.
    pub fn translation_m(&self) -> [f64; 3] {
        let t = self.a_from_b.translation.vector;
        [t.x, t.y, t.z]
    }

    /// Standard deviations of the rotation (rad) and translation (m) components.
    pub fn std_devs(&self) -> Option<([f64; 3], [f64; 3])> {
        let c = self.covariance.as_ref()?;
        let s = |i: usize| c[(i, i)].max(0.0).sqrt();
        Some(([s(0), s(1), s(2)], [s(3), s(4), s(5)]))
    }
}

/// Covariance from an information matrix: its inverse scaled by the reduced χ² when
/// that exceeds 1 (never more confident than the nominal noise). `None` when singular.
pub fn covariance(information: &Matrix6, chi2: f64, rows: usize) -> Option<Matrix6> {
    let eig = information.symmetric_eigen();
    let max = eig.eigenvalues.max();
    if !(max.is_finite() && max > 0.0) || eig.eigenvalues.min() <= max * 1e-14 {
        return None;
    }
    let inv = eig.eigenvectors
        * Matrix6::from_diagonal(&eig.eigenvalues.map(|l| 1.0 / l))
        * eig.eigenvectors.transpose();
    let dof = rows.saturating_sub(6).max(1) as f64;
    Some(inv * (chi2 / dof).max(1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn output_forms_agree() {
        let iso = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_euler_angles(0.1, 0.2, 2.9),
        );
        let mut r = Registration::not_enough(Degeneracy::ParallelCollinear, Diagnostics::default());
        r.a_from_b = iso;
        let m = r.matrix_row_major();
        assert_eq!([m[3], m[7], m[11], m[15]], [1.0, 2.0, 3.0, 1.0]);
        let [w, x, y, z] = r.quaternion_wxyz();
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        assert!(q.angle_to(&iso.rotation) < 1e-12 && w >= 0.0);
        let rot = q.to_rotation_matrix();
        assert!((rot[(0, 1)] - m[1]).abs() < 1e-12 && (rot[(2, 0)] - m[8]).abs() < 1e-12);
        assert!(r.to_string_reason().contains("not enough structure"));
        assert!(covariance(&Matrix6::zeros(), 0.0, 10).is_none());
    }

    impl Registration {
        fn to_string_reason(&self) -> String {
            self.degeneracy.map(|d| d.to_string()).unwrap_or_default()
        }
    }
}
