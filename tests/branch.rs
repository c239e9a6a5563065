//! End-to-end tests of the branch module: the `trunkline branch` command on a synthetic
//! pair, and disparity accuracy on Middlebury data when `../shared/data/camera` exists
//! (or `TRUNKLINE_DATA` names it).

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use trunkline::branch::synthetic::texture;
use trunkline::branch::{compute_disparity, score_disparity, DisparityParams, MatchMeasure};
use trunkline::io::{image::load_gray, pfm::load_pfm};

/// Left, right and mask of a textured branch (vertical band, radius 8 px, columns
/// 112–128) at disparity 64 before a wall at 50.
fn write_pair(dir: &Path) -> [PathBuf; 3] {
    let (w, h) = (220u32, 140u32);
    let on = |x: i64| (112..=128).contains(&x);
    let px = |x: i64, y: i64, d_fg: i64, d_bg: i64| -> u8 {
        if on(x + d_fg) {
            (30.0 + 0.8 * texture(1, x + d_fg, y)) as u8
        } else {
            (10.0 + 0.9 * texture(2, x + d_bg, y)) as u8
        }
    };
    let left = image::GrayImage::from_fn(w, h, |x, y| image::Luma([px(x as i64, y as i64, 0, 0)]));
    let right =
        image::GrayImage::from_fn(w, h, |x, y| image::Luma([px(x as i64, y as i64, 64, 50)]));
    let mask = image::GrayImage::from_fn(w, h, |x, y| {
        image::Luma([if on(x as i64) && (10..130).contains(&y) {
            255
        } else {
            0
        }])
    });
    let paths = ["left.png", "right.png", "mask.png"].map(|n| dir.join(n));
    left.save(&paths[0]).unwrap();
    right.save(&paths[1]).unwrap();
    mask.save(&paths[2]).unwrap();
    paths
}

#[test]
fn cli_writes_mesh_disparity_and_json() {
    let dir = tempfile::tempdir().unwrap();
    let [l, r, m] = write_pair(dir.path());
    let (ply, pfm, json) = (
        dir.path().join("b.ply"),
        dir.path().join("d.pfm"),
        dir.path().join("b.json"),
    );
    let out = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .arg("branch")
        .args([&l, &r])
        .arg("--mask")
        .arg(&m)
        .args([
            "--focal",
            "640",
            "--baseline",
            "0.1",
            "--dmin",
            "48",
            "--dmax",
            "96",
            "--window",
            "15",
        ])
        .arg("-o")
        .arg(&ply)
        .arg("--disparity")
        .arg(&pfm)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&ply).unwrap();
    assert!(bytes.starts_with(b"ply\nformat binary_little_endian"));
    let d = load_pfm(&pfm).unwrap();
    assert_eq!((d.width, d.height), (220, 140));
    // The branch centre row 70, column 120: disparity 64 (PFM rows are read back top-down).
    assert!(
        (d.data[70 * 220 + 120] - 64.0).abs() < 0.5,
        "{}",
        d.data[70 * 220 + 120]
    );
    assert!(d.data.iter().any(|v| v.is_infinite()));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("mask 6.6% of the image (given)")
            && stdout.contains("1 skeleton branches")
            && stdout.contains("0 warning(s)"),
        "{stdout}"
    );
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(j["warnings"], serde_json::json!([]));
    assert!(j["mask_otsu"].is_null());
    let branches = j["branches"].as_array().unwrap();
    assert_eq!(branches.len(), 1, "{j}");
    let v = branches[0]["vertices"].as_array().unwrap();
    assert!(v.len() >= 2);
    // Z = f·B/d = 640·0.1/64 = 1 m; radius ≈ 8.5 px · Z/f.
    let z = branches[0]["end_points_m"][0][2].as_f64().unwrap();
    assert!((z - 1.0).abs() < 0.01, "{z}");
    let radius = v[v.len() / 2]["radius_px"].as_f64().unwrap();
    assert!((radius - 8.5).abs() <= 1.0, "{radius}");
    assert_eq!(
        j["mesh"]["vertices"].as_u64().unwrap(),
        24 * j["pieces"].as_array().unwrap().len() as u64
    );
    // OBJ by extension.
    let obj = dir.path().join("b.obj");
    let st = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .arg("branch")
        .args([&l, &r])
        .arg("--mask")
        .arg(&m)
        .args(["--focal", "640", "--baseline", "0.1", "-o"])
        .arg(&obj)
        .status()
        .unwrap();
    assert!(st.success());
    assert!(std::fs::read_to_string(&obj)
        .unwrap()
        .lines()
        .any(|l| l.starts_with("f ")));
}

