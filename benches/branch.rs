//! Branch-module speed: the Aloe-half disparity map (641 × 555, d ∈ [48, 96], 15 × 15
//! NCC) on one thread and on all threads, and Yokoi thinning of the 706 × 706
//! `retina_vessels.png` mask. Without `../shared/data/camera` the inputs are synthetic
//! images of the same sizes.

use criterion::{criterion_group, criterion_main, Criterion};
use image::GrayImage;
use std::path::{Path, PathBuf};
use trunkline::branch::{
    compute_disparity, yokoi_thin, BinaryImage, DisparityParams, MatchMeasure,
};

fn data() -> PathBuf {
    std::env::var_os("TRUNKLINE_CAMERA_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/camera"))
}

fn noise(w: u32, h: u32, shift: i64) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        let x = x as i64 + shift;
        let v = (x.wrapping_mul(73856093) ^ (y as i64).wrapping_mul(19349663)) as u64;
        image::Luma([(v.wrapping_mul(0x9E3779B97F4A7C15) >> 56) as u8])
    })
}

fn aloe() -> (GrayImage, GrayImage) {
    let d = data().join("aloe_half");
    match (
        trunkline::io::image::load_gray(&d.join("left.png")),
        trunkline::io::image::load_gray(&d.join("right.png")),
    ) {
        (Ok(l), Ok(r)) => (l, r),
        _ => {
            eprintln!("aloe_half not found: synthetic 641 × 555 pair");
            (noise(641, 555, 0), noise(641, 555, 70))
        }
    }
}

fn vessels() -> BinaryImage {
    match trunkline::io::image::load_mask(&data().join("retina_vessels.png")) {
        Ok(m) => BinaryImage::from_gray(&m),
        Err(_) => {
            eprintln!("retina_vessels.png not found: synthetic 706 × 706 tree");
            let mut m = BinaryImage::new(706, 706);
            for y in 0..706usize {
                for x in 0..706usize {
                    let (dx, dy) = (x as f64 - 353.0, y as f64 - 353.0);
                    let a = dy.atan2(dx);
                    let spoke = ((a * 12.0).sin().abs() < 0.05)
                        || ((dx * dx + dy * dy).sqrt() % 60.0 < 4.0);
                    m.pixels[y * 706 + x] = spoke && dx.hypot(dy) < 340.0;
                }
            }
            m
        }
    }
}

fn bench(c: &mut Criterion) {
    let (l, r) = aloe();
    let mut g = c.benchmark_group("disparity_aloe_half");
    g.sample_size(20);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for (name, measure) in [("ncc", MatchMeasure::Ncc), ("sad", MatchMeasure::Sad)] {
        let p = DisparityParams {
            measure,
            ..Default::default()
        };
        g.bench_function(format!("{name}_1_thread"), |b| {
            b.iter(|| one.install(|| compute_disparity(&l, &r, &p).unwrap()))
        });
        g.bench_function(format!("{name}_all_threads"), |b| {
            b.iter(|| compute_disparity(&l, &r, &p).unwrap())
        });
    }
    g.finish();
    let m = vessels();
    c.bench_function("yokoi_thin_retina_706", |b| b.iter(|| yokoi_thin(&m)));
}

criterion_group!(benches, bench);
criterion_main!(benches);
