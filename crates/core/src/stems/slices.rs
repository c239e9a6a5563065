//! Stage 2 — horizontal slices above the ground, clustered in 2D (DBSCAN over a grid of
//! cells of its radius), one robust circle per cluster ([`crate::geometry::fit_circle_robust`]),
//! kept by its inliers, arc coverage and residual.

use super::params::StemParams;
use crate::geometry::{fit_circle_robust, RobustCircleOptions, Vec2};
use rayon::prelude::*;

/// A circle fitted in one slice.
#[derive(Debug, Clone, PartialEq)]
pub struct SliceCircle {
    /// Slice index from the lowest, 0-based.
    pub slice: u32,
    /// Centre in XY, metres.
    pub center_m: Vec2,
    /// Mean Z of the inliers, metres.
    pub z_m: f64,
    /// Mean height of the inliers above the ground, metres.
    pub height_m: f64,
    /// Radius, metres.
    pub radius_m: f64,
    /// RMS residual of the inliers, metres.
    pub rms_m: f64,
    /// Arc coverage of the inliers, radians.
    pub arc_coverage_rad: f64,
    /// The inliers, metres (same frame as the input).
    pub points: Vec<[f64; 3]>,
}

/// Counts of the slice stage.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct SliceCounts {
    /// Slices cut.
    pub slices: u64,
    /// Points in the slices.
    pub points: u64,
    /// DBSCAN clusters with enough points for a circle.
    pub clusters: u64,
    /// Circles kept.
    pub circles: u64,
}

/// Points binned in square cells of the DBSCAN radius: a point's neighbours within the
/// radius are in its cell's 3 × 3 block, whose cells lie in three runs of the cells
/// sorted by (row, column). For one fixed radius this does per query what a k-d tree
/// does in a few comparisons, and it is built by one radix sort.
struct CellGrid {
    /// Point indices, sorted by cell.
    order: Vec<u32>,
    /// Where each cell's points start in `order` (one more entry at the end).
    starts: Vec<u32>,
    /// Each point's cell, an index into `blocks`.
    cell_of: Vec<u32>,
    /// Per cell, the three runs of cells (first, end) its 3 × 3 block covers, found once
    /// per cell rather than once per query.
    blocks: Vec<[u32; 6]>,
}

impl CellGrid {
    fn new(pts: &[[f32; 2]], cell_m: f32) -> Option<CellGrid> {
        let (mut x0, mut y0) = (f32::INFINITY, f32::INFINITY);
        for q in pts {
            x0 = x0.min(q[0]);
            y0 = y0.min(q[1]);
        }
        if !(x0.is_finite() && y0.is_finite() && cell_m > 0.0) {
            return None;
        }
        let inv = 1.0 / cell_m;
        // Columns and rows from 1, so that the block's first column is never negative.
        let cell = |v: f32, lo: f32| ((v - lo) * inv).clamp(0.0, 1e9) as u64 + 1;
        let mut keyed: Vec<(u64, u32)> = pts
            .iter()
            .enumerate()
            .map(|(i, q)| (cell(q[1], y0) << 32 | cell(q[0], x0), i as u32))
            .collect();
        // By cell, then index (a stable radix sort of keys made in index order).
        radsort::sort_by_key(&mut keyed, |&(key, _)| key);
        // The occupied cells' keys (row << 32 | column), sorted.
        let (mut keys, mut starts) = (Vec::new(), Vec::new());
        let mut cell_of = vec![0u32; pts.len()];
        for (k, &(key, i)) in keyed.iter().enumerate() {
            if keys.last() != Some(&key) {
                keys.push(key);
                starts.push(k as u32);
            }
            cell_of[i as usize] = (keys.len() - 1) as u32;
        }
        starts.push(keyed.len() as u32);
        let order = keyed.into_iter().map(|(_, i)| i).collect();
        let blocks = keys
            .iter()
            .map(|&key| {
                let (row, column) = (key >> 32, key & 0xffff_ffff);
                let mut b = [0u32; 6];
                for (k, r) in (row - 1..=row + 1).enumerate() {
                    let (lo, hi) = (r << 32 | (column - 1), r << 32 | (column + 1));
                    let first = keys.partition_point(|&k| k < lo);
                    let last = first + keys[first..].partition_point(|&k| k <= hi);
                    b[2 * k] = first as u32;
                    b[2 * k + 1] = last as u32;
                }
                b
            })
            .collect();
        Some(CellGrid {
            order,
            starts,
            cell_of,
            blocks,
        })
    }

