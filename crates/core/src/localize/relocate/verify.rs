//! Verification of a candidate pose with the registration's own machinery: the scan's
//! trunks placed by the candidate pick nearby map trees as candidate pairs, the
//! pairwise-consistency graph and its maximum clique ([`super::super::associate`],
//! [`super::super::clique`]) pick the consistent ones, and [`super::super::hypothesis`]
//! (closed form, Gauss–Newton on SE(3), re-gating) fits the 6D pose. The height, which
//! vertical map axes leave free, is then set so the scan's ground meets the map's at the
//! matched trees.

use super::super::associate::{compatibility_graph, Candidate};
use super::super::clique::max_clique;
use super::super::landmark::{Landmark, ScanLandmarks};
use super::super::params::{AssociateParams, RegisterParams};
use super::super::refine::{pair_fit, Matrix6};
use super::params::RelocateParams;
use super::query::Query;
use super::tree_map::TreeMap;
use super::vote::Pose2;
use crate::geometry::{median, Vec3};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};

/// Gate on the direction angle when the map's axes are assumed vertical: trunks lean.
const VERTICAL_MAP_ANGLE_RAD: f64 = 0.35;

/// Range that makes a map foot weightless in the refinement (no measured ground), metres.
const UNKNOWN_FOOT_RANGE_M: f64 = 1e4;

/// A verified pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Verified {
    /// `local_from_scan` (the map's local frame).
    pub local_from_scan: Isometry3<f64>,
    /// Inliers `(map tree, query trunk, residual m)`, by query trunk.
    pub inliers: Vec<(usize, usize, f64)>,
    /// RMS of the residuals, metres.
    pub rms_m: f64,
    /// Standard deviations of the heading (rad) and of the horizontal position (m, the
    /// larger axis) from the refinement's information with the height left out
    /// (vertical map axes leave it free); `None` when singular.
    pub std: Option<(f64, f64)>,
}

/// Heading and horizontal-position standard deviations from a 6 × 6 information matrix
/// (ω_x, ω_y, ω_z, v_x, v_y, v_z) with v_z left out, scaled by the reduced χ² when above 1.
pub fn heading_position_std(info: &Matrix6, chi2: f64, rows: usize) -> Option<(f64, f64)> {
    let keep = [0, 1, 2, 3, 4];
    let sub = nalgebra::SMatrix::<f64, 5, 5>::from_fn(|r, c| info[(keep[r], keep[c])]);
    let scale = sub.diagonal().max().max(1e-300);
    let cov = (sub / scale).try_inverse()? / scale;
    let s = (chi2 / rows.saturating_sub(5).max(1) as f64).max(1.0);
    let (yaw, x, y) = (cov[(2, 2)] * s, cov[(3, 3)] * s, cov[(4, 4)] * s);
    (yaw >= 0.0 && x >= 0.0 && y >= 0.0 && yaw.is_finite() && x.is_finite() && y.is_finite())
        .then(|| (yaw.sqrt(), x.max(y).sqrt()))
}

/// The registration parameters the verification runs with.
pub fn register_params(map: &TreeMap, p: &RelocateParams) -> RegisterParams {
    let mut rp = RegisterParams::default();
    rp.refine.inlier_distance_m = p.inlier_distance_m;
    rp.refine.inlier_angle_rad = if map.has_axes {
        p.inlier_angle_deg.to_radians()
    } else {
        VERTICAL_MAP_ANGLE_RAD
    };
    rp.associate = AssociateParams {
        distance_tol_m: p.pair_distance_tol_m,
        height_change_max_m: 0.3,
        angle_tol_rad: if map.has_axes {
            p.inlier_angle_deg.to_radians()
        } else {
            std::f64::consts::PI
        },
        max_clique_steps: p.max_clique_steps,
        ..AssociateParams::default()
    };
    rp
}

/// Whether radii `a` and `b` (either unknown passes) may be the same trunk.
pub fn radius_ok(a: Option<f64>, b: f64, p: &RelocateParams) -> bool {
    a.is_none_or(|a| (a - b).abs() <= p.radius_abs_tol_m + p.radius_rel_tol * a.max(b))
}

