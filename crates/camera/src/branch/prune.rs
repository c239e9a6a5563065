//! Spur pruning (the stereo fruit-tree paper §2.2): "false branches" left by thinning a ragged outline are
//! removed by length.
//!
//! 1. Branch points (`N₈ > 2`) and end points (`N₈ = 1`) are found.
//! 2. In a copy, the 8-neighbourhoods of branch points become background, which cuts the
//!    skeleton into separate segments.
//! 3. Each segment is labelled and its pixels counted.
//! 4. A segment between two branch points is trunk, one between two end points an
//!    isolated piece: both are kept. A segment with one end point and one branch point is
//!    an end branch, removed when it has fewer than `min_branch_px` pixels.
//!
//! After removal, the cut pixels left dangling by a removed segment are cleared and the
//! skeleton is thinned again, so that it stays 1 pixel wide where a junction disappeared.

use super::mask::BinaryImage;
use super::thinning::{neighbour_count, yokoi_thin, OFFSETS};

/// What pruning did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct PruneReport {
    /// Branch points found (`N₈ > 2`).
    pub branch_points: usize,
    /// End points before pruning (`N₈ = 1`).
    pub end_points_before: usize,
    /// End branches removed.
    pub removed_branches: usize,
    /// Skeleton pixels removed.
    pub removed_px: usize,
    /// End points after pruning.
    pub end_points_after: usize,
}

/// Removes end branches shorter than `min_branch_px` pixels from a 1-pixel-wide skeleton.
pub fn prune_spurs(skeleton: &BinaryImage, min_branch_px: usize) -> (BinaryImage, PruneReport) {
    let (w, h) = (skeleton.width, skeleton.height);
    let mut report = PruneReport::default();
    let n8: Vec<u32> = (0..w * h)
        .map(|i| {
            if skeleton.pixels[i] {
                neighbour_count(skeleton, i % w, i / w)
            } else {
                0
            }
        })
        .collect();
    let is_end = |i: usize| skeleton.pixels[i] && n8[i] == 1;
    let branch: Vec<usize> = (0..w * h)
        .filter(|&i| skeleton.pixels[i] && n8[i] > 2)
        .collect();
    report.branch_points = branch.len();
    report.end_points_before = (0..w * h).filter(|&i| is_end(i)).count();
    // Step 2: cut the 3×3 neighbourhood of every branch point.
    let mut cut = vec![false; w * h];
    let mut copy = skeleton.clone();
    for &b in &branch {
        let (x, y) = ((b % w) as i64, (b / w) as i64);
        for (dx, dy) in OFFSETS.iter().copied().chain([(0, 0)]) {
            if copy.get(x + dx, y + dy) {
                let j = (y + dy) as usize * w + (x + dx) as usize;
                copy.pixels[j] = false;
                cut[j] = true;
            }
        }
    }
    // Steps 3–4: label segments, classify, remove short end branches.
    let mut out = skeleton.clone();
    let mut seen = vec![false; w * h];
    let mut segment = Vec::new();
    let mut stack = Vec::new();
    for s in 0..w * h {
        if !copy.pixels[s] || seen[s] {
            continue;
        }
        segment.clear();
        seen[s] = true;
        stack.push(s);
        let (mut ends, mut touches_cut) = (0usize, false);
        while let Some(i) = stack.pop() {
            segment.push(i);
            ends += is_end(i) as usize;
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for (dx, dy) in OFFSETS {
                let (nx, ny) = (x + dx, y + dy);
                if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= h {
                    continue;
                }
                let j = ny as usize * w + nx as usize;
                touches_cut |= cut[j];
                if copy.pixels[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        if ends >= 1 && touches_cut && segment.len() < min_branch_px {
            report.removed_branches += 1;
            for &i in &segment {
                out.pixels[i] = false;
            }
        }
    }
    if report.removed_branches > 0 {
        // Cut pixels that now dangle (were not end points and now have ≤ 1 neighbour)
        // belonged to a removed branch; peel them until none is left.
        let cut_px: Vec<usize> = (0..w * h).filter(|&i| cut[i]).collect();
        loop {
            let dangling: Vec<usize> = cut_px
                .iter()
                .copied()
                .filter(|&i| {
                    out.pixels[i] && !is_end(i) && neighbour_count(&out, i % w, i / w) <= 1
                })
                .collect();
            if dangling.is_empty() {
                break;
            }
            for i in dangling {
                out.pixels[i] = false;
            }
        }
        out = yokoi_thin(&out);
    }
    report.removed_px = skeleton.count() - out.count();
    report.end_points_after = (0..w * h)
        .filter(|&i| out.pixels[i] && neighbour_count(&out, i % w, i / w) == 1)
        .count();
    (out, report)
}

/// End points (`N₈ = 1`) of a skeleton, as `(x, y)`.
pub fn end_points(skeleton: &BinaryImage) -> Vec<(usize, usize)> {
    let w = skeleton.width;
    (0..skeleton.pixels.len())
        .filter(|&i| skeleton.pixels[i] && neighbour_count(skeleton, i % w, i / w) == 1)
        .map(|i| (i % w, i / w))
        .collect()
}
