//! Accuracy table on simulated scans: `cargo run --release -p trunkline-dev --example accuracy -- [SEEDS] [SENSOR]`.
//!
//! For each scene type, SEEDS scans (default 10): recall over trees hit on >= 12 rows
//! (any point) and over trees hit on >= 12 rows with >= 3 points (a circle needs 3),
//! precision, radius RMSE, median axis error, mean |e_k| and the share of |e_k| < 5 mm;
//! last, recall over trees seen on >= 12 such rows away from the field-of-view edges.
//! `UNORGANISED=1`: each scan's points lose their rows and columns and get the virtual
//! rows chosen from the cloud, as `extract` does with an unorganised file and no flags.
mod common;
use rayon::prelude::*;
use trunkline::eval::{
    detectable_any_point, detectable_in_view, detectable_usable_rows, evaluate_detectable,
    Evaluation,
};
use trunkline::scan::{NoddingSensor, Sensor, SpinningSensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seeds: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(10);
    let sensor = match args.get(2).map(String::as_str).unwrap_or("nodding") {
        "vlp16" => Sensor::Spinning(SpinningSensor::vlp16()),
        "os64" => Sensor::Spinning(SpinningSensor::os1_64()),
        _ => Sensor::Nodding(NoddingSensor::hokuyo_utm30lx()),
    };
    let params = common::params_from_env()?;
    println!("| scene | scans | det. (any) | recall (any) | det. (>=3 pts) | recall (>=3 pts) | precision | radius RMSE mm | median axis err ° | mean |e_k| mm | |e_k|<5mm | det. (in view) | recall (in view) |");
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for kind in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped] {
        let per: Vec<(Evaluation, Evaluation, Vec<f64>, Evaluation)> = (1..=seeds)
            .into_par_iter()
            .map(|seed| {
                let scene = generate_scene(kind, seed);
                let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
                let mut opts = if std::env::var("NOISE").as_deref() == Ok("0") {
                    SimOptions::noiseless()
                } else {
                    SimOptions::default()
                };
                if std::env::var("MIXED").as_deref() == Ok("0") {
                    opts.mixed_pixel_probability = 0.0;
                }
                if std::env::var("DROPOUT").as_deref() == Ok("0") {
                    opts.dropout_probability = 0.0;
                }
                let sim = simulate(&scene, &sensor, &pose, &opts, seed).unwrap();
                let ex = if std::env::var("UNORGANISED").as_deref() == Ok("1") {
                    trunkline::trunk::extract(&unorganised(&sim.scan), &params).unwrap()
                } else {
                    trunkline::trunk::extract(&sim.scan, &params).unwrap()
                };
                let any = detectable_any_point(&sim.truth);
                let usable = detectable_usable_rows(&sim.scan, &sim.truth);
                let in_view = detectable_in_view(&sim.scan, &sim.truth);
                let ek = ex.trunks.iter().map(|t| t.fitting_error_m).collect();
                (
                    evaluate_detectable(&ex.trunks, &sim.truth, &any),
                    evaluate_detectable(&ex.trunks, &sim.truth, &usable),
                    ek,
                    evaluate_detectable(&ex.trunks, &sim.truth, &in_view),
                )
            })
            .collect();
        let (mut a, mut u, mut ek) = (Evaluation::default(), Evaluation::default(), Vec::new());
        let mut v = Evaluation::default();
        for (x, y, e, w) in &per {
            a.absorb(x);
            u.absorb(y);
            ek.extend_from_slice(e);
            v.absorb(w);
        }
        let rmse = (a
            .matches
            .iter()
            .map(|m| m.radius_error_m.powi(2))
            .sum::<f64>()
            / a.matches.len().max(1) as f64)
            .sqrt();
        let mut ax: Vec<f64> = a
            .matches
            .iter()
            .map(|m| m.axis_error_rad.to_degrees())
            .collect();
        ax.sort_by(f64::total_cmp);
        let med = ax.get(ax.len() / 2).copied().unwrap_or(f64::NAN);
        let mean_abs = ek.iter().map(|e| e.abs()).sum::<f64>() / ek.len().max(1) as f64;
        let below = ek.iter().filter(|e| e.abs() < 0.005).count() as f64 / ek.len().max(1) as f64;
        println!(
            "| {kind} | {seeds} | {} | {:.3} | {} | {:.3} | {:.3} | {:.1} | {:.2} | {:.2} | {:.1} % | {} | {:.3} |",
            a.detectable, a.recall(), u.detectable, u.recall(), a.precision(), rmse * 1e3, med, mean_abs * 1e3, below * 100.0, v.detectable, v.recall()
        );
    }
    Ok(())
}

/// The scan's points without rows or columns, on the virtual rows chosen from the cloud.
fn unorganised(scan: &trunkline::scan::Scan) -> trunkline::scan::Scan {
    use trunkline::scan::{build_virtual_rows, choose_grid, GridRequest};
    let xyz: Vec<[f64; 3]> = scan
        .points()
        .map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect();
    let request = GridRequest {
        projection: None,
        row_step_rad: None,
        col_step_rad: None,
    };
    let choice = choose_grid(&xyz, [0.0; 3], &request).unwrap();
    build_virtual_rows(&xyz, &choice.chosen.grid).unwrap()
}
