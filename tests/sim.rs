//! Simulator tests: analytic ranges, determinism, sanity of scenes and truth.

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use trunkline::geometry::Vec3;
use trunkline::scan::{NoddingSensor, Sensor, SpinningSensor};
use trunkline::sim::shapes::{Cylinder, Ray};
use trunkline::sim::{
    generate_scene, generate_scene_with, hit, pose_on_ground, simulate, GroundPlane, SceneIndex,
    SceneKind, SceneParams, Shape, SimOptions, Truth,
};
use trunkline::Error;

const TOL_M: f64 = 1e-9;

fn cast(scene: &trunkline::sim::Scene, origin: Vec3, dir: Vec3) -> Option<f64> {
    let ray = Ray {
        origin_m: origin,
        direction: dir.normalize(),
    };
    SceneIndex::new(scene).cast(&ray, 100.0).map(|h| h.range_m)
}

fn cylinder(bottom: Vec3, top: Vec3, r: f64) -> Shape {
    Shape::Cylinder(Cylinder::from_segment(bottom, top, r).unwrap())
}

fn nodding() -> Sensor {
    Sensor::Nodding(NoddingSensor::hokuyo_utm30lx())
}

#[test]
fn vertical_cylinder_at_analytic_range() {
    let mut scene = trunkline::sim::Scene::new(GroundPlane::flat(-100.0));
    scene.add_primitive(
        cylinder(Vec3::new(5.0, 0.0, -1.0), Vec3::new(5.0, 0.0, 3.0), 0.2),
        0,
    );
    // Front of the trunk at x = 5 − 0.2.
    let t = cast(&scene, Vec3::new(0.0, 0.0, 1.0), Vec3::x()).unwrap();
    assert!((t - 4.8).abs() < TOL_M, "{t}");
    // Beam passing 0.12 m to the side: chord half-length sqrt(0.2² − 0.12²) = 0.16.
    let t = cast(&scene, Vec3::new(0.0, 0.12, 1.0), Vec3::x()).unwrap();
    assert!((t - 4.84).abs() < TOL_M, "{t}");
    // Missing beam, and a beam above the top.
    assert!(cast(&scene, Vec3::new(0.0, 0.25, 1.0), Vec3::x()).is_none());
    assert!(cast(&scene, Vec3::new(0.0, 0.0, 3.5), Vec3::x()).is_none());
}

#[test]
fn tilted_cylinders_at_analytic_range() {
    let a = 10f64.to_radians();
    let r = 0.3;
    // Leaning away along X: axis through (5, 0, 0) along (sin a, 0, cos a). At z = 1 the
    // axis is at x = 5 + tan a; a horizontal line in the axis plane meets the surface
    // where the perpendicular distance (x_axis − x)·cos a equals r.
    let mut scene = trunkline::sim::Scene::new(GroundPlane::flat(-100.0));
    let base = Vec3::new(5.0, 0.0, 0.0);
    scene.add_primitive(
        cylinder(base, base + Vec3::new(a.sin(), 0.0, a.cos()) * 4.0, r),
        0,
    );
    let t = cast(&scene, Vec3::new(0.0, 0.0, 1.0), Vec3::x()).unwrap();
    assert!((t - (5.0 + a.tan() - r / a.cos())).abs() < TOL_M, "{t}");
    // Leaning sideways along Y: from (5, 0, 0) the ray point (x, 0, 1) has axial part
    // cos a and squared distance (x − 5)² + sin² a to the axis, so x = 5 − sqrt(r² − sin² a).
    let mut scene = trunkline::sim::Scene::new(GroundPlane::flat(-100.0));
    scene.add_primitive(
        cylinder(base, base + Vec3::new(0.0, a.sin(), a.cos()) * 4.0, r),
        0,
    );
    let t = cast(&scene, Vec3::new(0.0, 0.0, 1.0), Vec3::x()).unwrap();
    let expected = 5.0 - (r * r - a.sin() * a.sin()).sqrt();
    assert!((t - expected).abs() < TOL_M, "{t} vs {expected}");
    assert!((expected - 4.755_365).abs() < 1e-6, "{expected}");
}

