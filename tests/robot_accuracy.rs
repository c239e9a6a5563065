//! Spinning-LiDAR accuracy: VLP-16 and OS1-64 simulated scans, normal and
//! cluttered scenes, 10 seeds each; and virtual rows for an unorganised nodding scan.
//!
//! Trunks are matched to true trees by the project's matcher
//! (`trunkline::eval::evaluate`: the trunk's axis midpoint within max(0.3 m, 1.5 R)
//! of a trunk piece, one-to-one, nearest first); a tree is detectable when it is hit on
//! ≥ 12 rows; *fittable* when, in addition, it has ≥ 3 points per row on average (a
//! circle needs 3 points: far thin trees seen by one beam per ring are detectable but
//! not fittable). Recall = matched trees / trees of the class; precision = trunks
//! matched to any tree / trunks. Run with `--nocapture` to see the table.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use trunkline::eval::evaluate;
use trunkline::params::Params;
use trunkline::scan::{
    build_virtual_rows, NoddingSensor, Projection, Scan, Sensor, SpinningSensor, VirtualGrid,
};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions, Truth};
use trunkline::trunk::{extract, Trunk};

const SEEDS: u64 = 10;
const MIN_ROWS: u32 = 12;

#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    detectable: usize,
    detected: usize,
    fittable: usize,
    fitted: usize,
    trunks: usize,
    trunks_matched: usize,
    radius_sq_sum: f64,
    axis_deg_sum: f64,
    ek_abs_sum: f64,
    matched: usize,
}

impl Tally {
    fn add(&mut self, o: &Tally) {
        self.detectable += o.detectable;
        self.detected += o.detected;
        self.fittable += o.fittable;
        self.fitted += o.fitted;
        self.trunks += o.trunks;
        self.trunks_matched += o.trunks_matched;
        self.radius_sq_sum += o.radius_sq_sum;
        self.axis_deg_sum += o.axis_deg_sum;
        self.ek_abs_sum += o.ek_abs_sum;
        self.matched += o.matched;
    }
    fn recall(&self) -> f64 {
        self.detected as f64 / self.detectable.max(1) as f64
    }
    fn recall_fittable(&self) -> f64 {
        self.fitted as f64 / self.fittable.max(1) as f64
    }
    fn precision(&self) -> f64 {
        self.trunks_matched as f64 / self.trunks.max(1) as f64
    }
    fn radius_rmse_m(&self) -> f64 {
        (self.radius_sq_sum / self.matched.max(1) as f64).sqrt()
    }
    fn axis_deg(&self) -> f64 {
        self.axis_deg_sum / self.matched.max(1) as f64
    }
    fn ek_mm(&self) -> f64 {
        self.ek_abs_sum / self.matched.max(1) as f64 * 1e3
    }
}

/// The project's one matcher ([`evaluate`]), with the fittable trees counted on top.
fn score(trunks: &[Trunk], truth: &Truth) -> Tally {
    let ev = evaluate(trunks, truth, MIN_ROWS);
    let mut tally = Tally {
        detectable: ev.detectable,
        detected: ev.detected,
        trunks: ev.trunks,
        trunks_matched: ev.matched_trunks,
        matched: ev.matches.len(),
        ..Default::default()
    };
    for m in &ev.matches {
        tally.radius_sq_sum += m.radius_error_m.powi(2);
        tally.axis_deg_sum += m.axis_error_rad.to_degrees();
        tally.ek_abs_sum += trunks[m.trunk].fitting_error_m.abs();
    }
    for tree in truth.trees_seen(MIN_ROWS) {
        if tree.points_hit >= 3 * tree.rows_hit {
            tally.fittable += 1;
            tally.fitted += ev.matches.iter().any(|m| m.tree == tree.id) as usize;
        }
    }
    tally
}

