//! Least-squares refinement of `a_from_b` over point-to-line distances (Gauss–Newton on
//! SE(3), Cauchy-weighted), its information matrix, and the inlier gate.
//!
//! Per matched pair, with K points sampled along each observed axis segment:
//! - each B sample moved into A: its distance to A's axis line (2 residuals);
//! - each A sample moved into B: its distance to B's axis line (2 residuals), so the
//!   longer of two segments constrains the direction whichever scan saw it;
//! - the feet (bottom ends): their offset along A's axis (1 residual, its own scale).
//!   Lines alone leave the translation along near-parallel trunks free; the feet pin it
//!   where both scans saw the trunk reach the ground, and a foot hidden by undergrowth
//!   is down-weighted by the Cauchy loss.
//!
//! The update is a left perturbation `a_from_b ← exp(ω, v) · a_from_b`; the state vector
//! and the covariance are ordered (ω_x, ω_y, ω_z, v_x, v_y, v_z) in A's frame.

use super::associate::Candidate;
use super::landmark::Landmark;
use super::params::RefineParams;
use crate::geometry::{orthonormal_basis, Vec3};
use nalgebra::{
    Isometry3, Matrix2x3, Matrix3, Point3, SMatrix, Translation3, UnitQuaternion, Vector6,
};

/// First scale factor of the graduated Cauchy loss (halved each iteration down to 1).
const GRADUATED_START: f64 = 8.0;

/// 6 × 6 matrix (rotation block first).
pub type Matrix6 = SMatrix<f64, 6, 6>;

/// Result of [`refine`].
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    /// The refined transform mapping B's points into A's frame.
    pub a_from_b: Isometry3<f64>,
    /// Information matrix of the whitened residuals at the solution: the Cauchy-weighted
    /// lines plus, when at least `min_agreeing_feet` agree, the agreeing feet.
    pub information: Matrix6,
    /// Feet whose residual is within 2 scales at the solution.
    pub feet_agreeing: usize,
    /// Sum of weighted squared whitened residuals at the solution.
    pub chi2: f64,
    /// Residual rows.
    pub rows: usize,
    /// RMS point-to-line distance over the matched pairs (unweighted), metres.
    pub rms_m: f64,
    /// Iterations run.
    pub iterations: usize,
}

#[inline]
fn skew(p: &Vec3) -> Matrix3<f64> {
    p.cross_matrix()
}

fn perp_basis(d: &Vec3) -> Matrix2x3<f64> {
    let b = orthonormal_basis(*d).expect("landmark directions are unit vectors");
    Matrix2x3::from_rows(&[b.u.transpose(), b.v.transpose()])
}

/// Accumulates one residual block `r` (whitened by `sigma`) with Jacobian `j`.
struct Normal {
    h: Matrix6,
    h_lines: Matrix6,
    h_feet: Matrix6,
    feet_agreeing: usize,
    g: Vector6<f64>,
    chi2: f64,
    rows: usize,
    sq_m2: f64,
    lines: usize,
}

impl Normal {
    fn new() -> Self {
        Normal {
            h: Matrix6::zeros(),
            h_lines: Matrix6::zeros(),
            h_feet: Matrix6::zeros(),
            feet_agreeing: 0,
            g: Vector6::zeros(),
            chi2: 0.0,
            rows: 0,
            sq_m2: 0.0,
            lines: 0,
        }
    }

    fn add<const R: usize>(
        &mut self,
        r: &SMatrix<f64, R, 1>,
        j: &SMatrix<f64, R, 6>,
        sigma: f64,
        line: bool,
    ) {
        let z = r.norm() / sigma;
        let w = 1.0 / (1.0 + z * z);
        let (rw, jw) = (r / sigma, j / sigma);
        let jtj = jw.transpose() * jw;
        self.h += jtj * w;
        if line {
            self.h_lines += jtj * w;
        } else if z <= 2.0 {
            self.h_feet += jtj;
            self.feet_agreeing += 1;
        }
        self.g += jw.transpose() * rw * w;
        self.chi2 += w * z * z;
        self.rows += R;
        if line {
            self.sq_m2 += r.norm_squared();
            self.lines += 1;
        }
    }
}