/// A bright branch band (columns 112–128, disparity 64) on a dark wall (disparity 50).
fn write_bright_pair(dir: &Path) -> [PathBuf; 2] {
    let on = |x: i64| (112..=128).contains(&x);
    let px = |x: i64, y: i64, d_fg: i64, d_bg: i64| -> u8 {
        if on(x + d_fg) {
            (170.0 + 0.3 * texture(1, x + d_fg, y)) as u8
        } else {
            (20.0 + 0.3 * texture(2, x + d_bg, y)) as u8
        }
    };
    let img = |d_fg, d_bg| {
        image::GrayImage::from_fn(220, 140, |x, y| {
            image::Luma([px(x as i64, y as i64, d_fg, d_bg)])
        })
    };
    let paths = ["bl.png", "br.png"].map(|n| dir.join(n));
    img(0, 0).save(&paths[0]).unwrap();
    img(64, 50).save(&paths[1]).unwrap();
    paths
}

fn branch_cli(l: &Path, r: &Path, extra: &[&str], dir: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .arg("branch")
        .args([l, r])
        .args(["--focal", "640", "--baseline", "0.1", "--window", "15"])
        .args(extra)
        .arg("-o")
        .arg(dir.join("m.ply"))
        .arg("--json")
        .arg(dir.join("m.json"))
        .output()
        .unwrap()
}

#[test]
fn otsu_takes_the_smaller_side_as_branch() {
    let dir = tempfile::tempdir().unwrap();
    let [l, r] = write_bright_pair(dir.path());
    let out = branch_cli(&l, &r, &[], dir.path());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("m.json")).unwrap()).unwrap();
    // The band, all 17 × 140 pixels of it, bright side; one branch 1 m away.
    assert_eq!(j["mask_otsu"]["foreground"], "bright", "{}", j["mask_otsu"]);
    assert_eq!(j["mask_px"], 17 * 140);
    assert_eq!(j["branches"].as_array().unwrap().len(), 1);
    let z = j["branches"][0]["end_points_m"][0][2].as_f64().unwrap();
    assert!((z - 1.0).abs() < 0.01, "{z}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("bright side"));
    // Forcing the other side makes the wall the "branch".
    let dark = branch_cli(&l, &r, &["--foreground", "dark"], dir.path());
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("m.json")).unwrap()).unwrap();
    assert!(dark.status.success());
    assert_eq!(j["mask_px"], 220 * 140 - 17 * 140);
}

#[test]
fn doubtful_models_warn_and_empty_ones_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let [l, r, _] = write_pair(dir.path());
    // No mask: Otsu cuts the texture into specks.
    let out = branch_cli(&l, &r, &[], dir.path());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning: branch: the mask is fragmented"),
        "{stderr}"
    );
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("m.json")).unwrap()).unwrap();
    assert_eq!(j["warnings"][0]["kind"], "fragmented", "{}", j["warnings"]);
    assert!(j["warnings"][0]["median_px"].as_u64().unwrap() < 15);
    // The same image twice: nothing lies at disparity 48–96, so no branch has a depth.
    let (ply, json) = (dir.path().join("e.ply"), dir.path().join("e.json"));
    let out = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .arg("branch")
        .args([&l, &l])
        .args([
            "--focal",
            "640",
            "--baseline",
            "0.1",
            "--foreground",
            "bright",
        ])
        .arg("-o")
        .arg(&ply)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("no branch could be placed in 3D") && stderr.contains("nothing written"),
        "{stderr}"
    );
    assert!(!ply.exists() && !json.exists());
}

