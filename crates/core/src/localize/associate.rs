//! Association without an initial guess: pairwise invariants and a maximum clique.
//!
//! 1. Candidates: every pair (trunk i of A, trunk j of B) whose radii agree.
//! 2. Two candidates (i, j) and (k, l) are compatible when i ≠ k, j ≠ l and the pair
//!    (i, k) in A looks like the pair (j, l) in B: the same angle between the two
//!    directions, and the same separation of their crossings of the plane through the
//!    sensor perpendicular to up ([`ScanLandmarks`]). The separation is invariant under
//!    the rigid motion up to the sensor's height change along up, which moves the
//!    crossing of a leaning trunk; the tolerance grows with how differently the two
//!    trunks lean (their `drift_per_m`).
//! 3. Consensus: the largest set of mutually compatible candidates, a maximum clique
//!    ([`super::clique`]). Trunks seen in one scan only never enter it.
//!
//! The invariants say nothing about handedness; a mirror-image consensus fails the
//! rigid fit of [`super::refine`] and is rejected there.

use super::clique::{max_clique, Clique, Graph};
use super::landmark::ScanLandmarks;
use super::params::AssociateParams;

/// A candidate correspondence: landmark `a` of scan A and landmark `b` of scan B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Candidate {
    /// Index in A.
    pub a: usize,
    /// Index in B.
    pub b: usize,
}

/// Pairwise invariants of one scan, `n × n` row-major.
#[derive(Debug, Clone, PartialEq)]
struct PairTable {
    n: usize,
    separation_m: Vec<f64>,
    drift: Vec<f64>,
    angle_rad: Vec<f64>,
}

impl PairTable {
    fn new(s: &ScanLandmarks) -> Self {
        let n = s.len();
        let mut t = PairTable {
            n,
            separation_m: vec![0.0; n * n],
            drift: vec![0.0; n * n],
            angle_rad: vec![0.0; n * n],
        };
        for i in 0..n {
            for k in i + 1..n {
                let sep = (s.crossing_m[k] - s.crossing_m[i]).norm();
                let drift = (s.drift_per_m[k] - s.drift_per_m[i]).norm();
                let cos = s.landmarks[i]
                    .direction
                    .dot(&s.landmarks[k].direction)
                    .clamp(-1.0, 1.0);
                for (x, y) in [(i, k), (k, i)] {
                    t.separation_m[x * n + y] = sep;
                    t.drift[x * n + y] = drift;
                    t.angle_rad[x * n + y] = cos.acos();
                }
            }
        }
        t
    }

    #[inline]
    fn get(&self, i: usize, k: usize) -> (f64, f64, f64) {
        let x = i * self.n + k;
        (self.separation_m[x], self.drift[x], self.angle_rad[x])
    }
}

/// The consensus graph and its best clique.
#[derive(Debug, Clone, PartialEq)]
pub struct Association {
    /// Candidate correspondences (vertices of the graph).
    pub candidates: Vec<Candidate>,
    /// Compatibility between candidates.
    pub graph: Graph,
    /// The maximum clique (indices into `candidates`).
    pub clique: Clique,
}

impl Association {
    /// The clique as correspondences.
    pub fn matches(&self) -> Vec<Candidate> {
        self.clique
            .vertices
            .iter()
            .map(|&v| self.candidates[v])
            .collect()
    }
}

/// Candidate correspondences: radii agree within tolerance; at most
/// `max_candidates`, best radius agreement first, then in (a, b) order.
pub fn candidates(a: &ScanLandmarks, b: &ScanLandmarks, p: &AssociateParams) -> Vec<Candidate> {
    let mut out: Vec<(f64, Candidate)> = Vec::new();
    for (ia, la) in a.landmarks.iter().enumerate() {
        for (ib, lb) in b.landmarks.iter().enumerate() {
            let tol = p.radius_abs_tol_m + p.radius_rel_tol * la.radius_m.max(lb.radius_m);
            let diff = (la.radius_m - lb.radius_m).abs();
            if diff <= tol {
                out.push((diff / tol, Candidate { a: ia, b: ib }));
            }
        }
    }
    if out.len() > p.max_candidates {
        out.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        out.truncate(p.max_candidates);
        out.sort_by_key(|x| x.1);
    }
    out.into_iter().map(|(_, c)| c).collect()
}

