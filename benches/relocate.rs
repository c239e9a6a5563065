//! Global relocalisation: one query (a scan's trunks against the whole map) and the
//! map's index build, for stands of 1, 4 and 16 ha (420 trees per ha).
use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use std::hint::black_box;
use std::time::Duration;
use trunkline::localize::landmarks_from_scan;
use trunkline::localize::relocate::{RelocateParams, Relocator};
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::stand::{inventory, query_pose, stand_scene, InventoryNoise};
use trunkline::sim::{simulate, SceneKind, SimOptions};

fn relocate(c: &mut Criterion) {
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let params = trunkline::params::Params::default();
    let mut group = c.benchmark_group("relocate");
    group
        .measurement_time(Duration::from_secs(4))
        .sample_size(20);
    for ha in [1.0, 4.0, 16.0] {
        let scene = stand_scene(SceneKind::Normal, ha, 77).unwrap();
        let noise = InventoryNoise {
            missing_fraction: 0.05,
            phantom_fraction: 0.02,
            position_sigma_m: 0.05,
            dbh_sigma_m: 0.02,
            offset_m: [500_000.0, 5_000_000.0],
            ..InventoryNoise::default()
        };
        let (map, _) = inventory(&scene, &noise, 1);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let pose = query_pose(&scene, &mut rng, 40.0, 8f64.to_radians());
        let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), 1).unwrap();
        let ex = trunkline::trunk::extract(&sim.scan, &params).unwrap();
        let landmarks = landmarks_from_scan(&sim.scan, &ex.trunks);
        let reloc = Relocator::new(&map, RelocateParams::default()).unwrap();
        let r = reloc.locate(&landmarks).unwrap();
        assert!(r.is_confident(), "{ha} ha");
        let t0 = std::time::Instant::now();
        reloc.locate(&landmarks).unwrap();
        eprintln!(
            "{ha} ha: {} trunks, {} votes cast, {} inliers, {:.1} ms",
            landmarks.len(),
            r.votes_cast,
            r.inliers(),
            t0.elapsed().as_secs_f64() * 1e3
        );
        let name = format!(
            "{ha}ha_{}trees_{}triangles",
            map.len(),
            reloc.triangle_count()
        );
        group.bench_function(format!("query_{name}"), |b| {
            b.iter(|| reloc.locate(black_box(&landmarks)).unwrap())
        });
        group.bench_function(format!("index_{name}"), |b| {
            b.iter(|| Relocator::new(black_box(&map), RelocateParams::default()).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, relocate);
criterion_main!(benches);
