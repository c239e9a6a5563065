//! The tail of radius and e_k errors, the missed trees and the false trunks over simulated
//! scans: `cargo run --release -p trunkline-dev --example accuracy_tail -- [SEEDS]`.
mod common;
use trunkline::eval::{detectable_usable_rows, evaluate_detectable};
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn main() -> anyhow::Result<()> {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let params = common::params_from_env()?;
    for kind in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped] {
        for seed in 1..=seeds {
            let scene = generate_scene(kind, seed);
            let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
            let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed)?;
            let ex = trunkline::trunk::extract(&sim.scan, &params)?;
            let usable = detectable_usable_rows(&sim.scan, &sim.truth);
            let ev = evaluate_detectable(&ex.trunks, &sim.truth, &usable);
            for m in &ev.matches {
                let t = &ex.trunks[m.trunk];
                let tree = sim.truth.trees.iter().find(|x| x.id == m.tree).unwrap();
                if m.radius_error_m.abs() > 0.01 || t.fitting_error_m.abs() > 0.005 {
                    println!("BAD {kind} s{seed} tree {} {:?} d={:.1} R={:.3} dR={:+.1}mm ek={:+.1}mm circ={} pts={} secs={} {:?} rows_hit={} pts_hit={}",
                        tree.id, tree.form, tree.distance_m, tree.radius_m, m.radius_error_m*1e3, t.fitting_error_m*1e3, t.circles, t.points, t.sections, t.label, tree.rows_hit, tree.points_hit);
                }
            }
            let matched: std::collections::HashSet<u32> =
                ev.matches.iter().map(|m| m.tree).collect();
            for (i, tree) in sim.truth.trees.iter().enumerate() {
                if usable[i] && !matched.contains(&tree.id) {
                    let b = tree.pieces[0].bottom_m;
                    println!("MISS {kind} s{seed} tree {} {:?} d={:.1} R={:.3} az={:.0} rows_hit={} pts_hit={}", tree.id, tree.form, tree.distance_m, tree.radius_m, b[1].atan2(b[0]).to_degrees(), tree.rows_hit, tree.points_hit);
                }
            }
            for (i, t) in ex.trunks.iter().enumerate() {
                if !ev.matches.iter().any(|m| m.trunk == i) {
                    println!("FP {kind} s{seed} trunk {i} R={:.3} ek={:+.1}mm circ={} at {:.1},{:.1},{:.1}", t.radius_m, t.fitting_error_m*1e3, t.circles, t.bottom_m.x, t.bottom_m.y, t.bottom_m.z);
                }
            }
        }
    }
    Ok(())
}
