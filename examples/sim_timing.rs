//! Scratch timing: median of repeated nodding scans per scene kind, with and without noise.
use std::time::Instant;
use trunkline::scan::{NoddingSensor, Sensor, SpinningSensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn median_ms(mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..9)
        .map(|_| {
            let t0 = Instant::now();
            f();
            t0.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[4]
}

fn main() {
    let nodding = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let vlp = Sensor::Spinning(SpinningSensor::vlp16());
    for kind in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped] {
        for seed in [1u64, 2, 3] {
            let scene = generate_scene(kind, seed);
            let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
            let noisy = SimOptions::default();
            let clean = SimOptions::noiseless();
            let t_noisy = median_ms(|| drop(simulate(&scene, &nodding, &pose, &noisy, seed)));
            let t_clean = median_ms(|| drop(simulate(&scene, &nodding, &pose, &clean, seed)));
            let t_vlp = median_ms(|| drop(simulate(&scene, &vlp, &pose, &noisy, seed)));
            let sim = simulate(&scene, &nodding, &pose, &noisy, seed).unwrap();
            println!(
                "{kind:9} seed {seed}: nodding {t_noisy:5.1} ms (noiseless {t_clean:5.1}), vlp16 {t_vlp:4.1} ms | prims {:5} trees {:2} seen {:2} (>=12 rows {:2}) points {:6} {:?}",
                scene.primitives.len(),
                scene.trees.len(),
                sim.truth.trees_seen(1).count(),
                sim.truth.trees_seen(12).count(),
                sim.scan.point_count(),
                sim.truth.counts
            );
        }
    }
}
