//! The azimuth seam of a spinning LiDAR's rings (our addition to stage 1).
//!
//! A ring covers 360°: its last beam and its first are neighbours, so a trunk seen
//! across the seam arrives as two segments, one at each end of the row, and both ends
//! touch the first or last column, which for a scanner with a limited field of view
//! would be an edge that no silhouette reaches. A ring has no such edge. Here:
//! - [`row_wraps`] tells from a row's own points whether it closes on itself (the gap
//!   from its last point round to its first is as small as its beams' spacing);
//! - [`open_seam`] moves a wrapped row's seam to its first stage-1 break, so a trunk
//!   across the seam is one segment.

use super::segment::same_surface;
use crate::scan::Point;

/// Rows with fewer points are not used to tell whether rows wrap.
pub const MIN_POINTS_TO_TELL: usize = 32;

/// XY angle from `a` to `b`, counter-clockwise, in [0, 2π).
#[inline]
fn turn_rad(a: &Point, b: &Point) -> f64 {
    let (ax, ay, bx, by) = (a.x as f64, a.y as f64, b.x as f64, b.y as f64);
    let t = (ax * by - ay * bx).atan2(ax * bx + ay * by);
    if t < 0.0 {
        t + std::f64::consts::TAU
    } else {
        t
    }
}

/// The beam spacing of a row: the median XY turn between points one column apart,
/// radians.
struct BeamStep {
    median_rad: f64,
    /// Pairs of points one column apart.
    pairs: usize,
}

/// The row's [`BeamStep`] from `turns` (the [`turn_rad`] of each pair of consecutive
/// points); `None` when it has no pair of points one column apart.
fn beam_step(points: &[Point], turns: &[f64]) -> Option<BeamStep> {
    let mut steps: Vec<f64> = points
        .windows(2)
        .zip(turns)
        .filter(|(w, _)| w[1].column == w[0].column + 1)
        // A ring turns one way; the other way is a turn of 2π − t.
        .map(|(_, &t)| t.min(std::f64::consts::TAU - t))
        .collect();
    if steps.is_empty() {
        return None;
    }
    let (pairs, m) = (steps.len(), steps.len() / 2);
    Some(BeamStep {
        median_rad: *steps.select_nth_unstable_by(m, f64::total_cmp).1,
        pairs,
    })
}

/// Neighbouring pairs of beams a row needs for its beam spacing to tell, with the row's
/// width in beams, that it covers a full turn.
const MIN_PAIRS_TO_TELL: usize = 8;

/// Whether a row (points in ascending column order) closes on itself in azimuth: with
/// `columns` (beams a row has) known, when that many times the median turn between
/// neighbouring beams is a full turn to within 10 % (a ring whose returns are only the
/// trunks round the sensor, as an upper ring in a forest, tells so too); else when the XY
/// turn from its last point round to its first is at most twice that median turn (those
/// two are neighbouring beams too), or less than half the widest turn inside the row
/// (the widest gap of the ring is elsewhere: no field-of-view edge at the seam). `None`
/// for rows of fewer than [`MIN_POINTS_TO_TELL`] points that the first test does not
/// settle.
pub fn row_wraps(points: &[Point], columns: Option<u32>) -> Option<bool> {
    // Each pair's turn once: the beam step, the direction of travel and the widest turn
    // all use it.
    let turns: Vec<f64> = points.windows(2).map(|w| turn_rad(&w[0], &w[1])).collect();
    let step = beam_step(points, &turns);
    if let (Some(n), Some(s)) = (columns, &step) {
        let turn = s.median_rad * n as f64;
        if s.pairs >= MIN_PAIRS_TO_TELL && (turn / std::f64::consts::TAU - 1.0).abs() <= 0.1 {
            return Some(true);
        }
    }
    if points.len() < MIN_POINTS_TO_TELL {
        return None;
    }
    // Direction of travel: the sign of the summed turns between consecutive points.
    let signed: f64 = turns
        .iter()
        .map(|&t| {
            if t > std::f64::consts::PI {
                t - std::f64::consts::TAU
            } else {
                t
            }
        })
        .sum();
    let (first, last) = (&points[0], &points[points.len() - 1]);
    let closing = if signed >= 0.0 {
        turn_rad(last, first)
    } else {
        turn_rad(first, last)
    };
    let widest = points
        .windows(2)
        .zip(&turns)
        .map(|(w, &t)| {
            if signed >= 0.0 {
                t
            } else {
                turn_rad(&w[1], &w[0])
            }
        })
        .fold(0.0, f64::max);
    let step = step?.median_rad;
    Some(closing <= 2.0 * step || closing < 0.5 * widest)
}

