//! Scan-to-scan 6D registration from trunk landmarks, and trunk odometry — the next step
//! named in the conclusion of Song et al. ("align the successive 3D scans based on these
//! high-level features … the full 6D transformation is then used to track the robot
//! pose"). Issue 8.
//!
//! [`register`] composes the stages, no initial guess needed:
//! 1. [`landmark`] — per scan, a reference up (robust mean direction) and where each
//!    axis crosses the plane through the sensor perpendicular to it;
//! 2. [`associate`] — candidate pairs by radius, pairwise invariants (separation of the
//!    crossings, angle between directions) and a maximum clique ([`clique`]) of
//!    mutually compatible pairs;
//! 3. [`align`] — a closed-form first transform (Kabsch over directions and crossings,
//!    feet for the offset along up);
//! 4. [`refine`] — Gauss–Newton on SE(3) over point-to-line distances along the axis
//!    segments (and the feet), re-gating the inliers;
//! 5. checks that turn a weak answer into "not enough structure" ([`Degeneracy`]): too
//!    few landmarks or inliers, a rival transform nearly as well supported, parallel and
//!    collinear trunks, a weakly constrained direction of the covariance.
//!
//! [`odometry`] chains registrations over a sequence of scans, scan to scan and scan to
//! a landmark [`map`]; the simulator crate makes scan pairs and paths with ground truth.
//!
//! # Examples
//! ```
//! use trunkline_core::geometry::Vec3;
//! use trunkline_core::localize::{register, Landmark, RegisterParams};
//! use nalgebra::{Isometry3, Translation3, UnitQuaternion};
//! let a: Vec<Landmark> = [(4.0, 1.0), (-3.0, 6.0), (7.5, -4.0), (-6.0, -5.0), (1.0, 9.0)]
//!     .iter()
//!     .map(|&(x, y)| {
//!         let foot = Vec3::new(x, y, -1.0);
//!         Landmark::new(foot, foot + Vec3::new(0.02 * x, 0.01 * y, 6.0), 0.2).unwrap()
//!     })
//!     .collect();
//! let b_from_a = Isometry3::from_parts(
//!     Translation3::new(1.0, -0.5, 0.1),
//!     UnitQuaternion::from_euler_angles(0.05, 0.0, 0.5),
//! );
//! let b: Vec<Landmark> = a.iter().rev().map(|l| l.transformed(&b_from_a)).collect();
//! let r = register(&a, &b, &RegisterParams::default()).unwrap();
//! assert!(!r.is_degenerate());
//! assert!((r.a_from_b * b_from_a).translation.vector.norm() < 1e-6);
//! assert_eq!(r.inliers(), 5);
//! ```

pub mod align;
pub mod associate;
pub mod clique;
pub mod ground;
pub mod landmark;
pub mod map;
pub mod odometry;
pub mod params;
pub mod refine;
pub mod relocate;
pub mod result;

pub use ground::{attach_ground_feet, GroundParams};
pub use landmark::{Landmark, ScanLandmarks};
pub use map::LandmarkMap;
pub use odometry::{Odometry, OdometryParams, OdometryStep};
pub use params::{AssociateParams, DegeneracyParams, RefineParams, RegisterParams};
pub use result::{Degeneracy, Diagnostics, Match, Registration};

use crate::trunk::Trunk;
use crate::{Error, Result};
use associate::Candidate;
use nalgebra::Isometry3;
use refine::Refined;

/// A refined transform and its inliers.
#[derive(Debug, Clone, PartialEq)]
pub struct Hypothesis {
    /// The refinement at the final inliers.
    pub refined: Refined,
    /// One-to-one inliers.
    pub inliers: Vec<Candidate>,
}

/// Closed form from `seed`, then refine and re-gate among `cands` twice.
pub fn hypothesis(
    a: &ScanLandmarks,
    b: &ScanLandmarks,
    seed: &[Candidate],
    cands: &[Candidate],
    p: &RegisterParams,
) -> Option<Hypothesis> {
    let rp = &p.refine;
    let init = align::initial_transform(
        a,
        b,
        seed,
        2.0 * rp.foot_sigma_m + 20.0 * rp.foot_sigma_per_m,
    )?;
    let (la, lb) = (&a.landmarks, &b.landmarks);
    let mut refined = refine::refine(la, lb, seed, init, rp);
    let mut inliers = seed.to_vec();
    for _ in 0..2 {
        let next = refine::gate(
            la,
            lb,
            cands,
            &refined.a_from_b,
            rp.inlier_distance_m,
            rp.inlier_angle_rad,
            rp.samples_per_segment,
        );
        if next == inliers || next.len() < 2 {
            break;
        }
        refined = refine::refine(la, lb, &next, refined.a_from_b, rp);
        inliers = next;
    }
    Some(Hypothesis { refined, inliers })
}

