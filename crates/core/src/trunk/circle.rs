//! Stage 3 — a circle per segment (Song et al. §IV-A, docs/pipeline.md).
//!
//! Points are projected on the plane through the sensor O perpendicular to the current
//! axis estimate. The radius comes from the angular span: R_sub (eq. 3) when the end
//! beams are tangent, R_sup (eq. 5, + root, both ends) when the outside neighbour beams
//! are, R = (R_sub + R_sup)/2 (eq. 6). The centre is the least-squares fit with R fixed
//! (eq. 7). A circle is valid when the centre and O lie on opposite sides of the segment
//! (a convex contour), the segment has enough points, R ≤ R_max, and both ends are
//! silhouette edges (our addition, since the bounds assume them): not hidden behind a
//! nearer return, not next to a dropout inside the surface, not at the field-of-view edge.

use super::one_sided::TangentRay;
use super::section::SectionSegment;
use super::segment::same_surface;
use crate::geometry::{fit_circle_fixed_radius, Basis, Vec2, Vec3};
use crate::params::Params;
use smallvec::SmallVec;

/// Circle of one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentCircle {
    /// 3D centre on the axis line, at the height of the segment's mass centre, metres.
    pub center_m: Vec3,
    /// Estimated radius R (eq. 6), metres.
    pub radius_m: f64,
    /// Lower bound R_sub (eq. 3), metres.
    pub r_sub_m: f64,
    /// Upper bound R_sup (eq. 5), metres.
    pub r_sup_m: f64,
    /// Whether the circle passed the validity checks (its centre supports the axis).
    pub valid: bool,
    /// Whether its radius is a measurement: both ends silhouettes, a convex contour, at
    /// least two points. A two-point segment bounds the radius as well as a longer one
    /// but gives no reliable centre; leaving it out would bias far, thin trees, seen
    /// with two or three points per row, towards the rows that happened to show three.
    pub radius_valid: bool,
    /// When exactly one end is a silhouette and the other is hidden (behind a nearer
    /// return, cut by the field of view, or next to a dropout) on a convex contour with
    /// enough points: the ray the trunk is tangent to at the silhouette, for
    /// [`super::one_sided`]. `None` otherwise.
    pub tangent: Option<TangentRay>,
}

/// R_sub = r_sub tan α (eq. 3), α half the angular span of the segment, r_sub the mean
/// range of its end points.
#[inline]
pub fn radius_lower_bound_m(r_first_m: f64, r_last_m: f64, half_span_rad: f64) -> f64 {
    0.5 * (r_first_m + r_last_m) * half_span_rad.tan()
}

/// R_sup for one end (eq. 5, + root): `r_m` the end point's range, `delta_rad` the angle
/// to the outside neighbour beam, `alpha_rad` half the span between both neighbour beams.
///
/// R = r cos δ tan α + r tan² α sin δ + r tan α √(cos² δ + 2 cos δ tan α sin δ + tan² α sin² δ − 1)
#[inline]
pub fn radius_upper_bound_m(r_m: f64, delta_rad: f64, alpha_rad: f64) -> f64 {
    let (sd, cd) = delta_rad.sin_cos();
    let ta = alpha_rad.tan();
    let disc = cd * cd + 2.0 * cd * ta * sd + ta * ta * sd * sd - 1.0;
    r_m * (cd * ta + ta * ta * sd + ta * disc.max(0.0).sqrt())
}

/// Signed angle from `a` to `b`, radians.
#[inline]
pub(super) fn angle(a: Vec2, b: Vec2) -> f64 {
    (a.x * b.y - a.y * b.x).atan2(a.dot(&b))
}

/// Inputs of [`fit_segment_circle`] besides the points.
#[derive(Debug, Clone, Copy)]
pub struct SegmentContext<'a> {
    /// Projection plane basis; `n` is the current axis direction.
    pub basis: &'a Basis,
    /// Return of the beam before the segment, if any.
    pub prev_m: Option<[f32; 3]>,
    /// Return of the beam after the segment, if any.
    pub next_m: Option<[f32; 3]>,
    /// When the beam before has no return, the return two beams before, if any.
    pub prev_beyond_m: Option<[f32; 3]>,
    /// When the beam after has no return, the return two beams after, if any.
    pub next_beyond_m: Option<[f32; 3]>,
    /// An end lies on the first or last beam of the field of view.
    pub at_fov_edge: bool,
    /// Column of the first point (column 0 puts the first end on the field-of-view edge).
    pub first_column: u32,
    /// Column of the last point minus column of the first.
    pub column_span: u32,
    /// R_max, metres.
    pub max_radius_m: f64,
    /// Minimum points for a valid circle.
    pub min_points: usize,
    /// Occlusion margin, metres (see `CircleParams::occlusion_margin_m`).
    pub occlusion_margin_m: f64,
    /// Radius to fit the centre with (eq. 7), metres; `None`: the segment's own R (eq. 6).
    pub centre_radius_m: Option<f64>,
    /// Check that both ends are silhouettes (our addition; off in paper mode).
    pub end_checks: bool,
}

