//! Stages 3–4 for sparse trunks (our addition): a trunk about two beams wide.
//!
//! Far or thin trunks show one or two returns a row, so the paper's circles (three
//! points, Song et al. §IV-A) never form. Two things still hold:
//!
//! - **Centres.** Once the radius is common to the section, two points fix a centre
//!   behind them (eq. 7 with R known), so a two-point silhouette supports the axis.
//! - **Radius.** With the sampling phase uniform from row to row, a row puts on average
//!   φ / δ returns on a trunk of angular width φ at beam step δ. The bounds of eqs. 3–5
//!   for a row of n returns average to about a half-angle of n δ / 2, so their mean over
//!   *all* rows estimates the width without bias, provided the one-return rows count
//!   too (half-angle δ / 2). Leaving them out keeps only the rows whose phase showed two,
//!   and the radius comes out at about one beam step of range (tens of millimetres too
//!   wide for a 0.06 m trunk at 23 m).

use super::circle::{angle, SegmentCircle};
use super::section::{Section, SectionSegment};
use super::segment::same_surface;
use crate::geometry::{Basis, Vec2, Vec3};
use crate::params::Params;

/// Whether at least half of the section's segments have fewer points than a circle
/// needs (`min_segment_points`, 3 by default: at most two): a trunk about two beams wide,
/// whose rows give no circle of the paper's.
pub fn mostly_two_points(section: &Section, min_segment_points: u32) -> bool {
    let two = section
        .segments
        .iter()
        .filter(|g| g.end - g.start < min_segment_points)
        .count();
    2 * two >= section.segments.len()
}

/// The section without its segments of more than `min_segment_points` points (3 by
/// default): a trunk about two beams wide shows one to three returns a row, depending on
/// the sampling phase.
pub fn narrow_rows(section: &Section, min_segment_points: u32) -> Section {
    let mut out = Section {
        id: section.id,
        points: Vec::with_capacity(section.points.len()),
        segments: Vec::with_capacity(section.segments.len()),
    };
    for (k, g) in section.segments.iter().enumerate() {
        if g.end - g.start <= min_segment_points {
            let start = out.points.len() as u32;
            out.points.extend_from_slice(section.segment_points(k));
            out.segments.push(SectionSegment {
                start,
                end: out.points.len() as u32,
                ..*g
            });
        }
    }
    out
}

