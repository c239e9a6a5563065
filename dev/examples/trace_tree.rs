//! Stages 1–4 for the sections near one tree of a simulated nodding scan: how each
//! section ends (height filter, too few valid circles, fitted) and, with `circles`, why
//! its circles are invalid. With `cross`, the sections of the cross lines instead:
//! `cargo run --release -p trunkline-dev --example trace_tree -- SCENE SEED TREE [circles] [cross]`.
use trunkline::geometry::{orthonormal_basis, Vec3};
use trunkline::params::Params;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SimOptions};
use trunkline::trunk::axis::{fit_section, SectionOutcome};
use trunkline::trunk::circle::{fit_segment_circle, SegmentContext};
use trunkline::trunk::cross::{fit_trimmed, CrossLines};
use trunkline::trunk::section::{Section, SectionAssembler};
use trunkline::trunk::segment::segment_row;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let kind = a[1].parse()?;
    let seed: u64 = a[2].parse()?;
    let id: u32 = a[3].parse()?;
    let circles = a.iter().any(|s| s == "circles");
    let cross = a.iter().any(|s| s == "cross");
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let scene = generate_scene(kind, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed)?;
    let tree = sim.truth.tree(id).unwrap();
    let b = tree.pieces[0].bottom_m;
    let params = Params::default();
    // Height filter off, to see the short sections too.
    let mut loose = params.section.clone();
    loose.min_segments = 1;
    loose.min_height_m = 0.0;
    let columns = sim.scan.points().map(|p| p.column.saturating_add(1)).max();
    let mut asm = SectionAssembler::new(params.max_trunk_radius_m, loose.clone());
    asm.set_columns(columns);
    let mut lines = CrossLines::new();
    let (mut all, mut segs): (Vec<Section>, _) = (Vec::new(), Vec::new());
    for row in &sim.scan.rows {
        segs.clear();
        segment_row(&row.points, params.max_trunk_radius_m, &mut segs);
        asm.push_row(row, &segs, &mut all);
        lines.push_row(row);
    }
    asm.finish(&mut all);
    if cross {
        let mut p = params.clone();
        p.section = loose;
        all = lines.assemble(&p).sections;
    }
    let near = |s: &Section| {
        let n = s.points.len() as f64;
        let (x, y) = s
            .points
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p[0] as f64, y + p[1] as f64));
        ((x / n - b[0]).powi(2) + (y / n - b[1]).powi(2)).sqrt() < 1.0
    };
    for s in all.into_iter().filter(near) {
        println!(
            "section {:#x}: {} segments (rows or, for cross lines, columns {}..{}), {} points, height {:.2} m, tall enough {}",
            s.id,
            s.segments.len(),
            s.segments[0].row,
            s.segments[s.segments.len() - 1].row,
            s.points.len(),
            s.height_m(),
            s.is_tall_enough(&params.section)
        );
        if !s.is_tall_enough(&params.section) {
            continue;
        }
        for o in fit_section(s.clone(), &params) {
            match o {
                SectionOutcome::Fitted(f) => println!(
                    "  fitted R={:.3} valid {}/{} dir {:.3?}",
                    f.radius_m,
                    f.valid_circles(),
                    f.circles.len(),
                    f.axis.direction
                ),
                SectionOutcome::Rejected { valid, invalid, .. } => {
                    println!("  rejected: valid {valid} invalid {invalid}")
                }
            }
        }
        if cross {
            println!(
                "  kept after trimming: {}",
                fit_trimmed(s.clone(), &params).len()
            );
        }
        if circles {
            print_circles(&s, &params);
        }
    }
    Ok(())
}

/// Each segment's first-pass circle (vertical projection) and its neighbours' ranges.
fn print_circles(s: &Section, params: &Params) {
    let basis = orthonormal_basis(Vec3::z()).unwrap();
    let range = |p: Option<[f32; 3]>| p.map(|p| (p[0] * p[0] + p[1] * p[1]).sqrt());
    for (k, g) in s.segments.iter().enumerate() {
        let ctx = SegmentContext::of_segment(&basis, g, params, None);
        let c = fit_segment_circle(s.segment_points(k), &ctx);
        println!(
            "    line {} beams {}..{} n={} z={:.2} fov_edge={} prev={:?} next={:?} R={:.3} [{:.3}, {:.3}] valid={} radius_valid={}",
            g.row,
            g.first_column,
            g.last_column,
            g.end - g.start,
            s.segment_points(k)[0][2],
            g.at_fov_edge,
            range(g.prev_m),
            range(g.next_m),
            c.radius_m,
            c.r_sub_m,
            c.r_sup_m,
            c.valid,
            c.radius_valid
        );
    }
}
