//! Accuracy of one simulated scan: `cargo run --release -p trunkline-dev --example eval_scan -- SCENE SEED [SENSOR]`.
mod common;
use trunkline::eval::{evaluate, DETECTABLE_MIN_ROWS};
use trunkline::scan::{NoddingSensor, Sensor, SpinningSensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SimOptions};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let kind = args
        .get(1)
        .map(String::as_str)
        .unwrap_or("normal")
        .parse()?;
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let sensor = match args.get(3).map(String::as_str).unwrap_or("nodding") {
        "vlp16" => Sensor::Spinning(SpinningSensor::vlp16()),
        "os64" => Sensor::Spinning(SpinningSensor::os1_64()),
        _ => Sensor::Nodding(NoddingSensor::hokuyo_utm30lx()),
    };
    let scene = generate_scene(kind, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let opts = if std::env::var("NOISE").as_deref() == Ok("0") {
        SimOptions::noiseless()
    } else {
        SimOptions::default()
    };
    let sim = simulate(&scene, &sensor, &pose, &opts, seed)?;
    let ex = trunkline::trunk::extract(&sim.scan, &common::params_from_env()?)?;
    let ev = evaluate(&ex.trunks, &sim.truth, DETECTABLE_MIN_ROWS);
    println!(
        "recall {:.3} precision {:.3} ({} detectable, {} trunks)",
        ev.recall(),
        ev.precision(),
        ev.detectable,
        ev.trunks
    );
    for t in &sim.truth.trees {
        let m = ev.matches.iter().find(|m| m.tree == t.id);
        let foot = t.pieces[0].bottom_m;
        println!(
            "tree {:>2} {:?} r={:.3} dist={:>5.1} az={:>6.1} rows={:>3} pts={:>5} {}",
            t.id,
            t.form,
            t.radius_m,
            t.distance_m,
            foot[1].atan2(foot[0]).to_degrees(),
            t.rows_hit,
            t.points_hit,
            match m {
                Some(m) => format!(
                    "MATCH trunk {} dr={:+.1}mm pos={:.3} axis={:.2}° {:?} e_k={:.1}mm",
                    m.trunk,
                    m.radius_error_m * 1e3,
                    m.position_error_m,
                    m.axis_error_rad.to_degrees(),
                    ex.trunks[m.trunk].label,
                    ex.trunks[m.trunk].fitting_error_m * 1e3
                ),
                None if t.rows_hit >= DETECTABLE_MIN_ROWS => "MISSED".into(),
                None => String::new(),
            }
        );
    }
    for (i, t) in ex.trunks.iter().enumerate() {
        if !ev.matches.iter().any(|m| m.trunk == i) {
            println!(
                "UNMATCHED trunk {i} r={:.3} dist={:.1} len={:.2} circles={} points={} e_k={:.1}mm {:?}",
                t.radius_m,
                t.bottom_m.xy().norm(),
                (t.top_m - t.bottom_m).norm(),
                t.circles,
                t.points,
                t.fitting_error_m * 1e3,
                t.label
            );
        }
    }
    if let Some(id) = std::env::var("ROWS")
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
    {
        row_spans(&sim.scan, &sim.truth.hit_ids, id);
    }
    if let Some(dbg) = std::env::var("TREE")
        .ok()
        .and_then(|v| v.parse::<u32>().ok())
    {
        if let Some(m) = ev.matches.iter().find(|m| m.tree == dbg) {
            for id in &ex.trunks[m.trunk].section_ids {
                let f = ex.sections.iter().find(|f| f.id == *id).unwrap();
                println!(
                    "section {id}: z {:.2}..{:.2}, {} circles, r={:.3}",
                    f.lowest_z_m,
                    f.highest_z_m,
                    f.circles.len(),
                    f.radius_m
                );
                for c in &f.circles {
                    println!(
                        "   valid={} R={:.3} sub={:.3} sup={:.3} z={:.2}",
                        c.valid, c.radius_m, c.r_sub_m, c.r_sup_m, c.center_m.z
                    );
                }
            }
        }
    }
    for (i, t) in ex.trunks.iter().enumerate() {
        if !ev.matches.iter().any(|m| m.trunk == i) {
            println!(
                "false trunk {i}: bottom {:?} r={:.3} len={:.2} {:?}",
                t.bottom_m.as_slice(),
                t.radius_m,
                t.length_m(),
                t.label
            );
        }
    }
    Ok(())
}

/// Per-row azimuth span of a tree's true points (debug aid, `ROWS=id`).
#[allow(dead_code)]
pub fn row_spans(scan: &trunkline::scan::Scan, hit_ids: &[u32], tree: u32) {
    let mut k = 0;
    for row in &scan.rows {
        let mut az: Vec<(u32, f64, f32)> = Vec::new();
        for p in &row.points {
            if hit_ids[k] == tree {
                az.push((p.column, (p.y as f64).atan2(p.x as f64).to_degrees(), p.z));
            }
            k += 1;
        }
        if az.len() >= 2 {
            let lo = az.iter().map(|a| a.1).fold(f64::INFINITY, f64::min);
            let hi = az.iter().map(|a| a.1).fold(f64::NEG_INFINITY, f64::max);
            println!(
                "row {:>3}: {:>3} pts cols {}..{} az span {:.3}° z {:.2}",
                row.index,
                az.len(),
                az[0].0,
                az[az.len() - 1].0,
                hi - lo,
                az[0].2
            );
        }
    }
}
