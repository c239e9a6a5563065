//! Stage 4 — section axis (Song et al. §IV-B, docs/pipeline.md), iterated with stage 3.
//!
//! The valid circle centres of a section are fitted with a least-squares 3D line; the
//! axis d_k is the part of it between the heights of the section's lowest and highest
//! point, and the section radius is the mean valid radius. The new direction becomes the
//! normal of the projection plane and stages 3–4 repeat until the direction settles.

use super::circle::{fit_segment_circle, SegmentCircle, SegmentContext};
use super::common_radius::fit_common_radius;
use super::section::{z_range_m, Section};
use super::sparse::{mostly_two_points, narrow_rows};
use crate::geometry::{fit_line3_iter, orthonormal_basis, Line3, LineMoments, Vec3};
use crate::params::Params;

/// A section with its circles and axis.
#[derive(Debug, Clone, PartialEq)]
pub struct SectionFit {
    /// Section identifier (creation order).
    pub id: u32,
    /// Fitted axis line l_k (direction up).
    pub axis: Line3,
    /// Axis point at the height of the lowest point, metres.
    pub bottom_m: Vec3,
    /// Axis point at the height of the highest point, metres.
    pub top_m: Vec3,
    /// Mean radius of the valid circles, metres.
    pub radius_m: f64,
    /// Largest valid circle radius R^k_max (eq. 12), metres.
    pub max_circle_radius_m: f64,
    /// Height of the lowest point, metres.
    pub lowest_z_m: f64,
    /// Height of the highest point, metres.
    pub highest_z_m: f64,
    /// One circle per segment, in segment order.
    pub circles: Vec<SegmentCircle>,
    /// Circle/axis iterations run.
    pub iterations: u32,
    /// The section's points (for the fitting error), metres.
    pub points: Vec<[f32; 3]>,
}

impl SectionFit {
    /// Number of valid circles.
    pub fn valid_circles(&self) -> usize {
        self.circles.iter().filter(|c| c.valid).count()
    }
}

/// Outcome of stages 3–4 for one section.
#[derive(Debug, Clone, PartialEq)]
pub enum SectionOutcome {
    /// The section has an axis.
    Fitted(SectionFit),
    /// Too few valid circles for an axis.
    Rejected {
        /// Section identifier.
        id: u32,
        /// Valid circles in the last iteration.
        valid: u32,
        /// Invalid circles in the last iteration.
        invalid: u32,
    },
}

pub(super) fn circles_for(
    section: &Section,
    direction: Vec3,
    centre_radius_m: Option<f64>,
    params: &Params,
) -> Vec<SegmentCircle> {
    let Some(basis) = orthonormal_basis(direction) else {
        return Vec::new();
    };
    (0..section.segments.len())
        .map(|k| {
            let ctx =
                SegmentContext::of_segment(&basis, &section.segments[k], params, centre_radius_m);
            fit_segment_circle(section.segment_points(k), &ctx)
        })
        .collect()
}

/// Identifier flag of the upper part of a section split at a kink.
pub const SPLIT_ID_FLAG: u32 = 1 << 31;

/// Runs stages 3–4 on a closed section, splitting it where its circle centres bend.
///
/// The paper assumes that a bent tree falls into two straight sections (§V-A, "Bending");
/// stage 2 can chain across a smooth kink, so after the axis fit the centres are tested
/// for a kink: when two lines, one through each part, turn by more than
/// `axis.kink_min_turn_rad` and halve the residual, the section is split at the kink and
/// each part fitted again (our addition). Sections tilted more than `axis.max_tilt_rad`
/// from vertical are rejected.
pub fn fit_section(mut section: Section, params: &Params) -> Vec<SectionOutcome> {
    // A sparse trunk: its few three-point circles would carry the axis alone, and its
    // wider segments are something else joined to it (clutter, the ground at its foot).
    let mut sparse_fit = None;
    let min_points = params.circle.min_segment_points;
    if params.additions()
        && params.axis.two_point_centres
        && mostly_two_points(&section, min_points)
    {
        // Without its wider rows the section must still pass the height filter.
        let narrow = narrow_rows(&section, min_points);
        let fit = narrow
            .is_tall_enough(&params.section)
            .then(|| fit_common_radius(&narrow, params, true));
        if let Some(f) = fit.flatten() {
            sparse_fit = Some(SectionOutcome::Fitted(f));
            section = narrow;
        }
    }
    let mut outcome = sparse_fit.unwrap_or_else(|| fit_straight(&section, params));
    if params.additions() && matches!(outcome, SectionOutcome::Rejected { .. }) {
        if let Some(f) = fit_common_radius(&section, params, false) {
            outcome = SectionOutcome::Fitted(f);
        }
    }
    if let SectionOutcome::Fitted(f) = &outcome {
        if let Some(k) = kink_index(f, params).filter(|_| params.additions()) {
            let (lower, upper) = split_at(&section, k);
            let mut out = fit_section(lower, params);
            out.extend(fit_section(upper, params));
            return out;
        }
    }
    vec![outcome.with_points(section)]
}