#[test]
fn sphere_at_analytic_range_and_nearest_wins() {
    let mut scene = trunkline::sim::Scene::new(GroundPlane::flat(-100.0));
    scene.add_sphere(Vec3::new(3.0, 4.0, 1.0), 0.5, hit::LEAF);
    // Along (0.6, 0.8, 0): centre at distance 5, front at 4.5.
    let t = cast(&scene, Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.6, 0.8, 0.0)).unwrap();
    assert!((t - 4.5).abs() < TOL_M, "{t}");
    // Off-centre by 0.3: half chord sqrt(0.25 − 0.09) = 0.4.
    scene.add_sphere(Vec3::new(4.0, 0.3, 1.0), 0.5, hit::SHRUB);
    let t = cast(&scene, Vec3::new(0.0, 0.0, 1.0), Vec3::x()).unwrap();
    assert!((t - 3.6).abs() < TOL_M, "{t}");
    // A trunk in front of the sphere is hit first.
    scene.add_primitive(
        cylinder(Vec3::new(2.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 2.0), 0.1),
        0,
    );
    let ray = Ray {
        origin_m: Vec3::new(0.0, 0.0, 1.0),
        direction: Vec3::x(),
    };
    let h = SceneIndex::new(&scene).cast(&ray, 100.0).unwrap();
    assert!((h.range_m - 1.9).abs() < TOL_M && h.target == 0);
    assert!((h.normal + Vec3::x()).norm() < 1e-12);
}

#[test]
fn ground_flat_and_sloped_at_analytic_range() {
    let flat = trunkline::sim::Scene::new(GroundPlane::flat(0.0));
    let down30 = Vec3::new(30f64.to_radians().cos(), 0.0, -30f64.to_radians().sin());
    // 1 m above the ground, 30° down: range 1 / sin 30° = 2.
    let t = cast(&flat, Vec3::new(0.0, 0.0, 1.0), down30).unwrap();
    assert!((t - 2.0).abs() < TOL_M, "{t}");
    assert!(cast(&flat, Vec3::new(0.0, 0.0, 1.0), Vec3::x()).is_none());

    let g = 20f64.to_radians().tan();
    let sloped = trunkline::sim::Scene::new(GroundPlane {
        slope_x: g,
        slope_y: 0.0,
        height_m: 0.0,
    });
    // Horizontal beam uphill meets z = g·x = 1 at x = 1/g.
    let t = cast(&sloped, Vec3::new(0.0, 0.0, 1.0), Vec3::x()).unwrap();
    assert!((t - 1.0 / g).abs() < TOL_M, "{t}");
    // 45° down uphill: 1 − t/√2 = g·t/√2.
    let t = cast(&sloped, Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, -1.0)).unwrap();
    assert!((t - 2f64.sqrt() / (1.0 + g)).abs() < TOL_M, "{t}");
    // Straight down onto z = 0.1 x + 0.2 y + 0.5 from (1, 1, 3): 3 − 0.8.
    let oblique = trunkline::sim::Scene::new(GroundPlane {
        slope_x: 0.1,
        slope_y: 0.2,
        height_m: 0.5,
    });
    let t = cast(&oblique, Vec3::new(1.0, 1.0, 3.0), -Vec3::z()).unwrap();
    assert!((t - 2.2).abs() < TOL_M, "{t}");
}

#[test]
fn simulate_places_points_in_the_sensor_frame() {
    // One horizontal ring of 4 beams: column 2 looks along +X of L.
    let sensor = Sensor::Spinning(SpinningSensor {
        name: "test".into(),
        ring_elevation_rad: vec![0.0],
        ring_azimuth_offset_rad: vec![0.0],
        columns: 4,
        max_range_m: 30.0,
        min_range_m: 0.1,
        range_noise_m: 0.0,
    });
    let mut scene = trunkline::sim::Scene::new(GroundPlane::flat(0.0));
    scene.add_primitive(
        cylinder(Vec3::new(0.0, 5.0, -1.0), Vec3::new(0.0, 5.0, 3.0), 0.2),
        0,
    );
    // Yaw 90°: L's X is world +Y, so the trunk at world (0, 5) is 4.8 m ahead.
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 1.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2),
    );
    let sim = simulate(&scene, &sensor, &pose, &SimOptions::noiseless(), 0).unwrap();
    let p = sim.scan.points().find(|p| p.column == 2).unwrap();
    assert!(
        (p.x - 4.8).abs() < 1e-5 && p.y.abs() < 1e-5 && p.z.abs() < 1e-5,
        "{p:?}"
    );
    assert_eq!(sim.truth.hit_ids, vec![0]);
}

