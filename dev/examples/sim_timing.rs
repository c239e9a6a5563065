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

/// Process CPU time (user + system, all threads), ms, from /proc (Linux; 0 elsewhere).
fn cpu_ms() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let fields: Vec<&str> = stat.rsplit(") ").next().unwrap_or("").split(' ').collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (ticks(11) + ticks(12)) * 10.0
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
            let c0 = cpu_ms();
            let t_noisy = median_ms(|| drop(simulate(&scene, &nodding, &pose, &noisy, seed)));
            let cpu_noisy = (cpu_ms() - c0) / 9.0;
            let t_clean = median_ms(|| drop(simulate(&scene, &nodding, &pose, &clean, seed)));
            let t_vlp = median_ms(|| drop(simulate(&scene, &vlp, &pose, &noisy, seed)));
            let sim = simulate(&scene, &nodding, &pose, &noisy, seed).unwrap();
            println!(
                "{kind:9} seed {seed}: nodding {t_noisy:5.1} ms wall, {cpu_noisy:5.1} ms CPU (noiseless {t_clean:5.1}), vlp16 {t_vlp:4.1} ms | prims {:5} trees {:2} seen {:2} (>=12 rows {:2}) points {:6} {:?}",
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