/// The normal equations of all residuals at `t`.
fn linearize(
    a: &[Landmark],
    b: &[Landmark],
    matches: &[Candidate],
    t: &Isometry3<f64>,
    p: &RefineParams,
    scale: f64,
) -> Normal {
    let mut ne = Normal::new();
    let k = p.samples_per_segment.max(2);
    let rt = t.rotation.to_rotation_matrix().into_inner().transpose();
    for m in matches {
        let (la, lb) = (&a[m.a], &b[m.b]);
        let (ea, eb) = (perp_basis(&la.direction), perp_basis(&lb.direction));
        for s in 0..k {
            let f = s as f64 / (k - 1) as f64;
            // B sample into A, against A's line.
            let q = t.transform_point(&Point3::from(lb.sample(f))).coords;
            let r = ea * (q - la.bottom_m);
            let mut d = SMatrix::<f64, 3, 6>::zeros();
            d.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&q)));
            d.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&Matrix3::identity());
            ne.add(&r, &(ea * d), p.line_sigma_m * scale, true);
            // A sample into B, against B's line.
            let pa = la.sample(f);
            let back = t.inverse_transform_point(&Point3::from(pa)).coords;
            let r = eb * (back - lb.bottom_m);
            let mut d = SMatrix::<f64, 3, 6>::zeros();
            d.fixed_view_mut::<3, 3>(0, 0).copy_from(&(rt * skew(&pa)));
            d.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-rt));
            ne.add(&r, &(eb * d), p.line_sigma_m * scale, true);
        }
        let (foot_a, foot_b, sigma) = match (la.ground_foot_m, lb.ground_foot_m) {
            (Some(ga), Some(gb)) => (ga, gb, p.ground_sigma_m),
            _ => (
                la.bottom_m,
                lb.bottom_m,
                (p.foot_sigma_m.powi(2)
                    + (p.foot_sigma_per_m * la.foot_range_m).powi(2)
                    + (p.foot_sigma_per_m * lb.foot_range_m).powi(2))
                .sqrt(),
            ),
        };
        let fb = t.transform_point(&Point3::from(foot_b)).coords;
        let r = SMatrix::<f64, 1, 1>::new(la.direction.dot(&(fb - foot_a)));
        let mut d = SMatrix::<f64, 3, 6>::zeros();
        d.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&fb)));
        d.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Matrix3::identity());
        ne.add(&r, &(la.direction.transpose() * d), sigma * scale, false);
    }
    ne
}

/// Refines `init` over `matches` (module docs). With no matches it returns `init` and a
/// zero information matrix.
pub fn refine(
    a: &[Landmark],
    b: &[Landmark],
    matches: &[Candidate],
    init: Isometry3<f64>,
    p: &RefineParams,
) -> Refined {
    let mut t = init;
    let mut iterations = 0;
    // Graduated scale: the Cauchy loss starts wide and narrows to its nominal scale, so
    // a rough start is not mistaken for all-outliers.
    let scale_at = |i: usize| (GRADUATED_START / f64::powi(2.0, i as i32)).max(1.0);
    let mut ne = linearize(a, b, matches, &t, p, scale_at(0));
    while iterations < p.max_iterations && !matches.is_empty() {
        iterations += 1;
        // Tiny Levenberg damping keeps a rank-deficient system solvable; the
        // information matrix reports the deficiency.
        let damp = 1e-9 * (ne.h.trace() / 6.0).max(1e-12);
        let Some(chol) = (ne.h + Matrix6::identity() * damp).cholesky() else {
            break;
        };
        let xi = -chol.solve(&ne.g);
        if !xi.iter().all(|x| x.is_finite()) {
            break;
        }
        if xi.norm() == 0.0 {
            break;
        }
        let w = Vec3::new(xi[0], xi[1], xi[2]);
        let v = Vec3::new(xi[3], xi[4], xi[5]);
        t = Isometry3::from_parts(Translation3::from(v), UnitQuaternion::from_scaled_axis(w)) * t;
        let scale = scale_at(iterations);
        ne = linearize(a, b, matches, &t, p, scale);
        if scale == 1.0 && w.norm() < 1e-8 && v.norm() < 1e-7 {
            break;
        }
    }
    if scale_at(iterations) > 1.0 {
        ne = linearize(a, b, matches, &t, p, 1.0);
    }
    let information = if ne.feet_agreeing >= p.min_agreeing_feet {
        ne.h_lines + ne.h_feet
    } else {
        ne.h_lines
    };
    Refined {
        a_from_b: t,
        information,
        feet_agreeing: ne.feet_agreeing,
        chi2: ne.chi2,
        rows: ne.rows,
        rms_m: if ne.lines > 0 {
            (ne.sq_m2 / ne.lines as f64).sqrt()
        } else {
            0.0
        },
        iterations,
    }
}