fn run(
    kind: SceneKind,
    scene_seed: u64,
    scan_seed: u64,
) -> (trunkline::sim::Scene, trunkline::sim::SimulatedScan) {
    let scene = generate_scene(kind, scene_seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sim = simulate(&scene, &nodding(), &pose, &SimOptions::default(), scan_seed).unwrap();
    (scene, sim)
}

#[test]
fn same_seed_same_scan_whatever_the_thread_count() {
    let scene = generate_scene(SceneKind::Cluttered, 11);
    assert_eq!(scene, generate_scene(SceneKind::Cluttered, 11));
    assert_ne!(scene, generate_scene(SceneKind::Cluttered, 12));
    let pose = pose_on_ground(&scene, 0.5, -0.3, 0.4, 0.05, -0.03);
    let go = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| simulate(&scene, &nodding(), &pose, &SimOptions::default(), 5).unwrap())
    };
    let one = go(1);
    assert_eq!(one, go(2));
    assert_eq!(one, go(2));
    let other = simulate(&scene, &nodding(), &pose, &SimOptions::default(), 6).unwrap();
    assert_ne!(one.scan, other.scan);
}

#[test]
fn points_within_range_and_on_their_tree() {
    for kind in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped] {
        let (_, sim) = run(kind, 3, 4);
        let (scan, truth) = (&sim.scan, &sim.truth);
        assert_eq!(truth.hit_ids.len(), scan.point_count());
        let mut on_trees = 0;
        for (p, &id) in scan.points().zip(&truth.hit_ids) {
            let r = (p.range_sq() as f64).sqrt();
            assert!((0.1..=30.0 + 1e-4).contains(&r), "range {r}");
            if hit::is_tree(id) {
                let q = Vec3::new(p.x as f64, p.y as f64, p.z as f64);
                let d = truth.tree(id).unwrap().surface_distance(&q);
                assert!(
                    d.abs() < 4.0 * 0.01 + 1e-4,
                    "{kind}: tree {id} point off by {d}"
                );
                on_trees += 1;
            }
        }
        assert!(on_trees > 1000, "{kind}: only {on_trees} tree points");
        // Rows and columns ascend (scan.points() order).
        for row in &scan.rows {
            assert!(row.points.windows(2).all(|w| w[0].column < w[1].column));
        }
    }
}

#[test]
fn noiseless_tree_points_lie_on_the_surface() {
    let scene = generate_scene(SceneKind::Normal, 8);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sim = simulate(&scene, &nodding(), &pose, &SimOptions::noiseless(), 1).unwrap();
    assert_eq!(sim.truth.counts.mixed, 0);
    for (p, &id) in sim.scan.points().zip(&sim.truth.hit_ids) {
        if hit::is_tree(id) {
            let q = Vec3::new(p.x as f64, p.y as f64, p.z as f64);
            let d = sim.truth.tree(id).unwrap().surface_distance(&q);
            assert!(d.abs() < 1e-4, "tree {id}: {d}");
        }
    }
}

#[test]
fn nodding_scan_sees_most_trees_on_many_rows() {
    for seed in 1..=4 {
        let (_, sim) = run(SceneKind::Normal, seed, seed);
        // Trees in the field of view (the nodding scanner is blind within ~45° of −X).
        let in_view: Vec<_> = sim
            .truth
            .trees
            .iter()
            .filter(|t| {
                let b = t.pieces[0].bottom_m;
                b[1].atan2(b[0]).abs() < 125f64.to_radians()
            })
            .collect();
        let many = in_view.iter().filter(|t| t.rows_hit >= 12).count();
        assert!(
            many * 10 >= in_view.len() * 6,
            "seed {seed}: {many} of {} trees on ≥ 12 rows",
            in_view.len()
        );
        // Trees that are seen at all are seen on many rows.
        let seen: Vec<_> = sim.truth.trees_seen(1).collect();
        let seen_many = seen.iter().filter(|t| t.rows_hit >= 12).count();
        assert!(
            seen_many * 10 >= seen.len() * 8,
            "seed {seed}: {seen_many} of {}",
            seen.len()
        );
    }
}

#[test]
fn cluttered_has_more_understorey_than_normal() {
    for seed in 1..=3 {
        let (_, normal) = run(SceneKind::Normal, seed, 1);
        let (_, cluttered) = run(SceneKind::Cluttered, seed, 1);
        let clutter = |t: &Truth| t.counts.shrub + t.counts.leaf;
        assert!(
            clutter(&cluttered.truth) > 2 * clutter(&normal.truth),
            "seed {seed}: {} vs {}",
            clutter(&cluttered.truth),
            clutter(&normal.truth)
        );
    }
}

#[test]
fn occlusion_breaks_some_trunks_into_parts() {
    // Some tree shows a gap of ≥ 3 rows between rows that hit it.
    let broken = (1..=3).any(|seed| {
        let (_, sim) = run(SceneKind::Normal, seed, 1);
        let truth = &sim.truth;
        truth.trees.iter().any(|t| {
            let mut rows: Vec<u32> = truth.tree_points(&sim.scan, t.id).map(|p| p.row).collect();
            rows.dedup();
            rows.windows(2).any(|w| w[1] - w[0] >= 3)
        })
    });
    assert!(broken);
}