#[test]
fn cli_bad_input_is_one_line_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let [l, _, m] = write_pair(dir.path());
    let small = dir.path().join("small.png");
    image::GrayImage::new(100, 50).save(&small).unwrap();
    let ply = dir.path().join("b.ply");
    let run = |extra: &[&str], right: &Path| {
        Command::new(env!("CARGO_BIN_EXE_trunkline"))
            .arg("branch")
            .args([l.as_path(), right])
            .arg("--mask")
            .arg(&m)
            .args(["--focal", "640", "--baseline", "0.1", "-o"])
            .arg(&ply)
            .args(extra)
            .output()
            .unwrap()
    };
    for (extra, right, want) in [
        (&[][..], small.as_path(), "220×140"),
        (&["--dmin", "96", "--dmax", "48"][..], l.as_path(), "d_min"),
        (&["--window", "14"][..], l.as_path(), "window"),
        (
            &["--window", "181", "--dmin", "0", "--dmax", "8"][..],
            l.as_path(),
            "larger than",
        ),
    ] {
        let out = run(extra, right);
        assert_eq!(out.status.code(), Some(2), "{extra:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(want), "{extra:?}: {err}");
    }
    // Empty mask.
    let empty = dir.path().join("empty.png");
    image::GrayImage::new(220, 140).save(&empty).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .arg("branch")
        .args([&l, &l])
        .arg("--mask")
        .arg(&empty)
        .args(["--focal", "640", "--baseline", "0.1", "-o"])
        .arg(&ply)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no foreground"));
    assert!(!ply.exists(), "no output on error");
}

fn camera_data(test: &str) -> Option<PathBuf> {
    support::shared_data("camera", "aloe_half/left.png", test)
}

/// Peer figures on aloe_half, GT ∈ [48, 96]: OpenCV StereoBM block 15 — density 0.715,
/// bad2 4.36 %. Goal: bad2 at or below at equal or higher density.
#[test]
fn middlebury_accuracy_meets_the_stereobm_goal() {
    let Some(data) = camera_data("middlebury_accuracy_meets_the_stereobm_goal") else {
        return;
    };
    let aloe = data.join("aloe_half");
    let (l, r) = (
        load_gray(&aloe.join("left.png")).unwrap(),
        load_gray(&aloe.join("right.png")).unwrap(),
    );
    let gt: Vec<f32> = load_gray(&aloe.join("disp1.png"))
        .unwrap()
        .as_raw()
        .iter()
        .map(|&v| v as f32 / 2.0)
        .collect();
    let score = |p: &DisparityParams| {
        score_disparity(&compute_disparity(&l, &r, p).unwrap(), &gt, 48.0, 96.0).unwrap()
    };
    // SAD on the x-Sobel prefiltered pair (the defaults otherwise) beats StereoBM.
    let sad = score(&DisparityParams {
        measure: MatchMeasure::Sad,
        ..Default::default()
    });
    assert!(sad.bad2_pct <= 4.36 && sad.density >= 0.715, "SAD {sad:?}");
    // NCC (the paper's measure, the default) ties it: within 0.1 point of bad2 and 0.005 of density.
    let ncc = score(&DisparityParams::default());
    assert!(ncc.bad2_pct <= 4.46 && ncc.density >= 0.71, "NCC {ncc:?}");
    // The paper's NCC on grey values, for the record: far more edge-fattening errors.
    let raw = score(&DisparityParams {
        prefilter_cap: None,
        ..Default::default()
    });
    assert!(raw.bad2_pct > ncc.bad2_pct, "raw {raw:?}");
    // Jadeplant quarter size, range [5, 149] from its calib.txt (vmin 5, vmax 149).
    let jade = data.join("mb2014_Q/Jadeplant");
    let (l, r) = (
        load_gray(&jade.join("im0.png")).unwrap(),
        load_gray(&jade.join("im1.png")).unwrap(),
    );
    let gt = load_pfm(&jade.join("disp0GT.pfm")).unwrap().data;
    let p = DisparityParams {
        d_min: 5,
        d_max: 149,
        ..Default::default()
    };
    let s = score_disparity(&compute_disparity(&l, &r, &p).unwrap(), &gt, 5.0, 149.0).unwrap();
    assert!(s.density > 0.3 && s.bad2_pct < 12.0, "Jadeplant {s:?}");
}

