//! Crown module speed: the watershed feature regions (Sobel + open/close + Vincent–Soille
//! watershed + centroids) of a 400 × 400 NEON tile, and the matching of a synthetic pair.
//!
//! The tile is read from the shared data folder (`../shared/data/camera/neon/OSBS_029.png`
//! or `$TRUNKLINE_CAMERA_DATA/neon/OSBS_029.png`); without it a synthetic canopy is used.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use trunkline::crown::regions::{extract_regions, relief};
use trunkline::crown::synthetic::CanopyScene;
use trunkline::crown::watershed::watershed;
use trunkline::crown::{find_matches, CrownParams, StereoRig};

fn tile() -> (String, image::RgbImage) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let found = std::env::var_os("TRUNKLINE_CAMERA_DATA")
        .map(PathBuf::from)
        .into_iter()
        .chain([
            root.join("../shared/data/camera"),
            root.join("../../shared/data/camera"),
        ])
        .map(|d| d.join("neon/OSBS_029.png"))
        .find(|p| p.exists());
    if let Some(p) = found {
        if let Ok(img) = trunkline::io::image::load_rgb(&p) {
            return ("OSBS_029".into(), img);
        }
    }
    let rig = StereoRig {
        fu_px: 1000.0,
        fv_px: 1000.0,
        u0_px: 200.0,
        v0_px: 200.0,
        tx_m: 0.0,
        ty_m: 2.0,
    };
    (
        "synthetic".into(),
        CanopyScene::example().render(&rig, 400, 400).image1,
    )
}

fn bench(c: &mut Criterion) {
    let (name, img) = tile();
    let p = CrownParams::default();
    c.bench_function(&format!("crown/regions_400x400_{name}"), |b| {
        b.iter(|| {
            extract_regions(black_box(&img), None, &p.regions)
                .unwrap()
                .regions
                .len()
        })
    });
    let r = relief(&img, &p.regions);
    c.bench_function(&format!("crown/watershed_only_400x400_{name}"), |b| {
        b.iter(|| {
            watershed(black_box(&r), None, p.regions.connectivity)
                .unwrap()
                .region_count
        })
    });
    c.bench_function(&format!("crown/sobel_open_close_400x400_{name}"), |b| {
        b.iter(|| relief(black_box(&img), &p.regions))
    });

    let rig = StereoRig {
        fu_px: 600.0,
        fv_px: 600.0,
        u0_px: 80.0,
        v0_px: 80.0,
        tx_m: 0.0,
        ty_m: 2.0,
    };
    let pair = CanopyScene::example().render(&rig, 160, 160);
    let mut mp = CrownParams::default();
    mp.matching.disparity_min_px = 20;
    mp.matching.disparity_max_px = 50;
    c.bench_function("crown/regions_and_matching_160x160_synthetic", |b| {
        b.iter(|| {
            find_matches(&pair.image1, &pair.image2, None, &rig, &mp)
                .unwrap()
                .candidates
                .candidates
                .len()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
