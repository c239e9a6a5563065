//! Evaluates the crown module on real images (not shipped with the crate):
//!
//! - Middlebury 2006 third size Aloe and Flowerpots (`mb2006_third/*/view1.png`,
//!   `view5.png`, GT `disp1.png` / 3): share of accepted matches within 1 and 2 px of the
//!   GT disparity for several ratio thresholds K;
//! - NEON crown tiles (`neon/*.png` + `*.csv` boxes): region counts and the share of crown
//!   boxes holding a region centroid.
//!
//! Usage: `cargo run --release -p trunkline-dev --example crown_eval -- DATA_DIR [--se R] [--disk]
//! [--eight] [--floor G] [--wmin N] [--wmax N] [--cross PX | --no-cross] [--smin S×10]`,
//! DATA_DIR = the `camera/` folder; flags override the defaults. `CROWN_EVAL_DUMP=1`
//! also lists the accepted Middlebury matches more than 1 px off (K ≤ 0.9).

use std::path::Path;
use std::time::Instant;
use trunkline::crown::params::Connectivity;
use trunkline::crown::{find_matches, regions::extract_regions, CrownParams, StereoRig};
use trunkline::imaging::morphology::StructuringElement;
use trunkline::io::image::{load_gray, load_rgb};

const RATIOS: [f64; 5] = [0.8, 0.85, 0.9, 0.91, 0.95];

fn parse_params(args: &[String]) -> CrownParams {
    let mut p = CrownParams::default();
    let mut radius = 1;
    let mut disk = false;
    let mut i = 0;
    let val = |i: usize| {
        args.get(i + 1)
            .and_then(|s| s.parse::<u32>().ok())
            .expect("flag needs a number")
    };
    while i < args.len() {
        match args[i].as_str() {
            "--se" => {
                radius = val(i);
                i += 1;
            }
            "--disk" => disk = true,
            "--eight" => p.regions.connectivity = Connectivity::Eight,
            "--floor" => {
                p.regions.gradient_floor = val(i) as u16;
                i += 1;
            }
            "--wmin" => {
                p.matching.window_half_min_px = val(i);
                i += 1;
            }
            "--wmax" => {
                p.matching.window_half_max_px = val(i);
                i += 1;
            }
            "--cross" => {
                p.matching.cross_check_px = Some(f64::from(val(i)));
                i += 1;
            }
            "--no-cross" => p.matching.cross_check_px = None,
            "--smin" => {
                p.matching.score_min = f64::from(val(i)) / 10.0;
                i += 1;
            }
            other => panic!("unknown flag {other}"),
        }
        i += 1;
    }
    p.regions.structuring_element = if disk {
        StructuringElement::Disk { radius }
    } else {
        StructuringElement::Square { radius }
    };
    p
}

fn middlebury(
    dir: &Path,
    scene: &str,
    base: &CrownParams,
) -> Result<(), Box<dyn std::error::Error>> {
    let d = dir.join("mb2006_third").join(scene);
    let (l, r) = (
        load_rgb(&d.join("view1.png"))?,
        load_rgb(&d.join("view5.png"))?,
    );
    let gt = load_gray(&d.join("disp1.png"))?;
    let known: Vec<f64> = gt
        .as_raw()
        .iter()
        .filter(|&&v| v > 0)
        .map(|&v| f64::from(v) / 3.0)
        .collect();
    let (gmin, gmax) = known
        .iter()
        .fold((f64::MAX, 0f64), |(a, b), &v| (a.min(v), b.max(v)));
    // The papers restrict the search to the disparity range: here the GT's, ±2 px.
    let mut p = base.clone();
    p.matching.disparity_min_px = (gmin.floor() as u32).saturating_sub(2).max(1);
    p.matching.disparity_max_px = gmax.ceil() as u32 + 2;
    p.matching.ratio_max = 1.0;
    // Rectified left → right pair: camera 2 to the right, t₂ = (−B, 0, 0).
    let rig = StereoRig {
        fu_px: 1.0,
        fv_px: 1.0,
        u0_px: 0.0,
        v0_px: 0.0,
        tx_m: -1.0,
        ty_m: 0.0,
    };
    let t = Instant::now();
    let found = find_matches(&l, &r, None, &rig, &p)?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    println!(
        "{scene}: {}×{}, search d ∈ [{}, {}], {} regions, {} candidates, {ms:.0} ms (regions + matching)",
        l.width(),
        l.height(),
        p.matching.disparity_min_px,
        p.matching.disparity_max_px,
        found.regions.regions.len(),
        found.candidates.candidates.len()
    );
    println!(
        "  {:>5} {:>8} {:>8} {:>9} {:>9} {:>9}",
        "K", "accepted", "with GT", "≤1 px", "≤2 px", "En px"
    );
    if std::env::var_os("CROWN_EVAL_DUMP").is_some() {
        for m in found.candidates.accepted(0.9) {
            let g = gt.get_pixel(m.u1.round() as u32, m.v1.round() as u32).0[0];
            let reg = found
                .regions
                .regions
                .iter()
                .find(|r| r.id == m.region_id)
                .unwrap();
            let e = (m.u1 - m.u2) - f64::from(g) / 3.0;
            if g > 0 && e.abs() > 1.0 {
                println!(
                    "    bad: u {:.0} v {:.0} px {} box {}x{} gt {:.1} got {:.1} score {:.2} K {:.2}",
                    m.u1, m.v1, reg.pixel_count, reg.bbox.width(), reg.bbox.height(), f64::from(g) / 3.0, m.u1 - m.u2, m.score, m.ratio
                );
            }
        }
    }
    for k in RATIOS {
        let acc = found.candidates.accepted(k);
        let errs: Vec<f64> = acc
            .iter()
            .filter_map(|m| {
                let g = gt.get_pixel(m.u1.round() as u32, m.v1.round() as u32).0[0];
                (g > 0).then(|| ((m.u1 - m.u2) - f64::from(g) / 3.0).abs())
            })
            .collect();
        let n = errs.len().max(1) as f64;
        let within = |t: f64| errs.iter().filter(|&&e| e <= t).count() as f64 / n;
        let en = trunkline::crown::registration::registration_error(&acc);
        println!(
            "  {k:>5.2} {:>8} {:>8} {:>9.3} {:>9.3} {:>9}",
            acc.len(),
            errs.len(),
            within(1.0),
            within(2.0),
            en.map_or("-".into(), |e| format!("{e:.2}"))
        );
    }
    Ok(())
}

