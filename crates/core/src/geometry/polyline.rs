//! Multi-segment (polyline) approximation of a curve: the recursive split of Ramer (1972)
//! and Douglas & Peucker (1973) — the "multi-segment approximation method" with which
//! the stereo fruit-tree paper §2 turns each skeleton branch into straight pieces.

use super::Vec2;

/// Indices of the vertices kept when `points` is approximated by straight segments so that
/// no point lies farther than `tolerance` from its segment: a segment is split at its
/// farthest point while that distance exceeds `tolerance`.
///
/// The first and last indices are always kept; the result is increasing. Fewer than two
/// points give all indices. A non-finite or negative `tolerance` keeps every point.
///
/// # Examples
/// ```
/// use trunkline_core::geometry::{polyline::simplify, Vec2};
/// let l: Vec<Vec2> = (0..=20).map(|i| {
///     let t = i as f64;
///     Vec2::new(t, if t <= 10.0 { 0.0 } else { t - 10.0 })
/// }).collect();
/// assert_eq!(simplify(&l, 0.5), vec![0, 10, 20]);
/// ```
pub fn simplify(points: &[Vec2], tolerance: f64) -> Vec<usize> {
    let n = points.len();
    if n < 3 || !(tolerance.is_finite() && tolerance >= 0.0) {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (mut far, mut far_d) = (a, -1.0);
        for (i, p) in points.iter().enumerate().take(b).skip(a + 1) {
            let d = distance_to_segment(p, &points[a], &points[b]);
            if d > far_d {
                far_d = d;
                far = i;
            }
        }
        if far_d > tolerance {
            keep[far] = true;
            stack.push((a, far));
            stack.push((far, b));
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

/// Distance from `p` to the segment `a`–`b` (to `a` when the segment is a point).
pub fn distance_to_segment(p: &Vec2, a: &Vec2, b: &Vec2) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    if len2 == 0.0 {
        return (p - a).norm();
    }
    let t = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_point_within_tolerance_of_its_segment() {
        let pts: Vec<Vec2> = (0..200)
            .map(|i| {
                let t = i as f64 * 0.05;
                Vec2::new(10.0 * t.cos() * t, 10.0 * t.sin())
            })
            .collect();
        for tol in [0.1, 1.0, 3.0] {
            let k = simplify(&pts, tol);
            assert_eq!((k[0], *k.last().unwrap()), (0, 199));
            for w in k.windows(2) {
                for p in &pts[w[0]..=w[1]] {
                    assert!(distance_to_segment(p, &pts[w[0]], &pts[w[1]]) <= tol + 1e-12);
                }
            }
        }
        let coarse = simplify(&pts, 3.0).len();
        assert!(coarse < simplify(&pts, 0.1).len() && coarse >= 3);
    }

    #[test]
    fn degenerate_inputs() {
        assert_eq!(simplify(&[], 1.0), Vec::<usize>::new());
        assert_eq!(simplify(&[Vec2::zeros(), Vec2::x()], 1.0), vec![0, 1]);
        let ring: Vec<Vec2> = (0..=8)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 8.0;
                Vec2::new(5.0 * a.cos(), 5.0 * a.sin())
            })
            .collect();
        // Closed loop: first == last, split against the point distance.
        assert!(simplify(&ring, 1.0).len() >= 4);
        assert_eq!(simplify(&ring, f64::NAN).len(), 9);
    }
}
