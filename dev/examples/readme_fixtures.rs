//! Simulated stand-ins for the files the README's examples name, so that every command
//! of the README can be run in order on a fresh clone (`scripts/readme_commands.sh`).
//!
//! `cargo run --release -p trunkline-dev --example readme_fixtures -- DIR` writes into DIR:
//! - `plot.laz`: a registered plot, four nodding stations merged (no rows; multi-view);
//! - `scan.laz`: one nodding scan in file coordinates, the scanner at (5, 5, 1.3);
//! - `a.laz`, `b.laz`: two scans of one scene from poses 1.6 m apart;
//! - `drive.mcap`: six nodding scans along a path, PointCloud2 on `/points`;
//! - `uav1.png`, `uav2.png`: a synthetic canopy seen from two shots 2 m apart;
//! - `left.png`, `right.png`: a bright textured branch before a dark wall (disparities
//!   64 and 50 px);
//! - `im0.png`, `im1.png`, `calib.txt`: the same pair as a Middlebury 2014 scene, with a
//!   disparity offset of 8 px.

use anyhow::{ensure, Context, Result};
use std::path::Path;
use trunkline::branch::synthetic::texture;
use trunkline::crown::synthetic::CanopyScene;
use trunkline::crown::StereoRig;
use trunkline::io::mcap::PointCloudMcapWriter;
use trunkline::io::pointcloud2::{pointcloud2_from_scan, CloudEncoding};
use trunkline::localize::simulate::path_poses;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{
    generate_scene, merge_stations, pose_on_ground, simulate, slope_plot, SceneKind, SimOptions,
};

fn nodding() -> Sensor {
    Sensor::Nodding(NoddingSensor::hokuyo_utm30lx())
}

/// A plain LAZ cloud (point format 0, 0.1 mm scale): no row, no ring, no viewpoint.
fn write_plain_laz(path: &Path, xyz: &[[f64; 3]]) -> Result<()> {
    let mut b = las::Builder::from((1, 2));
    b.point_format = las::point::Format::new(0)?;
    b.point_format.is_compressed = true;
    b.transforms = las::Vector {
        x: las::Transform {
            scale: 1e-4,
            offset: 0.0,
        },
        y: las::Transform {
            scale: 1e-4,
            offset: 0.0,
        },
        z: las::Transform {
            scale: 1e-4,
            offset: 0.0,
        },
    };
    let mut w = las::Writer::from_path(path, b.into_header()?)?;
    for p in xyz {
        w.write_point(las::Point {
            x: p[0],
            y: p[1],
            z: p[2],
            ..Default::default()
        })?;
    }
    w.close()?;
    Ok(())
}

/// A bright textured branch (columns 112–128) at disparity 64 px before a dark wall at
/// 50 px, 220 × 140: fruit-tree rows are imaged against a dark backdrop, so the Otsu mask
/// finds the branch.
fn branch_pair() -> [image::GrayImage; 2] {
    let on = |x: i64| (112..=128).contains(&x);
    let px = |x: i64, y: i64, d_fg: i64, d_bg: i64| -> u8 {
        if on(x + d_fg) {
            (120.0 + 0.5 * texture(1, x + d_fg, y)) as u8
        } else {
            (10.0 + 0.3 * texture(2, x + d_bg, y)) as u8
        }
    };
    let img = |d_fg, d_bg| {
        image::GrayImage::from_fn(220, 140, |x, y| {
            image::Luma([px(x as i64, y as i64, d_fg, d_bg)])
        })
    };
    [img(0, 0), img(64, 50)]
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    ensure!(args.len() == 2, "usage: readme_fixtures DIR");
    let dir = Path::new(&args[1]);
    std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
    let opts = SimOptions::default();

    let plot = slope_plot(2, 25.0)?;
    write_plain_laz(&dir.join("plot.laz"), &merge_stations(&plot, 4)?)?;

    let scene = generate_scene(SceneKind::Normal, 5);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut scan = simulate(&scene, &nodding(), &pose, &opts, 5)?.scan;
    scan.origin_m = [5.0, 5.0, 1.3];
    trunkline::io::write_las(&dir.join("scan.laz"), &scan)?;

    let scene = generate_scene(SceneKind::Normal, 4);
    let pose_a = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let pose_b = pose_on_ground(&scene, 1.5, 0.6, 0.3, 0.0, 0.0);
    for (name, pose, seed) in [("a.laz", pose_a, 40), ("b.laz", pose_b, 41)] {
        let s = simulate(&scene, &nodding(), &pose, &opts, seed)?;
        trunkline::io::write_las(&dir.join(name), &s.scan)?;
    }

    let scene = generate_scene(SceneKind::Normal, 12);
    let poses = path_poses(&scene, 48, 40.0, 1f64.to_radians());
    let mut w =
        PointCloudMcapWriter::create(&dir.join("drive.mcap"), Some(mcap::Compression::Zstd), None)?;
    for (k, pose) in poses[..6].iter().enumerate() {
        let s = simulate(&scene, &nodding(), pose, &opts, k as u64)?;
        let enc = CloudEncoding {
            frame_id: "laser".into(),
            stamp_s: 100.0 + 0.5 * k as f64,
            ..Default::default()
        };
        w.write_cloud("/points", &pointcloud2_from_scan(&s.scan, &enc), false)?;
    }
    w.finish()?;

    let rig = StereoRig {
        fu_px: 600.0,
        fv_px: 600.0,
        u0_px: 80.0,
        v0_px: 80.0,
        tx_m: 0.0,
        ty_m: 2.0,
    };
    let pair = CanopyScene::example().render(&rig, 160, 160);
    pair.image1.save(dir.join("uav1.png"))?;
    pair.image2.save(dir.join("uav2.png"))?;

    let [left, right] = branch_pair();
    left.save(dir.join("left.png"))?;
    right.save(dir.join("right.png"))?;
    // As Middlebury 2014: the right image shifted 8 px right (its principal point 8 px
    // further right), so the images hold disparities 8 px smaller than the true ones
    // (doffs = 8).
    let [im0, im1] = branch_pair();
    im0.save(dir.join("im0.png"))?;
    let mut shifted = image::GrayImage::new(220, 140);
    image::imageops::replace(&mut shifted, &im1, 8, 0);
    shifted.save(dir.join("im1.png"))?;
    std::fs::write(
        dir.join("calib.txt"),
        "cam0=[700 0 110; 0 700 70; 0 0 1]\ncam1=[700 0 118; 0 700 70; 0 0 1]\ndoffs=8\nbaseline=120\nwidth=220\nheight=140\nndisp=96\nvmin=40\nvmax=60\n",
    )?;
    println!("{}: README stand-ins written", dir.display());
    Ok(())
}