/// For a row that wraps: when its last and first points are neighbouring beams on one
/// surface (the seam cuts a segment in two), writes to `out` the row rotated to start at
/// its first stage-1 break (more than `max_missing_beams` missing beams, or an occlusion
/// split), the points moved from
/// the start to the end numbered on from the last column. Returns false (and leaves `out`
/// alone) when the seam cuts nothing or the row has no break.
pub fn open_seam(
    points: &[Point],
    r_max_m: f64,
    max_missing_beams: u32,
    out: &mut Vec<Point>,
) -> bool {
    let n = points.len();
    if n < 4 {
        return false;
    }
    let (first, last) = (&points[0], &points[n - 1]);
    let xy = |p: &Point| [p.x as f64, p.y as f64];
    // Cheap tests first: most rows (every row of a scanner with a limited field of view)
    // end on two points far apart.
    if !same_surface(xy(last), xy(first), r_max_m) {
        return false;
    }
    // The beam spacing from the pairs at both ends of the row.
    let turn = |a: &Point, b: &Point| {
        let t = turn_rad(a, b);
        t.min(std::f64::consts::TAU - t)
    };
    let step = [(0, 1), (n - 2, n - 1)]
        .into_iter()
        .filter(|&(i, k)| points[k].column == points[i].column + 1)
        .map(|(i, k)| turn(&points[i], &points[k]))
        .fold(f64::INFINITY, f64::min);
    if !step.is_finite() || turn(last, first) > 1.5 * step {
        return false;
    }
    let Some(j) = (1..n).find(|&j| {
        let (a, b) = (&points[j - 1], &points[j]);
        b.column > a.column + 1 + max_missing_beams || !same_surface(xy(a), xy(b), r_max_m)
    }) else {
        return false;
    };
    let shift = last.column + 1 - first.column;
    out.clear();
    out.extend_from_slice(&points[j..]);
    out.extend(points[..j].iter().map(|p| {
        let mut q = *p;
        q.column += shift;
        q
    }));
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trunk::segment::segment_row;

    /// A ring of `n` beams at 8 m, with a trunk of radius 0.2 m at 5 m on the −X axis
    /// (azimuth 180°, across the seam of columns that start at −180°).
    fn ring_with_trunk_on_seam(n: u32) -> Vec<Point> {
        let step = std::f64::consts::TAU / n as f64;
        let (cx, cy, rad) = (-5.0f64, 0.0f64, 0.2f64);
        (0..n)
            .map(|c| {
                let a = -std::f64::consts::PI + (c as f64 + 0.5) * step;
                let (dx, dy) = (a.cos(), a.sin());
                // Ray–circle intersection, nearest; else the wall at 8 m.
                let b = dx * cx + dy * cy;
                let disc = b * b - (cx * cx + cy * cy - rad * rad);
                let r = if disc >= 0.0 && b > 0.0 {
                    b - disc.sqrt()
                } else {
                    8.0
                };
                Point::new((r * dx) as f32, (r * dy) as f32, 0.0, 0, c)
            })
            .collect()
    }

    #[test]
    fn a_ring_wraps_and_a_270_degree_row_does_not() {
        let ring = ring_with_trunk_on_seam(1024);
        assert_eq!(row_wraps(&ring, None), Some(true));
        // The same beams over 270° only: the seam is a 90° field-of-view gap.
        let fov: Vec<Point> = ring[..768].to_vec();
        assert_eq!(row_wraps(&fov, None), Some(false));
        assert_eq!(row_wraps(&fov, Some(768)), Some(false));
        // Reversed column order (clockwise ring) wraps too.
        let mut cw = ring.clone();
        for p in &mut cw {
            p.y = -p.y;
        }
        assert_eq!(row_wraps(&cw, None), Some(true));
        assert_eq!(row_wraps(&ring[..10], None), None);
    }

    /// An upper ring in a forest: returns only where trunks stand round the sensor, the
    /// widest gap anywhere. Its points alone cannot tell; its beam spacing times its
    /// 1024 columns is a full turn.
    #[test]
    fn a_sparse_ring_wraps_by_its_beam_spacing() {
        let ring = ring_with_trunk_on_seam(1024);
        let sparse: Vec<Point> = ring
            .iter()
            .filter(|p| matches!(p.column % 200, 37..=41) || p.column > 1019)
            .copied()
            .collect();
        assert!(sparse.len() >= 25, "{}", sparse.len());
        assert_ne!(row_wraps(&sparse, None), Some(true));
        assert_eq!(row_wraps(&sparse, Some(1024)), Some(true));
        // A 270° scanner's row of the same spacing is not a full turn.
        let partial: Vec<Point> = sparse.iter().filter(|p| p.column < 768).copied().collect();
        assert_ne!(row_wraps(&partial, Some(768)), Some(true));
        assert_eq!(row_wraps(&sparse[..3], Some(1024)), None);
    }

    #[test]
    fn opening_the_seam_makes_the_trunk_one_segment() {
        let ring = ring_with_trunk_on_seam(1024);
        let narrow = |pts: &[Point]| {
            let mut segs = Vec::new();
            segment_row(pts, 0.5, &mut segs);
            // The trunk's pieces; the wall's segment spans most of the ring.
            segs.into_iter()
                .filter(|s| s.width_m < 1.0 && s.len() < 100)
                .map(|s| s.len())
                .collect::<Vec<_>>()
        };
        // Cut by the seam: two pieces, at both ends of the row.
        let cut = narrow(&ring);
        assert_eq!(cut.len(), 2, "{cut:?}");
        let mut out = Vec::new();
        assert!(open_seam(&ring, 0.5, 0, &mut out));
        assert_eq!(out.len(), ring.len());
        assert!(out.windows(2).all(|w| w[0].column < w[1].column));
        let whole = narrow(&out);
        // Brute force: the beams that hit the trunk.
        let on_trunk = ring
            .iter()
            .filter(|p| (p.x as f64).hypot(p.y as f64) < 6.0)
            .count();
        assert_eq!(whole, vec![on_trunk]);
        assert_eq!(cut.iter().sum::<usize>(), on_trunk);
    }

    #[test]
    fn a_seam_on_a_missing_beam_is_left_alone() {
        let ring = ring_with_trunk_on_seam(1024);
        // Column 0 without return: the seam is a break already (the trunk's two pieces
        // are split by the missing beam as any row would be).
        let gap: Vec<Point> = ring[1..].to_vec();
        let mut out = Vec::new();
        assert!(!open_seam(&gap, 0.5, 0, &mut out));
        assert!(out.is_empty());
        // A 270° row: its ends are far apart.
        assert!(!open_seam(&ring[..768], 0.5, 0, &mut out));
    }
}
