//! Development harnesses of trunkline live in `examples/` here; run them from the
//! repository root with `cargo run --release -p trunkline-dev --example NAME`.

use trunkline::geometry::{orthonormal_basis, Vec3};
use trunkline::params::Params;
use trunkline::trunk::axis::{fit_section, SectionOutcome};
use trunkline::trunk::circle::{fit_segment_circle, SegmentContext};
use trunkline::trunk::section::Section;
use trunkline::trunk::Trunk;

/// Prints a section (rows, points, of them `own` on the traced tree when given, height)
/// and, when it is tall enough for stage 3, how stages 3–4 end for it. Returns whether it
/// was tall enough.
pub fn print_section(s: &Section, params: &Params, own: Option<usize>) -> bool {
    let tall = s.is_tall_enough(&params.section);
    println!(
        "section {:#x}: {} segments (rows, or columns for cross lines, {}..{}), {} points{}, height {:.2} m, tall enough {tall}",
        s.id,
        s.segments.len(),
        s.segments.first().map_or(0, |g| g.row),
        s.segments.last().map_or(0, |g| g.row),
        s.points.len(),
        own.map(|n| format!(" ({n} of the tree)")).unwrap_or_default(),
        s.height_m(),
    );
    if !tall {
        return false;
    }
    for o in fit_section(s.clone(), params) {
        match o {
            SectionOutcome::Fitted(f) => println!(
                "  fitted {:#x} R={:.3} valid {}/{} dir {:.3?} z {:.2}..{:.2}",
                f.id,
                f.radius_m,
                f.valid_circles(),
                f.circles.len(),
                f.axis.direction,
                f.lowest_z_m,
                f.highest_z_m
            ),
            SectionOutcome::Rejected { valid, invalid, .. } => {
                println!("  rejected: valid {valid} invalid {invalid}")
            }
        }
    }
    true
}

/// Each segment's first-pass circle (vertical projection), its range and its neighbours'
/// ranges (next beam, and the first beyond the occlusion gap).
pub fn print_circles(s: &Section, params: &Params) {
    let Some(basis) = orthonormal_basis(Vec3::z()) else {
        return;
    };
    let range = |p: Option<[f32; 3]>| p.map(|p| (p[0] * p[0] + p[1] * p[1]).sqrt());
    for (k, g) in s.segments.iter().enumerate() {
        let ctx = SegmentContext::of_segment(&basis, g, params, None);
        let c = fit_segment_circle(s.segment_points(k), &ctx);
        let p = s.segment_points(k)[0];
        println!(
            "    row {} beams {}..{} n={} z={:.2} r={:.2} fov_edge={} prev={:?} next={:?} prev_beyond={:?} next_beyond={:?} R={:.3} [{:.3}, {:.3}] valid={} radius_valid={}",
            g.row,
            g.first_column,
            g.last_column,
            g.end - g.start,
            p[2],
            (p[0] * p[0] + p[1] * p[1]).sqrt(),
            g.at_fov_edge,
            range(g.prev_m),
            range(g.next_m),
            range(g.prev_beyond_m),
            range(g.next_beyond_m),
            c.radius_m,
            c.r_sub_m,
            c.r_sup_m,
            c.valid,
            c.radius_valid
        );
    }
}

/// One line per trunk: id, label, radius, e_k, sections, ends.
pub fn print_trunk(t: &Trunk) {
    println!(
        "trunk {} {:?} R={:.3} ek={:+.1}mm sections {:?} bottom {:.2?} top {:.2?}",
        t.id,
        t.label,
        t.radius_m,
        t.fitting_error_m * 1e3,
        t.section_ids,
        t.bottom_m,
        t.top_m
    );
}
