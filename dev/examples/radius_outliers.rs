//! Matched trunks of simulated nodding scans whose radius is off by more than a bound, with
//! how their radius was measured: `cargo run --release -p trunkline-dev --example radius_outliers -- [SEEDS] [MM]`.
use trunkline::eval::{detectable_any_point, evaluate_detectable};
use trunkline::params::Params;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let seeds: u64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let bound_m = a.get(2).and_then(|s| s.parse::<f64>().ok()).unwrap_or(15.0) * 1e-3;
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let params = Params::default();
    for kind in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped] {
        for seed in 1..=seeds {
            let scene = generate_scene(kind, seed);
            let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
            let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed)?;
            let ex = trunkline::trunk::extract(&sim.scan, &params)?;
            let ev = evaluate_detectable(&ex.trunks, &sim.truth, &detectable_any_point(&sim.truth));
            let ek_mode = std::env::var("EK").is_ok();
            for m in ev.matches.iter().filter(|m| {
                if ek_mode {
                    ex.trunks[m.trunk].fitting_error_m.abs() >= 0.005
                } else {
                    m.radius_error_m.abs() > bound_m
                }
            }) {
                let t = &ex.trunks[m.trunk];
                let secs: Vec<String> = t
                    .section_ids
                    .iter()
                    .filter_map(|id| ex.sections.iter().find(|f| f.id == *id))
                    .map(|f| {
                        let two = f.circles.iter().filter(|c| c.radius_valid).count();
                        let one = f
                            .circles
                            .iter()
                            .filter(|c| c.valid && !c.radius_valid)
                            .count();
                        format!(
                            "{:#x}: R={:.3} two-sided {two} one-sided {one} of {}",
                            f.id,
                            f.radius_m,
                            f.circles.len()
                        )
                    })
                    .collect();
                println!(
                    "{kind} {seed} tree {} e_k {:+.1} mm dR {:+.1} mm R={:.3} at {:.1} m: {}",
                    m.tree,
                    t.fitting_error_m * 1e3,
                    m.radius_error_m * 1e3,
                    t.radius_m,
                    t.bottom_m.xy().norm(),
                    secs.join("; ")
                );
            }
        }
    }
    Ok(())
}
