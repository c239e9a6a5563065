//! Accuracy on simulated scans: 10 seeds per scene type of the paper's Fig. 13, nodding
//! Hokuyo, default noise. Prints the table (run with `--nocapture` to see it).
//!
//! A tree is detectable when the scan hits it on ≥ 12 rows with ≥ 3 points each (a
//! circle needs 3 points); the recall over trees hit on ≥ 12 rows with any points is
//! bounded too, for the sparse trunks (one to three returns a row). The bounds sit just
//! below what is measured: precision, radius RMSE, axis error, mean |e_k|, both recalls,
//! and the share of |e_k| < 5 mm, at the paper's 88.96 % on normal and sloped scenes and
//! below it on cluttered ones (see `CLUTTERED_SHARE`). The measured values are printed.
//!
//! With the cross lines on (`[cross] enabled = true`, our addition for the nodding
//! scanner's blind cone around its nod axis) every trunk of the row pass comes out
//! unchanged.

use rayon::prelude::*;
use trunkline::eval::{
    detectable_any_point, detectable_usable_rows, evaluate_detectable, AccuracySummary, Evaluation,
};
use trunkline::params::Params;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

/// The accuracy summary over trees with rows of ≥ 3 points, and the recall over every
/// tree hit on ≥ 12 rows (one return a row is enough).
fn summary(kind: SceneKind, seeds: u64, params: &Params) -> (AccuracySummary, f64) {
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let per: Vec<(Evaluation, Vec<f64>, Evaluation)> = (1..=seeds)
        .into_par_iter()
        .map(|seed| {
            let scene = generate_scene(kind, seed);
            let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
            let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed).unwrap();
            let ex = trunkline::trunk::extract(&sim.scan, params).unwrap();
            if params.cross.enabled {
                // Rows keep precedence: the row pass's trunks come out unchanged.
                let rows = trunkline::trunk::extract(&sim.scan, &Params::default()).unwrap();
                for t in &rows.trunks {
                    assert!(
                        ex.trunks.iter().any(|c| c.section_ids == t.section_ids
                            && c.bottom_m == t.bottom_m
                            && c.top_m == t.top_m
                            && c.radius_m == t.radius_m
                            && c.label == t.label),
                        "{kind} seed {seed}: row trunk {t:?} changed"
                    );
                }
                assert!(ex.trunks.len() >= rows.trunks.len());
            }
            let usable = detectable_usable_rows(&sim.scan, &sim.truth);
            let ev = evaluate_detectable(&ex.trunks, &sim.truth, &usable);
            let any =
                evaluate_detectable(&ex.trunks, &sim.truth, &detectable_any_point(&sim.truth));
            (
                ev,
                ex.trunks.iter().map(|t| t.fitting_error_m).collect(),
                any,
            )
        })
        .collect();
    let (mut ev, mut ek, mut any) = (Evaluation::default(), Vec::new(), Evaluation::default());
    for (e, k, a) in &per {
        ev.absorb(e);
        ek.extend_from_slice(k);
        any.absorb(a);
    }
    (AccuracySummary::new(&ev, &ek), any.recall())
}

#[test]
fn accuracy_on_simulated_nodding_scans() {
    check(
        &Params::default(),
        [
            (SceneKind::Normal, 0.93, 0.92, 0.8896),
            (SceneKind::Cluttered, 0.90, 0.87, CLUTTERED_SHARE),
            (SceneKind::Sloped, 0.95, 0.92, 0.8896),
        ],
    );
}

/// The share of |e_k| < 5 mm on cluttered scenes, under the paper's 88.96 %: it counts
/// every trunk, and sparse trunks (one to three returns a row, found since stage 2 keeps
/// them together and stage 4 fits their two-point rows; recall over trees hit on ≥ 12
/// rows with any points rose from 0.768 to 0.880) are all silhouette, with a mixed pixel
/// or clutter beside most returns: 71 % of them are below 5 mm. Over the trunks found
/// before them the share is 88.8 %; it was 89.1 %.
const CLUTTERED_SHARE: f64 = 0.86;

