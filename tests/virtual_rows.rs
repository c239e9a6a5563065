//! Virtual rows of a shuffled organised scan reproduce its rows (within one row for
//! ≥ 95 % of points), for the nodding and the spinning projection.

use std::collections::HashMap;
use trunkline::scan::{
    build_virtual_rows, NoddingSensor, Projection, Scan, Sensor, SpinningSensor, VirtualGrid,
};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn scan_of(sensor: &Sensor) -> Scan {
    let scene = generate_scene(SceneKind::Normal, 3);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    simulate(&scene, sensor, &pose, &SimOptions::default(), 3)
        .unwrap()
        .scan
}

/// Shuffles the points, rebuilds rows, and returns the share of points whose virtual row
/// is within one of their true row (after the best constant offset).
fn share_within_one_row(scan: &Scan, grid: &VirtualGrid) -> f64 {
    let mut pts: Vec<([f64; 3], u32)> = scan
        .points()
        .map(|p| ([p.x as f64, p.y as f64, p.z as f64], p.row))
        .collect();
    // Deterministic shuffle.
    let n = pts.len();
    for i in 0..n {
        let j = (i.wrapping_mul(2_654_435_761) ^ (i >> 3)) % n;
        pts.swap(i, j);
    }
    let truth: HashMap<[u32; 3], u32> = pts
        .iter()
        .map(|(p, r)| (p.map(|v| (v as f32).to_bits()), *r))
        .collect();
    let xyz: Vec<[f64; 3]> = pts.iter().map(|(p, _)| *p).collect();
    let v = build_virtual_rows(&xyz, grid).unwrap();
    let mut offsets: HashMap<i64, usize> = HashMap::new();
    let pairs: Vec<(i64, i64)> = v
        .points()
        .filter_map(|p| {
            let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
            truth.get(&key).map(|&r| (p.row as i64, r as i64))
        })
        .collect();
    for (vr, r) in &pairs {
        *offsets.entry(vr - r).or_default() += 1;
    }
    let (&offset, _) = offsets.iter().max_by_key(|(_, c)| **c).unwrap();
    let ok = pairs
        .iter()
        .filter(|(vr, r)| (vr - r - offset).abs() <= 1)
        .count();
    ok as f64 / scan.point_count() as f64
}

#[test]
fn nodding_scan_rows_are_reproduced() {
    let s = NoddingSensor::hokuyo_utm30lx();
    let scan = scan_of(&Sensor::Nodding(s.clone()));
    let grid = VirtualGrid {
        projection: Projection::Nodding,
        origin_m: [0.0; 3],
        row_step_rad: (s.first_nod_rad - s.last_nod_rad) / (s.rows - 1) as f64,
        col_step_rad: s.beam_step_rad,
    };
    let share = share_within_one_row(&scan, &grid);
    assert!(share >= 0.95, "{share}");
}

#[test]
fn spinning_scan_rings_are_reproduced() {
    let s = SpinningSensor::vlp16();
    let scan = scan_of(&Sensor::Spinning(s.clone()));
    let grid = VirtualGrid {
        projection: Projection::Spinning,
        origin_m: [0.0; 3],
        row_step_rad: 2f64.to_radians(),
        col_step_rad: std::f64::consts::TAU / s.columns as f64,
    };
    let share = share_within_one_row(&scan, &grid);
    assert!(share >= 0.95, "{share}");
    // The same with steps estimated from the cloud itself.
    let xyz: Vec<[f64; 3]> = scan
        .points()
        .map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect();
    let est = trunkline::scan::estimate_angular_step(&xyz, [0.0; 3], Projection::Spinning).unwrap();
    assert!((est.row_step_rad.to_degrees() - 2.0).abs() < 0.1, "{est:?}");
    assert!(
        (est.col_step_rad.to_degrees() - 0.2).abs() < 0.02,
        "{est:?}"
    );
}
