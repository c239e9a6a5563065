//! Circles with one silhouette (our addition to stage 3, see docs/additions.md).
//!
//! The radius bounds of eqs. 3–5 need both ends of a segment to be silhouette edges. A
//! trunk standing behind another, or cut by the field of view, shows one silhouette on
//! every row, and its circles are invalid. Its points still lie on the circle, and the
//! circle is tangent to the beam that grazes the visible silhouette (between the end
//! beam and its outside neighbour). Over the rows of a section the trunk keeps one
//! radius: one least-squares fit gives that radius from all the rows at once, each row
//! with its own tangent point along its ray.

use crate::geometry::Vec2;

/// A ray from the sensor O that a circle is tangent to, in the projection plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentRay {
    /// Unit direction of the ray from O.
    pub direction: Vec2,
    /// Unit normal of the ray on the side of the circle's centre.
    pub inward: Vec2,
    /// Start value of the tangent point's distance along the ray, metres.
    pub start_m: f64,
}

/// The points of one segment and the ray its circle is tangent to.
#[derive(Debug, Clone)]
pub struct TangentGroup {
    /// The tangent ray.
    pub ray: TangentRay,
    /// Projected points, metres.
    pub points: Vec<Vec2>,
}

/// The common radius of [`fit_common_tangent_radius`] and how well the points fix it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TangentRadiusFit {
    /// Radius R, metres.
    pub radius_m: f64,
    /// Standard error of R from the residuals and the normal equations, metres.
    pub standard_error_m: f64,
    /// Root-mean-square residual |p − c| − R, metres.
    pub rms_m: f64,
}

/// Gauss–Newton iterations at most.
const MAX_ITERATIONS: usize = 50;

