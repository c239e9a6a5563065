//! Skeleton → branches: the pixel chains between nodes (end points and branch points) of
//! a pruned 1-pixel-wide skeleton, each in order from one node to the other.

use super::mask::BinaryImage;
use super::thinning::{neighbour_count, OFFSETS};

/// One skeleton branch: its pixels `(x, y)` in order along the branch. The end pixels are
/// the nodes it joins (an end point or a pixel of a branch-point cluster); a closed loop
/// repeats its first pixel at the end.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkeletonBranch {
    /// Ordered pixels.
    pub pixels: Vec<(u32, u32)>,
}

/// Traces every branch of `skeleton`. Nodes are pixels with `N₈ ≠ 2`; 8-adjacent branch
/// points form one junction.
pub fn trace_branches(skeleton: &BinaryImage) -> Vec<SkeletonBranch> {
    let (w, h) = (skeleton.width, skeleton.height);
    const NONE: u32 = u32::MAX;
    let on = |i: usize| skeleton.pixels[i];
    let n8: Vec<u32> = (0..w * h)
        .map(|i| {
            if on(i) {
                neighbour_count(skeleton, i % w, i / w)
            } else {
                0
            }
        })
        .collect();
    let is_node = |i: usize| on(i) && n8[i] != 2;
    let neighbours = |i: usize| {
        let (x, y) = ((i % w) as i64, (i / w) as i64);
        OFFSETS.into_iter().filter_map(move |(dx, dy)| {
            let (nx, ny) = (x + dx, y + dy);
            (nx >= 0 && ny >= 0 && (nx as usize) < w && (ny as usize) < h)
                .then(|| ny as usize * w + nx as usize)
        })
    };
    // Junction clusters: 8-connected components of nodes with N₈ > 2; ends are their own.
    let mut cluster = vec![NONE; w * h];
    let mut next_id = 0u32;
    for s in 0..w * h {
        if !is_node(s) || cluster[s] != NONE {
            continue;
        }
        cluster[s] = next_id;
        let mut stack = vec![s];
        while let Some(i) = stack.pop() {
            if n8[i] <= 2 {
                continue;
            }
            for j in neighbours(i) {
                if is_node(j) && n8[j] > 2 && cluster[j] == NONE {
                    cluster[j] = next_id;
                    stack.push(j);
                }
            }
        }
        next_id += 1;
    }
    let xy = |i: usize| ((i % w) as u32, (i / w) as u32);
    let mut visited = vec![false; w * h];
    let mut branches = Vec::new();
    let mut seen_pairs = std::collections::HashSet::new();
    for start in 0..w * h {
        if !is_node(start) {
            continue;
        }
        if n8[start] == 0 {
            branches.push(SkeletonBranch {
                pixels: vec![xy(start)],
            });
            continue;
        }
        for q in neighbours(start) {
            if !on(q) {
                continue;
            }
            if is_node(q) {
                // Two nodes side by side: a branch without interior pixels.
                let (a, b) = (cluster[start], cluster[q]);
                if a != b && seen_pairs.insert((a.min(b), a.max(b), start.min(q), start.max(q))) {
                    branches.push(SkeletonBranch {
                        pixels: vec![xy(start), xy(q)],
                    });
                }
                continue;
            }
            if visited[q] {
                continue;
            }
            let mut path = vec![start, q];
            visited[q] = true;
            let home = cluster[start];
            loop {
                let cur = *path.last().expect("path starts with two pixels");
                // Stop at a node (not the home junction right after leaving it).
                let node = neighbours(cur).find(|&j| {
                    is_node(j) && j != start && !(cluster[j] == home && path.len() <= 2)
                });
                if let Some(j) = node {
                    path.push(j);
                    break;
                }
                // Otherwise continue along unvisited chain pixels, 4-neighbours first.
                let next = neighbours(cur)
                    .filter(|&j| on(j) && !is_node(j) && !visited[j])
                    .min_by_key(|&j| (j % w).abs_diff(cur % w) + (j / w).abs_diff(cur / w));
                match next {
                    Some(j) => {
                        visited[j] = true;
                        path.push(j);
                    }
                    None => break,
                }
            }
            branches.push(SkeletonBranch {
                pixels: path.into_iter().map(xy).collect(),
            });
        }
    }
    // Closed loops without nodes.
    for start in 0..w * h {
        if !on(start) || visited[start] || is_node(start) {
            continue;
        }
        visited[start] = true;
        let mut path = vec![start];
        while let Some(j) = neighbours(*path.last().expect("non-empty"))
            .filter(|&j| on(j) && !visited[j])
            .min_by_key(|&j| {
                let c = *path.last().expect("non-empty");
                (j % w).abs_diff(c % w) + (j / w).abs_diff(c / w)
            })
        {
            visited[j] = true;
            path.push(j);
        }
        path.push(start);
        branches.push(SkeletonBranch {
            pixels: path.into_iter().map(xy).collect(),
        });
    }
    branches
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draw(w: usize, h: usize, pts: &[(usize, usize)]) -> BinaryImage {
        let mut m = BinaryImage::new(w, h);
        for &(x, y) in pts {
            m.pixels[y * w + x] = true;
        }
        m
    }

    #[test]
    fn t_junction_gives_three_branches_and_a_loop_one() {
        let mut pts: Vec<(usize, usize)> = (2..=18).map(|x| (x, 5)).collect();
        pts.extend((6..=15).map(|y| (10, y)));
        let b = trace_branches(&draw(21, 17, &pts));
        assert_eq!(b.len(), 3, "{b:?}");
        // Every chain pixel (N₈ = 2) lies on exactly one branch.
        let img = draw(21, 17, &pts);
        for &(x, y) in &pts {
            if neighbour_count(&img, x, y) == 2 {
                let n = b
                    .iter()
                    .filter(|br| br.pixels.contains(&(x as u32, y as u32)))
                    .count();
                assert_eq!(n, 1, "pixel {x},{y}");
            }
        }
        let mut lens: Vec<usize> = b.iter().map(|b| b.pixels.len()).collect();
        lens.sort();
        assert_eq!(lens, vec![8, 8, 10]);
        for br in &b {
            for p in br.pixels.windows(2) {
                let (dx, dy) = (p[0].0.abs_diff(p[1].0), p[0].1.abs_diff(p[1].1));
                assert!(dx <= 1 && dy <= 1, "gap in {br:?}");
            }
        }
        // A square loop: one closed branch.
        let mut sq: Vec<(usize, usize)> = (2..=8).map(|x| (x, 2)).collect();
        sq.extend((2..=8).map(|x| (x, 8)));
        sq.extend((3..=7).map(|y| (2, y)));
        sq.extend((3..=7).map(|y| (8, y)));
        // Thinning drops the 4 redundant corner pixels (their neighbours would be N₈ = 3).
        let ring = crate::branch::thinning::yokoi_thin(&draw(11, 11, &sq));
        let l = trace_branches(&ring);
        assert_eq!(l.len(), 1, "{l:?}");
        assert_eq!(l[0].pixels.len(), sq.len() - 4 + 1);
        assert_eq!(l[0].pixels.first(), l[0].pixels.last());
    }
}
