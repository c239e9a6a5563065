//! Disparity accuracy of the branch module on Middlebury pairs.
//!
//! `cargo run --release -p trunkline-dev --example branch_eval -- ../shared/data/camera`
//!
//! Prints one table row per (scene, measure): density, bad1 %, bad2 %, MAE on pixels whose
//! ground truth lies in the search range, and the matching time.

use std::path::Path;
use std::time::Instant;
use trunkline::branch::{compute_disparity, score_disparity, DisparityParams, MatchMeasure};
use trunkline::io::{image::load_gray, pfm::load_pfm};

fn main() -> anyhow::Result<()> {
    let data = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "../shared/data/camera".into());
    let data = Path::new(&data);
    println!(
        "{:<22} {:>7} {:>9} {:>8} {:>7} {:>7} {:>8} {:>9}",
        "scene", "measure", "range", "density", "bad1%", "bad2%", "MAE px", "time ms"
    );
    // Aloe, half size: GT = disp1.png / 2, scored where GT ∈ [48, 96].
    let aloe = data.join("aloe_half");
    let (l, r) = (
        load_gray(&aloe.join("left.png"))?,
        load_gray(&aloe.join("right.png"))?,
    );
    let gt: Vec<f32> = load_gray(&aloe.join("disp1.png"))?
        .as_raw()
        .iter()
        .map(|&v| v as f32 / 2.0)
        .collect();
    let base = DisparityParams::default();
    run("aloe_half", &l, &r, &gt, &base)?;
    for measure in [MatchMeasure::Sad, MatchMeasure::Ssd] {
        run(
            "aloe_half",
            &l,
            &r,
            &gt,
            &DisparityParams {
                measure,
                ..base.clone()
            },
        )?;
    }
    run(
        "aloe_half no LR",
        &l,
        &r,
        &gt,
        &DisparityParams {
            left_right_max_diff: None,
            ..base.clone()
        },
    )?;
    run(
        "aloe_half no speckle",
        &l,
        &r,
        &gt,
        &DisparityParams {
            speckle_min_region_px: 0,
            ..base.clone()
        },
    )?;
    run(
        "aloe_half grey (paper)",
        &l,
        &r,
        &gt,
        &DisparityParams {
            prefilter_cap: None,
            ..base.clone()
        },
    )?;
    let paper = DisparityParams {
        prefilter_cap: None,
        speckle_min_region_px: 0,
        left_right_max_diff: None,
        ..base.clone()
    };
    run("aloe_half paper only", &l, &r, &gt, &paper)?;
    // Jadeplant, quarter size: PFM GT (rows bottom-up, inf = unknown); calib vmin 5,
    // vmax 149 at this size, so search [5, 149].
    let jade = data.join("mb2014_Q/Jadeplant");
    let (l, r) = (
        load_gray(&jade.join("im0.png"))?,
        load_gray(&jade.join("im1.png"))?,
    );
    let gt = load_pfm(&jade.join("disp0GT.pfm"))?.data;
    let p = DisparityParams {
        d_min: 5,
        d_max: 149,
        ..base.clone()
    };
    run("Jadeplant_Q", &l, &r, &gt, &p)?;
    run(
        "Jadeplant_Q",
        &l,
        &r,
        &gt,
        &DisparityParams {
            measure: MatchMeasure::Sad,
            ..p.clone()
        },
    )?;
    Ok(())
}

fn run(
    name: &str,
    l: &image::GrayImage,
    r: &image::GrayImage,
    gt: &[f32],
    p: &DisparityParams,
) -> anyhow::Result<()> {
    let t = Instant::now();
    let map = compute_disparity(l, r, p)?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let s = score_disparity(&map, gt, p.d_min as f32, p.d_max as f32)?;
    println!(
        "{:<22} {:>7} {:>9} {:>8.3} {:>7.2} {:>7.2} {:>8.3} {:>9.1}",
        name,
        format!("{:?}", p.measure).to_lowercase(),
        format!("[{},{}]", p.d_min, p.d_max),
        s.density,
        s.bad1_pct,
        s.bad2_pct,
        s.mae_px,
        ms
    );
    if std::env::var_os("BRANCH_EVAL_STATS").is_some() {
        println!("    {:?}", map.stats);
    }
    Ok(())
}
