//! Cross lines — stages 1–4 along the columns where a nodding scanner's rows cross
//! trunks steeply (our addition; Song et al. works on rows only). Off by default.
//!
//! A nodding scanner turns its scan plane about one axis (the Hokuyo of §II about Y),
//! so near that axis every row passes through the same line: rows cross trunks there
//! steeply or lengthwise, a steep row's ends are the ground horizon or the trunk's own
//! length rather than its silhouettes, the bounds of eqs. 3–5 do not hold and the tree
//! is missed (most of the nodding misses of the accuracy tests lie within 20° of the
//! nod axis). There rows and columns are nearly orthogonal, so the columns cross those
//! trunks at a shallow angle. A point where its row runs steeper than its column (slopes
//! from the beam directions of neighbouring returns, no trigonometry) goes into a cross
//! line: the steep points of one column in row order. Cross lines go through stages 1–4
//! exactly as rows do, a cross line's neighbours being the adjacent columns and its
//! field-of-view edges the first and last row. A cross section keeps only its
//! valid-circle segments and must still pass the height filter; it is dropped where a
//! row section of the same tree (eq. 12) exists, so rows keep precedence and stages 5–6
//! see each trunk from one pass. Rings of spinning sensors and spinning virtual rows run
//! level, so they give next to no cross points; nodding virtual rows behave like the
//! scanner's own rows. The pass needs the whole scan, so it runs at `finish`.

mod lines;

pub use lines::{CrossLines, CrossSections};

use super::axis::{fit_section, SectionFit, SectionOutcome};
use super::cluster::axis_distance_m;
use super::section::{passes_height_filter, z_range_m, Section};
use crate::params::Params;
use rayon::prelude::*;

/// Identifier flag of a section assembled from cross lines.
pub const CROSS_ID_FLAG: u32 = 1 << 30;

/// Counts of the cross-line pass.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct CrossCounts {
    /// Points put into cross lines.
    pub points: u64,
    /// Cross sections fitted by stages 3–4.
    pub sections_fitted: u64,
    /// Of those, dropped because a row section of the same tree exists.
    pub sections_duplicate: u64,
}

/// Fitted cross sections of trees the rows did not find, with the pass's counts.
#[derive(Debug, Clone, Default)]
pub struct CrossFits {
    /// Cross sections to cluster with the row sections.
    pub fits: Vec<SectionFit>,
    /// Counts of the pass.
    pub counts: CrossCounts,
}

/// Runs stages 1–4 over the cross lines and returns the fitted cross sections that no
/// section of `row_fits` already covers.
pub fn fit_cross_lines(lines: CrossLines, row_fits: &[SectionFit], params: &Params) -> CrossFits {
    let assembled = lines.assemble(params);
    let fits: Vec<SectionFit> = assembled
        .sections
        .into_par_iter()
        .flat_map_iter(|s| fit_trimmed(s, params))
        .collect();
    let fitted = fits.len() as u64;
    let fits: Vec<SectionFit> = fits
        .into_iter()
        .filter(|c| !row_fits.iter().any(|r| covers(r, c)))
        .collect();
    CrossFits {
        counts: CrossCounts {
            points: assembled.points,
            sections_fitted: fitted,
            sections_duplicate: fitted - fits.len() as u64,
        },
        fits,
    }
}
/// Stages 3–4 on a cross section, keeping of each fitted part only the segments whose
/// circle is valid. Near the nod axis cross lines also run over the ground and low
/// foliage in narrow pieces that rows would show wide (and drop by eq. 2), so a cross
/// section keeps only what its circles measured, and must still pass the height filter.
pub fn fit_trimmed(section: Section, params: &Params) -> Vec<SectionFit> {
    let lengths: Vec<usize> = section
        .segments
        .iter()
        .map(|g| (g.end - g.start) as usize)
        .collect();
    let mut next = 0;
    let mut out = Vec::new();
    for outcome in fit_section(section, params) {
        let f = match outcome {
            SectionOutcome::Fitted(f) => f,
            SectionOutcome::Rejected { valid, invalid, .. } => {
                next += (valid + invalid) as usize;
                continue;
            }
        };
        let part = next..next + f.circles.len();
        next = part.end;
        // Each part holds its segments' points in segment order.
        let Some(lens) = lengths.get(part) else {
            return Vec::new();
        };
        if lens.iter().sum::<usize>() != f.points.len() {
            return Vec::new();
        }
        if let Some(t) = trim(f, lens, params) {
            out.push(t);
        }
    }
    out
}

