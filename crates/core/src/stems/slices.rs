//! Stage 2 — horizontal slices above the ground, clustered in 2D (DBSCAN over a kiddo
//! k-d tree), one robust circle per cluster ([`crate::geometry::fit_circle_robust`]),
//! kept by its inliers, arc coverage and residual.

use super::params::StemParams;
use crate::geometry::{fit_circle_robust, RobustCircleOptions, Vec2};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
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

/// DBSCAN labels of `pts` (None = noise), a cluster id per point.
pub fn dbscan(pts: &[[f32; 2]], eps_m: f64, min_points: usize) -> Vec<Option<u32>> {
    let mut labels = vec![None; pts.len()];
    let Ok(tree) = ImmutableKdTree::<f32, 2>::new_from_slice(pts) else {
        return labels;
    };
    let r2 = (eps_m * eps_m) as f32;
    let neighbours = |i: usize, out: &mut Vec<usize>| {
        out.clear();
        tree.query(&pts[i])
            .within::<SquaredEuclidean<f32>>(r2)
            .unsorted()
            .visit(|h| out.push(h.item as usize));
    };
    let mut visited = vec![false; pts.len()];
    let (mut next_id, mut nb, mut queue) = (0u32, Vec::new(), Vec::new());
    for i in 0..pts.len() {
        if visited[i] {
            continue;
        }
        visited[i] = true;
        neighbours(i, &mut nb);
        if nb.len() < min_points {
            continue;
        }
        let id = next_id;
        next_id += 1;
        labels[i] = Some(id);
        queue.clear();
        queue.extend(nb.iter().copied());
        while let Some(j) = queue.pop() {
            if labels[j].is_none() {
                labels[j] = Some(id);
            }
            if visited[j] {
                continue;
            }
            visited[j] = true;
            neighbours(j, &mut nb);
            if nb.len() >= min_points {
                queue.extend(nb.iter().copied().filter(|&k| labels[k].is_none()));
            }
        }
    }
    labels
}

/// Cuts the slices, clusters them and fits circles. `heights` are the points' heights
/// above the ground ([`super::ground::heights_above`]).
pub fn slice_circles(
    points: &[[f64; 3]],
    heights: &[f64],
    p: &StemParams,
) -> (Vec<SliceCircle>, SliceCounts) {
    let n_slices = ((p.max_height_m - p.min_height_m) / p.slice_thickness_m).ceil() as usize;
    let mut by_slice: Vec<Vec<u32>> = vec![Vec::new(); n_slices];
    for (i, &h) in heights.iter().enumerate() {
        if h >= p.min_height_m && h < p.max_height_m {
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
