//! Trunk odometry on simulated 50-scan paths:
//! `cargo run --release -p trunkline-dev --example odometry_eval -- [SCANS] [LENGTH_M] [--tum DIR]`.
//!
//! Per scene kind, SCANS (default 50) nodding scans along an elliptic loop of about
//! LENGTH_M (default 40 m; [`path_poses`]) with a ±2° roll/pitch sway, each extracted and
//! pushed into [`Odometry`] twice: scan to scan only, and with the scan-to-map
//! refinement. Drift: the final pose error relative to the first scan, as % of the path
//! length (translation) and °/m (rotation); also the worst position error along the way.
use rayon::prelude::*;
use std::io::Write;
use trunkline::localize::odometry::PoseSource;
use trunkline::localize::simulate::{path_length_m, path_poses};
use trunkline::localize::{landmarks_from_scan, pose_error, Landmark, Odometry, OdometryParams};
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, simulate, SceneKind, SimOptions};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scans: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(50);
    let length_m: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(40.0);
    let tum_dir = args
        .iter()
        .position(|a| a == "--tum")
        .and_then(|i| args.get(i + 1))
        .map(std::path::PathBuf::from);
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let params = trunkline::params::Params::default();
    println!("| scene | mode | scans | path m | final trans err m | drift % | final rot err ° | °/m | worst pos err m | scan-to-map / scan-to-scan / const-vel |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for kind in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped] {
        let scene = generate_scene(kind, 31);
        let poses = path_poses(&scene, scans, length_m, 2f64.to_radians());
        let len = path_length_m(&poses);
        let landmarks: Vec<Vec<Landmark>> = poses
            .par_iter()
            .enumerate()
            .map(|(k, pose)| -> anyhow::Result<Vec<Landmark>> {
                let sim = simulate(
                    &scene,
                    &sensor,
                    pose,
                    &SimOptions::default(),
                    500 + k as u64,
                )?;
                let ex = trunkline::trunk::extract(&sim.scan, &params)?;
                Ok(landmarks_from_scan(&sim.scan, &ex.trunks))
            })
            .collect::<anyhow::Result<_>>()?;
        for use_map in [false, true] {
            let mut odo = Odometry::new(OdometryParams {
                use_map,
                ..OdometryParams::default()
            })?;
            let t0 = std::time::Instant::now();
            for (k, l) in landmarks.iter().enumerate() {
                odo.push(k as f64, l.clone())?;
            }
            let per_scan_ms = t0.elapsed().as_secs_f64() * 1e3 / scans as f64;
            let traj = odo.trajectory();
            let truth = |k: usize| poses[0].inverse() * poses[k];
            let (rot, tr) = pose_error(&traj[scans - 1].world_from_scan, &truth(scans - 1));
            let worst = (0..scans)
                .map(|k| pose_error(&traj[k].world_from_scan, &truth(k)).1)
                .fold(0.0, f64::max);
            let count = |s: PoseSource| traj.iter().filter(|t| t.source == s).count();
            println!(
                "| {} | {} | {scans} | {len:.1} | {tr:.3} | {:.2} | {:.3} | {:.4} | {worst:.3} | {} / {} / {} ({per_scan_ms:.2} ms/scan) |",
                kind.name(),
                if use_map { "scan-to-map" } else { "scan-to-scan" },
                100.0 * tr / len,
                rot.to_degrees(),
                rot.to_degrees() / len,
                count(PoseSource::ScanToMap),
                count(PoseSource::ScanToScan),
                count(PoseSource::ConstantVelocity),
            );
            if let Some(dir) = &tum_dir {
                std::fs::create_dir_all(dir)?;
                let mode = if use_map { "map" } else { "s2s" };
                let mut w = std::fs::File::create(dir.join(format!("{}_{mode}.tum", kind.name())))?;
                for s in traj {
                    writeln!(w, "{}", s.tum_line())?;
                }
                let mut w = std::fs::File::create(dir.join(format!("{}_truth.tum", kind.name())))?;
                for (k, s) in traj.iter().enumerate() {
                    let mut t = s.clone();
                    t.world_from_scan = truth(k);
                    writeln!(w, "{}", t.tum_line())?;
                }
            }
        }
    }
    Ok(())
}
