//! Extraction speed against LAS decode speed, on the bundled nodding scan.
//!
//! - `extract/normal`: the whole pipeline over rows already in memory, one thread
//!   (a local one-thread rayon pool), points per second;
//! - `extract/normal_cross_lines`: the same with the cross lines on (`[cross]`, our
//!   addition for nodding scanners; off by default);
//! - `las_decode/normal`: reading the same points from an uncompressed LAS 1.4 file in
//!   the page cache (`read_las`, rows included), points per second.
//!
//! Their ratio is the figure of merit: extraction should be no slower than the decode.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::path::Path;
use trunkline::io::{read_las, write_las, ReadOptions};
use trunkline::params::Params;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scans/normal.laz");
    let scan = read_las(&path, &ReadOptions::default())
        .expect("bundled scan")
        .scan;
    let points = scan.point_count() as u64;
    let params = Params::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();

    let mut g = c.benchmark_group("extract");
    g.throughput(Throughput::Elements(points));
    g.bench_function("normal", |b| {
        b.iter(|| pool.install(|| trunkline::trunk::extract(&scan, &params).unwrap()))
    });
    let mut cross = params.clone();
    cross.cross.enabled = true;
    g.bench_function("normal_cross_lines", |b| {
        b.iter(|| pool.install(|| trunkline::trunk::extract(&scan, &cross).unwrap()))
    });
    g.finish();

    let dir = tempfile::tempdir().unwrap();
    let las = dir.path().join("normal.las");
    write_las(&las, &scan).unwrap();
    let mut g = c.benchmark_group("las_decode");
    g.throughput(Throughput::Elements(points));
    g.bench_function("normal", |b| {
        b.iter(|| read_las(&las, &ReadOptions::default()).unwrap())
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30);
    targets = bench
}
criterion_main!(benches);
