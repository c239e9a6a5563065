//! The streaming LAS/LAZ reader of the stem pipeline (`stream_las_xyz`, chunk-parallel
//! for LAZ) against the in-memory reader, and on damaged files.

mod support;
use support::write_plain_las;

use trunkline::io::las_points::{read_las_xyz, stream_las_xyz};

/// 230 000 points (five LAZ chunks of 50 000) on a spiral.
fn cloud() -> Vec<[f64; 3]> {
    (0..230_000)
        .map(|k| {
            let a = k as f64 * 0.001;
            [
                3.0 + a.cos() * (1.0 + 0.0001 * k as f64),
                -2.0 + a.sin(),
                0.00001 * k as f64,
            ]
        })
        .collect()
}

fn streamed(path: &std::path::Path, origin: [f64; 3]) -> trunkline::Result<Vec<[f64; 3]>> {
    let mut out = Vec::new();
    stream_las_xyz(path, origin, &mut |b| {
        out.extend_from_slice(b);
        Ok(())
    })?;
    Ok(out)
}

#[test]
fn streamed_points_are_the_points_read_whole_in_their_order() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["plot.laz", "plot.las"] {
        let path = dir.path().join(name);
        write_plain_las(&path, &cloud());
        let origin = [1.0, 2.0, -0.5];
        let (whole, _) = read_las_xyz(&path, origin).unwrap();
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let got = pool.install(|| streamed(&path, origin)).unwrap();
            assert_eq!(got.len(), 230_000);
            assert!(got == whole, "{name}, {threads} threads");
        }
    }
}

#[test]
fn truncated_or_damaged_laz_is_an_error_not_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plot.laz");
    write_plain_las(&path, &cloud());
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.path().join("cut.laz");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = streamed(&cut, [0.0; 3]).unwrap_err().to_string();
    assert!(e.contains("cut.laz"), "{e}");
    // Bytes flipped inside the second chunk: an error naming the file, or points.
    let mut bad = bytes.clone();
    let at = bytes.len() * 2 / 5;
    for b in &mut bad[at..at + 64] {
        *b ^= 0x5a;
    }
    let damaged = dir.path().join("damaged.laz");
    std::fs::write(&damaged, &bad).unwrap();
    match streamed(&damaged, [0.0; 3]) {
        Ok(p) => assert_eq!(p.len(), 230_000),
        Err(e) => assert!(e.to_string().contains("damaged.laz"), "{e}"),
    }
}
