//! Stage 1 — segmentation of each row (Song et al. §III-A, docs/pipeline.md).
//!
//! Consecutive points of a row are split when a beam between them has no return
//! (column gap > 1) or when their XY distance exceeds the occlusion distance D_t: the
//! largest gap two consecutive beams can show on one circle of radius R_max.

use crate::scan::Point;

/// One segment of a row: points `start..end` of the row, with its XY position
/// descriptors (paper §III-B).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// First point index in the row.
    pub start: usize,
    /// One past the last point index in the row.
    pub end: usize,
    /// XY distance from the first to the last point, metres (w).
    pub width_m: f64,
    /// XY mass centre of the points, metres (μ).
    pub center_xy_m: [f64; 2],
}

impl Segment {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    /// True for a segment without points (never produced by [`segment_row`]).
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }
}

/// D_t (eq. 1 as checked in docs/pipeline.md) for a tangent point at XY range `r_m`, beams
/// `δ` apart (given as cos δ and sin δ), circle radius `radius_m`:
///
/// b = r cos δ + R sin δ, t = b − √(b² − r²), D_t = √(2 R t sin δ).
///
/// Returns `None` when b² < r² (the next beam misses the circle: split).
///
/// # Examples
/// ```
/// use trunkline_core::trunk::segment::occlusion_distance_m;
/// let d = 0.25f64.to_radians();
/// let dt = occlusion_distance_m(10.0, d.cos(), d.sin(), 0.5).unwrap();
/// assert!((dt - 0.2068).abs() < 1e-4);
/// ```
#[inline]
pub fn occlusion_distance_m(
    r_m: f64,
    cos_delta: f64,
    sin_delta: f64,
    radius_m: f64,
) -> Option<f64> {
    let b = r_m * cos_delta + radius_m * sin_delta;
    let disc = b * b - r_m * r_m;
    if disc < 0.0 || b <= 0.0 {
        return None;
    }
    let t = b - disc.sqrt();
    let d2 = 2.0 * radius_m * t * sin_delta;
    (d2 >= 0.0).then(|| d2.sqrt())
}

/// True when consecutive projected points `a`, `b` may lie on one circle of radius
/// `r_max_m`: |a b| ≤ max(D_t with a as tangent point, D_t with b as tangent point).
/// The symmetric form keeps the test independent of scan direction.
#[inline]
pub fn same_surface(a: [f64; 2], b: [f64; 2], r_max_m: f64) -> bool {
    let ra = (a[0] * a[0] + a[1] * a[1]).sqrt();
    let rb = (b[0] * b[0] + b[1] * b[1]).sqrt();
    same_surface_at(a, ra, b, rb, r_max_m)
}