/// Registers landmark set `b` onto `a` without an initial guess: `a_from_b` maps B's
/// points into A's frame. See the module docs for the stages and the degeneracy checks.
///
/// Errors: invalid parameters or a non-finite landmark. A lack of structure is not an
/// error but a result with [`Registration::degeneracy`] set.
pub fn register(a: &[Landmark], b: &[Landmark], params: &RegisterParams) -> Result<Registration> {
    params.validate()?;
    for (name, set) in [("A", a), ("B", b)] {
        if let Some(i) = set.iter().position(|l| !landmark_is_finite(l)) {
            return Err(Error::NonFinite {
                what: format!("landmark {i} of scan {name} (or it has no direction)"),
            });
        }
    }
    let dp = &params.degeneracy;
    let mut diag = Diagnostics::default();
    if a.len() < dp.min_inliers || b.len() < dp.min_inliers {
        let why = Degeneracy::TooFewLandmarks {
            a: a.len(),
            b: b.len(),
        };
        return Ok(Registration::not_enough(why, diag));
    }
    let (sa, sb) = (
        ScanLandmarks::new(a.to_vec()),
        ScanLandmarks::new(b.to_vec()),
    );
    let assoc = associate::associate(&sa, &sb, &params.associate);
    diag.candidates = assoc.candidates.len();
    diag.clique = assoc.clique.vertices.len();
    diag.clique_exact = assoc.clique.exact;
    let seed = assoc.matches();
    let too_few = |found| Degeneracy::TooFewMatches { found };
    if seed.len() < dp.min_inliers {
        return Ok(Registration::not_enough(too_few(seed.len()), diag));
    }
    let Some(best) = hypothesis(&sa, &sb, &seed, &assoc.candidates, params) else {
        return Ok(Registration::not_enough(too_few(0), diag));
    };
    diag.iterations = best.refined.iterations;
    let mut out = Registration {
        a_from_b: best.refined.a_from_b,
        matches: best
            .inliers
            .iter()
            .map(|c| Match { a: c.a, b: c.b })
            .collect(),
        rms_m: best.refined.rms_m,
        covariance: result::covariance(
            &best.refined.information,
            best.refined.chi2,
            best.refined.rows,
        ),
        degeneracy: None,
        diagnostics: diag,
    };
    let n = best.inliers.len();
    out.diagnostics.rival_inliers = rival_inliers(&sa, &sb, &assoc, &best, params);
    out.degeneracy = if n < dp.min_inliers {
        Some(too_few(n))
    } else if out.diagnostics.rival_inliers >= 2
        && out.diagnostics.rival_inliers + dp.rival_margin >= n
    {
        Some(Degeneracy::Ambiguous {
            inliers: n,
            rival: out.diagnostics.rival_inliers,
        })
    } else if parallel_and_collinear(&sa, &best.inliers, dp) {
        Some(Degeneracy::ParallelCollinear)
    } else {
        weakly_constrained(&out, dp)
    };
    Ok(out)
}

/// The landmarks of extracted `trunks` with their ground feet from `scan` (the scan the
/// trunks came from).
pub fn landmarks_from_scan(scan: &crate::scan::Scan, trunks: &[Trunk]) -> Vec<Landmark> {
    let mut l: Vec<Landmark> = trunks.iter().map(Landmark::from_trunk).collect();
    attach_ground_feet(scan, &mut l, &GroundParams::default());
    l
}

/// [`register`] on extracted trunks (bottom ends only, no ground feet: prefer
/// [`landmarks_from_scan`] when the scans are at hand).
pub fn register_trunks(a: &[Trunk], b: &[Trunk], params: &RegisterParams) -> Result<Registration> {
    let la: Vec<Landmark> = a.iter().map(Landmark::from_trunk).collect();
    let lb: Vec<Landmark> = b.iter().map(Landmark::from_trunk).collect();
    register(&la, &lb, params)
}