    /// The three runs of cells of the 3 × 3 block around point `i`.
    fn block_cells(&self, i: usize) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        let b = &self.blocks[self.cell_of[i] as usize];
        (0..3).map(move |k| b[2 * k] as usize..b[2 * k + 1] as usize)
    }

    /// Calls `visit` with every point of the 3 × 3 block of cells around point `i`.
    fn block(&self, i: usize, mut visit: impl FnMut(u32)) {
        for cells in self.block_cells(i) {
            let span = self.starts[cells.start] as usize..self.starts[cells.end] as usize;
            for &j in &self.order[span] {
                visit(j);
            }
        }
    }
}

/// What DBSCAN's expansion ([`expand_clusters`]) asks of a set of points.
trait Neighbourhood {
    /// The neighbours of point `i` (itself included), into `out`.
    fn neighbours(&self, i: usize, out: &mut Vec<usize>);
    /// Point `i` has just been labelled.
    fn labelled(&mut self, _i: usize) {}
    /// Whether every point that can be a neighbour of `i` is labelled already: a core
    /// point `i` then adds nothing to its cluster, so its neighbours need not be found.
    fn settled(&self, _i: usize) -> bool {
        false
    }
}

/// The grid's neighbourhood, with a count of the points not yet labelled in each cell.
struct GridNeighbourhood<'a> {
    pts: &'a [[f32; 2]],
    grid: CellGrid,
    r2: f32,
    unlabelled: Vec<u32>,
}

impl Neighbourhood for GridNeighbourhood<'_> {
    fn neighbours(&self, i: usize, out: &mut Vec<usize>) {
        out.clear();
        let p = self.pts[i];
        self.grid.block(i, |j| {
            let q = self.pts[j as usize];
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            if dx * dx + dy * dy <= self.r2 {
                out.push(j as usize);
            }
        });
    }

    fn labelled(&mut self, i: usize) {
        self.unlabelled[self.grid.cell_of[i] as usize] -= 1;
    }

    fn settled(&self, i: usize) -> bool {
        self.grid
            .block_cells(i)
            .all(|cells| self.unlabelled[cells].iter().all(|&n| n == 0))
    }
}

/// DBSCAN labels of `pts` (None = noise), a cluster id per point. Neighbours are the
/// points within `eps_m` (inclusive), found in a grid of cells of that size; a point
/// whose block of cells is all labelled already is not searched (it could add nothing).
pub fn dbscan(pts: &[[f32; 2]], eps_m: f64, min_points: usize) -> Vec<Option<u32>> {
    let mut labels = vec![None; pts.len()];
    let Some(grid) = CellGrid::new(pts, eps_m as f32) else {
        return labels;
    };
    let unlabelled = grid.starts.windows(2).map(|w| w[1] - w[0]).collect();
    let mut space = GridNeighbourhood {
        pts,
        grid,
        r2: (eps_m * eps_m) as f32,
        unlabelled,
    };
    expand_clusters(&mut labels, min_points, &mut space);
    labels
}

/// DBSCAN's expansion over `labels.len()` points, given each point's neighbours (itself
/// included): seeds in index order, so the labels do not depend on the order in which
/// the neighbours are listed.
fn expand_clusters(labels: &mut [Option<u32>], min_points: usize, space: &mut impl Neighbourhood) {
    let mut visited = vec![false; labels.len()];
    let (mut next_id, mut nb, mut queue) = (0u32, Vec::new(), Vec::new());
    for i in 0..labels.len() {
        if visited[i] {
            continue;
        }
        visited[i] = true;
        space.neighbours(i, &mut nb);
        if nb.len() < min_points {
            continue;
        }
        let id = next_id;
        next_id += 1;
        labels[i] = Some(id);
        space.labelled(i);
        queue.clear();
        join(id, &nb, labels, space, &mut queue);
        while let Some(j) = queue.pop() {
            if visited[j] {
                continue;
            }
            visited[j] = true;
            if space.settled(j) {
                continue;
            }
            space.neighbours(j, &mut nb);
            if nb.len() >= min_points {
                join(id, &nb, labels, space, &mut queue);
            }
        }
    }
}

/// Labels the unlabelled points of `nb` with cluster `id` and queues them. A point joins
/// its cluster when it is queued: every point queued belongs to that cluster, so the
/// labels are those of labelling it when it is taken off the queue.
fn join(
    id: u32,
    nb: &[usize],
    labels: &mut [Option<u32>],
    space: &mut impl Neighbourhood,
    queue: &mut Vec<usize>,
) {
    for &k in nb {
        if labels[k].is_none() {
            labels[k] = Some(id);
            space.labelled(k);
            queue.push(k);
        }
    }
}

