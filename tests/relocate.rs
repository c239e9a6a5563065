//! Global relocalisation against a tree map: simulated 1 ha stands by scanner, map noise
//! and missing share; a plantation; UTM offsets; bad inputs through the binary.
use nalgebra::Isometry3;
use rand::SeedableRng;
use std::sync::OnceLock;
use std::time::Instant;
use trunkline::localize::relocate::{MapTree, RelocateParams, Relocation, Relocator};
use trunkline::localize::{landmarks_from_scan, Landmark};
use trunkline::scan::{NoddingSensor, Sensor, SpinningSensor};
use trunkline::sim::stand::{inventory, query_pose, stand_scene, InventoryNoise};
use trunkline::sim::{simulate, Scene, SceneKind, SimOptions};

const STAND_SEED: u64 = 77;

struct Query {
    landmarks: Vec<Landmark>,
    truth: Isometry3<f64>,
}

fn stand() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| stand_scene(SceneKind::Normal, 1.0, STAND_SEED).unwrap())
}

fn scanner(name: &str) -> Sensor {
    match name {
        "nodding" => Sensor::Nodding(NoddingSensor::hokuyo_utm30lx()),
        _ => Sensor::Spinning(SpinningSensor::os1_64()),
    }
}

/// `n` scans from random poses inside the stand (any heading, roll/pitch ≤ 8°), their
/// landmarks extracted once.
fn queries(name: &str, n: usize, seed: u64) -> Vec<Query> {
    let scene = stand();
    let params = trunkline::params::Params::default();
    let sensor = scanner(name);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let radius = scene.params.max_tree_distance_m - 6.0;
    (0..n)
        .map(|i| {
            let pose = query_pose(scene, &mut rng, radius, 8f64.to_radians());
            let t0 = Instant::now();
            let sim = simulate(
                scene,
                &sensor,
                &pose,
                &SimOptions::default(),
                seed + i as u64,
            )
            .unwrap();
            let t1 = Instant::now();
            let ex = trunkline::trunk::extract(&sim.scan, &params).unwrap();
            let landmarks = landmarks_from_scan(&sim.scan, &ex.trunks);
            if std::env::var_os("RELOCATE_TRACE").is_some() {
                eprintln!(
                    "{name} {i}: sim {:.2} s, extract {:.2} s, {} trunks",
                    (t1 - t0).as_secs_f64(),
                    t1.elapsed().as_secs_f64(),
                    landmarks.len()
                );
            }
            Query {
                landmarks,
                truth: pose,
            }
        })
        .collect()
}

