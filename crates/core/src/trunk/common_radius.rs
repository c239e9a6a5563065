//! Stages 3–4 with one radius for the whole section (our additions to Song et al.
//! §IV-A–B): trunks about two beams wide ([`super::sparse`]) and trunks seen on one
//! silhouette only ([`super::one_sided`]), whose segments give too few radii of their own.

use super::axis::{circles_for, section_fit, SectionFit};
use super::circle::SegmentCircle;
use super::one_sided::{fit_common_tangent_radius, TangentGroup};
use super::section::Section;
use super::sparse::sparse_radius_m;
use crate::geometry::{fit_line3_iter, orthonormal_basis, Line3, Vec2, Vec3};
use crate::params::Params;

/// Whether `points` extend less along the plane normal `basis.n` than across it.
fn is_cross_section(points: &[[f32; 3]], basis: &crate::geometry::Basis) -> bool {
    let (Some(a), Some(b)) = (points.first(), points.last()) else {
        return false;
    };
    let v = |p: &[f32; 3]| Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
    let (lo, hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            let t = v(p).dot(&basis.n);
            (l.min(t), h.max(t))
        });
    let d = v(b) - v(a);
    let across = Vec2::new(d.dot(&basis.u), d.dot(&basis.v)).norm();
    hi - lo < across
}

/// Stages 3–4 with one radius for the whole section (our additions), then its centres
/// fitted with that radius (eq. 7) and the axis iterated as in [`super::axis`]:
///
/// - `sparse` (see [`super::sparse`]): a trunk about two beams wide, with at least
///   `axis.min_valid_circles` radius measurements. The radius is
///   [`sparse_radius_m`]; every segment whose ends are silhouettes, two-point ones
///   included, gives a centre.
/// - otherwise, one-sided circles (see [`super::one_sided`]): a trunk behind another or
///   cut by the field of view, with fewer radius measurements than that. The radius is
///   the common radius of the circles tangent to the visible silhouettes, which give
///   centres as the valid circles do.
pub(super) fn fit_common_radius(
    section: &Section,
    params: &Params,
    sparse: bool,
) -> Option<SectionFit> {
    let mut direction = Vec3::z();
    let mut iterations = 0;
    loop {
        iterations += 1;
        let basis = orthonormal_basis(direction)?;
        // A one-sided circle needs a cross-section: a row that cuts the trunk steeply
        // (along its axis more than across it) is not one.
        let slice: Vec<bool> = (0..section.segments.len())
            .map(|k| is_cross_section(section.segment_points(k), &basis))
            .collect();
        let mut first = circles_for(section, direction, None, params);
        for (k, c) in first.iter_mut().enumerate() {
            if !slice[k] {
                c.tangent = None;
            }
        }
        let measured: Vec<f64> = first
            .iter()
            .filter(|c| c.radius_valid)
            .map(|c| c.radius_m)
            .collect();
        // A sparse trunk needs enough radius measurements; a section with that many
        // failed for too few centres, which one-sided circles do not repair.
        if sparse != (measured.len() >= params.axis.min_valid_circles as usize) {
            return None;
        }
        let usable = |k: usize, c: &SegmentCircle| {
            c.valid
                || if sparse {
                    c.radius_valid
                } else {
                    c.tangent.is_some() && slice[k]
                }
        };
        let radius_m = if sparse {
            sparse_radius_m(section, &basis, &first, params)?
        } else {
            let groups: Vec<TangentGroup> = first
                .iter()
                .enumerate()
                .filter_map(|(k, c)| {
                    let ray = c.tangent?;
                    let points = section
                        .segment_points(k)
                        .iter()
                        .map(|p| {
                            let v = Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                            Vec2::new(v.dot(&basis.u), v.dot(&basis.v))
                        })
                        .collect();
                    Some(TangentGroup { ray, points })
                })
                .collect();
            if groups.len() < params.axis.min_valid_circles as usize {
                return None;
            }
            let start = first
                .iter()
                .filter(|c| c.tangent.is_some())
                .map(|c| c.radius_m)
                .fold(0.0, f64::max);
            let fit = fit_common_tangent_radius(&groups, start, params.max_trunk_radius_m)?;
            // A short arc does not fix the radius: ask the visible chord to be at least
            // `circle.one_sided_min_chord_ratio` radii long on average.
            let chord = groups
                .iter()
                .map(|g| (g.points[g.points.len() - 1] - g.points[0]).norm())
                .sum::<f64>()
                / groups.len() as f64;
            if chord < params.circle.one_sided_min_chord_ratio * fit.radius_m {
                return None;
            }
            fit.radius_m
        };
        let mut circles = circles_for(section, direction, Some(radius_m), params);
        for (_, c) in circles
            .iter_mut()
            .enumerate()
            .filter(|(k, c)| usable(*k, c))
        {
            // The centre counts for the axis; the radius is a measurement only where
            // both silhouettes were seen.
            c.valid = true;
            c.radius_m = radius_m;
        }
        let valid = circles.iter().filter(|c| c.valid).count() as u32;
        if valid < params.axis.min_valid_circles {
            return None;
        }
        let fit = fit_line3_iter(circles.iter().filter(|c| c.valid).map(|c| c.center_m))?;
        let clump = fit.flatness > params.axis.max_centre_flatness;
        let line = if clump {
            Line3 {
                point_m: fit.line.point_m,
                direction,
            }
        } else {
            fit.line
        };
        if line.direction.z.clamp(-1.0, 1.0).acos() > params.axis.max_tilt_rad {
            return None;
        }
        let turn = direction.dot(&line.direction).clamp(-1.0, 1.0).acos();
        direction = line.direction;
        if clump || turn < params.axis.convergence_rad || iterations >= params.axis.max_iterations {
            return Some(section_fit(section, line, radius_m, circles, iterations));
        }
    }
}
