//! Trunk registration: simulated pairs, degenerate inputs, odometry.
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::{Rng, SeedableRng};
use trunkline::geometry::Vec3;
use trunkline::localize::simulate::{
    path_length_m, path_poses, random_pair_poses, simulate_pair, PairRanges,
};
use trunkline::localize::{
    landmarks_from_scan, pose_error, register, Degeneracy, Landmark, Odometry, OdometryParams,
    RegisterParams,
};
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, simulate, SceneKind, SimOptions};

fn nodding() -> Sensor {
    Sensor::Nodding(NoddingSensor::hokuyo_utm30lx())
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// 30 pairs (10 per scene) in the ranges: ≥ 90 % success, no confident wrong
/// answer, medians within the bounds.
#[test]
fn simulated_pairs_register_within_bounds() {
    let params = trunkline::params::Params::default();
    let (mut ok, mut wrong) = (0, 0);
    let (mut rot, mut tr) = (Vec::new(), Vec::new());
    let n = 30;
    for i in 0..n {
        let kind = [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped][i % 3];
        let scene = generate_scene(kind, 5000 + i as u64);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(i as u64);
        let (pa, pb, _) = random_pair_poses(&scene, &mut rng, &PairRanges::default());
        let pair = simulate_pair(
            &scene,
            &nodding(),
            &pa,
            &pb,
            &SimOptions::default(),
            i as u64,
        )
        .unwrap();
        let ea = trunkline::trunk::extract(&pair.a.scan, &params).unwrap();
        let eb = trunkline::trunk::extract(&pair.b.scan, &params).unwrap();
        let la = landmarks_from_scan(&pair.a.scan, &ea.trunks);
        let lb = landmarks_from_scan(&pair.b.scan, &eb.trunks);
        let reg = register(&la, &lb, &RegisterParams::default()).unwrap();
        let (r, t) = pose_error(&reg.a_from_b, &pair.a_from_b);
        let success = !reg.is_degenerate() && r.to_degrees() < 1.0 && t < 0.10;
        if success {
            ok += 1;
            rot.push(r.to_degrees());
            tr.push(t);
        } else if !reg.is_degenerate() {
            wrong += 1;
        }
    }
    assert!(ok * 10 >= n * 9, "{ok} of {n} pairs registered");
    assert_eq!(wrong, 0, "confident wrong answers");
    assert!(
        median(rot.clone()) <= 0.2,
        "median rotation {}°",
        median(rot)
    );
    assert!(
        median(tr.clone()) <= 0.03,
        "median translation {} m",
        median(tr)
    );
}

fn random_forest(rng: &mut impl Rng, n: usize, spread_m: f64) -> Vec<Landmark> {
    (0..n)
        .map(|_| {
            let foot = Vec3::new(
                rng.random_range(-spread_m..spread_m),
                rng.random_range(-spread_m..spread_m),
                -1.0 + rng.random_range(-0.2..0.2),
            );
            let lean = Vec3::new(
                rng.random_range(-0.04..0.04),
                rng.random_range(-0.04..0.04),
                1.0,
            );
            let mut l = Landmark::new(
                foot,
                foot + lean.normalize() * rng.random_range(3.0..8.0),
                rng.random_range(0.08..0.3),
            )
            .unwrap();
            l.ground_foot_m = Some(foot);
            l
        })
        .collect()
}

fn motion() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(1.5, -0.8, 0.2),
        UnitQuaternion::from_euler_angles(0.05, -0.08, 0.6),
    )
}

#[test]
fn empty_or_tiny_sets_are_not_enough_structure() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    let a = random_forest(&mut rng, 10, 15.0);
    let p = RegisterParams::default();
    for (x, y) in [
        (&[][..], &[][..]),
        (&a[..], &[][..]),
        (&[][..], &a[..]),
        (&a[..], &a[..2]),
    ] {
        let r = register(x, y, &p).unwrap();
        assert!(matches!(
            r.degeneracy,
            Some(Degeneracy::TooFewLandmarks { .. })
        ));
        assert!(r.matches.is_empty());
        assert_eq!(r.a_from_b, Isometry3::identity());
    }
}

#[test]
fn fewer_than_three_common_trunks_is_never_confident() {
    let p = RegisterParams::default();
    for seed in 0..20 {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(100 + seed);
        let a = random_forest(&mut rng, 12, 15.0);
        let others = random_forest(&mut rng, 10, 15.0);
        let common = 1 + seed as usize % 2;
        let b_from_a = motion().inverse();
        let mut b: Vec<Landmark> = a[..common]
            .iter()
            .map(|l| l.transformed(&b_from_a))
            .collect();
        b.extend(others.iter().map(|l| l.transformed(&b_from_a)));
        let r = register(&a, &b, &p).unwrap();
        if !r.is_degenerate() {
            // Only acceptable if it is right (the "others" happened to fit A's trunks).
            let (rot, t) = pose_error(&r.a_from_b, &motion());
            panic!(
                "seed {seed}: confident with {} inliers, errors {rot} rad {t} m",
                r.inliers()
            );
        }
    }
}

