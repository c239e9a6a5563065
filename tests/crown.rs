//! Crown module end to end: a synthetic canopy rendered from two known positions, bad
//! input, the CLI, and (when the shared data folder is present) the real images.

mod support;

use std::path::{Path, PathBuf};
use std::process::Command;
use trunkline::crown::synthetic::{CanopyScene, RenderedPair};
use trunkline::crown::{reconstruct, CrownParams, CrownReconstruction, StereoRig};

const W: u32 = 160;
const H: u32 = 160;

fn rig() -> StereoRig {
    // Flight along v as in Xu et al. eq. 13: 2 m between the shots, 30–40 px disparity.
    StereoRig {
        fu_px: 600.0,
        fv_px: 600.0,
        u0_px: 80.0,
        v0_px: 80.0,
        tx_m: 0.0,
        ty_m: 2.0,
    }
}

fn params() -> CrownParams {
    let mut p = CrownParams::default();
    p.matching.disparity_min_px = 20;
    p.matching.disparity_max_px = 50;
    p
}

fn scene() -> (CanopyScene, RenderedPair) {
    let s = CanopyScene::example();
    let pair = s.render(&rig(), W, H);
    (s, pair)
}

fn run(pair: &RenderedPair) -> CrownReconstruction {
    reconstruct(&pair.image1, &pair.image2, None, &rig(), &params()).unwrap()
}

#[test]
fn synthetic_canopy_matches_depths_and_model() {
    let (s, pair) = scene();
    let r = run(&pair);
    let rig = rig();
    assert!(
        r.regions.regions.len() > 80,
        "feature points found: {}",
        r.regions.regions.len()
    );
    assert!(
        r.accepted.len() > 40,
        "accepted matches: {}",
        r.accepted.len()
    );
    let mut within_1px = 0;
    let mut depth_ok = 0;
    for m in &r.accepted {
        let z = s.depth1_at(&rig, m.u1, m.v1);
        let d_true = rig.fv_px * rig.ty_m / z;
        if (m.disparity_px - d_true).abs() <= 1.0 {
            within_1px += 1;
        }
    }
    for p in &r.points {
        let m = r
            .accepted
            .iter()
            .find(|m| m.region_id == p.region_id)
            .unwrap();
        let z = s.depth1_at(&rig, m.u1, m.v1);
        if (p.camera_m.z - z).abs() <= 0.02 * z {
            depth_ok += 1;
        }
    }
    let n = r.accepted.len() as f64;
    let share = within_1px as f64 / n;
    let depth_share = depth_ok as f64 / r.points.len() as f64;
    eprintln!(
        "synthetic: {} regions, {} accepted, {:.3} within 1 px, {:.3} of depths within 2 %, En {:?}",
        r.regions.regions.len(),
        r.accepted.len(),
        share,
        depth_share,
        r.registration_error_px
    );
    assert!(share >= 0.9, "share within 1 px: {share}");
    assert!(
        depth_share >= 0.9,
        "share of depths within 2 %: {depth_share}"
    );
    // Skeleton and model: the depth limit of the papers is reached and not exceeded.
    assert_eq!(r.skeleton.max_depth, 4);
    assert!(r.skeleton.trunks.iter().all(|t| t.depth <= 4));
    assert!(
        (r.skeleton.height_m - (r.points_tree_m.iter().map(|p| p.z).fold(f64::MIN, f64::max)))
            .abs()
            < 1e-9
    );
    assert!(!r.model.mesh.is_empty());
    assert!(r.model.lsystem.starts_with("!(") && r.model.lsystem.contains('['));
    assert!(r.registration_error_px.is_some());
}