fn run(sensor: &Sensor, kind: SceneKind, seed: u64) -> Tally {
    let scene = generate_scene(kind, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sim = simulate(&scene, sensor, &pose, &SimOptions::default(), seed).unwrap();
    let ex = extract(&sim.scan, &Params::default()).unwrap();
    score(&ex.trunks, &sim.truth)
}

fn row(name: &str, kind: SceneKind, t: &Tally) -> String {
    format!(
        "| {name:<7} | {:<9} | {:>5} | {:>6.3} | {:>5} | {:>6.3} | {:>5} | {:>9.3} | {:>9.1} | {:>9.2} | {:>12.2} |",
        kind.name(),
        t.detectable,
        t.recall(),
        t.fittable,
        t.recall_fittable(),
        t.trunks,
        t.precision(),
        t.radius_rmse_m() * 1e3,
        t.axis_deg(),
        t.ek_mm()
    )
}

#[test]
fn spinning_lidar_accuracy_table() {
    use rayon::prelude::*;
    let sensors = [
        ("VLP-16", Sensor::Spinning(SpinningSensor::vlp16())),
        ("OS1-64", Sensor::Spinning(SpinningSensor::os1_64())),
    ];
    let mut lines = vec![
        "| sensor  | scene     | det.  | recall | fit.  | recall | trunk | precision | R RMSE mm | axis err° | mean|e_k| mm |".to_string(),
        "|---------|-----------|-------|--------|-------|--------|-------|-----------|-----------|-----------|--------------|".to_string(),
    ];
    let mut results = Vec::new();
    for (name, sensor) in &sensors {
        for kind in [SceneKind::Normal, SceneKind::Cluttered] {
            let tallies: Vec<Tally> = (1..=SEEDS)
                .into_par_iter()
                .map(|seed| run(sensor, kind, seed))
                .collect();
            let mut total = Tally::default();
            for t in &tallies {
                total.add(t);
            }
            lines.push(row(name, kind, &total));
            results.push((*name, kind, total));
        }
    }
    println!("{} seeds per row\n{}", SEEDS, lines.join("\n"));
    // Bounds sit just outside the worst row measured (10 seeds, deterministic): recall
    // 0.828, fittable recall 0.857, precision 0.989, radius RMSE 14.6 mm, axis 0.53°,
    // mean |e_k| 4.67 mm.
    // The |e_k| bound rose from 4.0 to 4.3 mm when one missing beam became bridged in
    // rings (`segment.bridge_missing_beams_full_revolution`): on cluttered OS1-64 scenes
    // mean |e_k| went from 2.94 to 4.10 mm while fittable recall rose from 0.920 to 0.960
    // (VLP-16: 0.810 to 0.857), and on the independent simulator's OS1-64 scans recall
    // rose from 0.833 to 0.870 with radius RMSE from 8.2 to 6.5 mm.
    // It rose again to 5.0 mm with sparse trunks (one to three returns a ring, kept
    // together in stage 2 and fitted from their two-point rings): OS1-64 recall over all
    // detectable trees went from 0.543 to 0.870 (normal) and 0.529 to 0.828 (cluttered),
    // and cluttered mean |e_k| from 4.10 to 4.67 mm, as far trunks seen on a few rings
    // carry clutter and mixed pixels beside every return; on the independent
    // simulator's OS1-64 scans recall rose from 0.870 to 0.907 (radius RMSE 6.5 to
    // 6.2 mm, mean |e_k| 1.30 to 1.31 mm).
    for (name, kind, t) in results {
        let what = format!("{name} {}", kind.name());
        assert!(
            t.detectable >= 10,
            "{what}: {} detectable trees",
            t.detectable
        );
        assert!(t.recall() >= 0.82, "{what}: recall {:.3}", t.recall());
        assert!(
            t.recall_fittable() >= 0.83,
            "{what}: recall of fittable trees {:.3}",
            t.recall_fittable()
        );
        assert!(
            t.precision() >= 0.98,
            "{what}: precision {:.3}",
            t.precision()
        );
        assert!(
            t.radius_rmse_m() <= 0.0155,
            "{what}: radius RMSE {:.4}",
            t.radius_rmse_m()
        );
        assert!(
            t.axis_deg() <= 0.6,
            "{what}: axis error {:.2}°",
            t.axis_deg()
        );
        assert!(t.ek_mm() <= 5.0, "{what}: mean |e_k| {:.2} mm", t.ek_mm());
    }
}

/// Drops row/column, shuffles, rebuilds rows from the origin.
fn unorganised(scan: &Scan, projection: Projection, seed: u64) -> Scan {
    let mut xyz: Vec<[f64; 3]> = scan
        .points()
        .map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect();
    xyz.shuffle(&mut rand_pcg::Pcg64::seed_from_u64(seed));
    let steps = trunkline::scan::estimate_angular_step(&xyz, [0.0; 3], projection).unwrap();
    let grid = VirtualGrid {
        projection,
        origin_m: [0.0; 3],
        row_step_rad: steps.row_step_rad,
        col_step_rad: steps.col_step_rad,
    };
    build_virtual_rows(&xyz, &grid).unwrap()
}

#[test]
fn unorganised_nodding_scan_keeps_recall_and_radius() {
    use rayon::prelude::*;
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    for projection in [Projection::Nodding, Projection::Spinning] {
        let per_seed: Vec<(Tally, Tally)> = (1..=6u64)
            .into_par_iter()
            .map(|seed| {
                let scene = generate_scene(SceneKind::Normal, seed);
                let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
                let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed).unwrap();
                let params = Params::default();
                let organised = score(&extract(&sim.scan, &params).unwrap().trunks, &sim.truth);
                let virt = unorganised(&sim.scan, projection, seed);
                let virtual_ = score(&extract(&virt, &params).unwrap().trunks, &sim.truth);
                (organised, virtual_)
            })
            .collect();
        let (mut a, mut b) = (Tally::default(), Tally::default());
        for (o, v) in &per_seed {
            a.add(o);
            b.add(v);
        }
        println!(
            "nodding scans, 6 seeds, virtual rows ({projection:?}):\n  organised: recall {:.3} precision {:.3} R RMSE {:.1} mm\n  virtual:   recall {:.3} precision {:.3} R RMSE {:.1} mm",
            a.recall(),
            a.precision(),
            a.radius_rmse_m() * 1e3,
            b.recall(),
            b.precision(),
            b.radius_rmse_m() * 1e3
        );
        if projection == Projection::Nodding {
            assert!(
                (a.recall() - b.recall()).abs() <= 0.05,
                "recall {:.3} organised vs {:.3} virtual",
                a.recall(),
                b.recall()
            );
            assert!(
                (a.radius_rmse_m() - b.radius_rmse_m()).abs() <= 0.005,
                "radius RMSE {:.4} organised vs {:.4} virtual",
                a.radius_rmse_m(),
                b.radius_rmse_m()
            );
        }
    }
}
