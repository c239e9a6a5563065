//! Trunk registration per scan pair after extraction (< 1 ms), and the ground
//! feet per scan.
use criterion::{criterion_group, criterion_main, Criterion};
use rand::SeedableRng;
use std::hint::black_box;
use trunkline::localize::simulate::{random_pair_poses, simulate_pair, PairRanges};
use trunkline::localize::{landmarks_from_scan, register, RegisterParams};
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, SceneKind, SimOptions};

fn registration(c: &mut Criterion) {
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let params = trunkline::params::Params::default();
    let rp = RegisterParams::default();
    let mut group = c.benchmark_group("localize");
    for (i, kind) in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped]
        .into_iter()
        .enumerate()
    {
        let scene = generate_scene(kind, 1000 + i as u64);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(77 + i as u64);
        let (pa, pb, _) = random_pair_poses(&scene, &mut rng, &PairRanges::default());
        let pair = simulate_pair(&scene, &sensor, &pa, &pb, &SimOptions::default(), 1).unwrap();
        let ea = trunkline::trunk::extract(&pair.a.scan, &params).unwrap();
        let eb = trunkline::trunk::extract(&pair.b.scan, &params).unwrap();
        let la = landmarks_from_scan(&pair.a.scan, &ea.trunks);
        let lb = landmarks_from_scan(&pair.b.scan, &eb.trunks);
        group.bench_function(format!("register_{kind}_{}x{}", la.len(), lb.len()), |b| {
            b.iter(|| register(black_box(&la), black_box(&lb), &rp).unwrap())
        });
        group.bench_function(format!("ground_feet_{kind}"), |b| {
            b.iter(|| landmarks_from_scan(black_box(&pair.a.scan), &ea.trunks))
        });
    }
    group.finish();
}

criterion_group!(benches, registration);
criterion_main!(benches);