/// Cuts the slices, clusters them and fits circles. `heights` are the points' heights
/// above the ground ([`super::dtm::heights_above`]).
pub fn slice_circles(
    points: &[[f64; 3]],
    heights: &[f64],
    p: &StemParams,
) -> (Vec<SliceCircle>, SliceCounts) {
    let n_slices = ((p.max_height_m - p.min_height_m) / p.slice_thickness_m).ceil() as usize;
    let mut by_slice: Vec<Vec<u32>> = vec![Vec::new(); n_slices];
    for (i, &h) in heights.iter().enumerate() {
        if p.in_height_band(h) {
            let s = ((h - p.min_height_m) / p.slice_thickness_m) as usize;
            if s < n_slices {
                by_slice[s].push(i as u32);
            }
        }
    }
    let per_slice: Vec<(Vec<SliceCircle>, u64)> = by_slice
        .par_iter()
        .enumerate()
        .map(|(s, idx)| fit_slice(s as u32, idx, points, heights, p))
        .collect();
    let mut counts = SliceCounts {
        slices: n_slices as u64,
        points: by_slice.iter().map(|v| v.len() as u64).sum(),
        ..SliceCounts::default()
    };
    let mut out = Vec::new();
    for (c, clusters) in per_slice {
        counts.clusters += clusters;
        out.extend(c);
    }
    counts.circles = out.len() as u64;
    (out, counts)
}