/// The papers' matching alone (no cross-check, boxes up to 31 × 31): measured 0.895 of
/// the matches within 1 px (the misses sit at crown edges, occluded in image 2), against
/// 1.000 with the defaults. Guarded at 0.85 so that a regression shows.
#[test]
fn synthetic_canopy_with_the_papers_matching_only() {
    let (s, pair) = scene();
    let rig = rig();
    let mut p = params();
    p.matching.cross_check_px = None;
    p.matching.window_half_max_px = 15;
    let r = reconstruct(&pair.image1, &pair.image2, None, &rig, &p).unwrap();
    let ok = r
        .accepted
        .iter()
        .filter(|m| {
            (m.disparity_px - rig.fv_px * rig.ty_m / s.depth1_at(&rig, m.u1, m.v1)).abs() <= 1.0
        })
        .count();
    let share = ok as f64 / r.accepted.len() as f64;
    eprintln!(
        "synthetic, papers' matching only: {} accepted, {share:.3} within 1 px",
        r.accepted.len()
    );
    assert!(r.accepted.len() > 40 && share >= 0.85, "{share}");
}

#[test]
fn bad_input_gives_clear_errors() {
    let (_, pair) = scene();
    let rig = rig();
    let p = params();
    let small = image::RgbImage::new(W - 1, H);
    let e = reconstruct(&pair.image1, &small, None, &rig, &p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("differ in size"), "{e}");
    let black = image::GrayImage::new(W, H);
    let e = reconstruct(&pair.image1, &pair.image2, Some(&black), &rig, &p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no foreground"), "{e}");
    for k in [0.0, 1.5, -1.0] {
        let mut q = p.clone();
        q.matching.ratio_max = k;
        let e = reconstruct(&pair.image1, &pair.image2, None, &rig, &q)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ratio_max"), "{e}");
    }
    let zero_f = StereoRig { fu_px: 0.0, ..rig };
    let e = reconstruct(&pair.image1, &pair.image2, None, &zero_f, &p)
        .unwrap_err()
        .to_string();
    assert!(e.contains("focal length"), "{e}");
    // A flat pair has no feature to match: an error, not a panic.
    let flat = image::RgbImage::from_pixel(W, H, image::Rgb([30, 90, 30]));
    assert!(reconstruct(&flat, &flat, None, &rig, &p).is_err());
    let e = trunkline::io::image::load_rgb(Path::new("/nonexistent/left.png"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("left.png"), "{e}");
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
}

#[test]
fn cli_end_to_end() {
    let (_, pair) = scene();
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = (dir.path().join("l.png"), dir.path().join("r.png"));
    pair.image1.save(&l).unwrap();
    pair.image2.save(&r).unwrap();
    let (ply, json) = (dir.path().join("model.ply"), dir.path().join("out.json"));
    let geo_f = |fu: &'static str| {
        [
            "--fu", fu, "--fv", "600", "--u0", "80", "--v0", "80", "--tx", "0", "--ty", "2",
            "--dmin", "20", "--dmax", "50",
        ]
    };
    let geo = geo_f("600");
    let out = bin()
        .arg("crown")
        .args([&l, &r])
        .args(geo)
        .arg("-o")
        .arg(&ply)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read(&ply).unwrap();
    assert!(text.starts_with(b"ply\n"));
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("limbs (depth ≤ 4)")
            && String::from_utf8_lossy(&out.stdout).contains("0 warning(s)")
            && out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let m = &doc["matches"][0];
    for k in ["u1", "v1", "u2", "v2", "score", "ratio"] {
        assert!(m[k].is_number(), "match field {k}: {m}");
    }
    assert_eq!(m.as_object().unwrap().len(), 6);
    let reg = &doc["regions"][0];
    assert!(
        reg["id"].is_number()
            && reg["centroid"].as_array().unwrap().len() == 2
            && reg["pixels"].is_number()
    );
    assert!(doc["En"].is_number());
    assert!(doc["points"].as_array().unwrap().len() > 10);
    let t = &doc["skeleton"]["limbs"][1];
    assert!(
        t["parent"].is_number()
            && t["depth"].is_number()
            && t["start"].is_array()
            && t["end"].is_array()
    );
    assert!(doc["skeleton"]["limbs"][0]["parent"].is_null());
    assert_eq!(doc["warnings"], serde_json::json!([]));

    // Doubtful pairs: the first image against itself mirrored (unrelated content), and
    // against itself (nothing correlates at the 20–50 px searched).
    let mirrored = dir.path().join("mirrored.png");
    image::imageops::flip_horizontal(&pair.image1)
        .save(&mirrored)
        .unwrap();
    for (second, kind) in [(&mirrored, "weak_correlation"), (&l, "weak_correlation")] {
        let out = bin()
            .arg("crown")
            .args([&l, second])
            .args(geo)
            .arg("-o")
            .arg(&ply)
            .arg("--json")
            .arg(&json)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{err}");
        let doc: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
        let kinds: Vec<&str> = doc["warnings"]
            .as_array()
            .unwrap()
            .iter()
            .filter_map(|w| w["kind"].as_str())
            .collect();
        assert!(kinds.contains(&kind), "{kind}: {kinds:?} / {err}");
        assert!(err.contains("warning: crown:"), "{err}");
    }

    // Errors: one line, exit code 2, nothing written.
    let bad_ply = dir.path().join("bad.ply");
    let (ls, rs) = (l.display().to_string(), r.display().to_string());
    let missing = dir.path().join("missing.png").display().to_string();
    let cases: Vec<(Vec<String>, &str, &str)> = vec![
        (vec![missing, rs.clone()], "600", "missing.png"),
        (
            vec![ls.clone(), rs.clone(), "--ratio".into(), "1.2".into()],
            "600",
            "ratio_max",
        ),
        (vec![ls.clone(), rs.clone()], "0", "focal length"),
        (
            vec![
                ls.clone(),
                rs.clone(),
                "--mask".into(),
                dir.path().join("black.png").display().to_string(),
            ],
            "600",
            "no foreground",
        ),
    ];
    image::GrayImage::new(W, H)
        .save(dir.path().join("black.png"))
        .unwrap();
    for (args, fu, want) in cases {
        let mut c = bin();
        c.arg("crown").args(&args[..2]).args(geo_f(fu));
        c.args(&args[2..]).arg("-o").arg(&bad_ply);
        let out = c.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(want) && err.trim().lines().count() == 1,
            "{err}"
        );
        assert!(!bad_ply.exists());
    }
}

