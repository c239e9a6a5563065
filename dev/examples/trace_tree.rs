//! Stages 1–4 for the sections near one tree of a simulated nodding scan: how each
//! section ends (height filter, too few valid circles, fitted) and, with `circles`, why
//! its circles are invalid. With `cross`, the sections of the cross lines instead:
//! `cargo run --release -p trunkline-dev --example trace_tree -- SCENE SEED TREE [circles] [cross]`.
use trunkline::params::Params;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SimOptions};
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
    let mut loose = params.clone();
    loose.section.min_segments = 1;
    loose.section.min_height_m = 0.0;
    let columns = sim.scan.points().map(|p| p.column.saturating_add(1)).max();
    let mut asm = SectionAssembler::for_params(&loose);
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
        all = lines.assemble(&loose).sections;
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
        if !trunkline_dev::print_section(&s, &params, None) {
            continue;
        }
        if cross {
            println!(
                "  kept after trimming: {}",
                fit_trimmed(s.clone(), &params).len()
            );
        }
        if circles {
            trunkline_dev::print_circles(&s, &params);
        }
    }
    Ok(())
}
