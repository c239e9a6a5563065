//! Registered plots and SLAM submaps from the simulator: several nodding scans of one
//! scene from stations around its centre, merged in the scene's frame (what a crew gets
//! after registering terrestrial stations, or a robot after merging scans along its
//! path). The result has no single viewpoint, so it exercises the multi-view pipeline.

use crate::{generate_scene_with, pose_on_ground, simulate, Scene, SceneKind, SceneParams};
use crate::{Error, Result, SimOptions};
use trunkline_core::scan::{NoddingSensor, Sensor};

/// Stations of [`merge_stations`]: the plot centre, then four stations 5.5 m around it,
/// each with its own heading (x, y in metres, yaw in radians).
pub const STATIONS: [(f64, f64, f64); 5] = [
    (0.0, 0.0, 0.0),
    (5.5, 0.0, 2.0),
    (0.0, 5.5, -1.0),
    (-5.5, 0.0, 0.7),
    (0.0, -5.5, 2.6),
];

/// A plot of radius 9 m on a slope of `slope_deg`, dense enough for about 15 stems
/// (6 trees per 100 m²).
pub fn slope_plot(seed: u64, slope_deg: f64) -> Result<Scene> {
    let p = SceneParams {
        tree_density_per_100m2: 6.0,
        max_tree_distance_m: 9.0,
        clear_radius_m: 0.5,
        ground_slope_rad: slope_deg.to_radians(),
        ..SceneParams::for_kind(SceneKind::Sloped)
    };
    generate_scene_with(&p, seed)
}

/// The points of `n` nodding scans (1 to 5, of [`STATIONS`]) of `scene`, merged in the
/// scene's frame; scan `k` uses noise stream `11 + k`.
///
/// Errors: `n` is 0 or more than 5, or a scan cannot be simulated.
pub fn merge_stations(scene: &Scene, n: usize) -> Result<Vec<[f64; 3]>> {
    if n == 0 || n > STATIONS.len() {
        return Err(Error::param(
            "stations",
            format!("{n} stations: 1 to {} are defined", STATIONS.len()),
        ));
    }
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let mut out = Vec::new();
    for (k, &(x, y, yaw)) in STATIONS.iter().take(n).enumerate() {
        let pose = pose_on_ground(scene, x, y, yaw, 0.0, 0.0);
        let sim = simulate(scene, &sensor, &pose, &SimOptions::default(), 11 + k as u64)?;
        for row in &sim.scan.rows {
            for p in &row.points {
                let w = pose * nalgebra::Point3::new(p.x as f64, p.y as f64, p.z as f64);
                out.push([w.x, w.y, w.z]);
            }
        }
    }
    Ok(out)
}