#[test]
fn shrubs_and_leaves_stand_in_front_of_trunks() {
    // In a row, a shrub or leaf return right next to (±1 column) a trunk return and
    // nearer than it: the trunk's silhouette is cut by understorey in front of it.
    for kind in [SceneKind::Normal, SceneKind::Cluttered] {
        let (_, sim) = run(kind, 1, 1);
        let mut ids = sim.truth.hit_ids.iter();
        let mut cuts = 0;
        for row in &sim.scan.rows {
            let row_ids: Vec<u32> = ids.by_ref().take(row.points.len()).copied().collect();
            for (k, w) in row.points.windows(2).enumerate() {
                let (a, b) = (row_ids[k], row_ids[k + 1]);
                let near_clutter =
                    |c: u32, t: u32, pc: &trunkline::scan::Point, pt: &trunkline::scan::Point| {
                        (c == hit::SHRUB || c == hit::LEAF)
                            && hit::is_tree(t)
                            && pc.range_sq() < pt.range_sq()
                    };
                if w[1].column == w[0].column + 1
                    && (near_clutter(a, b, &w[0], &w[1]) || near_clutter(b, a, &w[1], &w[0]))
                {
                    cuts += 1;
                }
            }
        }
        assert!(cuts >= 5, "{kind}: {cuts} occlusion edges");
    }
}

#[test]
fn scenes_follow_their_parameters() {
    let mut forms = std::collections::HashSet::new();
    for kind in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped] {
        for seed in 0..4 {
            let scene = generate_scene(kind, seed);
            let p = &scene.params;
            assert!(
                scene.trees.len() >= 15,
                "{kind} {seed}: {} trees",
                scene.trees.len()
            );
            for t in &scene.trees {
                forms.insert(t.form);
                assert!((0.04..=0.45).contains(&t.radius_m));
                let foot = t.pieces[0].bottom_m;
                assert!(foot.x.hypot(foot.y) <= p.max_tree_distance_m);
                assert!((foot.z - scene.ground.height_at(foot.x, foot.y)).abs() < 1e-9);
                for q in &t.pieces {
                    for e in [q.bottom_m, q.top_m] {
                        assert!(
                            e.x.hypot(e.y) >= p.clear_radius_m,
                            "{kind} {seed}: piece in the clear zone"
                        );
                    }
                }
            }
            let slope = scene.ground.slope_rad().to_degrees();
            match kind {
                SceneKind::Sloped => assert!((15.0..=25.0).contains(&slope), "{slope}"),
                _ => assert!(slope.abs() < 1e-9),
            }
            let sensor = pose_on_ground(&scene, 2.0, -3.0, 0.0, 0.0, 0.0)
                .translation
                .vector;
            assert!((sensor.z - scene.ground.height_at(2.0, -3.0) - 1.0).abs() < 1e-12);
        }
    }
    assert_eq!(forms.len(), 4);
}

#[test]
fn noise_options_behave() {
    let scene = generate_scene(SceneKind::Normal, 2);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let clean = simulate(&scene, &nodding(), &pose, &SimOptions::noiseless(), 1).unwrap();
    let noisy = simulate(&scene, &nodding(), &pose, &SimOptions::default(), 1).unwrap();
    let ratio = noisy.scan.point_count() as f64 / clean.scan.point_count() as f64;
    assert!((0.98..=0.995).contains(&ratio), "dropout ratio {ratio}");
    assert!(noisy.truth.counts.mixed > 0 && clean.truth.counts.mixed == 0);
    let again = simulate(&scene, &nodding(), &pose, &SimOptions::noiseless(), 99).unwrap();
    assert_eq!(clean.scan, again.scan);
}

#[test]
fn truth_round_trips_through_json() {
    let (_, sim) = run(SceneKind::Sloped, 5, 6);
    let json = serde_json::to_string(&sim.truth).unwrap();
    let back: Truth = serde_json::from_str(&json).unwrap();
    // serde_json's float parsing may differ in the last bit: compare the rest exactly.
    let t = &sim.truth;
    assert!(
        back.hit_ids == t.hit_ids
            && back.counts == t.counts
            && back.scene_params.kind == t.scene_params.kind
    );
    assert_eq!(back.trees.len(), t.trees.len());
    for (a, b) in back.trees.iter().zip(&t.trees) {
        assert!(
            a.id == b.id
                && a.form == b.form
                && a.rows_hit == b.rows_hit
                && a.points_hit == b.points_hit
        );
        assert!((a.radius_m - b.radius_m).abs() < 1e-12);
        for (p, q) in a.pieces.iter().zip(&b.pieces) {
            assert!(p.role == q.role && (0..3).all(|k| (p.top_m[k] - q.top_m[k]).abs() < 1e-12));
        }
    }
    assert!(json.contains("\"scene_kind\":\"sloped\"") && json.contains("\"form\":\""));
    let pose = back.world_from_sensor.to_isometry();
    assert!((pose.translation.vector.z - 1.0).abs() < 1e-12);
}