/// The shared camera data, when this checkout sits beside it.
fn camera_data(test: &str) -> Option<PathBuf> {
    support::shared_data("camera", "mb2006_third/Aloe/view1.png", test)
}

#[test]
fn middlebury_aloe_when_available() {
    let Some(dir) = camera_data("middlebury_aloe_when_available") else {
        return;
    };
    let d = dir.join("mb2006_third/Aloe");
    let load = |n: &str| trunkline::io::image::load_rgb(&d.join(n)).unwrap();
    let gt = trunkline::io::image::load_gray(&d.join("disp1.png")).unwrap();
    let rig = StereoRig {
        fu_px: 1.0,
        fv_px: 1.0,
        u0_px: 0.0,
        v0_px: 0.0,
        tx_m: -1.0,
        ty_m: 0.0,
    };
    let mut p = CrownParams::default();
    p.matching.disparity_min_px = 10;
    p.matching.disparity_max_px = 75;
    let found =
        trunkline::crown::find_matches(&load("view1.png"), &load("view5.png"), None, &rig, &p)
            .unwrap();
    let acc = found.candidates.accepted(0.91);
    let errs: Vec<f64> = acc
        .iter()
        .filter_map(|m| {
            let g = gt.get_pixel(m.u1.round() as u32, m.v1.round() as u32).0[0];
            (g > 0).then(|| ((m.u1 - m.u2) - f64::from(g) / 3.0).abs())
        })
        .collect();
    let share = errs.iter().filter(|&&e| e <= 1.0).count() as f64 / errs.len() as f64;
    eprintln!("Aloe: {} accepted, {share:.3} within 1 px", acc.len());
    assert!(
        acc.len() > 300 && share > 0.9,
        "{} matches, {share}",
        acc.len()
    );
}
