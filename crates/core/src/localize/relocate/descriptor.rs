//! Rotation-invariant descriptors of local tree constellations: triangles of trees
//! whose sides lie within `[min_side_m, max_side_m]`, keyed by their sorted side
//! lengths, with the orientation (clockwise or not) that a rigid motion in the plane
//! keeps and a mirror flips.
//!
//! A triangle's vertices are ordered by the length of the side opposite them (shortest
//! first); the key is the three sorted lengths binned by `side_bin_m`. Sorting is
//! 1-Lipschitz in the max norm, so two triangles whose sides agree within a tolerance
//! under some vertex correspondence also agree sorted: a look-up of the bins within the
//! tolerance around the sorted query sides finds every match ([`TriangleIndex::matches`]
//! then tries the vertex orders that fit, for near-isosceles triangles).

use nalgebra::Vector2;
use std::collections::HashMap;

/// One triangle of points `v` (indices), sides `sides_m[k]` opposite `v[k]`, ascending.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangle {
    /// Vertex indices, ordered by the opposite side (shortest first).
    pub v: [u32; 3],
    /// Side lengths opposite `v[0]`, `v[1]`, `v[2]`, metres, ascending.
    pub sides_m: [f64; 3],
    /// True when `v[0] → v[1] → v[2]` turns counter-clockwise.
    pub ccw: bool,
}

impl Triangle {
    /// The triangle of points `i`, `j`, `k` of `pts`; `None` outside the side bounds.
    pub fn new(pts: &[Vector2<f64>], ids: [u32; 3], min_m: f64, max_m: f64) -> Option<Self> {
        let p = |k: usize| pts[ids[k] as usize];
        let opp = [
            (p(1) - p(2)).norm(),
            (p(0) - p(2)).norm(),
            (p(0) - p(1)).norm(),
        ];
        if opp.iter().any(|&s| s < min_m || s > max_m) {
            return None;
        }
        let mut order = [0usize, 1, 2];
        order.sort_by(|&a, &b| opp[a].total_cmp(&opp[b]));
        let v = order.map(|o| ids[o]);
        let q = |k: usize| pts[v[k] as usize];
        let (a, b) = (q(1) - q(0), q(2) - q(0));
        Some(Triangle {
            v,
            sides_m: order.map(|o| opp[o]),
            ccw: a.perp(&b) > 0.0,
        })
    }
}

/// Every triangle of `pts` with sides in `[min_m, max_m]`, each once (`i < j < k`),
/// stopping after `limit` triangles; `neighbours(i)` lists the points within `max_m` of
/// point `i` (any order, may include `i`). Returns the triangles and whether the limit cut
/// the list.
pub fn triangles(
    pts: &[Vector2<f64>],
    neighbours: impl Fn(usize) -> Vec<u32>,
    min_m: f64,
    max_m: f64,
    limit: usize,
) -> (Vec<Triangle>, bool) {
    let mut out = Vec::new();
    for i in 0..pts.len() {
        let mut nb: Vec<u32> = neighbours(i)
            .into_iter()
            .filter(|&j| j as usize > i)
            .collect();
        nb.sort_unstable();
        for (a, &j) in nb.iter().enumerate() {
            for &k in &nb[a + 1..] {
                if let Some(t) = Triangle::new(pts, [i as u32, j, k], min_m, max_m) {
                    if out.len() == limit {
                        return (out, true);
                    }
                    out.push(t);
                }
            }
        }
    }
    (out, false)
}

/// The map's triangles hashed by binned sorted sides: stored sorted by bin, then by
/// shortest side, so a bin is one contiguous run scanned in order.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleIndex {
    /// The triangles, by bin.
    pub triangles: Vec<Triangle>,
    bins: HashMap<[u16; 3], (u32, u32)>,
    bin_m: f64,
}

/// A triangle match: query vertex `query[k]` corresponds to map vertex `map[k]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TriangleMatch {
    /// Query point indices.
    pub query: [u32; 3],
    /// Map point indices.
    pub map: [u32; 3],
}

/// The six orders of three vertices; odd permutations (the last three) flip the
/// orientation.
const PERMUTATIONS: [[usize; 3]; 6] = [
    [0, 1, 2],
    [1, 2, 0],
    [2, 0, 1],
    [0, 2, 1],
    [2, 1, 0],
    [1, 0, 2],
];