#[test]
fn parallel_collinear_trunks_are_not_enough_structure() {
    let p = RegisterParams::default();
    for spacing in [[0.0, 3.0, 6.0, 9.0, 12.0], [0.0, 2.1, 5.3, 6.9, 11.4]] {
        let a: Vec<Landmark> = spacing
            .iter()
            .map(|&x| {
                let foot = Vec3::new(x + 2.0, 4.0, -1.0);
                let mut l = Landmark::new(foot, foot + Vec3::z() * 6.0, 0.2).unwrap();
                l.ground_foot_m = Some(foot);
                l
            })
            .collect();
        let b: Vec<Landmark> = a
            .iter()
            .map(|l| l.transformed(&motion().inverse()))
            .collect();
        let r = register(&a, &b, &p).unwrap();
        assert!(
            matches!(
                r.degeneracy,
                Some(Degeneracy::ParallelCollinear | Degeneracy::Ambiguous { .. })
            ),
            "{spacing:?}: {:?}",
            r.degeneracy
        );
    }
}

#[test]
fn identical_scans_give_the_exact_identity() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
    let a = random_forest(&mut rng, 14, 15.0);
    let r = register(&a, &a, &RegisterParams::default()).unwrap();
    assert_eq!(r.degeneracy, None);
    assert_eq!(r.a_from_b, Isometry3::identity());
    assert_eq!(r.inliers(), 14);
    assert!(r.matches.iter().all(|m| m.a == m.b));
    assert!(r.rms_m < 1e-12);
    // The same on a simulated scan.
    let scene = generate_scene(SceneKind::Normal, 3);
    let pose = trunkline::sim::pose_on_ground(&scene, 0.0, 0.0, 0.3, 0.02, -0.01);
    let sim = simulate(&scene, &nodding(), &pose, &SimOptions::default(), 1).unwrap();
    let ex = trunkline::trunk::extract(&sim.scan, &trunkline::params::Params::default()).unwrap();
    let l = landmarks_from_scan(&sim.scan, &ex.trunks);
    let r = register(&l, &l, &RegisterParams::default()).unwrap();
    assert_eq!(r.a_from_b, Isometry3::identity(), "{:?}", r.degeneracy);
    assert_eq!(r.matrix_row_major()[..4], [1.0, 0.0, 0.0, 0.0]);
    assert_eq!(r.quaternion_wxyz(), [1.0, 0.0, 0.0, 0.0]);
}

#[test]
fn synthetic_forest_registers_exactly_without_a_guess() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
    let a = random_forest(&mut rng, 15, 15.0);
    let b_from_a = motion().inverse();
    // B sees 10 of A's trunks, shuffled, and 4 of its own.
    let mut b: Vec<Landmark> = a[3..13]
        .iter()
        .rev()
        .map(|l| l.transformed(&b_from_a))
        .collect();
    b.extend(random_forest(&mut rng, 4, 15.0));
    let r = register(&a, &b, &RegisterParams::default()).unwrap();
    assert_eq!(r.degeneracy, None);
    let (rot, t) = pose_error(&r.a_from_b, &motion());
    assert!(rot < 1e-9 && t < 1e-8, "{rot} {t}");
    assert_eq!(r.inliers(), 10);
    assert!(r.std_devs().is_some());
}

#[test]
fn non_finite_landmarks_are_an_error() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(2);
    let mut a = random_forest(&mut rng, 5, 10.0);
    a[2].bottom_m.x = f64::NAN;
    let e = register(&a, &a[..4], &RegisterParams::default()).unwrap_err();
    assert!(
        matches!(&e, trunkline::Error::NonFinite { what } if what.starts_with("landmark 2 of scan A")),
        "{e}"
    );
}

/// A short simulated drive (12 scans, ~10 m): odometry stays within 2 % of the path.
#[test]
fn odometry_follows_a_simulated_path() {
    let scene = generate_scene(SceneKind::Normal, 21);
    let poses = path_poses(&scene, 48, 40.0, 2f64.to_radians());
    let poses = &poses[..12];
    let params = trunkline::params::Params::default();
    let mut odo = Odometry::new(OdometryParams::default()).unwrap();
    for (k, pose) in poses.iter().enumerate() {
        let sim = simulate(&scene, &nodding(), pose, &SimOptions::default(), k as u64).unwrap();
        let ex = trunkline::trunk::extract(&sim.scan, &params).unwrap();
        odo.push(k as f64, landmarks_from_scan(&sim.scan, &ex.trunks))
            .unwrap();
    }
    let truth = poses[0].inverse() * poses[poses.len() - 1];
    let est = odo.trajectory().last().unwrap().world_from_scan;
    let (rot, t) = pose_error(&est, &truth);
    let len = path_length_m(poses);
    assert!(t / len < 0.02, "drift {t} m over {len} m");
    assert!(
        rot.to_degrees() / len < 0.05,
        "rotation drift {}°",
        rot.to_degrees()
    );
}
