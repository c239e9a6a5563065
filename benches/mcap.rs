//! MCAP decode + trunk extraction throughput: a 100-message OS1-64 file of
//! organised PointCloud2 clouds (64 × 1024, NaN = no return, zstd chunks), written here
//! from simulated scans (10 scenes, each sent 10 times).
//!
//! Groups: `messages` (throughput in messages/s) and `points` (points/s), each for
//! decode only, decode + extraction on one thread (the per-core figure; target ≥ 20
//! messages/s, an OS1-64 at 20 Hz in real time), and on all threads.
//!
//! `cargo bench --bench mcap`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::hint::black_box;
use std::path::Path;
use trunkline::io::mcap::{McapReadOptions, McapScanReader, PointCloudMcapWriter};
use trunkline::io::pointcloud2::{pointcloud2_from_scan, CloudEncoding};
use trunkline::params::Params;
use trunkline::scan::{Sensor, SpinningSensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

const MESSAGES: usize = 100;

fn write_file(path: &Path) -> u64 {
    let sensor = Sensor::Spinning(SpinningSensor::os1_64());
    let mut clouds = Vec::new();
    let mut points = 0u64;
    for seed in 1..=10u64 {
        let kind = if seed % 2 == 0 {
            SceneKind::Cluttered
        } else {
            SceneKind::Normal
        };
        let scene = generate_scene(kind, seed);
        let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
        let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed).unwrap();
        points += sim.scan.point_count() as u64;
        clouds.push(sim.scan);
    }
    let mut w = PointCloudMcapWriter::create(path, Some(mcap::Compression::Zstd), None).unwrap();
    for i in 0..MESSAGES {
        let scan = &clouds[i % clouds.len()];
        let c = pointcloud2_from_scan(
            scan,
            &CloudEncoding {
                organised: true,
                stamp_s: 1_700_000_000.0 + i as f64 * 0.1,
                frame_id: "os_sensor".into(),
                ..Default::default()
            },
        );
        w.write_cloud("/ouster/points", &c, false).unwrap();
    }
    w.finish().unwrap();
    points * (MESSAGES / clouds.len()) as u64
}

/// Reads every scan; with `extract`, runs the pipeline on each. Returns trunks found.
fn run(path: &Path, extract: bool) -> usize {
    let params = Params::default();
    let mut trunks = 0;
    for item in McapScanReader::open(path, &McapReadOptions::default()).unwrap() {
        let s = item.unwrap();
        if extract {
            trunks += trunkline::trunk::extract(&s.cloud.scan, &params)
                .unwrap()
                .trunks
                .len();
        } else {
            trunks += s.cloud.scan.rows.len();
        }
    }
    trunks
}

/// Like the CLI: batches of messages extracted in parallel.
fn run_parallel(path: &Path) -> usize {
    use rayon::prelude::*;
    let params = Params::default();
    let mut reader = McapScanReader::open(path, &McapReadOptions::default()).unwrap();
    let batch = 2 * rayon::current_num_threads();
    let mut trunks = 0;
    loop {
        let scans: Vec<_> = reader.by_ref().take(batch).map(|s| s.unwrap()).collect();
        if scans.is_empty() {
            return trunks;
        }
        trunks += scans
            .par_iter()
            .map(|s| {
                trunkline::trunk::extract(&s.cloud.scan, &params)
                    .unwrap()
                    .trunks
                    .len()
            })
            .sum::<usize>();
    }
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("os1_64_100.mcap");
    let points = write_file(&path);
    let size = std::fs::metadata(&path).unwrap().len();
    eprintln!(
        "bench file: {MESSAGES} OS1-64 messages, {points} valid points, {:.1} MB",
        size as f64 / 1e6
    );
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for (group, throughput) in [
        ("messages", Throughput::Elements(MESSAGES as u64)),
        ("points", Throughput::Elements(points)),
    ] {
        let mut g = c.benchmark_group(format!("mcap_os1_64/{group}"));
        g.sample_size(10);
        g.throughput(throughput);
        g.bench_function("decode", |b| b.iter(|| black_box(run(&path, false))));
        g.bench_function("decode_extract_1_thread", |b| {
            b.iter(|| one.install(|| black_box(run(&path, true))))
        });
        g.bench_function("decode_extract_all_threads", |b| {
            b.iter(|| black_box(run_parallel(&path)))
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
