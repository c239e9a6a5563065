//! Stages 1–4 around one labelled tree of a LAS/LAZ scan with per-point labels (one
//! little-endian i32 per point in file order, the tree id on trunk returns, as the
//! validation scans' `STEM.labels.i32`): its hits row by row, the segments and sections
//! holding them (height filter off), how each section ends, and the trunks near it:
//! `cargo run --release -p trunkline-dev --example trace_file -- SCAN.laz LABELS.i32 TREE [rows] [virtual] [nodding|spinning]`.
//! `virtual` builds virtual rows even when the file has rows; `rows` prints every row;
//! `circles` each segment's first-pass circle.
mod common;
use std::collections::HashMap;
use std::path::Path;
use trunkline::io::ReadOptions;
use trunkline::scan::Projection;
use trunkline::trunk::section::{Section, SectionAssembler};
use trunkline::trunk::segment::segment_row;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let (scan_path, labels_path) = (Path::new(&a[1]), Path::new(&a[2]));
    let id: i32 = a[3].parse()?;
    let flag = |s: &str| a.iter().any(|x| x == s);
    let opts = ReadOptions {
        force_virtual: flag("virtual"),
        projection: if flag("nodding") {
            Some(Projection::Nodding)
        } else if flag("spinning") {
            Some(Projection::Spinning)
        } else {
            None
        },
        ..ReadOptions::default()
    };
    // Labels by coordinates: the reader reorders the points.
    let bytes = std::fs::read(labels_path)?;
    let labels: Vec<i32> = bytes
        .chunks_exact(4)
        .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let mut reader = las::Reader::from_path(scan_path)?;
    let n_points = reader.header().number_of_points();
    let data = reader.read_points(n_points)?;
    let mut by_xyz: HashMap<[u32; 3], i32> = HashMap::new();
    for (((x, y), z), &l) in data.x().zip(data.y()).zip(data.z()).zip(&labels) {
        by_xyz.insert([x as f32, y as f32, z as f32].map(f32::to_bits), l);
    }
    let read = trunkline::io::read_las(scan_path, &opts)?;
    let scan = &read.scan;
    let label = |p: &trunkline::scan::Point| {
        by_xyz
            .get(&[p.x, p.y, p.z].map(f32::to_bits))
            .copied()
            .unwrap_or(i32::MIN)
    };
    let mine: Vec<[f32; 3]> = scan
        .points()
        .filter(|p| label(p) == id)
        .map(|p| [p.x, p.y, p.z])
        .collect();
    if mine.is_empty() {
        anyhow::bail!("no point of tree {id} in the scan's rows");
    }
    let n = mine.len() as f64;
    let c = [
        mine.iter().map(|p| p[0] as f64).sum::<f64>() / n,
        mine.iter().map(|p| p[1] as f64).sum::<f64>() / n,
    ];
    let zr = mine
        .iter()
        .fold((f32::MAX, f32::MIN), |(l, h), p| (l.min(p[2]), h.max(p[2])));
    println!(
        "tree {id}: {} points in rows, XY centre ({:.2}, {:.2}), range {:.2} m, azimuth {:.1}°, z {:.2}..{:.2}",
        mine.len(),
        c[0],
        c[1],
        c[0].hypot(c[1]),
        c[1].atan2(c[0]).to_degrees(),
        zr.0,
        zr.1
    );
    let params = common::params_from_env()?;
    let mut loose = params.clone();
    loose.section.min_segments = 1;
    loose.section.min_height_m = 0.0;
    let columns = scan.points().map(|p| p.column.saturating_add(1)).max();
    let mut asm = SectionAssembler::for_params(&loose);
    asm.set_columns(columns);
    let (mut all, mut segs): (Vec<Section>, _) = (Vec::new(), Vec::new());
    for row in &scan.rows {
        segs.clear();
        segment_row(&row.points, params.max_trunk_radius_m, &mut segs);
        if flag("rows") {
            let hits: Vec<usize> = (0..row.points.len())
                .filter(|&i| label(&row.points[i]) == id)
                .collect();
            if !hits.is_empty() {
                let in_seg: Vec<String> = segs
                    .iter()
                    .filter(|s| hits.iter().any(|&i| (s.start..s.end).contains(&i)))
                    .map(|s| {
                        let own = (s.start..s.end)
                            .filter(|&i| label(&row.points[i]) == id)
                            .count();
                        format!(
                            "[cols {}..{} n={} own={} w={:.3}]",
                            row.points[s.start].column,
                            row.points[s.end - 1].column,
                            s.len(),
                            own,
                            s.width_m
                        )
                    })
                    .collect();
                let p = &row.points[hits[0]];
                println!(
                    "row {} hits {} z={:.2} segments {}",
                    row.index,
                    hits.len(),
                    p.z,
                    in_seg.join(" ")
                );
            }
        }
        asm.push_row(row, &segs, &mut all);
    }
    asm.finish(&mut all);
    let own = |s: &Section| {
        s.points
            .iter()
            .filter(|p| by_xyz.get(&p.map(f32::to_bits)) == Some(&id))
            .count()
    };
    for s in all.into_iter().filter(|s| own(s) > 0) {
        if !trunkline_dev::print_section(&s, &params, Some(own(&s))) {
            continue;
        }
        if flag("circles") {
            trunkline_dev::print_circles(&s, &params);
        }
    }
    let ex = trunkline::trunk::extract(scan, &params)?;
    for t in &ex.trunks {
        let mid = (t.bottom_m + t.top_m) / 2.0;
        if (mid.x - c[0]).hypot(mid.y - c[1]) < 1.5 {
            trunkline_dev::print_trunk(t);
        }
    }
    Ok(())
}
