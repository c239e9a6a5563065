//! Test support shared by the integration tests: finding the data folder that sits beside
//! a checkout (`../shared/data`), and skipping visibly when it is absent.
//!
//! A test that needs that data calls [`shared_data`]. Without the folder it prints
//! `SKIPPED: …` with the reason and the test returns. With `TRUNKLINE_REQUIRE_SHARED_DATA=1`
//! (CI sets it when the folder exists), a missing file is a failure instead of a skip, so
//! CI cannot pass by skipping a test whose data is there.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// `../shared/data/<sub>` (or `$TRUNKLINE_DATA/<sub>`) when `probe` exists inside it;
/// otherwise prints why the calling test skips and returns `None`, or panics when
/// `TRUNKLINE_REQUIRE_SHARED_DATA` is set.
pub fn shared_data(sub: &str, probe: &str, test: &str) -> Option<PathBuf> {
    let root = std::env::var_os("TRUNKLINE_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    let dir = root.join(sub);
    if dir.join(probe).exists() {
        return Some(dir);
    }
    let why = format!(
        "{test}: {} not found (set TRUNKLINE_DATA to the data folder)",
        dir.join(probe).display()
    );
    if std::env::var_os("TRUNKLINE_REQUIRE_SHARED_DATA").is_some_and(|v| v == "1") {
        panic!("required data missing: {why}");
    }
    eprintln!("SKIPPED: {why}");
    None
}

/// Writes `xyz` as a LAS 1.4 file of plain points (point format 6, 0.1 mm scale, no row,
/// column or ring): a cloud without a single viewpoint's rows.
pub fn write_plain_las(path: &Path, xyz: &[[f64; 3]]) {
    write_plain_las_with(path, xyz, 1e-4, [0.0; 3]);
}

/// [`write_plain_las`] with the given scale and offsets (metres), as geo-referenced
/// files store large coordinates.
pub fn write_plain_las_with(path: &Path, xyz: &[[f64; 3]], scale: f64, offset_m: [f64; 3]) {
    let mut builder = las::Builder::from((1, 4));
    builder.point_format = las::point::Format::new(6).unwrap();
    let t = |offset| las::Transform { scale, offset };
    builder.transforms = las::Vector {
        x: t(offset_m[0]),
        y: t(offset_m[1]),
        z: t(offset_m[2]),
    };
    let mut w = las::Writer::from_path(path, builder.into_header().unwrap()).unwrap();
    for p in xyz {
        w.write_point(las::Point {
            x: p[0],
            y: p[1],
            z: p[2],
            gps_time: Some(0.0),
            ..Default::default()
        })
        .unwrap();
    }
    w.close().unwrap();
}

use trunkline::sim::Scene;

/// A plot of radius 9 m on a 25° slope, dense enough for ~15 stems.
pub fn slope_plot(seed: u64) -> Scene {
    trunkline::sim::slope_plot(seed, 25.0).unwrap()
}

/// `n` nodding scans (1 to 5): the plot centre, then four stations 5.5 m around it,
/// each with its own heading; points merged in world coordinates.
pub fn submap(scene: &Scene, n: usize) -> Vec<[f64; 3]> {
    trunkline::sim::merge_stations(scene, n).unwrap()
}

/// A merged 4-scan submap of [`slope_plot`]`(2)` written as a plain LAS/LAZ cloud.
pub fn write_merged_plot(path: &Path) {
    write_plain_las(path, &submap(&slope_plot(2), 4));
}
