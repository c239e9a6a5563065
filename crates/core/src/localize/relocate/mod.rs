//! Global relocalisation against a tree map: "where am I?" with no prior pose (after a
//! restart, a GNSS outage, for a loop closure).
//!
//! The map is a list of trees ([`MapTree`]: a forest inventory's stem positions, with
//! ground elevation and DBH when known, or the trunks of a map `odometry` wrote). A
//! [`Relocator`] is built once per map and kept in memory; each query takes one scan's
//! trunk landmarks (sensor frame) and runs:
//! 1. [`query`] — level the scan by its reference up (roll and pitch from the trunk axes),
//!    take each trunk's position at breast height above the scan's ground;
//! 2. [`descriptor`] — triangles of scan trunks (sides 1.5–12 m) looked up by their sorted,
//!    binned side lengths in the map's triangle index (built once), same orientation only,
//!    radii compared where both sides have one;
//! 3. [`vote`] — each triangle match proposes a planar pose (heading free); the
//!    best-supported pose bins become candidates;
//! 4. [`verify`] — per candidate, nearby map trees as candidate pairs, the registration's
//!    pairwise-consistency clique and Gauss–Newton refinement give the 6D pose and its
//!    inliers;
//! 5. the best-supported pose is the answer unless a *different* pose has nearly as many
//!    inliers (`ambiguous`: a regular plantation) or too few trunks agree (`degeneracy`).
//!
//! Cost: the map index holds O(N·k²) triangles for N trees with k neighbours within the
//! longest side; a query looks up its own triangles, each in a handful of hash bins, so
//! its time grows with the number of map triangles per bin — linearly in the map area
//! at worst, never as scan² × map².
//!
//! # Examples
//! ```
//! use trunkline_core::geometry::Vec3;
//! use trunkline_core::localize::relocate::{MapTree, RelocateParams, Relocator};
//! use trunkline_core::localize::Landmark;
//! use nalgebra::{Isometry3, Translation3, UnitQuaternion};
//! // A small irregular stand, UTM-sized coordinates.
//! let xy: Vec<(f64, f64)> = (0..60)
//!     .map(|i| {
//!         let f = i as f64;
//!         ((f * 7.31).sin() * 25.0 + (f * 0.37).cos() * 3.0, (f * 3.17).cos() * 25.0)
//!     })
//!     .collect();
//! let map: Vec<MapTree> = xy.iter().map(|&(x, y)| MapTree::at(x + 500_000.0, y + 5_000_000.0)).collect();
//! let reloc = Relocator::new(&map, RelocateParams::default()).unwrap();
//! // The sensor 1 m above the ground at (3, −2), heading 100°.
//! let map_from_scan = Isometry3::from_parts(
//!     Translation3::new(500_003.0, 4_999_998.0, 1.0),
//!     UnitQuaternion::from_euler_angles(0.0, 0.0, 100f64.to_radians()),
//! );
//! let scan: Vec<Landmark> = xy
//!     .iter()
//!     .filter(|&&(x, y)| (x - 3.0).hypot(y + 2.0) < 15.0)
//!     .map(|&(x, y)| {
//!         let s = map_from_scan.inverse();
//!         let b = s * nalgebra::Point3::new(x + 500_000.0, y + 5_000_000.0, 0.3);
//!         let t = s * nalgebra::Point3::new(x + 500_000.0, y + 5_000_000.0, 5.0);
//!         Landmark::new(b.coords, t.coords, 0.15).unwrap()
//!     })
//!     .collect();
//! let r = reloc.locate(&scan).unwrap();
//! assert!(r.is_confident());
//! let p = r.position_m();
//! assert!((p[0] - 500_003.0).abs() < 0.01 && (p[1] - 4_999_998.0).abs() < 0.01);
//! assert!((r.heading_deg() - 100.0).abs() < 0.1);
//! ```

pub mod descriptor;
pub mod params;
pub mod query;
pub mod result;
pub mod tree_map;
pub mod verify;
pub mod vote;

pub use params::RelocateParams;
pub use result::{RelocateDegeneracy, RelocateMatch, Relocation, RunnerUp};
pub use tree_map::{MapTree, TreeMap};