fn fit_slice(
    slice: u32,
    idx: &[u32],
    points: &[[f64; 3]],
    heights: &[f64],
    p: &StemParams,
) -> (Vec<SliceCircle>, u64) {
    let pts: Vec<[f32; 2]> = idx
        .iter()
        .map(|&i| {
            let q = points[i as usize];
            [q[0] as f32, q[1] as f32]
        })
        .collect();
    let labels = dbscan(&pts, p.cluster_eps_m, p.cluster_min_points as usize);
    let n_clusters = labels.iter().flatten().map(|&l| l + 1).max().unwrap_or(0) as usize;
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); n_clusters];
    for (k, l) in labels.iter().enumerate() {
        if let Some(l) = l {
            members[*l as usize].push(idx[k]);
        }
    }
    let opts = RobustCircleOptions {
        inlier_m: p.circle_inlier_m,
        samples: p.ransac_samples,
        confidence: p.ransac_confidence,
        min_samples: p.ransac_min_samples,
        min_radius_m: p.min_radius_m,
        max_radius_m: p.max_radius_m,
        seed: 0x5eed_0000 + slice as u64,
    };
    let mut out = Vec::new();
    let mut fitted = 0u64;
    for m in members
        .iter()
        .filter(|m| m.len() >= p.min_circle_points as usize)
    {
        fitted += 1;
        let xy: Vec<Vec2> = m
            .iter()
            .map(|&i| {
                let q = points[i as usize];
                Vec2::new(q[0], q[1])
            })
            .collect();
        let Some(rc) = fit_circle_robust(&xy, &opts) else {
            continue;
        };
        if !p.accepts_circle(rc.inliers.len(), m.len(), rc.arc_coverage_rad, rc.fit.rms_m) {
            continue;
        }
        let inl: Vec<u32> = rc.inliers.iter().map(|&k| m[k]).collect();
        let n = inl.len() as f64;
        out.push(SliceCircle {
            slice,
            center_m: rc.fit.center_m,
            z_m: inl.iter().map(|&i| points[i as usize][2]).sum::<f64>() / n,
            height_m: inl.iter().map(|&i| heights[i as usize]).sum::<f64>() / n,
            radius_m: rc.fit.radius_m,
            rms_m: rc.fit.rms_m,
            arc_coverage_rad: rc.arc_coverage_rad,
            points: inl.iter().map(|&i| points[i as usize]).collect(),
        });
    }
    (out, fitted)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dbscan_separates_two_blobs_and_leaves_noise() {
        let mut pts = Vec::new();
        for k in 0..20 {
            let a = k as f32 * 0.3;
            pts.push([0.1 * a.cos(), 0.1 * a.sin()]);
            pts.push([1.0 + 0.1 * a.cos(), 0.1 * a.sin()]);
        }
        pts.push([5.0, 5.0]);
        let l = dbscan(&pts, 0.08, 3);
        assert!(l[40].is_none());
        assert!(l.iter().step_by(2).take(20).all(|x| *x == l[0]));
        assert!(l.iter().skip(1).step_by(2).take(20).all(|x| *x == l[1]));
        assert_ne!(l[0], l[1]);
    }

    /// DBSCAN as textbooks give it: neighbours by brute force, seeds in index order, a
    /// point labelled when taken off its cluster's queue.
    fn textbook_dbscan(pts: &[[f32; 2]], r2: f32, min_points: usize) -> Vec<Option<u32>> {
        let neighbours = |i: usize| -> Vec<usize> {
            (0..pts.len())
                .filter(|&j| {
                    let (dx, dy) = (pts[i][0] - pts[j][0], pts[i][1] - pts[j][1]);
                    dx * dx + dy * dy <= r2
                })
                .collect()
        };
        let mut labels = vec![None; pts.len()];
        let mut visited = vec![false; pts.len()];
        let mut next_id = 0;
        for i in 0..pts.len() {
            if visited[i] {
                continue;
            }
            visited[i] = true;
            let nb = neighbours(i);
            if nb.len() < min_points {
                continue;
            }
            labels[i] = Some(next_id);
            let mut queue = nb;
            while let Some(j) = queue.pop() {
                if labels[j].is_none() {
                    labels[j] = Some(next_id);
                }
                if visited[j] {
                    continue;
                }
                visited[j] = true;
                let nb = neighbours(j);
                if nb.len() >= min_points {
                    queue.extend(nb.into_iter().filter(|&k| labels[k].is_none()));
                }
            }
            next_id += 1;
        }
        labels
    }

    /// The grid's neighbours are the brute-force ones: the same labels on clustered and
    /// scattered points, some on the cells' edges and some exactly the radius apart.
    #[test]
    fn dbscan_on_the_grid_equals_dbscan_by_brute_force() {
        let mut rng = crate::test_rng::Lcg(3);
        let mut rand = move || (rng.next_u64() >> 40) as f32 / (1u64 << 24) as f32;
        let mut pts: Vec<[f32; 2]> = Vec::new();
        for c in 0..30 {
            let (cx, cy) = (rand() * 20.0 - 10.0, rand() * 20.0 - 10.0);
            for _ in 0..(c % 7) * 15 {
                pts.push([cx + 0.3 * rand(), cy + 0.3 * rand()]);
            }
        }
        for _ in 0..500 {
            pts.push([rand() * 20.0 - 10.0, rand() * 20.0 - 10.0]);
        }
        for k in 0..40 {
            pts.push([0.25 * k as f32, 12.0]);
        }
        // A densely sampled stem slice, where most points' blocks fill up with labelled
        // points before they are taken off the queue (the search is skipped for those).
        for k in 0..1500 {
            let a = k as f32 * 2.399_963;
            let r = 0.15 + 0.01 * rand();
            pts.push([4.0 + r * a.cos(), -6.0 + r * a.sin()]);
        }
        for (eps, min_points) in [(0.05, 3), (0.25, 4), (0.1, 10)] {
            let got = dbscan(&pts, eps, min_points);
            let r2 = (eps * eps) as f32;
            let want = textbook_dbscan(&pts, r2, min_points);
            assert_eq!(got, want, "eps {eps}");
            assert!(got.iter().flatten().max().unwrap() > &5);
        }
        assert!(dbscan(&[], 0.1, 3).is_empty());
    }

    #[test]
    fn a_ring_in_each_slice_gives_one_circle_per_slice() {
        let p = StemParams::default();
        let mut pts = Vec::new();
        let mut h = Vec::new();
        for k in 0..4000 {
            let a = k as f64 * 2.399_963; // golden angle: bearings spread evenly
            let z = 0.3 + (k as f64 / 4000.0) * 1.0;
            pts.push([2.0 + 0.12 * a.cos(), -1.0 + 0.12 * a.sin(), z]);
            h.push(z);
        }
        // A line of clutter (a fallen branch) in the same slices.
        for k in 0..400 {
            let z = 0.3 + (k as f64 / 400.0) * 1.0;
            pts.push([3.0 + k as f64 * 0.004, 0.0, z]);
            h.push(z);
        }
        let (c, counts) = slice_circles(&pts, &h, &p);
        assert_eq!(c.len(), 10, "{counts:?}");
        for ci in &c {
            assert!((ci.radius_m - 0.12).abs() < 1e-3, "{}", ci.radius_m);
            assert!((ci.center_m - Vec2::new(2.0, -1.0)).norm() < 1e-3);
            assert!(
                ci.arc_coverage_rad > 6.0,
                "{} {}",
                ci.arc_coverage_rad,
                ci.points.len()
            );
        }
    }
}
