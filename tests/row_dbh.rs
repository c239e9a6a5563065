//! DBH of the row pipeline's trunks against simulated ground truth: single nodding
//! scans (Hokuyo UTM-30LX-like, default noise) of the sloped scene (20° ground), 8 seeds.
//!
//! Truth per matched tree (the project's matcher, `trunkline::eval`): the radius of the
//! trunk piece where its axis rises 1.3 m above the ground plane, and the ground plane's
//! height on the uphill side of the stem. Run with `--nocapture` for the table.

use rayon::prelude::*;
use trunkline::eval::{detectable_usable_rows, evaluate_detectable};
use trunkline::params::Params;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, PieceRole, SceneKind, SimOptions};

/// Per matched tree: (DBH error m, ground error m, ground seen), or `None` without DBH.
type TreeScore = Option<(f64, f64, bool)>;

fn scores(seed: u64, params: &Params) -> Vec<TreeScore> {
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let scene = generate_scene(SceneKind::Sloped, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed).unwrap();
    let ex = trunkline::trunk::extract(&sim.scan, params).unwrap();
    let usable = detectable_usable_rows(&sim.scan, &sim.truth);
    let ev = evaluate_detectable(&ex.trunks, &sim.truth, &usable);
    // The pose has no rotation: sensor frame = world frame shifted by the sensor position.
    let shift = pose.translation.vector;
    let g = &scene.ground;
    let ground = |x: f64, y: f64| g.height_at(x + shift.x, y + shift.y) - shift.z;
    let grad = g.slope_x.hypot(g.slope_y);
    ev.matches
        .iter()
        .filter(|m| m.detectable)
        .map(|m| {
            let t = &ex.trunks[m.trunk];
            let tree = &sim.truth.trees[m.tree as usize];
            let d = t.dbh.as_ref()?;
            // The trunk piece whose axis is 1.3 m above the ground (linear along it).
            let (dbh_true, _) = tree
                .pieces
                .iter()
                .filter(|p| p.role == PieceRole::Trunk)
                .find_map(|p| {
                    let (b, e) = (p.bottom_m, p.top_m);
                    let h = |q: [f64; 3]| q[2] - ground(q[0], q[1]) - 1.3;
                    let (hb, he) = (h(b), h(e));
                    (hb <= 0.0 && he >= 0.0).then(|| (2.0 * p.radius_m, hb / (hb - he)))
                })?;
            let foot = tree.pieces[0].bottom_m;
            let ground_true = ground(foot[0], foot[1]) + tree.pieces[0].radius_m * grad;
            Some((
                d.diameter_m - dbh_true,
                d.ground_z_m - ground_true,
                d.ground_seen,
            ))
        })
        .collect()
}

#[test]
fn dbh_of_single_nodding_scans_on_a_slope() {
    let params = Params::default();
    let all: Vec<TreeScore> = (1..=8u64)
        .into_par_iter()
        .flat_map_iter(|seed| scores(seed, &params))
        .collect();
    let with: Vec<(f64, f64, bool)> = all.iter().flatten().copied().collect();
    let seen: Vec<f64> = with.iter().filter(|s| s.2).map(|s| s.0).collect();
    let n = seen.len() as f64;
    let rmse = (seen.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
    let bias = seen.iter().sum::<f64>() / n;
    let mut dz: Vec<f64> = with.iter().map(|s| s.1.abs()).collect();
    dz.sort_by(f64::total_cmp);
    let dz_median = dz[dz.len() / 2];
    let share = with.len() as f64 / all.len() as f64;
    println!(
        "matched {} with DBH {} ground seen {}: DBH RMSE {:.1} mm bias {:+.1} mm, \
         median |ground error| {:.0} mm",
        all.len(),
        with.len(),
        seen.len(),
        rmse * 1e3,
        bias * 1e3,
        dz_median * 1e3
    );
    // Measured: 95 matched, 76 with a DBH (the others begin above breast height behind
    // nearer trunks or undergrowth), 75 of them on seen ground; DBH RMSE 16.0 mm, bias
    // -4.5 mm; median ground error 31 mm.
    assert!(all.len() >= 90, "{} matched trees", all.len());
    assert!(share >= 0.78, "share with DBH {share:.3}");
    assert!(seen.len() as f64 >= 0.95 * with.len() as f64);
    assert!(rmse <= 0.017, "DBH RMSE {rmse}");
    assert!(bias.abs() <= 0.005, "DBH bias {bias}");
    assert!(dz_median <= 0.035, "median ground error {dz_median}");
}