/// The common radius of a sparse section, metres: the mean R (eq. 6) of the circles
/// whose radius is a measurement (`circles[k].radius_valid`), with every one-return row
/// whose beam neighbours show it is a silhouette on both sides counted at a half-angle of
/// half a beam step. The beam step is the median step of the section's multi-point
/// segments in the plane of `basis`. `None` without any measurement.
pub fn sparse_radius_m(
    section: &Section,
    basis: &Basis,
    circles: &[SegmentCircle],
    params: &Params,
) -> Option<f64> {
    let proj = |p: &[f32; 3]| basis.in_plane(&Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
    let mut steps: Vec<f64> = section
        .segments
        .iter()
        .enumerate()
        .filter(|(_, g)| g.end - g.start >= 2 && g.last_column > g.first_column)
        .map(|(k, g)| {
            let pts = section.segment_points(k);
            angle(proj(&pts[0]), proj(&pts[pts.len() - 1])).abs()
                / (g.last_column - g.first_column) as f64
        })
        .filter(|s| s.is_finite() && *s > 0.0)
        .collect();
    if steps.is_empty() {
        return None;
    }
    steps.sort_by(f64::total_cmp);
    let step_rad = steps[steps.len() / 2];
    let mut sum = 0.0;
    let mut n = 0usize;
    for (k, g) in section.segments.iter().enumerate() {
        if circles.get(k).is_some_and(|c| c.radius_valid) {
            sum += circles[k].radius_m;
            n += 1;
        } else if g.end - g.start == 1 {
            let p = proj(&section.segment_points(k)[0]);
            if one_return_silhouette(g, p, &proj, params) {
                sum += p.norm() * (0.5 * step_rad).tan();
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// Whether a one-return row is a silhouette on both sides: not on a field-of-view edge,
/// no nearer return on either neighbour beam (or, where that beam has none, on the beam
/// beyond it: a dropout at an occluder's edge may have hit the occluder), and no dropout
/// inside the surface (the return two beams away continuing it), as the circles' end
/// checks ([`super::circle`]) rule.
fn one_return_silhouette(
    g: &SectionSegment,
    p: Vec2,
    proj: &impl Fn(&[f32; 3]) -> Vec2,
    params: &Params,
) -> bool {
    let margin = params.circle.occlusion_margin_m;
    let nearer = |nb: Option<[f32; 3]>| nb.is_some_and(|q| proj(&q).norm() < p.norm() - margin);
    let continues = |beyond: Option<[f32; 3]>| {
        beyond.is_some_and(|q| {
            let q = proj(&q);
            same_surface([p.x, p.y], [q.x, q.y], params.max_trunk_radius_m)
        })
    };
    !g.at_fov_edge
        && !nearer(g.prev_m.or(g.prev_beyond_m))
        && !nearer(g.next_m.or(g.next_beyond_m))
        && !continues(g.prev_beyond_m)
        && !continues(g.next_beyond_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::orthonormal_basis;
    use crate::scan::{Point, Row};
    use crate::trunk::axis::{fit_section, SectionOutcome};
    use crate::trunk::circle::{fit_segment_circle, SegmentContext};
    use crate::trunk::section::SectionAssembler;
    use crate::trunk::segment::segment_row;

    const STEP_DEG: f64 = 0.25;

    /// Rows of beams every 0.25° hitting a vertical trunk of `radius` at `range` (near
    /// hits only, nothing behind), the sampling phase stepping by the golden ratio of a
    /// beam from row to row, as a nodding scanner's rows fall on a trunk.
    fn sparse_rows(range: f64, radius: f64, rows: u32) -> Vec<Row> {
        (0..rows)
            .map(|i| {
                let phase = (i as f64 * 0.618_034).fract() * STEP_DEG;
                let mut points = Vec::new();
                for c in 0..400u32 {
                    let a = (c as f64 * STEP_DEG + phase - 50.0).to_radians();
                    let (s, co) = a.sin_cos();
                    // Ray from O along (co, s) against the circle at (range, 0).
                    let b = co * range;
                    let disc = b * b - (range * range - radius * radius);
                    if disc >= 0.0 && b > 0.0 {
                        let t = b - disc.sqrt();
                        points.push(Point::new(
                            (t * co) as f32,
                            (t * s) as f32,
                            0.2 * i as f32,
                            i,
                            c,
                        ));
                    }
                }
                Row { index: i, points }
            })
            .collect()
    }

    /// Each segment's circle (eq. 6 radius, no common radius) in the plane of `basis`.
    fn circles_of(section: &Section, basis: &Basis, params: &Params) -> Vec<SegmentCircle> {
        (0..section.segments.len())
            .map(|k| {
                let ctx = SegmentContext::of_segment(basis, &section.segments[k], params, None);
                fit_segment_circle(section.segment_points(k), &ctx)
            })
            .collect()
    }

    fn section_of(rows: &[Row], params: &Params) -> Section {
        let mut asm = SectionAssembler::for_params(params);
        let (mut closed, mut segs) = (Vec::new(), Vec::new());
        for row in rows {
            segs.clear();
            segment_row(&row.points, params.max_trunk_radius_m, &mut segs);
            asm.push_row(row, &segs, &mut closed);
        }
        asm.finish(&mut closed);
        assert_eq!(closed.len(), 1, "one section");
        closed.pop().unwrap()
    }

    #[test]
    fn a_trunk_of_one_or_two_returns_a_row_gets_its_radius_and_axis() {
        // 0.12 m across at 20 m: 1.375 beams, so rows show one or two returns.
        let (range, radius) = (20.0, 0.06);
        let rows = sparse_rows(range, radius, 40);
        let counts: Vec<usize> = rows.iter().map(|r| r.points.len()).collect();
        assert!(counts.iter().all(|&n| n == 1 || n == 2), "{counts:?}");
        let params = Params::default();
        let section = section_of(&rows, &params);
        assert!(mostly_two_points(
            &section,
            params.circle.min_segment_points
        ));
        let [SectionOutcome::Fitted(fit)] = &fit_section(section.clone(), &params)[..] else {
            panic!("not fitted");
        };
        assert!(
            (fit.radius_m - radius).abs() < 0.004,
            "radius {}",
            fit.radius_m
        );
        assert!(
            fit.axis.direction.z.abs() > (0.5f64).to_radians().cos(),
            "{:?}",
            fit.axis
        );
        let d = fit.axis.point_m.xy() - Vec2::new(range, 0.0);
        assert!(d.norm() < 0.01, "axis off by {} m", d.norm());

        // The two-return rows alone put the trunk at about a beam of range wide.
        let basis = orthonormal_basis(Vec3::z()).unwrap();
        let two: Vec<f64> = circles_of(&section, &basis, &params)
            .into_iter()
            .filter(|c| c.radius_valid)
            .map(|c| c.radius_m)
            .collect();
        let biased = two.iter().sum::<f64>() / two.len() as f64;
        assert!(biased - radius > 0.02, "two-return rows alone: {biased}");

        // The paper's steps find no circle of three points.
        let paper = Params::paper();
        let outcome = fit_section(section_of(&rows, &Params::default()), &paper);
        assert!(matches!(outcome[..], [SectionOutcome::Rejected { .. }]));
    }

    #[test]
    fn one_return_rows_count_only_as_silhouettes() {
        let rows = sparse_rows(20.0, 0.06, 40);
        let params = Params::default();
        let mut section = section_of(&rows, &params);
        let basis = orthonormal_basis(Vec3::z()).unwrap();
        let circles: Vec<SegmentCircle> = circles_of(&section, &basis, &params);
        let all = sparse_radius_m(&section, &basis, &circles, &params).unwrap();
        // A nearer return beside every one-return row hides its edge: those rows drop
        // out, and the radius goes back up to the two-return rows' mean.
        let two: Vec<f64> = circles
            .iter()
            .filter(|c| c.radius_valid)
            .map(|c| c.radius_m)
            .collect();
        let two_mean = two.iter().sum::<f64>() / two.len() as f64;
        for k in 0..section.segments.len() {
            if section.segments[k].end - section.segments[k].start == 1 {
                let p = section.segment_points(k)[0];
                section.segments[k].prev_m = Some([p[0] * 0.5, p[1] * 0.5, p[2]]);
            }
        }
        let hidden = sparse_radius_m(&section, &basis, &circles, &params).unwrap();
        assert!(all < two_mean - 0.01, "{all} vs {two_mean}");
        assert!((hidden - two_mean).abs() < 1e-12, "{hidden} vs {two_mean}");
        // The same occluder one beam farther, the beam between without return (a dropout
        // at its edge): still hidden.
        for g in section.segments.iter_mut().filter(|g| g.end - g.start == 1) {
            (g.prev_beyond_m, g.prev_m) = (g.prev_m.take(), None);
        }
        let past_dropout = sparse_radius_m(&section, &basis, &circles, &params).unwrap();
        assert!(
            (past_dropout - two_mean).abs() < 1e-12,
            "{past_dropout} vs {two_mean}"
        );
    }
}
