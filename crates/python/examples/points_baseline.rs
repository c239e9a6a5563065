//! Baseline of `trunkline.extract_points` timings: the same work in Rust, from arrays of
//! points held in memory (`Scan::from_points` + `trunk::extract`), median of N runs.
//!
//! `cargo run --release -p trunkline-python --example points_baseline -- scans/normal.laz 20`

use std::time::Instant;
use trunkline_core::scan::{Point, RowSource, Scan};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).map_or("scans/normal.laz", String::as_str);
    let runs: usize = args.get(2).map_or(Ok(20), |s| s.parse())?;
    let read = trunkline_io::read_las(path.as_ref(), &trunkline_io::ReadOptions::default())?;
    let xyz: Vec<[f64; 3]> = read
        .scan
        .points()
        .map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect();
    let rc: Vec<(u32, u32)> = read.scan.points().map(|p| (p.row, p.column)).collect();
    let params = trunkline_core::params::Params::default();
    let mut build = Vec::new();
    let mut total = Vec::new();
    let mut trunks = 0;
    for _ in 0..runs {
        let t0 = Instant::now();
        let pts: Vec<Point> = xyz
            .iter()
            .zip(&rc)
            .map(|(p, &(r, c))| Point::new(p[0] as f32, p[1] as f32, p[2] as f32, r, c))
            .collect();
        let scan = Scan::from_points(pts, RowSource::Real)?;
        let t1 = Instant::now();
        let ex = trunkline_core::trunk::extract(&scan, &params)?;
        trunks = ex.trunks.len();
        build.push((t1 - t0).as_secs_f64());
        total.push(t0.elapsed().as_secs_f64());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "{path}: {} points, {trunks} trunks; median of {runs}: points+scan {:.2} ms, total {:.2} ms",
        xyz.len(),
        median(&mut build) * 1e3,
        median(&mut total) * 1e3
    );
    Ok(())
}