/// Segment index where the valid circle centres of `f` turn, if they do.
fn kink_index(f: &SectionFit, params: &Params) -> Option<usize> {
    let min = params.axis.min_valid_circles as usize;
    let valid: Vec<(usize, Vec3)> = f
        .circles
        .iter()
        .enumerate()
        .filter(|(_, c)| c.valid)
        .map(|(i, c)| (i, c.center_m))
        .collect();
    if valid.len() < 2 * min {
        return None;
    }
    let one = fit_line3_iter(valid.iter().map(|v| v.1))?;
    let n = valid.len() as f64;
    // Prefix moments about the first centre: each split's two lines in O(1).
    let origin = valid[0].1;
    let mut prefix = Vec::with_capacity(valid.len() + 1);
    prefix.push(LineMoments::default());
    for (_, c) in &valid {
        let mut m = prefix[prefix.len() - 1];
        m.add(&(c - origin));
        prefix.push(m);
    }
    let all = prefix[valid.len()];
    let mut best: Option<(f64, usize)> = None;
    for (k, head) in prefix
        .iter()
        .enumerate()
        .take(valid.len() - min + 1)
        .skip(min)
    {
        let (a, b) = (head.fit()?, all.minus(head).fit()?);
        let turn = a.direction.dot(&b.direction).clamp(-1.0, 1.0).acos();
        let ss = a.ss_m2 + b.ss_m2;
        if turn > params.axis.kink_min_turn_rad && best.is_none_or(|(s, _)| ss < s) {
            best = Some((ss, k));
        }
    }
    let (ss, k) = best?;
    let two_rms = (ss / n).sqrt();
    (two_rms < 0.5 * one.rms_m).then(|| valid[k].0)
}

/// Splits a section before segment `k`.
fn split_at(section: &Section, k: usize) -> (Section, Section) {
    let cut = section.segments[k].start;
    let lower = Section {
        id: section.id,
        points: section.points[..cut as usize].to_vec(),
        segments: section.segments[..k].to_vec(),
    };
    let mut upper = Section {
        id: section.id | SPLIT_ID_FLAG,
        points: section.points[cut as usize..].to_vec(),
        segments: section.segments[k..].to_vec(),
    };
    for s in &mut upper.segments {
        s.start -= cut;
        s.end -= cut;
    }
    (lower, upper)
}

impl SectionOutcome {
    fn with_points(self, section: Section) -> Self {
        match self {
            SectionOutcome::Fitted(mut f) => {
                f.points = section.points;
                SectionOutcome::Fitted(f)
            }
            other => other,
        }
    }
}