/// The common radius R of circles tangent to each group's ray: the centre of group k is
/// s_k u_k + R n_k, and Σ_k Σ_i (|p_ki − s_k u_k − R n_k| − R)² is minimised over R and
/// every s_k (Gauss–Newton; the normal equations are an arrowhead, solved through the
/// Schur complement of the s_k). `None` when the fit does not settle in (0, `max_radius_m`]
/// or the groups have fewer points than two per unknown.
pub fn fit_common_tangent_radius(
    groups: &[TangentGroup],
    start_radius_m: f64,
    max_radius_m: f64,
) -> Option<TangentRadiusFit> {
    let n: usize = groups.iter().map(|g| g.points.len()).sum();
    if groups.is_empty() || n < 2 * (groups.len() + 1) {
        return None;
    }
    let mut s: Vec<f64> = groups.iter().map(|g| g.ray.start_m).collect();
    let mut radius = start_radius_m;
    let mut block = vec![(0.0, 0.0, 0.0); groups.len()];
    let (mut ss, mut schur) = (0.0, 0.0);
    for _ in 0..MAX_ITERATIONS {
        let (mut h_rr, mut g_r) = (0.0, 0.0);
        ss = 0.0;
        for (k, g) in groups.iter().enumerate() {
            let c = g.ray.direction * s[k] + g.ray.inward * radius;
            let (mut h_ss, mut h_sr, mut g_s) = (0.0, 0.0, 0.0);
            for p in &g.points {
                let d = p - c;
                let m = d.norm();
                if m < 1e-12 {
                    continue;
                }
                let a = -d.dot(&g.ray.direction) / m;
                let b = -d.dot(&g.ray.inward) / m - 1.0;
                let r = m - radius;
                h_ss += a * a;
                h_sr += a * b;
                h_rr += b * b;
                g_s += a * r;
                g_r += b * r;
                ss += r * r;
            }
            if h_ss < 1e-18 {
                return None;
            }
            block[k] = (h_ss, h_sr, g_s);
        }
        let mut rhs = g_r;
        schur = h_rr;
        for &(h_ss, h_sr, g_s) in &block {
            schur -= h_sr * h_sr / h_ss;
            rhs -= h_sr * g_s / h_ss;
        }
        if !(schur.is_finite() && schur > 1e-18) {
            return None;
        }
        let dr = -rhs / schur;
        radius += dr;
        let mut step = dr.abs();
        for (k, &(h_ss, h_sr, g_s)) in block.iter().enumerate() {
            let ds = -(g_s + h_sr * dr) / h_ss;
            s[k] += ds;
            step = step.max(ds.abs());
        }
        if !radius.is_finite() || radius <= 0.0 || radius > 4.0 * max_radius_m {
            return None;
        }
        if step < 1e-9 {
            break;
        }
    }
    let dof = (n - groups.len() - 1) as f64;
    (radius > 0.0 && radius <= max_radius_m).then(|| TangentRadiusFit {
        radius_m: radius,
        standard_error_m: (ss / dof / schur).sqrt(),
        rms_m: (ss / n as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Near hits of beams every `step` from O on a circle, from the beam `skip` beams
    /// inside the first silhouette onwards (the rest hidden), and the ray bisecting the
    /// last hit beam and the first missing one.
    fn one_sided(centre: Vec2, radius: f64, step: f64, hide: usize) -> TangentGroup {
        let mut hits = Vec::new();
        for k in -2000..2000 {
            let a = k as f64 * step;
            let d = Vec2::new(a.cos(), a.sin());
            let b = d.dot(&centre);
            let disc = b * b - (centre.norm_squared() - radius * radius);
            if disc >= 0.0 && b > 0.0 {
                hits.push((a, d * (b - disc.sqrt())));
            }
        }
        let (a_last, last) = hits[hits.len() - 1];
        let points: Vec<Vec2> = hits[hide..].iter().map(|h| h.1).collect();
        let t = a_last + 0.5 * step;
        let direction = Vec2::new(t.cos(), t.sin());
        TangentGroup {
            ray: TangentRay {
                direction,
                inward: Vec2::new(direction.y, -direction.x),
                start_m: last.norm(),
            },
            points,
        }
    }

    #[test]
    fn recovers_the_radius_of_half_hidden_circles() {
        let step = 0.25f64.to_radians();
        for &(range, radius) in &[(6.0, 0.32), (10.0, 0.15), (8.0, 0.25), (4.0, 0.1)] {
            // Rows whose beams meet the circle at different phases, half of each hidden.
            let groups: Vec<TangentGroup> = (0..8)
                .map(|k| {
                    let a = 0.3 + k as f64 * step / 8.0;
                    let c = Vec2::new(a.cos(), a.sin()) * range;
                    let all = one_sided(c, radius, step, 0).points.len();
                    one_sided(c, radius, step, all / 2)
                })
                .collect();
            let fit = fit_common_tangent_radius(&groups, 0.5 * radius, 0.5).unwrap();
            let r = fit.radius_m;
            // The bisector is off the true tangent by up to half a beam step.
            let tol = 0.5 * range * step + 1e-3;
            assert!(fit.rms_m < tol && fit.standard_error_m < tol, "{fit:?}");
            assert!((r - radius).abs() < tol, "range {range} R {radius}: {r}");
        }
    }

    #[test]
    fn too_few_points_or_a_radius_above_the_limit_give_none() {
        let step = 0.25f64.to_radians();
        let g = one_sided(Vec2::new(6.0, 0.0), 0.3, step, 0);
        let few = TangentGroup {
            points: g.points[..3].to_vec(),
            ..g.clone()
        };
        assert!(fit_common_tangent_radius(&[few], 0.1, 0.5).is_none());
        // A trunk wider than R_max is no trunk.
        let wide = one_sided(Vec2::new(6.0, 0.0), 0.8, step, 40);
        assert!(fit_common_tangent_radius(std::slice::from_ref(&wide), 0.3, 0.5).is_none());
        assert!(
            (fit_common_tangent_radius(&[wide], 0.3, 1.0)
                .unwrap()
                .radius_m
                - 0.8)
                .abs()
                < 0.02
        );
    }
}