/// Verifies `cand` (levelled scan XY → local XY); `None` without 3 consistent pairs.
pub fn verify(
    map: &TreeMap,
    q: &Query,
    cand: &Pose2,
    p: &RelocateParams,
    rp: &RegisterParams,
) -> Option<Verified> {
    // Candidate pairs around the predicted positions.
    let mut subset: Vec<usize> = Vec::new();
    let mut cands = Vec::new();
    for (j, pos) in q.positions_m.iter().enumerate() {
        let r = q.scan.landmarks[j].radius_m;
        for m in map.near(&cand.apply(pos), p.candidate_radius_m) {
            let m = m as usize;
            if !radius_ok(map.trees[m].radius_m, r, p) {
                continue;
            }
            let a = subset.iter().position(|&s| s == m).unwrap_or_else(|| {
                subset.push(m);
                subset.len() - 1
            });
            cands.push(Candidate { a, b: j });
        }
    }
    if cands.len() < 3 {
        return None;
    }
    // The candidate frame C: local, shifted so the predicted sensor is at the origin.
    let map_ground =
        median(subset.iter().map(|&m| map.trees[m].ground_z_m).collect()).unwrap_or(0.0);
    let origin = Vec3::new(cand.t_m.x, cand.t_m.y, map_ground - q.ground_z_m);
    let to_c = Isometry3::from_parts(Translation3::from(-origin), UnitQuaternion::identity());
    let map_c: Vec<Landmark> = subset
        .iter()
        .map(|&m| {
            let t = &map.trees[m];
            let mut l = t.landmark.transformed(&to_c);
            if t.landmark.ground_foot_m.is_none() {
                l.foot_range_m = UNKNOWN_FOOT_RANGE_M;
            }
            if t.radius_m.is_none() {
                l.radius_m = 0.0;
            }
            l
        })
        .collect();
    let map_sl = ScanLandmarks::new(map_c);
    let graph = compatibility_graph(&map_sl, &q.scan, &cands, &rp.associate);
    let clique = max_clique(&graph, None, rp.associate.max_clique_steps);
    if clique.vertices.len() < 3 {
        return None;
    }
    let seed: Vec<Candidate> = clique.vertices.iter().map(|&v| cands[v]).collect();
    let hyp = super::super::hypothesis(&map_sl, &q.scan, &seed, &cands, rp)?;
    let mut c_from_scan = hyp.refined.a_from_b;
    // Height: the scan's ground points onto the map's ground at the matched trees.
    let dz = median(
        hyp.inliers
            .iter()
            .map(|c| {
                let g = c_from_scan.transform_point(&Point3::from(q.ground_point_m[c.b]));
                (map.trees[subset[c.a]].ground_z_m - origin.z) - g.z
            })
            .collect(),
    )
    .unwrap_or(0.0);
    c_from_scan.translation.vector.z += dz;
    let samples = rp.refine.samples_per_segment;
    let mut inliers: Vec<(usize, usize, f64)> = hyp
        .inliers
        .iter()
        .map(|c| {
            let (d, _) = pair_fit(
                &map_sl.landmarks[c.a],
                &q.scan.landmarks[c.b],
                &c_from_scan,
                samples,
            );
            (subset[c.a], c.b, d)
        })
        .collect();
    inliers.sort_by_key(|x| x.1);
    let rms_m =
        (inliers.iter().map(|x| x.2 * x.2).sum::<f64>() / inliers.len().max(1) as f64).sqrt();
    let r = &hyp.refined;
    Some(Verified {
        local_from_scan: to_c.inverse() * c_from_scan,
        inliers,
        rms_m,
        std: heading_position_std(&r.information, r.chi2, r.rows),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn std_of_a_diagonal_information_and_a_free_height() {
        let mut info =
            Matrix6::from_diagonal(&nalgebra::Vector6::new(1e4, 1e4, 400.0, 100.0, 25.0, 0.0));
        let (yaw, pos) = heading_position_std(&info, 0.0, 100).unwrap();
        assert!((yaw - 0.05).abs() < 1e-12 && (pos - 0.2).abs() < 1e-12);
        // χ² above the rows scales the variances.
        let (yaw2, _) = heading_position_std(&info, 4.0 * 95.0, 100).unwrap();
        assert!((yaw2 - 0.1).abs() < 1e-12);
        info[(4, 4)] = 0.0;
        assert!(heading_position_std(&info, 0.0, 100).is_none());
    }
}