/// Stages 3–4 without kink splitting; the fit's `points` are left empty.
///
/// After the axis settles, the section radius is the mean R (eq. 6) of every segment
/// whose ends are silhouettes, two-point segments included, and the centres are fitted
/// once more with that radius (eq. 7) before the last line fit (our addition). The
/// paper averages the valid circles and fits each centre with its own R: far, thin trees
/// show two or three points per row, the two-point rows give no valid circle, and the
/// rows left over are those whose sampling phase made the trunk look wider (radius RMSE
/// 8–11 mm before, 5–6 mm after, over 10 seeds per scene); centres fitted with a larger
/// R sit too far behind the surface, which the common radius corrects as well.
fn fit_straight(section: &Section, params: &Params) -> SectionOutcome {
    let mut direction = Vec3::z();
    let mut iterations = 0;
    let mut circles;
    let mut line;
    loop {
        iterations += 1;
        circles = circles_for(section, direction, None, params);
        let valid = circles.iter().filter(|c| c.valid).count() as u32;
        let fit = (valid >= params.axis.min_valid_circles)
            .then(|| fit_line3_iter(circles.iter().filter(|c| c.valid).map(|c| c.center_m)))
            .flatten();
        let Some(fit) = fit else {
            return SectionOutcome::Rejected {
                id: section.id,
                valid,
                invalid: circles.len() as u32 - valid,
            };
        };
        // Centres in a clump carry no direction: keep the projection direction.
        let clump = params.additions() && fit.flatness > params.axis.max_centre_flatness;
        line = if clump {
            Line3 {
                point_m: fit.line.point_m,
                direction,
            }
        } else {
            fit.line
        };
        if params.additions() && line.direction.z.clamp(-1.0, 1.0).acos() > params.axis.max_tilt_rad
        {
            return SectionOutcome::Rejected {
                id: section.id,
                valid,
                invalid: circles.len() as u32 - valid,
            };
        }
        let turn = direction.dot(&line.direction).clamp(-1.0, 1.0).acos();
        direction = line.direction;
        if clump || turn < params.axis.convergence_rad || iterations >= params.axis.max_iterations {
            break;
        }
    }
    if !params.additions() {
        // The paper: the section radius is the mean radius of the valid circles.
        for c in &mut circles {
            c.radius_valid = c.valid;
        }
        let valid: Vec<f64> = circles
            .iter()
            .filter(|c| c.valid)
            .map(|c| c.radius_m)
            .collect();
        let radius_m = valid.iter().sum::<f64>() / valid.len() as f64;
        return SectionOutcome::Fitted(section_fit(section, line, radius_m, circles, iterations));
    }
    // The section radius from every radius measurement (two-point silhouettes too),
    // then the centres fitted once more with it (eq. 7) so that axis and radius agree.
    let measured: Vec<f64> = circles
        .iter()
        .filter(|c| c.radius_valid)
        .map(|c| c.radius_m)
        .collect();
    let radius_m = measured.iter().sum::<f64>() / measured.len() as f64;
    let refit = circles_for(section, direction, Some(radius_m), params);
    if let Some(fit) = fit_line3_iter(refit.iter().filter(|c| c.valid).map(|c| c.center_m)) {
        if refit.iter().filter(|c| c.valid).count() as u32 >= params.axis.min_valid_circles {
            line = if fit.flatness > params.axis.max_centre_flatness {
                Line3 {
                    point_m: fit.line.point_m,
                    direction,
                }
            } else {
                fit.line
            };
            circles = refit;
        }
    }
    SectionOutcome::Fitted(section_fit(section, line, radius_m, circles, iterations))
}