fn neon(dir: &Path, base: &CrownParams) -> Result<(), Box<dyn std::error::Error>> {
    let nd = dir.join("neon");
    let mut tiles: Vec<_> = std::fs::read_dir(&nd)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    tiles.sort();
    println!(
        "NEON tiles: {:>10} {:>8} {:>6} {:>10} {:>14} {:>10}",
        "tile", "regions", "boxes", "with ctr", "ctr per box", "ms"
    );
    for t in tiles {
        let img = load_rgb(&t)?;
        let boxes = read_boxes(&t)?;
        let start = Instant::now();
        let regs = extract_regions(&img, None, &base.regions)?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let inside = |b: &[f64; 4], c: &[f64; 2]| {
            c[0] >= b[0] && c[0] <= b[2] && c[1] >= b[1] && c[1] <= b[3]
        };
        let counts: Vec<usize> = boxes
            .iter()
            .map(|b| {
                regs.regions
                    .iter()
                    .filter(|r| inside(b, &r.centroid_px))
                    .count()
            })
            .collect();
        let with = counts.iter().filter(|&&c| c > 0).count();
        let name = t
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        println!(
            "            {name:>10} {:>8} {:>6} {:>10.3} {:>14.1} {ms:>10.1}",
            regs.regions.len(),
            boxes.len(),
            with as f64 / boxes.len().max(1) as f64,
            counts.iter().sum::<usize>() as f64 / boxes.len().max(1) as f64
        );
        let s = &regs.stats;
        let bins: Vec<String> = s
            .bins
            .iter()
            .map(|b| format!("{}:{:.3}", b.min_px, b.ratio))
            .collect();
        println!(
            "              sizes min {} max {} mean {:.1}; Table-1 classes {}",
            s.min_px,
            s.max_px,
            s.mean_px,
            bins.join(" ")
        );
    }
    Ok(())
}

/// Crown boxes from the `.csv` beside the tile, else from the Pascal VOC `.xml`.
fn read_boxes(tile: &Path) -> Result<Vec<[f64; 4]>, Box<dyn std::error::Error>> {
    let csv = tile.with_extension("csv");
    if csv.exists() {
        let text = std::fs::read_to_string(csv)?;
        return Ok(text
            .lines()
            .skip(1)
            .filter_map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                let n = |i: usize| f.get(i)?.trim().parse::<f64>().ok();
                Some([n(1)?, n(2)?, n(3)?, n(4)?])
            })
            .collect());
    }
    let text = std::fs::read_to_string(tile.with_extension("xml"))?;
    let tag = |s: &str, t: &str| -> Option<f64> {
        let a = s.find(&format!("<{t}>"))? + t.len() + 2;
        let b = s[a..].find(&format!("</{t}>"))? + a;
        s[a..b].trim().parse().ok()
    };
    Ok(text
        .split("<bndbox>")
        .skip(1)
        .filter_map(|b| {
            Some([
                tag(b, "xmin")?,
                tag(b, "ymin")?,
                tag(b, "xmax")?,
                tag(b, "ymax")?,
            ])
        })
        .collect())
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(dir) = args.first() else {
        eprintln!("usage: crown_eval DATA_DIR [--se R] [--disk] [--eight] [--floor G] [--wmin N] [--wmax N]");
        std::process::exit(2);
    };
    let p = parse_params(&args[1..]);
    println!(
        "parameters: {:?}, window half {}..={}",
        p.regions, p.matching.window_half_min_px, p.matching.window_half_max_px
    );
    let dir = Path::new(dir);
    for scene in ["Aloe", "Flowerpots"] {
        if let Err(e) = middlebury(dir, scene, &p) {
            eprintln!("{scene}: {e}");
        }
    }
    if let Err(e) = neon(dir, &p) {
        eprintln!("neon: {e}");
    }
}