/// `f` with only its valid-circle segments (of `lens` points each), if still tall enough.
fn trim(mut f: SectionFit, lens: &[usize], params: &Params) -> Option<SectionFit> {
    let mut points = Vec::with_capacity(f.points.len());
    let mut start = 0;
    for (c, &n) in f.circles.iter().zip(lens) {
        if c.valid {
            points.extend_from_slice(&f.points[start..start + n]);
        }
        start += n;
    }
    f.circles.retain(|c| c.valid);
    let (lo, hi) = z_range_m(&points);
    if (f.circles.len() as u32) < params.axis.min_valid_circles
        || !passes_height_filter(&params.section, f.circles.len(), hi - lo)
    {
        return None;
    }
    f.bottom_m = f.axis.at_height(lo)?;
    f.top_m = f.axis.at_height(hi)?;
    f.lowest_z_m = lo;
    f.highest_z_m = hi;
    f.points = points;
    Some(f)
}

/// Whether row section `r` is of the same tree as cross section `c`: eq. 12 between
/// the axes, or a valid centre of `c` within `r`'s height range that eq. 12 would join
/// to `r`'s axis line (a cross section can lean away from a trunk it starts on).
fn covers(r: &SectionFit, c: &SectionFit) -> bool {
    let reach = r.max_circle_radius_m + c.max_circle_radius_m;
    axis_distance_m(r, c) <= reach
        || c.circles.iter().any(|k| {
            k.center_m.z >= r.lowest_z_m
                && k.center_m.z <= r.highest_z_m
                && r.axis.distance_to(&k.center_m) <= reach
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;
    use crate::trunk::circle::SegmentCircle;
    use crate::trunk::cluster::tests::fit;

    fn circle(center_m: Vec3, valid: bool) -> SegmentCircle {
        SegmentCircle {
            center_m,
            radius_m: 0.2,
            r_sub_m: 0.19,
            r_sup_m: 0.21,
            valid,
            radius_valid: valid,
            tangent: None,
        }
    }

    #[test]
    fn a_cross_section_of_a_tree_the_rows_found_is_covered() {
        let rows = fit(0, Vec3::new(3.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 5.0), 0.2);
        // Above it, on the same axis (eq. 12 between the axes).
        let above = fit(1, Vec3::new(3.05, 0.0, 6.0), Vec3::new(3.05, 0.0, 9.0), 0.2);
        assert!(covers(&rows, &above));
        // Starting on it at 2 m and leaning away: the axes pass eq. 12 nowhere, but a
        // centre inside the row section's heights lies on its axis.
        let mut lean = fit(2, Vec3::new(3.5, 0.0, 2.0), Vec3::new(6.0, 0.0, 8.0), 0.2);
        assert!(axis_distance_m(&rows, &lean) > 0.4);
        lean.circles = vec![
            circle(Vec3::new(3.02, 0.0, 2.2), true),
            circle(Vec3::new(4.5, 0.0, 6.0), true),
        ];
        assert!(covers(&rows, &lean));
        lean.circles[0].center_m.z = 5.5; // above the row section: not the same tree
        assert!(!covers(&rows, &lean));
        // A tree a metre and a half away.
        let other = fit(3, Vec3::new(4.5, 0.0, 0.0), Vec3::new(4.5, 0.0, 5.0), 0.2);
        assert!(!covers(&rows, &other));
    }

    #[test]
    fn trimming_keeps_the_valid_circles_segments_and_the_height_filter() {
        let params = Params::default();
        let mut f = fit(0, Vec3::new(3.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 5.0), 0.2);
        let valid = [false, true, true, true, true, false];
        let lens = [2usize, 3, 3, 3, 3, 2];
        f.circles = (0..6)
            .map(|k| circle(Vec3::new(3.0, 0.0, k as f64), valid[k]))
            .collect();
        f.points = (0..6)
            .flat_map(|k| (0..lens[k]).map(move |_| [2.8f32, 0.0, k as f32]))
            .collect();
        let t = trim(f.clone(), &lens, &params).unwrap();
        assert_eq!(t.circles.len(), 4);
        assert_eq!(t.points.len(), 12);
        assert_eq!((t.lowest_z_m, t.highest_z_m), (1.0, 4.0));
        assert!((t.bottom_m - Vec3::new(3.0, 0.0, 1.0)).norm() < 1e-12);
        assert!((t.top_m - Vec3::new(3.0, 0.0, 4.0)).norm() < 1e-12);
        // Three valid circles are fewer than the four segments a section needs.
        f.circles[4].valid = false;
        assert!(trim(f, &lens, &params).is_none());
    }
}