#[test]
fn bad_input_is_an_error() {
    let p = SceneParams {
        tree_density_per_100m2: -1.0,
        ..SceneParams::default()
    };
    assert!(matches!(p.validate(), Err(Error::Param { .. })));
    assert!(matches!(
        generate_scene_with(&p, 1),
        Err(Error::Param { .. })
    ));
    for edit in [
        |p: &mut SceneParams| p.radius_min_m = f64::NAN,
        |p: &mut SceneParams| p.radius_max_m = 0.01,
        |p: &mut SceneParams| p.tilted_fraction = 0.9,
        |p: &mut SceneParams| p.clear_radius_m = 40.0,
        |p: &mut SceneParams| p.ground_slope_rad = f64::INFINITY,
        |p: &mut SceneParams| p.shrub_density_per_100m2 = -0.1,
    ] {
        let mut p = SceneParams::default();
        edit(&mut p);
        assert!(generate_scene_with(&p, 1).is_err(), "{p:?}");
    }
    assert!("forest".parse::<SceneKind>().is_err());
    assert_eq!(
        "Cluttered".parse::<SceneKind>().unwrap(),
        SceneKind::Cluttered
    );

    let scene = generate_scene(SceneKind::Normal, 1);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let opts = SimOptions {
        range_noise_m: Some(-0.01),
        ..SimOptions::default()
    };
    assert!(simulate(&scene, &nodding(), &pose, &opts, 1).is_err());
    let opts = SimOptions {
        dropout_probability: 1.5,
        ..SimOptions::default()
    };
    assert!(simulate(&scene, &nodding(), &pose, &opts, 1).is_err());
    let bad_pose = Isometry3::from_parts(
        Translation3::new(f64::NAN, 0.0, 0.0),
        UnitQuaternion::identity(),
    );
    assert!(simulate(&scene, &nodding(), &bad_pose, &SimOptions::default(), 1).is_err());

    // Extreme but valid: an empty forest scans only ground.
    let mut p = SceneParams::for_kind(SceneKind::Sloped);
    p.tree_density_per_100m2 = 0.0;
    p.shrub_density_per_100m2 = 0.0;
    p.stone_density_per_100m2 = 0.0;
    let empty = generate_scene_with(&p, 3).unwrap();
    assert!(empty.trees.is_empty());
    let sim = simulate(
        &empty,
        &nodding(),
        &pose_on_ground(&empty, 0.0, 0.0, 0.0, 0.0, 0.0),
        &SimOptions::default(),
        1,
    )
    .unwrap();
    assert!(sim
        .truth
        .hit_ids
        .iter()
        .all(|&h| h == hit::GROUND || h == hit::MIXED));
}

#[test]
fn pair_cast_equals_two_single_casts() {
    use rand::{Rng, SeedableRng};
    let scene = generate_scene(SceneKind::Cluttered, 4);
    let half_div = 0.075f64.to_radians();
    let index = SceneIndex::with_margin(&scene, 30.0 * half_div.tan() + 1e-3);
    let plain = SceneIndex::new(&scene);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
    let origin = Vec3::new(0.0, 0.0, 1.0);
    let mut hits = 0;
    for _ in 0..20_000 {
        let d = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-0.4..0.3),
        )
        .normalize();
        let b = trunkline::geometry::orthonormal_basis(d).unwrap();
        let a: f64 = rng.random_range(0.0..std::f64::consts::TAU);
        let off = b.u * a.cos() + b.v * a.sin();
        let ray = Ray {
            origin_m: origin,
            direction: d,
        };
        let probe = Ray {
            origin_m: origin,
            direction: (d * half_div.cos() + off * half_div.sin()).normalize(),
        };
        let [h1, h2] = index.cast_pair(&ray, &probe, 30.0);
        assert_eq!(h1, plain.cast(&ray, 30.0));
        assert_eq!(h2, plain.cast(&probe, 30.0));
        hits += h1.is_some_and(|h| h.target != hit::GROUND) as u32;
    }
    assert!(hits > 1000, "{hits}");
}