impl<'a> SegmentContext<'a> {
    /// The context of section segment `s` projected with `basis`, under `params`.
    pub fn of_segment(
        basis: &'a Basis,
        s: &SectionSegment,
        params: &Params,
        centre_radius_m: Option<f64>,
    ) -> Self {
        SegmentContext {
            basis,
            prev_m: s.prev_m,
            next_m: s.next_m,
            prev_beyond_m: s.prev_beyond_m,
            next_beyond_m: s.next_beyond_m,
            at_fov_edge: s.at_fov_edge,
            first_column: s.first_column,
            column_span: s.last_column.saturating_sub(s.first_column),
            max_radius_m: params.max_trunk_radius_m,
            min_points: params.circle.min_segment_points as usize,
            occlusion_margin_m: params.circle.occlusion_margin_m,
            centre_radius_m,
            end_checks: params.additions(),
        }
    }
}

/// Fits the circle of one segment. Never panics; degenerate input gives an invalid
/// circle.
pub fn fit_segment_circle(points: &[[f32; 3]], ctx: &SegmentContext<'_>) -> SegmentCircle {
    let b = ctx.basis;
    let proj = |p: &[f32; 3]| b.in_plane(&Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
    let invalid = SegmentCircle {
        center_m: Vec3::zeros(),
        radius_m: 0.0,
        r_sub_m: 0.0,
        r_sup_m: 0.0,
        valid: false,
        radius_valid: false,
        tangent: None,
    };
    if points.len() < 2 {
        return invalid;
    }
    // Segments rarely exceed 64 points: the projections stay on the stack.
    let proj_pts: SmallVec<[Vec2; 64]> = points.iter().map(proj).collect();
    let first = proj_pts[0];
    let last = proj_pts[proj_pts.len() - 1];
    let (r_first, r_last) = (first.norm(), last.norm());
    let span = angle(first, last);
    if !(span.abs() > 1e-12 && r_first > 1e-9 && r_last > 1e-9) {
        return invalid;
    }
    let sign = span.signum();
    let span = span.abs();
    // Nominal projected beam step, for neighbour beams without a return.
    let nominal = span / ctx.column_span.max(1) as f64;
    let outside = |nb: Option<[f32; 3]>, end: Vec2, before: bool| -> f64 {
        let d = nb.map(|p| {
            let q = proj(&p);
            let a = if before { angle(q, end) } else { angle(end, q) };
            a * sign
        });
        match d {
            Some(d) if d > 0.0 && d < 8.0 * nominal.max(1e-6) => d,
            _ => nominal,
        }
    };
    // An end whose outside neighbour returned nearer than it is hidden by an occluder,
    // not a silhouette edge: the span no longer bounds the radius.
    let occluded = |nb: Option<[f32; 3]>, end: Vec2| {
        nb.is_some_and(|p| proj(&p).norm() < end.norm() - ctx.occlusion_margin_m)
    };
    // An end next to a beam without return, with the surface going on right after it
    // (the stage-1 test passes across the gap), is a dropout inside the trunk, not an edge.
    let interrupted = |beyond: Option<[f32; 3]>, end: Vec2| {
        beyond.is_some_and(|p| {
            let q = proj(&p);
            same_surface([end.x, end.y], [q.x, q.y], ctx.max_radius_m)
        })
    };
    let fov_first = ctx.at_fov_edge && ctx.first_column == 0;
    let fov_last = ctx.at_fov_edge && !fov_first;
    // A beam without return between the end and a nearer return may have hit that
    // occluder too (a dropout at its edge): the end is hidden as well.
    let hidden_first = fov_first
        || occluded(ctx.prev_m.or(ctx.prev_beyond_m), first)
        || interrupted(ctx.prev_beyond_m, first);
    let hidden_last = fov_last
        || occluded(ctx.next_m.or(ctx.next_beyond_m), last)
        || interrupted(ctx.next_beyond_m, last);
    let ends_visible = !ctx.end_checks || (!hidden_first && !hidden_last);
    let d_first = outside(ctx.prev_m, first, true);
    let d_last = outside(ctx.next_m, last, false);
    let alpha_sub = 0.5 * span;
    let alpha_sup = 0.5 * (span + d_first + d_last);
    if alpha_sup >= std::f64::consts::FRAC_PI_2 {
        return invalid;
    }
    let r_sub = radius_lower_bound_m(r_first, r_last, alpha_sub);
    let r_sup = 0.5
        * (radius_upper_bound_m(r_first, d_first, alpha_sup)
            + radius_upper_bound_m(r_last, d_last, alpha_sup));
    let radius = 0.5 * (r_sub + r_sup);

    // Centre with R fixed (eq. 7), from a start behind the segment's middle.
    let mut mean = Vec2::zeros();
    let mut mean_n = 0.0;
    let mut mean_z = 0.0;
    for (p, q) in points.iter().zip(&proj_pts) {
        mean += q;
        mean_z += p[2] as f64;
        mean_n += Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64).dot(&b.n);
    }
    let n = points.len() as f64;
    mean /= n;
    mean_z /= n;
    mean_n /= n;
    let out = mean.try_normalize(1e-12).unwrap_or(Vec2::x());
    // Chord first→last; `side(q)` > 0 on one side. O's side is the sensor side.
    let chord = last - first;
    let side = |q: Vec2| chord.x * (q.y - first.y) - chord.y * (q.x - first.x);
    let o_side = side(Vec2::zeros());
    // Start the centre search on the side opposite to the bulge of the points: behind
    // the segment for a contour bulging towards O (convex), in front for one bulging
    // away (concave). Gauss–Newton then finds the least-squares centre of that side, and
    // the convexity check below accepts only centres behind the segment.
    let bulge: f64 = proj_pts.iter().map(|&q| side(q)).sum();
    let start_side = if bulge * o_side >= 0.0 { 1.0 } else { -1.0 };
    let fit_radius = ctx.centre_radius_m.unwrap_or(radius);
    let Some(fit) = fit_circle_fixed_radius(
        &proj_pts[..],
        fit_radius,
        mean + out * (start_side * fit_radius),
    ) else {
        return invalid;
    };
    let c = fit.center_m;
    // Convexity: the centre and O on opposite sides of the chord first→last.
    let convex = side(c) * o_side < 0.0;
    // Back to 3D: on the axis line through the plane centre, at the mass-centre height.
    let base = b.u * c.x + b.v * c.y;
    let t = if b.n.z > 0.1 {
        (mean_z - base.z) / b.n.z
    } else {
        mean_n
    };
    let center_m = base + b.n * t;
    let radius_valid =
        convex && ends_visible && radius.is_finite() && radius > 0.0 && radius <= ctx.max_radius_m;
    let valid =
        radius_valid && points.len() >= ctx.min_points && center_m.iter().all(|v| v.is_finite());
    // One silhouette: the true tangent beam lies between the end beam and its outside
    // neighbour; take the bisector, as eq. 6 takes the middle of R_sub and R_sup.
    let tangent = (ctx.end_checks
        && hidden_first != hidden_last
        && convex
        && points.len() >= ctx.min_points
        && center_m.iter().all(|v| v.is_finite()))
    .then(|| {
        let rot = |a: Vec2, t: f64| {
            let (s, c) = t.sin_cos();
            Vec2::new(c * a.x - s * a.y, s * a.x + c * a.y)
        };
        let (end, turn, inward) = if hidden_last {
            (first, -sign * 0.5 * d_first, sign)
        } else {
            (last, sign * 0.5 * d_last, -sign)
        };
        let direction = rot(end / end.norm(), turn);
        TangentRay {
            direction,
            inward: rot(direction, inward * std::f64::consts::FRAC_PI_2),
            start_m: end.norm(),
        }
    });
    SegmentCircle {
        center_m,
        radius_m: radius,
        r_sub_m: r_sub,
        r_sup_m: r_sup,
        valid,
        radius_valid,
        tangent,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::orthonormal_basis;

    /// Near hits of beams every `step` from O on a circle, with the first beam outside
    /// on each side (None when it hits nothing).
    fn scan_circle(c: Vec2, radius: f64, step: f64) -> (Vec<[f32; 3]>, u32) {
        let mut pts = Vec::new();
        let mut cols = Vec::new();
        for k in -700..700 {
            let a = k as f64 * step;
            let d = Vec2::new(a.cos(), a.sin());
            let b = d.dot(&c);
            let disc = b * b - (c.norm_squared() - radius * radius);
            if disc >= 0.0 && b > 0.0 {
                let t = b - disc.sqrt();
                pts.push([(t * d.x) as f32, (t * d.y) as f32, 0.0]);
                cols.push(k);
            }
        }
        let span = (cols.last().unwrap() - cols[0]) as u32;
        (pts, span)
    }

    fn fit(c: Vec2, radius: f64, step: f64) -> SegmentCircle {
        let (pts, span) = scan_circle(c, radius, step);
        let basis = orthonormal_basis(Vec3::z()).unwrap();
        let ctx = SegmentContext {
            basis: &basis,
            prev_m: None,
            next_m: None,
            prev_beyond_m: None,
            next_beyond_m: None,
            at_fov_edge: false,
            first_column: 1,
            column_span: span,
            max_radius_m: 0.5,
            min_points: 3,
            occlusion_margin_m: 0.05,
            centre_radius_m: None,
            end_checks: true,
        };
        fit_segment_circle(&pts, &ctx)
    }

    #[test]
    fn design_example_bounds() {
        let c = fit(Vec2::new(5.0, 0.3), 0.2, 0.25f64.to_radians());
        assert!((c.r_sub_m - 0.183).abs() < 5e-4, "{c:?}");
        assert!((c.r_sup_m - 0.208).abs() < 5e-4, "{c:?}");
        assert!(c.valid);
    }

    #[test]
    fn bounds_bracket_the_true_radius_over_ranges_and_radii() {
        let step = 0.25f64.to_radians();
        for range in [1.0, 2.5, 5.0, 10.0, 15.0, 20.0, 25.0] {
            for radius in [0.05, 0.1, 0.2, 0.3, 0.45] {
                for phase in [0.0, 0.3, 0.7] {
                    let a = 0.4 + phase * step;
                    let c = Vec2::new(a.cos(), a.sin()) * range;
                    // Beams sit at fixed angles k·step: the phase moves the circle.
                    let (pts, _) = scan_circle(c, radius, step);
                    if pts.len() < 2 {
                        continue;
                    }
                    let s = fit(c, radius, step);
                    assert!(
                        s.r_sub_m <= radius + 1e-9,
                        "range {range} R {radius}: {s:?}"
                    );
                    assert!(radius < s.r_sup_m, "range {range} R {radius}: {s:?}");
                }
            }
        }
    }

    #[test]
    fn upper_bound_root_is_the_near_hit() {
        // Tangent beams at ±α around a circle of radius R at distance D: r = √(D² − R²)
        // is the tangent length, and with δ = 0 eq. 5 gives r tan α = R.
        let (d, r_true) = (6.0f64, 0.3f64);
        let alpha = (r_true / d).asin();
        let r = (d * d - r_true * r_true).sqrt();
        assert!((radius_upper_bound_m(r, 0.0, alpha) - r * alpha.tan()).abs() < 1e-12);
        assert!((radius_lower_bound_m(r, r, alpha) - r_true).abs() < 1e-12);
    }

    #[test]
    fn centre_is_recovered_and_lies_behind_the_arc() {
        let c = Vec2::new(3.0, -4.0);
        let s = fit(c, 0.25, 0.25f64.to_radians());
        assert!(s.valid);
        // R is estimated, not exact, so the centre moves by about |R − R_true|.
        let err = (Vec2::new(s.center_m.x, s.center_m.y) - c).norm();
        assert!(err <= 1.5 * (s.radius_m - 0.25).abs() + 2e-3, "{err} {s:?}");
    }

    #[test]
    fn concave_or_degenerate_segments_are_invalid() {
        let basis = orthonormal_basis(Vec3::z()).unwrap();
        let ctx = SegmentContext {
            basis: &basis,
            prev_m: None,
            next_m: None,
            prev_beyond_m: None,
            next_beyond_m: None,
            at_fov_edge: false,
            first_column: 1,
            column_span: 2,
            max_radius_m: 0.5,
            min_points: 3,
            occlusion_margin_m: 0.05,
            centre_radius_m: None,
            end_checks: true,
        };
        // The far side of a circle centred at (4.7, 0): concave as seen from O.
        let pts: Vec<[f32; 3]> = [-0.4f64, -0.2, 0.0, 0.2, 0.4]
            .iter()
            .map(|&a| [(4.7 + 0.3 * a.cos()) as f32, (0.3 * a.sin()) as f32, 0.0])
            .collect();
        let s = fit_segment_circle(
            &pts,
            &SegmentContext {
                column_span: 4,
                ..ctx
            },
        );
        assert!(!s.valid, "{s:?}");
        assert!(!fit_segment_circle(&pts[..1], &ctx).valid);
        let same = [[1.0f32, 0.0, 0.0]; 3];
        assert!(!fit_segment_circle(&same, &ctx).valid);
    }
}
