//! Stages 1–4 for one tree of a scan with independent truth (`STEM.laz`, `STEM.gt.json`,
//! `STEM.labels.i32`): which sections hold its points, how each ends (height filter, too
//! few valid circles, fitted) and, with `circles`, each segment's circle; then the trunks
//! of the whole pipeline near it:
//! `cargo run --release -p trunkline-dev --example trace_validation -- DIR/STEM TREE [circles] [paper]`.
use std::collections::HashMap;
use std::path::Path;
use trunkline::io::{read_las, ReadOptions};
use trunkline::params::Params;
use trunkline::trunk::section::{Section, SectionAssembler};
use trunkline::trunk::segment::segment_row;

fn key(p: [f32; 3]) -> (u32, u32, u32) {
    (p[0].to_bits(), p[1].to_bits(), p[2].to_bits())
}

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let stem = &a[1];
    let id: i32 = a[2].parse()?;
    let circles = a.iter().any(|s| s == "circles");
    let mut params = Params::default();
    if a.iter().any(|s| s == "paper") {
        params = Params::paper();
    }
    let laz = format!("{stem}.laz");
    let labels: Vec<i32> = std::fs::read(format!("{stem}.labels.i32"))?
        .chunks_exact(4)
        .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let gt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{stem}.gt.json"))?)?;
    let tree = gt["trees"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["id"].as_i64() == Some(id as i64))
        .unwrap();
    println!(
        "tree {id}: form {} radius {} rows_hit {} points {} pieces {}",
        tree["form"], tree["radius"], tree["rows_hit"], tree["points"], tree["pieces"]
    );
    let mut label_of = HashMap::new();
    let mut reader = las::Reader::from_path(&laz)?;
    let mut pd = las::PointDataBuilder::new()
        .for_header(reader.header())
        .build();
    reader.fill_points(u64::MAX, &mut pd)?;
    for (((x, y), z), &l) in pd.x().zip(pd.y()).zip(pd.z()).zip(&labels) {
        label_of.insert(key([x as f32, y as f32, z as f32]), l);
    }
    let scan = read_las(Path::new(&laz), &ReadOptions::default())?.scan;
    let lab = |p: [f32; 3]| label_of.get(&key(p)).copied().unwrap_or(-9);
    // Rows that see the tree: points per row and how stage 1 cut them.
    let mut segs = Vec::new();
    for row in &scan.rows {
        let mine: Vec<usize> = (0..row.points.len())
            .filter(|&i| {
                let p = &row.points[i];
                lab([p.x, p.y, p.z]) == id
            })
            .collect();
        if mine.is_empty() {
            continue;
        }
        segs.clear();
        segment_row(&row.points, params.max_trunk_radius_m, &mut segs);
        let cut: Vec<String> = segs
            .iter()
            .filter(|s| mine.iter().any(|&i| i >= s.start && i < s.end))
            .map(|s| {
                let own = mine.iter().filter(|&&i| i >= s.start && i < s.end).count();
                let other: Vec<i32> = (s.start..s.end)
                    .map(|i| {
                        let p = &row.points[i];
                        lab([p.x, p.y, p.z])
                    })
                    .filter(|&l| l != id)
                    .collect();
                format!(
                    "[{}..{} n={} own={} w={:.3} other={:?}]",
                    row.points[s.start].column,
                    row.points[s.end - 1].column,
                    s.len(),
                    own,
                    s.width_m,
                    other
                )
            })
            .collect();
        let p = &row.points[mine[0]];
        let prev = mine[0].checked_sub(1).map(|i| {
            let q = &row.points[i];
            (
                q.column,
                lab([q.x, q.y, q.z]),
                (q.x * q.x + q.y * q.y).sqrt(),
            )
        });
        let last = *mine.last().unwrap();
        let next = row.points.get(last + 1).map(|q| {
            (
                q.column,
                lab([q.x, q.y, q.z]),
                (q.x * q.x + q.y * q.y).sqrt(),
            )
        });
        println!(
            "row {} own {} cols {}..{} z={:.2} r={:.2} prev={:?} next={:?} segs {}",
            row.index,
            mine.len(),
            p.column,
            row.points[last].column,
            p.z,
            (p.x * p.x + p.y * p.y).sqrt(),
            prev,
            next,
            cut.join(" ")
        );
    }
    let mut loose = params.clone();
    loose.section.min_segments = 1;
    loose.section.min_height_m = 0.0;
    let columns = scan.points().map(|p| p.column.saturating_add(1)).max();
    let mut asm = SectionAssembler::for_params(&loose);
    asm.set_columns(columns);
    let mut all: Vec<Section> = Vec::new();
    for row in &scan.rows {
        segs.clear();
        segment_row(&row.points, params.max_trunk_radius_m, &mut segs);
        asm.push_row(row, &segs, &mut all);
    }
    asm.finish(&mut all);
    for s in &all {
        let own = s.points.iter().filter(|&&p| lab(p) == id).count();
        if own == 0 {
            continue;
        }
        if !trunkline_dev::print_section(s, &params, Some(own)) {
            continue;
        }
        if circles {
            trunkline_dev::print_circles(s, &params);
        }
    }
    let ex = trunkline::trunk::extract(&scan, &params)?;
    let b = &tree["pieces"][0]["base"];
    let (bx, by) = (b[0].as_f64().unwrap(), b[1].as_f64().unwrap());
    for t in &ex.trunks {
        let m = (t.bottom_m + t.top_m) * 0.5;
        if ((m.x - bx).powi(2) + (m.y - by).powi(2)).sqrt() < 1.5 {
            trunkline_dev::print_trunk(t);
        }
    }
    for f in &ex.sections {
        let m = (f.bottom_m + f.top_m) * 0.5;
        if ((m.x - bx).powi(2) + (m.y - by).powi(2)).sqrt() < 1.5 {
            println!(
                "fit {:#x}: z {:.2}..{:.2} R={:.3} Rmax={:.3} dir {:.3?} bottom {:.2?}",
                f.id,
                f.lowest_z_m,
                f.highest_z_m,
                f.radius_m,
                f.max_circle_radius_m,
                f.axis.direction,
                f.bottom_m
            );
        }
    }
    Ok(())
}