/// The compatibility graph over `cands` (module docs, step 2).
pub fn compatibility_graph(
    a: &ScanLandmarks,
    b: &ScanLandmarks,
    cands: &[Candidate],
    p: &AssociateParams,
) -> Graph {
    let (ta, tb) = (PairTable::new(a), PairTable::new(b));
    let mut g = Graph::new(cands.len());
    for (u, cu) in cands.iter().enumerate() {
        for (v, cv) in cands.iter().enumerate().skip(u + 1) {
            if cu.a == cv.a || cu.b == cv.b {
                continue;
            }
            let (sa, da, aa) = ta.get(cu.a, cv.a);
            let (sb, db, ab) = tb.get(cu.b, cv.b);
            if (aa - ab).abs() > p.angle_tol_rad {
                continue;
            }
            let tol = p.distance_tol_m
                + p.distance_rel_tol * sa.max(sb)
                + p.height_change_max_m * da.max(db);
            if (sa - sb).abs() <= tol {
                g.add_edge(u, v);
            }
        }
    }
    g
}

/// Candidates, graph and maximum clique for scans `a` and `b`.
pub fn associate(a: &ScanLandmarks, b: &ScanLandmarks, p: &AssociateParams) -> Association {
    let cands = candidates(a, b, p);
    let graph = compatibility_graph(a, b, &cands, p);
    let clique = max_clique(&graph, None, p.max_clique_steps);
    Association {
        candidates: cands,
        graph,
        clique,
    }
}

#[cfg(test)]
mod tests {
    use super::super::landmark::Landmark;
    use super::*;
    use crate::geometry::Vec3;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn forest() -> Vec<Landmark> {
        [
            (4.0, 1.0, 0.10),
            (-3.0, 6.0, 0.22),
            (7.5, -4.0, 0.15),
            (-6.0, -5.0, 0.18),
            (1.0, 9.0, 0.12),
            (10.0, 3.0, 0.25),
        ]
        .iter()
        .map(|&(x, y, r)| {
            let b = Vec3::new(x, y, -1.0);
            Landmark::new(b, b + Vec3::new(0.01 * x, -0.01 * y, 6.0), r).unwrap()
        })
        .collect()
    }

    #[test]
    fn recovers_a_permuted_subset_without_a_guess() {
        let a = forest();
        let iso = Isometry3::from_parts(
            Translation3::new(2.0, -1.0, 0.2),
            UnitQuaternion::from_euler_angles(0.08, -0.1, 0.6),
        );
        // B sees trunks 5, 0, 2, 3 of A (in that order) and one of its own.
        let mut b: Vec<Landmark> = [5, 0, 2, 3]
            .iter()
            .map(|&i| a[i].transformed(&iso))
            .collect();
        b.push(Landmark::new(Vec3::new(-9.0, 2.0, -1.0), Vec3::new(-9.0, 2.0, 4.0), 0.15).unwrap());
        let (sa, sb) = (ScanLandmarks::new(a), ScanLandmarks::new(b));
        let mut m = associate(&sa, &sb, &AssociateParams::default()).matches();
        m.sort();
        let expect: Vec<Candidate> = [(0, 1), (2, 2), (3, 3), (5, 0)]
            .iter()
            .map(|&(a, b)| Candidate { a, b })
            .collect();
        assert_eq!(m, expect);
    }

    #[test]
    fn empty_sets_give_no_candidates() {
        let e = ScanLandmarks::new(Vec::new());
        let a = ScanLandmarks::new(forest());
        assert!(associate(&e, &a, &AssociateParams::default())
            .matches()
            .is_empty());
        assert!(associate(&a, &e, &AssociateParams::default())
            .matches()
            .is_empty());
    }
}