/// The fit of `section` on `line` (ends at its lowest and highest point).
pub(super) fn section_fit(
    section: &Section,
    line: Line3,
    radius_m: f64,
    circles: Vec<SegmentCircle>,
    iterations: u32,
) -> SectionFit {
    let max_circle_radius_m = circles
        .iter()
        .filter(|c| c.valid)
        .map(|c| c.radius_m)
        .fold(0.0, f64::max);
    let (lo, hi) = z_range_m(&section.points);
    let end_at = |z: f64| {
        line.at_height(z).unwrap_or_else(|| {
            // A near-horizontal axis: project the extreme point on the line.
            let p = section
                .points
                .iter()
                .map(|p| Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
                .min_by(|a, b| (a.z - z).abs().total_cmp(&(b.z - z).abs()))
                .unwrap_or(line.point_m);
            line.at(line.param_of(&p))
        })
    };
    SectionFit {
        id: section.id,
        axis: line,
        bottom_m: end_at(lo),
        top_m: end_at(hi),
        radius_m,
        max_circle_radius_m,
        lowest_z_m: lo,
        highest_z_m: hi,
        circles,
        iterations,
        points: Vec::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trunk::section::SectionSegment;

    /// A section of a tilted cylinder scanned by horizontal rows of beams every 0.25°.
    fn cylinder_section(axis_dir: Vec3, base: Vec3, radius: f64, rows: u32) -> Section {
        let dir = axis_dir.normalize();
        let mut s = Section::default();
        for row in 0..rows {
            let z = 0.2 * row as f64;
            let start = s.points.len() as u32;
            let (mut first, mut last) = (u32::MAX, 0);
            for c in 0..1440u32 {
                let a = (c as f64 * 0.25).to_radians() - std::f64::consts::PI;
                let elev = (z / base.xy().norm()).atan();
                let d = Vec3::new(a.cos() * elev.cos(), a.sin() * elev.cos(), elev.sin());
                // Ray–infinite cylinder: |(t d − base) × dir| = R.
                let w = -base;
                let dc = d - dir * d.dot(&dir);
                let wc = w - dir * w.dot(&dir);
                let (qa, qb, qc) = (
                    dc.dot(&dc),
                    2.0 * dc.dot(&wc),
                    wc.dot(&wc) - radius * radius,
                );
                let disc = qb * qb - 4.0 * qa * qc;
                if disc < 0.0 {
                    continue;
                }
                let t = (-qb - disc.sqrt()) / (2.0 * qa);
                if t <= 0.0 {
                    continue;
                }
                let p = d * t;
                s.points.push([p.x as f32, p.y as f32, p.z as f32]);
                first = first.min(c);
                last = last.max(c);
            }
            s.segments.push(SectionSegment {
                row,
                start,
                end: s.points.len() as u32,
                first_column: first,
                last_column: last,
                prev_m: None,
                next_m: None,
                prev_beyond_m: None,
                next_beyond_m: None,
                at_fov_edge: false,
            });
        }
        s
    }

    #[test]
    fn recovers_a_ten_degree_tilt() {
        let tilt = 10f64.to_radians();
        let dir = Vec3::new(tilt.sin() * 0.6, tilt.sin() * 0.8, tilt.cos());
        let s = cylinder_section(dir, Vec3::new(4.0, 3.0, 0.0), 0.2, 12);
        let out = fit_section(s, &Params::default());
        assert_eq!(out.len(), 1, "a straight section is not split");
        let SectionOutcome::Fitted(f) = &out[0] else {
            panic!("rejected");
        };
        assert!(!f.points.is_empty());
        let err = f
            .axis
            .direction
            .dot(&dir)
            .clamp(-1.0, 1.0)
            .acos()
            .to_degrees();
        assert!(err < 0.5, "axis error {err}°, {} iterations", f.iterations);
        assert!((f.radius_m - 0.2).abs() < 0.01, "radius {}", f.radius_m);
        assert!(f.iterations > 1);
        assert!((f.bottom_m.z - f.lowest_z_m).abs() < 1e-9);
    }

    #[test]
    fn too_few_valid_circles_is_a_rejection() {
        let s = cylinder_section(Vec3::z(), Vec3::new(4.0, 3.0, 0.0), 0.2, 2);
        assert!(matches!(
            fit_section(s, &Params::default())[..],
            [SectionOutcome::Rejected { valid: 2, .. }]
        ));
    }

    #[test]
    fn a_kinked_section_is_split_in_two() {
        // Lower 12 rows vertical, upper 12 rows leaning 20°, joined at z = 2.4 m.
        let lower = cylinder_section(Vec3::z(), Vec3::new(4.0, 3.0, 0.0), 0.2, 12);
        let lean = 20f64.to_radians();
        let dir = Vec3::new(lean.sin(), 0.0, lean.cos());
        let mut upper = cylinder_section(dir, Vec3::new(4.0, 3.0, 0.0), 0.2, 24);
        // Keep the upper rows (z ≥ 2.4) of the leaning cylinder, shifted to start at the kink.
        let first = 12;
        let cut = upper.segments[first].start;
        upper.points.drain(..cut as usize);
        upper.segments.drain(..first);
        let mut s = lower.clone();
        let base = s.points.len() as u32;
        for seg in &upper.segments {
            let mut seg = *seg;
            seg.start = seg.start - cut + base;
            seg.end = seg.end - cut + base;
            s.segments.push(seg);
        }
        s.points.extend_from_slice(&upper.points);
        let out = fit_section(s, &Params::default());
        assert_eq!(out.len(), 2, "{out:#?}");
        let dirs: Vec<Vec3> = out
            .iter()
            .map(|o| match o {
                SectionOutcome::Fitted(f) => f.axis.direction,
                _ => panic!("rejected part"),
            })
            .collect();
        assert!(dirs[0].z > 0.999);
        assert!((dirs[1].dot(&dir) - 1.0).abs() < 0.01);
    }
}