use super::landmark::Landmark;
use crate::trunk::Trunk;
use crate::validate::Validate;
use crate::{Error, Result};
use descriptor::{triangles, Triangle, TriangleIndex};
use nalgebra::{Isometry3, Vector2};
use query::Query;
use verify::{radius_ok, Verified};
use vote::{angle_diff, fit_pose2, Votes};

/// The query's triangles are drawn from at most this many times `max_query_triangles`
/// (memory bound for scans with many trunks).
const QUERY_TRIANGLE_POOL: usize = 20;

/// A tree map with its triangle index, ready for queries (module docs).
#[derive(Debug, Clone)]
pub struct Relocator {
    params: RelocateParams,
    map: Option<TreeMap>,
    index: TriangleIndex,
}

impl Relocator {
    /// Builds the local frame and the triangle index of `trees`. An empty list gives a
    /// relocator whose answers are [`RelocateDegeneracy::EmptyMap`]. Errors: invalid
    /// parameters, a non-finite tree, more triangles than `max_map_triangles`.
    pub fn new(trees: &[MapTree], params: RelocateParams) -> Result<Self> {
        params.validate()?;
        if trees.is_empty() {
            return Ok(Relocator {
                params,
                map: None,
                index: TriangleIndex::new(Vec::new(), 1.0),
            });
        }
        let map = TreeMap::new(trees, params.breast_height_m, params.max_side_m)?;
        let pts = &map.positions_m;
        let (tris, cut) = triangles(
            pts,
            |i| map.near(&pts[i], params.max_side_m),
            params.min_side_m,
            params.max_side_m,
            params.max_map_triangles,
        );
        if cut {
            return Err(Error::param(
                "relocate.max_map_triangles",
                format!(
                    "the map of {} trees has more than {} triangles; raise the budget or lower relocate.max_side_m",
                    trees.len(),
                    params.max_map_triangles
                ),
            ));
        }
        Ok(Relocator {
            index: TriangleIndex::new(tris, params.side_bin_m),
            params,
            map: Some(map),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &RelocateParams {
        &self.params
    }

    /// The map in its local frame (`None` for an empty map).
    pub fn map(&self) -> Option<&TreeMap> {
        self.map.as_ref()
    }

    /// Triangles in the index.
    pub fn triangle_count(&self) -> usize {
        self.index.len()
    }

    /// [`Relocator::locate`] on extracted trunks (no ground feet).
    pub fn locate_trunks(&self, trunks: &[Trunk]) -> Result<Relocation> {
        let l: Vec<Landmark> = trunks.iter().map(Landmark::from_trunk).collect();
        self.locate(&l)
    }

    /// Where the scan whose trunk `landmarks` (sensor frame, ideally with ground feet)
    /// are given stands in the map (module docs). Errors: a non-finite landmark; a lack
    /// of structure is a result with `degeneracy` or `ambiguous` set.
    pub fn locate(&self, landmarks: &[Landmark]) -> Result<Relocation> {
        if let Some(i) = landmarks.iter().position(|l| {
            ![l.bottom_m, l.top_m, l.direction]
                .iter()
                .all(|v| v.iter().all(|c| c.is_finite()))
                || !l.radius_m.is_finite()
        }) {
            return Err(Error::NonFinite {
                what: format!("scan landmark {i}"),
            });
        }
        let p = &self.params;
        let Some(map) = &self.map else {
            return Ok(Relocation::degenerate(RelocateDegeneracy::EmptyMap));
        };
        if landmarks.len() < 3 {
            return Ok(Relocation::degenerate(RelocateDegeneracy::TooFewTrunks {
                found: landmarks.len(),
            }));
        }
        let q = Query::new(
            landmarks,
            p.max_query_trunks,
            p.breast_height_m,
            p.min_side_m,
            p.max_side_m,
            p.max_query_triangles.saturating_mul(QUERY_TRIANGLE_POOL),
        );
        let votes = self.vote(map, &q);
        let cands = votes.best(
            p.max_candidates,
            p.distinct_distance_m.max(2.0 * p.vote_bin_m),
            (2.0 * p.vote_bin_deg).to_radians(),
        );
        if cands.is_empty() {
            let mut r = Relocation::degenerate(RelocateDegeneracy::NoCandidate);
            r.votes_cast = votes.cast;
            return Ok(r);
        }
        let rp = verify::register_params(map, p);
        let mut verified: Vec<(Verified, u32)> = cands
            .iter()
            .filter_map(|c| verify::verify(map, &q, &c.pose, p, &rp).map(|v| (v, c.votes)))
            .collect();
        verified.sort_by(|a, b| {
            b.0.inliers
                .len()
                .cmp(&a.0.inliers.len())
                .then(a.0.rms_m.total_cmp(&b.0.rms_m))
        });
        let Some((best, best_votes)) = verified.first() else {
            let mut r = Relocation::degenerate(RelocateDegeneracy::NoCandidate);
            r.votes_cast = votes.cast;
            r.candidates_verified = cands.len();
            return Ok(r);
        };
        let to_map = |v: &Verified| map.map_from_local * v.local_from_scan;
        let heading = |iso: &Isometry3<f64>| {
            let x = iso.rotation * nalgebra::Vector3::x();
            x.y.atan2(x.x)
        };
        let best_iso = to_map(best);
        let runner = verified[1..].iter().find(|(v, _)| {
            let iso = to_map(v);
            let d = (iso.translation.vector - best_iso.translation.vector)
                .xy()
                .norm();
            let h = angle_diff(heading(&iso), heading(&best_iso)).abs();
            d > p.distinct_distance_m || h > p.distinct_heading_deg.to_radians()
        });
        let n = best.inliers.len();
        let runner_up = runner.map(|(v, _)| {
            let iso = to_map(v);
            RunnerUp {
                inliers: v.inliers.len(),
                x_m: iso.translation.x,
                y_m: iso.translation.y,
                heading_deg: heading(&iso).to_degrees(),
            }
        });
        let (heading_std_deg, position_std_m) = best
            .std
            .map_or((f64::INFINITY, f64::INFINITY), |(h, x)| (h.to_degrees(), x));
        let ambiguous = runner_up
            .is_some_and(|r| r.inliers >= 3 && r.inliers as f64 >= p.ambiguity_ratio * n as f64);
        Ok(Relocation {
            map_from_scan: best_iso,
            matches: best
                .inliers
                .iter()
                .map(|&(m, j, d)| RelocateMatch {
                    map: m,
                    scan: q.input_index[j],
                    residual_m: d,
                })
                .collect(),
            rms_m: best.rms_m,
            votes: *best_votes,
            runner_up,
            ambiguous,
            heading_std_deg,
            position_std_m,
            degeneracy: if n < p.min_inliers {
                Some(RelocateDegeneracy::TooFewInliers { found: n })
            } else if heading_std_deg > p.max_heading_std_deg
                || position_std_m > p.max_position_std_m
            {
                Some(RelocateDegeneracy::WeaklyConstrained {
                    heading_std_deg,
                    position_std_m,
                })
            } else {
                None
            },
            candidates_verified: cands.len(),
            votes_cast: votes.cast,
        })
    }

    fn vote(&self, map: &TreeMap, q: &Query) -> Votes {
        let p = &self.params;
        let mut votes = Votes::new(p.vote_bin_m, p.vote_bin_deg.to_radians());
        let scan_radii: Vec<f64> = q.scan.landmarks.iter().map(|l| l.radius_m).collect();
        let accept = |qi: u32, mi: u32| {
            let r = map.radii_m[mi as usize];
            radius_ok((!r.is_nan()).then_some(r), scan_radii[qi as usize], p)
        };
        let n = q.triangles.len().min(p.max_query_triangles);
        let stride = q.triangles.len() as f64 / n.max(1) as f64;
        for i in 0..n {
            let t = &q.triangles[(i as f64 * stride) as usize];
            if votes.cast >= p.max_votes {
                break;
            }
            self.index.matches(t, p.side_tol_m, accept, |m| {
                let from: [Vector2<f64>; 3] = m.query.map(|i| q.positions_m[i as usize]);
                let to: [Vector2<f64>; 3] = m.map.map(|i| map.positions_m[i as usize]);
                if let Some(pose) = fit_pose2(&from, &to) {
                    votes.add(&pose);
                }
            });
        }
        votes
    }
}

/// Triangles of a query, for tests and benches.
pub fn query_triangles(q: &Query) -> &[Triangle] {
    &q.triangles
}