impl TriangleIndex {
    /// Hashes `triangles` by sides binned by `bin_m`.
    pub fn new(triangles: Vec<Triangle>, bin_m: f64) -> Self {
        let key = |t: &Triangle| t.sides_m.map(|s| bin(s, bin_m));
        let mut keyed: Vec<([u16; 3], Triangle)> =
            triangles.into_iter().map(|t| (key(&t), t)).collect();
        keyed.sort_unstable_by(|a, b| {
            a.0.cmp(&b.0)
                .then(a.1.sides_m[0].total_cmp(&b.1.sides_m[0]))
                .then(a.1.v.cmp(&b.1.v))
        });
        let mut bins: HashMap<[u16; 3], (u32, u32)> = HashMap::new();
        for (i, (k, _)) in keyed.iter().enumerate() {
            let e = bins.entry(*k).or_insert((i as u32, i as u32));
            e.1 = i as u32 + 1;
        }
        let triangles: Vec<Triangle> = keyed.into_iter().map(|(_, t)| t).collect();
        TriangleIndex {
            triangles,
            bins,
            bin_m,
        }
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// Calls `f` for every vertex correspondence between query triangle `q` and a map
    /// triangle whose sides agree within `tol_m` (same orientation); `accept(query,
    /// map)` may veto a vertex pair (e.g. by radius). Returns the matches passed to `f`.
    pub fn matches(
        &self,
        q: &Triangle,
        tol_m: f64,
        accept: impl Fn(u32, u32) -> bool,
        mut f: impl FnMut(TriangleMatch),
    ) -> usize {
        let lo = q.sides_m.map(|s| bin(s - tol_m, self.bin_m));
        let hi = q.sides_m.map(|s| bin(s + tol_m, self.bin_m));
        let mut n = 0;
        for b0 in lo[0]..=hi[0] {
            for b1 in lo[1].max(b0)..=hi[1] {
                for b2 in lo[2].max(b1)..=hi[2] {
                    let Some(&(start, end)) = self.bins.get(&[b0, b1, b2]) else {
                        continue;
                    };
                    let run = &self.triangles[start as usize..end as usize];
                    let first = run.partition_point(|m| m.sides_m[0] < q.sides_m[0] - tol_m);
                    for m in &run[first..] {
                        if m.sides_m[0] > q.sides_m[0] + tol_m {
                            break;
                        }
                        // Sorted sides within the tolerance: necessary for any order.
                        if (1..3).any(|k| (q.sides_m[k] - m.sides_m[k]).abs() > tol_m) {
                            continue;
                        }
                        for (pi, perm) in PERMUTATIONS.iter().enumerate() {
                            let flips = pi >= 3;
                            if (m.ccw != q.ccw) != flips {
                                continue;
                            }
                            let ok = (0..3).all(|k| {
                                (q.sides_m[perm[k]] - m.sides_m[k]).abs() <= tol_m
                                    && accept(q.v[perm[k]], m.v[k])
                            });
                            if ok {
                                n += 1;
                                f(TriangleMatch {
                                    query: perm.map(|p| q.v[p]),
                                    map: m.v,
                                });
                            }
                        }
                    }
                }
            }
        }
        n
    }
}

fn bin(s: f64, w: f64) -> u16 {
    (s.max(0.0) / w).floor().min(u16::MAX as f64) as u16
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation2;
    use rand::{Rng, SeedableRng};

    fn brute(pts: &[Vector2<f64>], lo: f64, hi: f64) -> usize {
        let n = pts.len();
        let mut c = 0;
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    let s = [
                        (pts[i] - pts[j]).norm(),
                        (pts[j] - pts[k]).norm(),
                        (pts[i] - pts[k]).norm(),
                    ];
                    c += s.iter().all(|&x| x >= lo && x <= hi) as usize;
                }
            }
        }
        c
    }

    /// The descriptor is invariant under rotation and translation, flips under a mirror,
    /// and the hashed look-up finds exactly the brute-force matches.
    #[test]
    fn invariant_and_complete_against_brute_force() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
        let pts: Vec<Vector2<f64>> = (0..60)
            .map(|_| Vector2::new(rng.random_range(-20.0..20.0), rng.random_range(-20.0..20.0)))
            .collect();
        let all = |_: usize| (0..pts.len() as u32).collect::<Vec<_>>();
        let (tris, cut) = triangles(&pts, all, 1.5, 12.0, usize::MAX);
        assert!(!cut);
        assert_eq!(tris.len(), brute(&pts, 1.5, 12.0));
        let rot = Rotation2::new(2.1);
        let moved: Vec<Vector2<f64>> = pts
            .iter()
            .map(|p| rot * p + Vector2::new(300.0, -7.0))
            .collect();
        let mirror: Vec<Vector2<f64>> = pts.iter().map(|p| Vector2::new(-p.x, p.y)).collect();
        let index = TriangleIndex::new(tris.clone(), 0.5);
        let tol = 0.3;
        for t in tris.iter().take(200) {
            let tm = Triangle::new(&moved, t.v, 1.5, 12.0).unwrap();
            assert!((0..3).all(|k| (tm.sides_m[k] - t.sides_m[k]).abs() < 1e-9));
            assert_eq!(tm.ccw, t.ccw);
            let tr = Triangle::new(&mirror, t.v, 1.5, 12.0).unwrap();
            assert_ne!(tr.ccw, t.ccw);
            // Hashed matches against brute force over all triangles and orders.
            let mut got = Vec::new();
            index.matches(&tm, tol, |_, _| true, |m| got.push(m));
            let mut want = Vec::new();
            for m in &tris {
                for (pi, perm) in PERMUTATIONS.iter().enumerate() {
                    let same_or = (m.ccw == tm.ccw) == (pi < 3);
                    if same_or && (0..3).all(|k| (tm.sides_m[perm[k]] - m.sides_m[k]).abs() <= tol)
                    {
                        want.push(TriangleMatch {
                            query: perm.map(|p| tm.v[p]),
                            map: m.v,
                        });
                    }
                }
            }
            let key = |m: &TriangleMatch| (m.query, m.map);
            got.sort_by_key(key);
            want.sort_by_key(key);
            assert_eq!(got, want);
            assert!(got.iter().any(|m| m.query == m.map));
        }
    }
}