/// [`same_surface`] with the ranges |O a| = `ra`, |O b| = `rb` already known (each point's
/// range is computed once per row). Bounds on t = r²/(b + √(b² − r²)) settle most pairs
/// without the exact D_t: with r the larger range,
/// - t ≥ r²/(2b) and b ≤ r + R give D_t² ≥ R sin δ r²/(r + R): accept below it;
/// - t ≤ r²/b and b ≥ r cos δ give D_t² ≤ 2 R r tan δ: split above it.
#[inline(always)]
fn same_surface_at(a: [f64; 2], ra: f64, b: [f64; 2], rb: f64, r_max_m: f64) -> bool {
    if ra < 1e-9 || rb < 1e-9 {
        return false;
    }
    let gap2 = (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    // ra rb cos δ and ra rb sin δ.
    let dot = a[0] * b[0] + a[1] * b[1];
    let cross = (a[0] * b[1] - a[1] * b[0]).abs();
    let r = ra.max(rb);
    let rr = ra * rb;
    if gap2 * (r + r_max_m) * rr <= r_max_m * cross * r * r {
        return true;
    }
    if dot > 0.0 && gap2 * dot > 2.0 * r_max_m * r * cross {
        return false;
    }
    same_surface_exact(gap2, dot, cross, ra, rb, r_max_m)
}

/// The exact test of [`same_surface_at`] for the pairs its bounds leave open (a few in a
/// hundred: kept out of line so that the bounds inline into the row loop).
#[inline(never)]
fn same_surface_exact(gap2: f64, dot: f64, cross: f64, ra: f64, rb: f64, r_max_m: f64) -> bool {
    let rr = ra * rb;
    let inv = 1.0 / rr;
    let cos_d = (dot * inv).clamp(-1.0, 1.0);
    let sin_d = (cross * inv).min(1.0);
    let dt = [ra, rb]
        .into_iter()
        .filter_map(|r| occlusion_distance_m(r, cos_d, sin_d, r_max_m))
        .fold(f64::NEG_INFINITY, f64::max);
    dt >= 0.0 && gap2 <= dt * dt
}

/// The paper's test alone: |a b| ≤ D_t with `a`, the earlier point of the row, as the
/// tangent point (the symmetric [`same_surface`] is our addition).
pub fn same_surface_paper(a: [f64; 2], b: [f64; 2], r_max_m: f64) -> bool {
    let ra = (a[0] * a[0] + a[1] * a[1]).sqrt();
    let rb = (b[0] * b[0] + b[1] * b[1]).sqrt();
    if ra < 1e-9 || rb < 1e-9 {
        return false;
    }
    let gap2 = (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    let inv = 1.0 / (ra * rb);
    let cos_d = ((a[0] * b[0] + a[1] * b[1]) * inv).clamp(-1.0, 1.0);
    let sin_d = ((a[0] * b[1] - a[1] * b[0]).abs() * inv).min(1.0);
    occlusion_distance_m(ra, cos_d, sin_d, r_max_m).is_some_and(|dt| gap2 <= dt * dt)
}

/// [`segment_row`] with the paper's one-sided occlusion test ([`same_surface_paper`]).
pub fn segment_row_paper(points: &[Point], r_max_m: f64, out: &mut Vec<Segment>) {
    segment_row_by(points, 0, out, |a, _, b, _| {
        same_surface_paper(a, b, r_max_m)
    });
}

/// Splits a row (points in ascending column order) into segments, appending to `out`:
/// the paper's stage 1, a split at every beam without return.
///
/// Allocation-free apart from `out`'s growth; one pass, one square root per point, no
/// trigonometry.
pub fn segment_row(points: &[Point], r_max_m: f64, out: &mut Vec<Segment>) {
    segment_row_bridging(points, r_max_m, 0, out);
}

/// [`segment_row`], except that up to `max_missing_beams` consecutive beams without
/// return between two points do not split them when the points pass the occlusion test
/// and their gap is at most 1.5 × (missing + 1) times the spacing of the segment's last
/// two neighbouring beams (so the segment must have such a pair): a dropout on the bark
/// does not cut a trunk's segment in two, a jump to another surface still does.
pub fn segment_row_bridging(
    points: &[Point],
    r_max_m: f64,
    max_missing_beams: u32,
    out: &mut Vec<Segment>,
) {
    segment_row_by(points, max_missing_beams, out, |a, ra, b, rb| {
        same_surface_at(a, ra, b, rb, r_max_m)
    });
}

#[inline(always)]
fn segment_row_by(
    points: &[Point],
    max_missing_beams: u32,
    out: &mut Vec<Segment>,
    same: impl Fn([f64; 2], f64, [f64; 2], f64) -> bool,
) {
    let Some(first) = points.first() else {
        return;
    };
    let xy = |p: &Point| [p.x as f64, p.y as f64];
    let range = |p: [f64; 2]| (p[0] * p[0] + p[1] * p[1]).sqrt();
    let close = |start: usize, end: usize, sx: f64, sy: f64, out: &mut Vec<Segment>| {
        let (a, b) = (xy(&points[start]), xy(&points[end - 1]));
        let n = (end - start) as f64;
        out.push(Segment {
            start,
            end,
            width_m: ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt(),
            center_xy_m: [sx / n, sy / n],
        });
    };
    let mut start = 0usize;
    let mut prev = xy(first);
    let mut prev_r = range(prev);
    let mut prev_col = first.column;
    let (mut sx, mut sy) = (prev[0], prev[1]);
    if max_missing_beams == 0 {
        // The paper's rule, the hot path: no spacing to track.
        for (j, q) in points.iter().enumerate().skip(1) {
            let p = xy(q);
            let r = range(p);
            let gap = q.column.saturating_sub(prev_col) > 1;
            if gap || !same(prev, prev_r, p, r) {
                close(start, j, sx, sy, out);
                start = j;
                sx = 0.0;
                sy = 0.0;
            }
            sx += p[0];
            sy += p[1];
            (prev, prev_r, prev_col) = (p, r, q.column);
        }
        close(start, points.len(), sx, sy, out);
        return;
    }
    // Squared XY spacing of the last two neighbouring beams in the current segment.
    let mut step2 = f64::INFINITY;
    for (j, q) in points.iter().enumerate().skip(1) {
        let p = xy(q);
        let r = range(p);
        let beams = q.column.saturating_sub(prev_col);
        let d2 = (p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2);
        // A bridged gap must also look like missing beams on the same surface: no wider
        // than the segment's own beam spacing times the beams it spans (with 50 % slack).
        let bridged = beams > 1
            && beams <= max_missing_beams.saturating_add(1)
            && d2 <= (1.5 * beams as f64).powi(2) * step2;
        let split = (beams > 1 && !bridged) || !same(prev, prev_r, p, r);
        if split {
            close(start, j, sx, sy, out);
            start = j;
            sx = 0.0;
            sy = 0.0;
            step2 = f64::INFINITY;
        } else if beams == 1 {
            step2 = d2;
        }
        sx += p[0];
        sy += p[1];
        (prev, prev_r, prev_col) = (p, r, q.column);
    }
    close(start, points.len(), sx, sy, out);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: search all circles of radius R through P (centre angle ψ on a fine
    /// grid) on which P is the visible (near) hit of its beam, intersect the next beam
    /// δ away, and keep the largest |P Q|.
    fn brute_dt(r: f64, delta: f64, radius: f64) -> f64 {
        let p = [r, 0.0];
        let dir = [delta.cos(), delta.sin()];
        let mut best: f64 = 0.0;
        let n = 400_000;
        for k in 0..n {
            let psi = std::f64::consts::TAU * k as f64 / n as f64;
            let c = [p[0] + radius * psi.cos(), p[1] + radius * psi.sin()];
            if c[0] < r {
                continue; // P would be the far hit of its own beam
            }
            let bq = dir[0] * c[0] + dir[1] * c[1];
            let disc = bq * bq - (c[0] * c[0] + c[1] * c[1] - radius * radius);
            if disc < 0.0 {
                continue;
            }
            let t = bq - disc.sqrt();
            if t > 0.0 {
                let q = [t * dir[0], t * dir[1]];
                best = best.max(((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt());
            }
        }
        best
    }

    /// The paper's construction, built directly: the circle tangent to beam j at P
    /// (centre on either side), intersected with beam j+1.
    fn tangent_construction(r: f64, delta: f64, radius: f64) -> f64 {
        let dir = [delta.cos(), delta.sin()];
        let mut best: f64 = 0.0;
        for side in [-1.0, 1.0] {
            let c = [r, side * radius];
            let bq = dir[0] * c[0] + dir[1] * c[1];
            let disc = bq * bq - (c[0] * c[0] + c[1] * c[1] - radius * radius);
            if disc >= 0.0 {
                let t = bq - disc.sqrt();
                best = best.max(((t * dir[0] - r).powi(2) + (t * dir[1]).powi(2)).sqrt());
            }
        }
        best
    }

    #[test]
    fn occlusion_distance_matches_design_value_and_brute_force() {
        let d = 0.25f64.to_radians();
        let dt = occlusion_distance_m(10.0, d.cos(), d.sin(), 0.5).unwrap();
        assert!((dt - 0.2068).abs() < 5e-5, "{dt}");
        for &(r, deg, radius) in &[
            (10.0, 0.25, 0.5),
            (2.0, 0.25, 0.5),
            (25.0, 1.0, 0.3),
            (5.0, 2.0, 0.45),
        ] {
            let d = f64::to_radians(deg);
            let a = occlusion_distance_m(r, d.cos(), d.sin(), radius).unwrap();
            let exact = tangent_construction(r, d, radius);
            assert!(
                (a - exact).abs() < 1e-9,
                "r={r} δ={deg}° R={radius}: {a} vs {exact}"
            );
            // The tangent circle is one of all circles of radius R through P (P visible):
            // the search over them can only find a larger gap, and not much larger.
            let search = brute_dt(r, d, radius);
            assert!(
                a <= search + 1e-9 && a > 0.95 * search,
                "r={r} δ={deg}°: {a} vs {search}"
            );
        }
    }

    #[test]
    fn quick_bounds_agree_with_the_exact_test() {
        // Random pairs around the decision boundary: the fast paths never accept a pair
        // the exact D_t test rejects, nor split a pair it accepts.
        let mut rng = crate::test_rng::Lcg(12345);
        let mut rnd = || rng.unit();
        let (mut accepted, mut split) = (0, 0);
        for _ in 0..200_000 {
            let (r, a, d) = (
                0.5 + 29.0 * rnd(),
                std::f64::consts::TAU * rnd(),
                (0.05 + 2.0 * rnd()).to_radians(),
            );
            let r2 = r * (0.7 + 0.6 * rnd());
            let p = [r * a.cos(), r * a.sin()];
            let q = [r2 * (a + d).cos(), r2 * (a + d).sin()];
            let exact = |slack: f64| {
                let dt = [r, r2]
                    .into_iter()
                    .filter_map(|x| occlusion_distance_m(x, d.cos(), d.sin(), 0.5))
                    .fold(f64::NEG_INFINITY, f64::max);
                let gap2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
                dt >= 0.0 && gap2 <= dt * dt * (1.0 + slack)
            };
            if same_surface(p, q, 0.5) {
                assert!(exact(1e-9), "accepted: r={r} r2={r2} δ={d}");
                accepted += 1;
            } else {
                assert!(!exact(-1e-9), "split: r={r} r2={r2} δ={d}");
                split += 1;
            }
        }
        assert!(accepted > 10_000 && split > 10_000, "{accepted} / {split}");
    }

    #[test]
    fn beam_that_misses_gives_none() {
        // Far away, large step: the next beam passes beside the circle.
        let d = 10f64.to_radians();
        assert!(occlusion_distance_m(20.0, d.cos(), d.sin(), 0.5).is_none());
    }

    #[test]
    fn splits_at_gaps_and_occlusions() {
        let step = 0.25f64.to_radians();
        let mut pts = Vec::new();
        // Tree A at 5 m (columns 0..10), tree B behind at 9 m (columns 10..20),
        // a missing beam at column 20, then B again.
        for c in 0..25u32 {
            if c == 20 {
                continue;
            }
            let r = if c < 10 { 5.0 } else { 9.0 };
            let a = c as f64 * step;
            pts.push(Point::new(
                (r * a.cos()) as f32,
                (r * a.sin()) as f32,
                0.0,
                0,
                c,
            ));
        }
        let mut segs = Vec::new();
        segment_row(&pts, 0.5, &mut segs);
        assert_eq!(segs.len(), 3, "{segs:?}");
        assert_eq!((segs[0].start, segs[0].end), (0, 10));
        assert_eq!((segs[1].start, segs[1].end), (10, 20));
        assert_eq!(segs[2].len(), 4);
        assert!(segs[0].width_m > 0.19 && segs[0].width_m < 0.2);
    }

    #[test]
    fn bridging_keeps_a_dropout_inside_a_trunk_and_splits_the_rest() {
        // Beams every 0.35° on a circle of radius 0.15 m centred 6 m away, and a wall
        // at 12 m beyond it.
        let step = 0.35f64.to_radians();
        let (cx, rad) = (6.0f64, 0.15f64);
        let mut row: Vec<Point> = (0..40u32)
            .map(|c| {
                let a = (c as f64 - 20.0) * step;
                let (dx, dy) = (a.cos(), a.sin());
                let b = dx * cx;
                let disc = b * b - (cx * cx - rad * rad);
                let r = if disc >= 0.0 { b - disc.sqrt() } else { 12.0 };
                Point::new((r * dx) as f32, (r * dy) as f32, 0.0, 0, c)
            })
            .collect();
        let on_trunk = |p: &Point| (p.x as f64) < 7.0;
        let n_trunk = row.iter().filter(|p| on_trunk(p)).count();
        assert!(n_trunk >= 5, "{n_trunk}");
        // Drop one beam in the middle of the trunk.
        let mid = row.iter().position(on_trunk).unwrap() + n_trunk / 2;
        row.remove(mid);
        let trunk_segments = |row: &[Point], max_missing: u32| {
            let mut segs = Vec::new();
            segment_row_bridging(row, 0.5, max_missing, &mut segs);
            segs.iter()
                .filter(|s| on_trunk(&row[s.start]))
                .map(|s| s.len())
                .collect::<Vec<_>>()
        };
        // The paper's rule splits the trunk at the dropout; one bridged beam keeps it.
        assert_eq!(trunk_segments(&row, 0).len(), 2);
        assert_eq!(trunk_segments(&row, 1), vec![n_trunk - 1]);
        // The jump from the trunk to the wall still splits, dropout or not.
        let mut segs = Vec::new();
        segment_row_bridging(&row, 0.5, 1, &mut segs);
        assert_eq!(segs.len(), 3);
        // Two missing beams are not bridged with a limit of one.
        row.remove(mid);
        assert_eq!(trunk_segments(&row, 1).len(), 2);
        assert_eq!(trunk_segments(&row, 2), vec![n_trunk - 2]);
    }
}