fn landmark_is_finite(l: &Landmark) -> bool {
    let v = [l.bottom_m, l.top_m, l.direction];
    v.iter().all(|x| x.iter().all(|c| c.is_finite()))
        && (l.direction.norm() - 1.0).abs() < 1e-6
        && l.radius_m.is_finite()
}

/// Inliers of the best rival: a clique among the candidates that `best` rejects (even
/// with loose gates), refined and gated like the best one; 0 when there is none or it
/// agrees with `best`.
fn rival_inliers(
    a: &ScanLandmarks,
    b: &ScanLandmarks,
    assoc: &associate::Association,
    best: &Hypothesis,
    p: &RegisterParams,
) -> usize {
    let rp = &p.refine;
    let t = &best.refined.a_from_b;
    let others: Vec<usize> = (0..assoc.candidates.len())
        .filter(|&v| {
            let c = assoc.candidates[v];
            let (d, ang) = refine::pair_fit(
                &a.landmarks[c.a],
                &b.landmarks[c.b],
                t,
                rp.samples_per_segment,
            );
            d > 3.0 * rp.inlier_distance_m || ang > 2.0 * rp.inlier_angle_rad
        })
        .collect();
    let rc = clique::max_clique(&assoc.graph, Some(&others), p.associate.max_clique_steps);
    if rc.vertices.len() < 2 || rc.vertices.len() + p.degeneracy.rival_margin < best.inliers.len() {
        return 0;
    }
    let seed: Vec<Candidate> = rc.vertices.iter().map(|&v| assoc.candidates[v]).collect();
    let Some(rival) = hypothesis(a, b, &seed, &assoc.candidates, p) else {
        return 0;
    };
    let diff = rival.refined.a_from_b.inverse() * t;
    let same = diff.translation.vector.norm() < 2.0 * rp.inlier_distance_m
        && diff.rotation.angle() < rp.inlier_angle_rad;
    if same {
        0
    } else {
        rival.inliers.len()
    }
}

/// All inlier directions within `parallel_tol_rad` of their mean and the inlier
/// crossings within `min_spread_m` of one line.
fn parallel_and_collinear(a: &ScanLandmarks, inliers: &[Candidate], p: &DegeneracyParams) -> bool {
    if inliers.is_empty() {
        return true;
    }
    let dirs: Vec<_> = inliers.iter().map(|c| a.landmarks[c.a].direction).collect();
    let Some(mean) = dirs
        .iter()
        .sum::<crate::geometry::Vec3>()
        .try_normalize(1e-12)
    else {
        return false;
    };
    let cos = p.parallel_tol_rad.cos();
    if dirs.iter().any(|d| d.dot(&mean) < cos) {
        return false;
    }
    let pts: Vec<_> = inliers.iter().map(|c| a.crossing_m[c.a]).collect();
    let n = pts.len() as f64;
    let c = pts.iter().sum::<crate::geometry::Vec3>() / n;
    let scatter: nalgebra::Matrix3<f64> = pts.iter().map(|p| (p - c) * (p - c).transpose()).sum();
    let mut ev: Vec<f64> = scatter.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(|x, y| y.total_cmp(x));
    (ev[1].max(0.0) / n).sqrt() < p.min_spread_m
}

/// `WeaklyConstrained` when the covariance is missing or too wide.
fn weakly_constrained(r: &Registration, p: &DegeneracyParams) -> Option<Degeneracy> {
    let (rot, tr) = r
        .std_devs()
        .unwrap_or(([f64::INFINITY; 3], [f64::INFINITY; 3]));
    let max = |v: [f64; 3]| v.iter().copied().fold(0.0, f64::max);
    let (rs, ts) = (max(rot), max(tr));
    (rs > p.max_rotation_std_rad || ts > p.max_translation_std_m).then_some(
        Degeneracy::WeaklyConstrained {
            translation_std_m: ts,
            rotation_std_rad: rs,
        },
    )
}

/// Rotation angle (rad) and translation norm (m) of `estimate⁻¹ · truth`.
pub fn pose_error(estimate: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let e = estimate.inverse() * truth;
    (e.rotation.angle(), e.translation.vector.norm())
}