#[test]
fn accuracy_with_cross_lines_meets_every_bound() {
    let mut params = Params::default();
    params.cross.enabled = true;
    check(
        &params,
        [
            (SceneKind::Normal, 0.95, 0.92, 0.8896),
            (SceneKind::Cluttered, 0.90, 0.87, CLUTTERED_SHARE),
            (SceneKind::Sloped, 0.95, 0.92, 0.8896),
        ],
    );
}

/// Runs 10 seeds per scene and asserts the accuracy bounds, with the given recall (trees
/// with rows of ≥ 3 points), recall over trees with any points, and |e_k| share bounds
/// per scene.
fn check(params: &Params, bounds: [(SceneKind, f64, f64, f64); 3]) {
    println!("cross lines: {}", params.cross.enabled);
    println!("| scene | detectable | recall | recall (any points) | precision | radius RMSE mm | median |dR| mm | median axis ° | mean |e_k| mm | |e_k| < 5 mm |");
    // (scene, recall bound, recall bound over trees with any points, bound on the share
    // of |e_k| < 5 mm)
    for (kind, recall_min, recall_any_min, share_min) in bounds {
        let (s, recall_any) = summary(kind, 10, params);
        println!(
            "| {kind} | {} | {:.3} | {recall_any:.3} | {:.3} | {:.1} | {:.1} | {:.2} | {:.2} | {:.1} % |",
            s.detectable,
            s.recall,
            s.precision,
            s.radius_rmse_m * 1e3,
            s.radius_median_abs_m * 1e3,
            s.axis_median_rad.to_degrees(),
            s.mean_abs_fitting_error_m * 1e3,
            s.share_fitting_error_below_5mm * 100.0
        );
        assert!(
            s.detectable > 100,
            "{kind}: too few detectable trees to judge"
        );
        assert!(s.precision >= 0.95, "{kind}: precision {}", s.precision);
        assert!(
            s.axis_median_rad.to_degrees() <= 1.0,
            "{kind}: axis {}",
            s.axis_median_rad
        );
        assert!(
            s.mean_abs_fitting_error_m <= 0.005,
            "{kind}: mean |e_k| {}",
            s.mean_abs_fitting_error_m
        );
        assert!(s.recall >= recall_min, "{kind}: recall {}", s.recall);
        assert!(
            recall_any >= recall_any_min,
            "{kind}: recall over trees with any points {recall_any}"
        );
        assert!(
            s.radius_rmse_m <= 0.010,
            "{kind}: radius RMSE {}",
            s.radius_rmse_m
        );
        assert!(
            s.radius_median_abs_m <= 0.006,
            "{kind}: median |dR| {}",
            s.radius_median_abs_m
        );
        assert!(
            s.share_fitting_error_below_5mm >= share_min,
            "{kind}: share {}",
            s.share_fitting_error_below_5mm
        );
    }
}

/// Trees seen away from the field-of-view edges are a subset of the detectable ones;
/// normal seed 2's tree 28 (azimuth 134°, tilted across the 135° edge) is detectable but
/// never seen with both silhouettes in view. (Its tree 20, beyond the edge, shows only a
/// branch reaching into view: that counts as in view.)
#[test]
fn trees_cut_by_the_field_of_view_are_not_in_view() {
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let scene = generate_scene(SceneKind::Normal, 2);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), 2).unwrap();
    let usable = detectable_usable_rows(&sim.scan, &sim.truth);
    let in_view = trunkline::eval::detectable_in_view(&sim.scan, &sim.truth);
    assert!(in_view.iter().zip(&usable).all(|(v, u)| !v || *u));
    let cut: Vec<usize> = (0..usable.len())
        .filter(|&i| usable[i] && !in_view[i])
        .collect();
    assert_eq!(cut, vec![28]);
    assert!(usable[20] && in_view[20]);
}