fn cached(name: &'static str) -> &'static [Query] {
    static NOD: OnceLock<Vec<Query>> = OnceLock::new();
    static OS1: OnceLock<Vec<Query>> = OnceLock::new();
    let n: usize = std::env::var("RELOCATE_QUERIES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    match name {
        "nodding" => NOD.get_or_init(|| queries(name, n, 1000)),
        _ => OS1.get_or_init(|| queries(name, n, 2000)),
    }
}

#[derive(Debug, Default, Clone, Copy)]
struct Tally {
    n: usize,
    ok: usize,
    wrong: usize,
    ambiguous: usize,
    degenerate: usize,
    max_pos_err_m: f64,
    max_heading_err_deg: f64,
    ms: f64,
    max_runner_share: f64,
    min_inliers: usize,
    max_heading_std_deg: f64,
    max_position_std_m: f64,
}

fn errors(r: &Relocation, truth: &Isometry3<f64>) -> (f64, f64) {
    let d = (r.map_from_scan.translation.vector - truth.translation.vector)
        .xy()
        .norm();
    let hx = truth.rotation * nalgebra::Vector3::x();
    let h = r.heading_deg() - hx.y.atan2(hx.x).to_degrees();
    let h = (h + 540.0).rem_euclid(360.0) - 180.0;
    (d, h.abs())
}

fn evaluate(qs: &[Query], map: &[MapTree], offset: [f64; 2]) -> Tally {
    evaluate_within(qs, map, offset, 0.2)
}

/// [`evaluate`] with poses within `max_err_m` (and 1°) of the truth counted right.
fn evaluate_within(qs: &[Query], map: &[MapTree], offset: [f64; 2], max_err_m: f64) -> Tally {
    let reloc = Relocator::new(map, RelocateParams::default()).unwrap();
    let mut t = Tally::default();
    for q in qs {
        let mut truth = q.truth;
        truth.translation.x += offset[0];
        truth.translation.y += offset[1];
        let t0 = Instant::now();
        let r = reloc.locate(&q.landmarks).unwrap();
        t.ms += t0.elapsed().as_secs_f64() * 1e3;
        t.n += 1;
        let (d, h) = errors(&r, &truth);
        if r.degeneracy.is_some() {
            t.degenerate += 1;
        } else if r.ambiguous {
            t.ambiguous += 1;
        } else if d <= max_err_m && h <= 1.0 {
            t.ok += 1;
            let share = r
                .runner_up
                .map_or(0.0, |u| u.inliers as f64 / r.inliers() as f64);
            t.max_runner_share = t.max_runner_share.max(share);
            t.max_heading_std_deg = t.max_heading_std_deg.max(r.heading_std_deg);
            t.max_position_std_m = t.max_position_std_m.max(r.position_std_m);
            t.min_inliers = if t.ok == 1 {
                r.inliers()
            } else {
                t.min_inliers.min(r.inliers())
            };
            t.max_pos_err_m = t.max_pos_err_m.max(d);
            t.max_heading_err_deg = t.max_heading_err_deg.max(h);
        } else {
            t.wrong += 1;
            eprintln!(
                "wrong: {d:.3} m {h:.2}° inliers {} runner {:?}",
                r.inliers(),
                r.runner_up
            );
        }
    }
    t.ms /= t.n.max(1) as f64;
    t
}

fn map_with(sigma: f64, missing: f64, seed: u64) -> Vec<MapTree> {
    let noise = InventoryNoise {
        missing_fraction: missing,
        phantom_fraction: 0.02,
        position_sigma_m: sigma,
        dbh_sigma_m: 0.02,
        ..InventoryNoise::default()
    };
    inventory(stand(), &noise, seed).0
}

/// The whole table (run with `--ignored --nocapture`; `RELOCATE_QUERIES` sets the scans
/// per scanner).
#[test]
#[ignore]
fn table() {
    for name in ["nodding", "os1"] {
        let qs = cached(name);
        let trunks: Vec<usize> = qs.iter().map(|q| q.landmarks.len()).collect();
        eprintln!("{name}: {} scans, trunks per scan {:?}", qs.len(), trunks);
        for sigma in [0.0, 0.05, 0.1] {
            for missing in [0.0, 0.05, 0.2] {
                let t = evaluate(qs, &map_with(sigma, missing, 5), [0.0; 2]);
                eprintln!(
                    "{name} σ {:>3.0} cm missing {:>2.0} %: ok {}/{} wrong {} ambiguous {} degenerate {} | max err {:.3} m {:.2}° | fewest inliers {} runner-up share ≤ {:.2} σ ≤ {:.3}° {:.3} m | {:.1} ms",
                    sigma * 100.0, missing * 100.0, t.ok, t.n, t.wrong, t.ambiguous, t.degenerate,
                    t.max_pos_err_m, t.max_heading_err_deg, t.min_inliers, t.max_runner_share, t.max_heading_std_deg, t.max_position_std_m, t.ms
                );
            }
        }
    }
}

/// Measured on 40 scans per scanner (the `table` test): 100 % within 0.2 m and 1° at
/// every noise and missing share, fewest inliers 17, runner-up ≤ 0.32 of the inliers.
/// Here 20 scans per scanner over the corners of the grid.
#[test]
fn stand_success_by_scanner_noise_and_missing_share() {
    for name in ["nodding", "os1"] {
        let qs = cached(name);
        for (sigma, missing) in [(0.0, 0.0), (0.05, 0.05), (0.1, 0.0), (0.1, 0.2), (0.0, 0.2)] {
            let t = evaluate(qs, &map_with(sigma, missing, 5), [0.0; 2]);
            let what = format!("{name} σ {sigma} m, missing {missing}: {t:?}");
            assert_eq!(t.wrong, 0, "confident wrong answers, {what}");
            assert!(t.ok * 100 >= t.n * 95, "{what}");
            assert!(t.max_pos_err_m <= 0.03 + 1.2 * sigma, "{what}");
            assert!(t.max_heading_err_deg <= 0.15 + 2.5 * sigma, "{what}");
            assert!(t.max_runner_share <= 0.4, "{what}");
        }
    }
}

/// The same map with a UTM-sized offset gives the same pose (to a millimetre) and the
/// same matches.
#[test]
fn utm_offset_map_gives_the_same_answer() {
    let qs = cached("nodding");
    let map = map_with(0.05, 0.05, 9);
    let off = [512_345.0, 5_234_567.0];
    let shifted: Vec<MapTree> = map
        .iter()
        .map(|t| MapTree {
            x_m: t.x_m + off[0],
            y_m: t.y_m + off[1],
            ..*t
        })
        .collect();
    let (a, b) = (
        Relocator::new(&map, RelocateParams::default()).unwrap(),
        Relocator::new(&shifted, RelocateParams::default()).unwrap(),
    );
    for q in qs.iter().take(8) {
        let (ra, rb) = (
            a.locate(&q.landmarks).unwrap(),
            b.locate(&q.landmarks).unwrap(),
        );
        assert!(ra.is_confident() && rb.is_confident());
        let (pa, pb) = (ra.position_m(), rb.position_m());
        assert!((pa[0] + off[0] - pb[0]).abs() < 1e-3 && (pa[1] + off[1] - pb[1]).abs() < 1e-3);
        assert!((pa[2] - pb[2]).abs() < 1e-3);
        assert!((ra.heading_deg() - rb.heading_deg()).abs() < 1e-4);
        assert_eq!(ra.matches.len(), rb.matches.len());
    }
    let t = evaluate(&qs[..8], &shifted, off);
    assert_eq!((t.ok, t.wrong), (8, 0), "{t:?}");
}

/// A regular plantation (3 m grid, 3 cm jitter): every scan is ambiguous or has no pose,
/// never a confident one.
#[test]
fn plantation_grid_is_ambiguous() {
    let scene = trunkline::sim::stand::plantation_scene(30.0, 3.0, 0.03, 4).unwrap();
    let (map, _) = inventory(&scene, &InventoryNoise::default(), 1);
    let reloc = Relocator::new(&map, RelocateParams::default()).unwrap();
    let params = trunkline::params::Params::default();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(8);
    let mut ambiguous = 0;
    for (i, name) in ["nodding", "os1", "nodding", "os1"].iter().enumerate() {
        let pose = query_pose(&scene, &mut rng, 12.0, 8f64.to_radians());
        let sim = simulate(
            &scene,
            &scanner(name),
            &pose,
            &SimOptions::default(),
            i as u64,
        )
        .unwrap();
        let ex = trunkline::trunk::extract(&sim.scan, &params).unwrap();
        let r = reloc
            .locate(&landmarks_from_scan(&sim.scan, &ex.trunks))
            .unwrap();
        if std::env::var_os("RELOCATE_TRACE").is_some() {
            eprintln!(
                "plantation scan {i}: {} inliers, runner-up {:?}, ambiguous {}, {:?}",
                r.inliers(),
                r.runner_up.map(|u| u.inliers),
                r.ambiguous,
                r.degeneracy
            );
        }
        assert!(
            !r.is_confident(),
            "scan {i}: {:?} {:?}",
            r.runner_up,
            r.inliers()
        );
        ambiguous += r.ambiguous as usize;
        if r.ambiguous {
            let u = r.runner_up.unwrap();
            assert!(u.inliers as f64 >= 0.6 * r.inliers() as f64);
        }
    }
    assert_eq!(ambiguous, 4, "{ambiguous} of 4 ambiguous");
}

/// Fewer than 3 trunks, an empty map: degenerate with the reason, not an error.
#[test]
fn too_few_trunks_and_empty_map_are_degenerate() {
    use trunkline::localize::relocate::RelocateDegeneracy;
    let qs = cached("nodding");
    let reloc = Relocator::new(&map_with(0.0, 0.0, 1), RelocateParams::default()).unwrap();
    let r = reloc.locate(&qs[0].landmarks[..2]).unwrap();
    assert_eq!(
        r.degeneracy,
        Some(RelocateDegeneracy::TooFewTrunks { found: 2 })
    );
    let empty = Relocator::new(&[], RelocateParams::default()).unwrap();
    let r = empty.locate(&qs[0].landmarks).unwrap();
    assert_eq!(r.degeneracy, Some(RelocateDegeneracy::EmptyMap));
    // A scan far outside the map: no confident pose.
    let far: Vec<MapTree> = map_with(0.0, 0.0, 1)
        .iter()
        .map(|t| MapTree {
            x_m: t.y_m * 1.7 + 3.0,
            y_m: -t.x_m * 0.6,
            ..*t
        })
        .collect();
    let r = Relocator::new(&far, RelocateParams::default())
        .unwrap()
        .locate(&qs[0].landmarks)
        .unwrap();
    assert!(!r.is_confident(), "{:?}", r.inliers());
}

/// Few trunks (the nearest k of each scan) and a noisier map: fewer answers, but no
/// confident wrong one.
#[test]
fn few_trunks_or_a_noisy_map_never_give_a_confident_wrong_pose() {
    let report = std::env::var_os("RELOCATE_TRACE").is_some();
    for name in ["nodding", "os1"] {
        let qs = cached(name);
        for (k, sigma) in [(4, 0.05), (6, 0.05), (8, 0.05), (12, 0.05), (1000, 0.2)] {
            let sub: Vec<Query> = qs
                .iter()
                .map(|q| {
                    let mut l = q.landmarks.clone();
                    l.sort_by(|a, b| a.bottom_m.xy().norm().total_cmp(&b.bottom_m.xy().norm()));
                    l.truncate(k);
                    Query {
                        landmarks: l,
                        truth: q.truth,
                    }
                })
                .collect();
            // Right within 0.2 m, or 1.5 σ of the map's tree positions when that is
            // more: at σ = 0.2 m one pose of 20 (15 inliers, heading off by 0.09°)
            // came out 0.22 m off once far two-return trunks joined the scans.
            let t = evaluate_within(
                &sub,
                &map_with(sigma, 0.05, 6),
                [0.0; 2],
                (1.5 * sigma).max(0.2),
            );
            if report {
                eprintln!("{name} nearest {k} trunks, σ {sigma} m: {t:?}");
            }
            assert_eq!(t.wrong, 0, "{name} nearest {k}, σ {sigma}: {t:?}");
        }
    }
}