#[test]
fn middlebury_calib_gives_depth_with_the_disparity_offset() {
    let dir = tempfile::tempdir().unwrap();
    let [l, r, m] = write_pair(dir.path());
    // f = 640 px, B = 100 mm, doffs 16 px: Z = 640 · 0.1 / (64 + 16) = 0.8 m.
    let calib = dir.path().join("calib.txt");
    std::fs::write(
        &calib,
        "cam0=[640 0 109.5; 0 640 69.5; 0 0 1]\ncam1=[640 0 125.5; 0 640 69.5; 0 0 1]\n\
         doffs=16\nbaseline=100\nwidth=220\nheight=140\nndisp=128\nvmin=48\nvmax=96\n",
    )
    .unwrap();
    let out = branch_cli(
        &l,
        &r,
        &[
            "--calib",
            calib.to_str().unwrap(),
            "--mask",
            m.to_str().unwrap(),
        ][..],
        dir.path(),
    );
    // branch_cli passes --focal 640 --baseline 0.1 too: the same values as the file.
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("m.json")).unwrap()).unwrap();
    assert_eq!(j["camera"]["doffs_px"], 16.0);
    assert_eq!(j["params"]["disparity"]["d_min"], 48);
    let z = j["branches"][0]["end_points_m"][0][2].as_f64().unwrap();
    assert!((z - 0.8).abs() < 0.01, "{z}");
    // A malformed file is named with its fault.
    std::fs::write(&calib, "cam0=[640 0 1; 0 640 1]\n").unwrap();
    let out = branch_cli(
        &l,
        &r,
        &["--calib", calib.to_str().unwrap()][..],
        dir.path(),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("calib.txt") && err.contains("cam0"), "{err}");
}

#[test]
fn jadeplant_depths_match_its_ground_truth() {
    let Some(data) = camera_data("jadeplant_depths_match_its_ground_truth") else {
        return;
    };
    let jade = data.join("mb2014_Q/Jadeplant");
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("j.json");
    let out = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .arg("branch")
        .args([jade.join("im0.png"), jade.join("im1.png")])
        .arg("--calib")
        .arg(jade.join("calib.txt"))
        .arg("-o")
        .arg(dir.path().join("j.ply"))
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let gt = load_pfm(&jade.join("disp0GT.pfm")).unwrap();
    let c = &j["camera"];
    let (f, b, doffs) = (
        c["focal_px"].as_f64().unwrap(),
        c["baseline_m"].as_f64().unwrap(),
        c["doffs_px"].as_f64().unwrap(),
    );
    let mut errs: Vec<f64> = Vec::new();
    for br in j["branches"].as_array().unwrap() {
        for v in br["vertices"].as_array().unwrap() {
            let Some(z) = v["point_m"][2].as_f64() else {
                continue;
            };
            let (u, row) = (
                v["u_px"].as_f64().unwrap().round() as usize,
                v["v_px"].as_f64().unwrap().round() as usize,
            );
            let g = gt.data[row * gt.width + u] as f64;
            if g.is_finite() {
                let z_gt = f * b / (g + doffs);
                errs.push((z - z_gt).abs() / z_gt);
            }
        }
    }
    errs.sort_by(f64::total_cmp);
    let within = errs.iter().filter(|&&e| e < 0.02).count() as f64 / errs.len() as f64;
    eprintln!(
        "Jadeplant: {} vertices, median depth error {:.3} %, {:.3} within 2 %",
        errs.len(),
        100.0 * errs[errs.len() / 2],
        within
    );
    // Measured: 1,860 vertices, median 0.06 %, 0.898 within 2 %.
    assert!(errs.len() > 1500 && errs[errs.len() / 2] < 0.002 && within > 0.88);
}