/// How well candidate (`la`, `lb`) fits `a_from_b`: the median distance of the samples
/// of each segment to the other's line (metres) and the angle between the directions.
pub fn pair_fit(
    la: &Landmark,
    lb: &Landmark,
    a_from_b: &Isometry3<f64>,
    samples: usize,
) -> (f64, f64) {
    let k = samples.max(2);
    let lb_in_a = lb.transformed(a_from_b);
    let (line_a, line_b) = (la.axis(), lb_in_a.axis());
    let mut d: Vec<f64> = (0..k)
        .flat_map(|s| {
            let f = s as f64 / (k - 1) as f64;
            [
                line_a.distance_to(&lb_in_a.sample(f)),
                line_b.distance_to(&la.sample(f)),
            ]
        })
        .collect();
    d.sort_by(f64::total_cmp);
    let median = 0.5 * (d[d.len() / 2] + d[(d.len() - 1) / 2]);
    let angle = la.direction.dot(&lb_in_a.direction).clamp(-1.0, 1.0).acos();
    (median, angle)
}

/// The one-to-one inliers of `a_from_b` among `cands`: pairs within `distance_m` and
/// `angle_rad` ([`pair_fit`]), best first.
pub fn gate(
    a: &[Landmark],
    b: &[Landmark],
    cands: &[Candidate],
    a_from_b: &Isometry3<f64>,
    distance_m: f64,
    angle_rad: f64,
    samples: usize,
) -> Vec<Candidate> {
    let mut scored: Vec<(f64, Candidate)> = cands
        .iter()
        .filter_map(|c| {
            let (d, ang) = pair_fit(&a[c.a], &b[c.b], a_from_b, samples);
            (d <= distance_m && ang <= angle_rad).then_some((d, *c))
        })
        .collect();
    scored.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let (mut used_a, mut used_b) = (vec![false; a.len()], vec![false; b.len()]);
    let mut out = Vec::new();
    for (_, c) in scored {
        if !used_a[c.a] && !used_b[c.b] {
            used_a[c.a] = true;
            used_b[c.b] = true;
            out.push(c);
        }
    }
    out.sort();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn forest() -> Vec<Landmark> {
        [
            (4.0, 1.0, 0.1),
            (-3.0, 6.0, -0.05),
            (7.5, -4.0, 0.0),
            (-6.0, -5.0, 0.12),
        ]
        .iter()
        .map(|&(x, y, lean)| {
            let f = Vec3::new(x, y, -1.0);
            Landmark::new(
                f,
                f + Vec3::new(lean, 0.3 * lean, 1.0).normalize() * 6.0,
                0.2,
            )
            .unwrap()
        })
        .collect()
    }

    #[test]
    fn converges_from_a_rough_start_and_reports_full_rank() {
        let a = forest();
        let truth = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, -0.4),
            UnitQuaternion::from_euler_angles(0.1, -0.05, 0.7),
        );
        let b: Vec<Landmark> = a.iter().map(|l| l.transformed(&truth.inverse())).collect();
        let m: Vec<Candidate> = (0..4).map(|i| Candidate { a: i, b: i }).collect();
        let start = Isometry3::from_parts(
            Translation3::new(1.2, 1.8, -0.2),
            UnitQuaternion::from_euler_angles(0.08, -0.03, 0.75),
        );
        let r = refine(&a, &b, &m, start, &RefineParams::default());
        let err = r.a_from_b.inverse() * truth;
        assert!(err.translation.vector.norm() < 1e-8, "{err:?}");
        assert!(err.rotation.angle() < 1e-9);
        assert!(r.rms_m < 1e-8);
        assert!(r.information.symmetric_eigenvalues().min() > 1.0);
        assert_eq!(gate(&a, &b, &m, &r.a_from_b, 0.1, 0.05, 5), m);
    }
}
