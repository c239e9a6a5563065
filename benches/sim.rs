//! Times one simulated nodding scan (194,580 beams) of a normal scene.
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn nodding_scan(c: &mut Criterion) {
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let mut group = c.benchmark_group("sim");
    group.sample_size(20);
    for kind in [SceneKind::Normal, SceneKind::Cluttered] {
        let scene = generate_scene(kind, 1);
        let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
        let opts = SimOptions::default();
        group.bench_function(format!("nodding_{kind}"), |b| {
            b.iter(|| {
                simulate(black_box(&scene), &sensor, &pose, &opts, 1).map(|s| s.scan.point_count())
            })
        });
    }
    group.bench_function("generate_cluttered", |b| {
        b.iter(|| generate_scene(SceneKind::Cluttered, black_box(1)))
    });
    group.finish();
}

criterion_group!(benches, nodding_scan);
criterion_main!(benches);
