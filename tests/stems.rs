//! The multi-view stem pipeline against simulated ground truth: merged submaps of
//! several scans from different poses (sensor-free world coordinates) over a slope.

mod support;
use support::{slope_plot as plot, submap, write_plain_las, write_plain_las_with};

use trunkline::geometry::Vec3;
use trunkline::sim::{pose_on_ground, PieceRole, Scene};
use trunkline::stems::{detect_multiview, extract_stems, StemParams};

/// Axis point and radius of the main stem at `z_m`.
fn stem_at(scene: &Scene, id: usize, z_m: f64) -> Option<(Vec3, f64)> {
    let t = &scene.trees[id];
    let piece = t
        .pieces
        .iter()
        .filter(|p| p.role == PieceRole::Trunk)
        .find(|p| p.bottom_m.z.min(p.top_m.z) <= z_m && z_m <= p.bottom_m.z.max(p.top_m.z))?;
    let d = piece.top_m - piece.bottom_m;
    let s = (z_m - piece.bottom_m.z) / d.z;
    Some((piece.bottom_m + d * s, piece.radius_m))
}

/// Scores on one plot: (found, to find, detections, false detections, DBH errors in m).
struct Score {
    found: usize,
    trees: usize,
    detections: usize,
    false_detections: usize,
    dbh_errors_m: Vec<f64>,
}

fn score(scene: &Scene, cloud: &[[f64; 3]], params: &StemParams) -> Score {
    let run = extract_stems(cloud, params).unwrap();
    // Trees to find: foot within 7 m of the centre (inside the stations' ring).
    let targets: Vec<usize> = (0..scene.trees.len())
        .filter(|&i| scene.trees[i].pieces[0].bottom_m.xy().norm() <= 7.0)
        .collect();
    let mut taken = vec![false; scene.trees.len()];
    let mut s = Score {
        found: 0,
        trees: targets.len(),
        detections: 0,
        false_detections: 0,
        dbh_errors_m: Vec::new(),
    };
    for t in &run.extraction.trunks {
        let d = t.dbh.as_ref().unwrap();
        let p = d.position_m;
        if p.xy().norm() > 7.5 {
            continue; // outside the scored plot
        }
        s.detections += 1;
        let best = (0..scene.trees.len())
            .filter(|&i| !taken[i])
            .filter_map(|i| stem_at(scene, i, p.z).map(|(a, r)| (i, (a - p).xy().norm(), r)))
            .filter(|&(_, dist, _)| dist <= 0.3)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, _, r)) => {
                taken[i] = true;
                if targets.contains(&i) {
                    s.found += 1;
                    s.dbh_errors_m.push(d.diameter_m - 2.0 * r);
                }
            }
            None => s.false_detections += 1,
        }
    }
    s
}

fn summary(scores: &[Score]) -> (f64, f64, f64, f64) {
    let found: usize = scores.iter().map(|s| s.found).sum();
    let trees: usize = scores.iter().map(|s| s.trees).sum();
    let det: usize = scores.iter().map(|s| s.detections).sum();
    let fp: usize = scores.iter().map(|s| s.false_detections).sum();
    let e: Vec<f64> = scores
        .iter()
        .flat_map(|s| s.dbh_errors_m.iter().copied())
        .collect();
    let rmse = (e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64).sqrt();
    let bias = e.iter().sum::<f64>() / e.len() as f64;
    let recall = found as f64 / trees as f64;
    let precision = 1.0 - fp as f64 / det.max(1) as f64;
    eprintln!(
        "found {found}/{trees}, detections {det} ({fp} false): recall {recall:.3}, precision {precision:.3}, DBH RMSE {:.2} cm, bias {:+.2} cm",
        rmse * 100.0,
        bias * 100.0
    );
    (recall, precision, rmse, bias)
}

#[test]
fn merged_submaps_on_a_25_degree_slope_give_stems_and_dbh() {
    let params = StemParams::default();
    // Measured (seeds 1–3, 26 stems to find): 3 scans recall 0.962, precision 1.000,
    // DBH RMSE 0.41 cm, bias −0.14 cm; 4 scans 1.000 / 1.000 / 0.49 / −0.03; 5 scans
    // 1.000 / 1.000 / 0.24 / −0.02. The miss with 3 scans is a 0.08 m stem with 1–5
    // points per slice (no slice holds a circle of 5 points).
    for (n, min_recall) in [(3, 0.95), (4, 1.0), (5, 1.0)] {
        let scores: Vec<Score> = (1..=3)
            .map(|seed| {
                let scene = plot(seed);
                score(&scene, &submap(&scene, n), &params)
            })
            .collect();
        eprint!("{n} scans: ");
        let (recall, precision, rmse, bias) = summary(&scores);
        assert!(recall >= min_recall, "{n} scans: recall {recall}");
        assert!(precision >= 0.96, "{n} scans: precision {precision}");
        assert!(rmse <= 0.006, "{n} scans: DBH RMSE {rmse}");
        assert!(bias.abs() <= 0.002, "{n} scans: DBH bias {bias}");
    }
}

#[test]
fn merged_submaps_are_multiview_and_single_scans_are_not() {
    let params = StemParams::default();
    let scene = plot(4);
    for (n, multiview) in [(1, false), (3, true)] {
        let cloud = submap(&scene, n);
        // Heights above the true ground plane.
        let h: Vec<f64> = cloud
            .iter()
            .map(|q| q[2] - scene.ground.height_at(q[0], q[1]))
            .collect();
        // Seen from the first station's sensor.
        let o = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0)
            .translation
            .vector;
        let rel: Vec<[f64; 3]> = cloud
            .iter()
            .map(|q| [q[0] - o.x, q[1] - o.y, q[2] - o.z])
            .collect();
        let e = detect_multiview(&rel, &h, &params);
        eprintln!("{n} scans: {e:?}");
        assert_eq!(e.multiview, multiview, "{n} scans: {e:?}");
    }
}

#[test]
fn the_tree_list_of_a_merged_submap_holds_its_stems_at_breast_height() {
    let scene = plot(2);
    let cloud = submap(&scene, 4);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plot.las");
    write_plain_las(&path, &cloud);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["extract", "--format", "trees"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let mut rows = text.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    assert_eq!(header, trunkline::io::tree_list::TREE_LIST_HEADER);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    // The library's stems on the same points (the file stores them to 0.1 mm, so the
    // binary's stems agree to about a millimetre), matched by position.
    let run = extract_stems(&cloud, &StemParams::default()).unwrap();
    let rows: Vec<Vec<&str>> = rows.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), run.extraction.trunks.len());
    assert!(rows.len() >= 10, "{} stems", rows.len());
    for r in &rows {
        let num = |name: &str| r[col(name)].parse::<f64>().unwrap();
        assert_eq!(r[col("position_at")], "breast_height");
        let here = Vec3::new(num("x"), num("y"), num("z"));
        let d = run
            .extraction
            .trunks
            .iter()
            .map(|t| t.dbh.clone().unwrap())
            .min_by(|a, b| {
                (a.position_m - here)
                    .norm()
                    .total_cmp(&(b.position_m - here).norm())
            })
            .unwrap();
        assert!(
            (d.position_m - here).norm() < 0.005,
            "{r:?} vs {:?}",
            d.position_m
        );
        assert!((num("dbh_m") - d.diameter_m).abs() < 0.003, "{r:?}");
        // Breast height: 1.3 m above the ground at the stem.
        assert!((num("z") - num("ground_z_m") - 1.3).abs() < 0.05, "{r:?}");
        assert!((0.0..=360.0).contains(&num("arc_coverage_deg")));
    }
}

/// A single 10 cm slice of a plot (as lidR's DBH example is): no trunk, and the output
/// says why instead of exiting quietly with nothing.
#[test]
fn a_thin_slice_says_why_it_has_no_trunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("slice.las");
    let mut pts = Vec::new();
    for (cx, cy) in [(6.0, 1.0), (4.0, -3.0), (-5.0, 2.0)] {
        for k in 0..3000 {
            let a = k as f64 * 0.37;
            let z = 4.13 + 0.1 * (k as f64 / 3000.0);
            pts.push([cx + 0.15 * a.cos(), cy + 0.15 * a.sin(), z]);
        }
    }
    write_plain_las(&path, &pts);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["extract", "--format", "json"])
        .arg(&path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning") && err.contains("spans 0.10 m in height"),
        "{err}"
    );
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let scan = &doc["scans"][0];
    assert_eq!(scan["trunks"].as_array().unwrap().len(), 0);
    let w = scan["warnings"][0].as_str().unwrap();
    assert!(
        w.starts_with("no trunk: all") && w.contains("thin slice"),
        "{w}"
    );
    assert!(err.contains("(scan 0): no trunk"), "{err}");
    // A scan with trunks carries no warning (the field is absent).
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["extract", "scans/normal.laz", "--format", "json"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(doc["scans"][0].get("warnings").is_none());
}

fn extract_json(path: &std::path::Path) -> (serde_json::Value, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["extract", "--format", "json"])
        .arg(path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    (serde_json::from_slice(&o.stdout).unwrap(), err)
}

fn xyz(v: &serde_json::Value) -> Vec3 {
    Vec3::new(
        v[0].as_f64().unwrap(),
        v[1].as_f64().unwrap(),
        v[2].as_f64().unwrap(),
    )
}

/// A plot in UTM coordinates (5,234 km north, millimetre scale, offsets in the header),
/// read with no flags: the same stems as the plot at the origin, shifted, with the same
/// DBH.
#[test]
fn a_plot_in_utm_coordinates_gives_the_same_stems() {
    let cloud = submap(&plot(2), 4);
    let shift = [512_345.0, 5_234_567.0, 310.0];
    let utm: Vec<[f64; 3]> = cloud
        .iter()
        .map(|p| [p[0] + shift[0], p[1] + shift[1], p[2] + shift[2]])
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let (local, geo) = (dir.path().join("local.las"), dir.path().join("utm.las"));
    write_plain_las_with(&local, &cloud, 1e-3, [0.0; 3]);
    write_plain_las_with(&geo, &utm, 1e-3, [512_000.0, 5_234_000.0, 300.0]);
    let (a, _) = extract_json(&local);
    let (b, err) = extract_json(&geo);
    assert!(err.contains("multi-view cloud"), "{err}");
    let (ta, tb) = (
        a["scans"][0]["trunks"].as_array().unwrap(),
        b["scans"][0]["trunks"].as_array().unwrap(),
    );
    assert!(ta.len() >= 10, "{} stems", ta.len());
    assert_eq!(ta.len(), tb.len());
    let s = Vec3::new(shift[0], shift[1], shift[2]);
    for t in tb {
        let p = xyz(&t["dbh_position_m"]) - s;
        let near = ta
            .iter()
            .min_by(|x, y| {
                (xyz(&x["dbh_position_m"]) - p)
                    .norm()
                    .total_cmp(&(xyz(&y["dbh_position_m"]) - p).norm())
            })
            .unwrap();
        assert!((xyz(&near["dbh_position_m"]) - p).norm() < 0.002, "{t}");
        let dd = near["dbh_m"].as_f64().unwrap() - t["dbh_m"].as_f64().unwrap();
        assert!(dd.abs() < 0.002, "DBH differs by {dd} m");
    }
    // The labelled copy finds the stems' points in the same frame.
    let labelled = dir.path().join("utm_trunks.las");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["extract", "--format", "json", "--labelled-out"])
        .arg(&labelled)
        .arg(&geo)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let on_trunks: u64 = err
        .split(" of them on trunks")
        .next()
        .and_then(|s| s.rsplit(", ").next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no labelled count in {err}"));
    let points: u64 = tb.iter().map(|t| t["points"].as_u64().unwrap()).sum();
    assert!(
        on_trunks >= points / 2 && on_trunks > 0,
        "{on_trunks} labelled, {points} fitted"
    );
}

/// A merged submap with its ground cut away (every point less than 0.5 m above the
/// terrain removed, as some inventory exports do): the stems are still found, none
/// claims to stand on seen ground (the shrubs, stones and cut stem bases left at the cut
/// do not make a ring of ground round a stem), and the output says why their DBH is
/// doubtful.
#[test]
fn a_plot_without_ground_says_its_stems_stand_on_no_measured_ground() {
    let scene = plot(2);
    let cloud: Vec<[f64; 3]> = submap(&scene, 4)
        .into_iter()
        .filter(|p| p[2] - scene.ground.height_at(p[0], p[1]) >= 0.5)
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no_ground.las");
    write_plain_las(&path, &cloud);
    let (doc, err) = extract_json(&path);
    let scan = &doc["scans"][0];
    let trunks = scan["trunks"].as_array().unwrap();
    assert!(trunks.len() >= 8, "{} stems", trunks.len());
    let on_seen = |ts: &[serde_json::Value]| {
        ts.iter()
            .filter(|t| t["ground_seen"] == serde_json::json!(true))
            .count()
    };
    assert_eq!(on_seen(trunks), 0, "{doc}");
    let w = scan["warnings"][0].as_str().unwrap_or_default();
    assert!(w.contains("no ground was measured"), "{doc}");
    assert!(
        err.contains("warning") && err.contains("no ground was measured"),
        "{err}"
    );
    // With its ground, every stem has seen it and there is no warning.
    let full = dir.path().join("plot.las");
    write_plain_las(&full, &submap(&scene, 4));
    let (doc, _) = extract_json(&full);
    let scan = &doc["scans"][0];
    assert!(scan.get("warnings").is_none(), "{}", scan["warnings"]);
    let trunks = scan["trunks"].as_array().unwrap();
    let seen = trunks
        .iter()
        .filter(|t| t["ground_seen"] == serde_json::json!(true))
        .count();
    assert!(
        seen == trunks.len(),
        "{seen} of {} on seen ground",
        trunks.len()
    );
}

/// A trunk bent at 2.4 m (straight and upright below, leaning 30° above: one line
/// cannot follow the whole of it) is found as its straight lower part, with its DBH.
#[test]
fn a_trunk_bent_above_breast_height_is_found_as_its_straight_lower_part() {
    let mut pts = Vec::new();
    for i in 0..80 {
        for j in 0..80 {
            pts.push([i as f64 * 0.1 - 4.0, j as f64 * 0.1 - 4.0, 0.0]);
        }
    }
    let (r, bend_m, lean) = (0.15, 2.4, 30f64.to_radians());
    for k in 0..24_000 {
        let z = k as f64 * 0.0002;
        let a = k as f64 * 0.61;
        // The axis: upright to the bend, then leaning towards +x.
        let x = if z < bend_m {
            0.0
        } else {
            (z - bend_m) * lean.tan()
        };
        pts.push([x + r * a.cos(), r * a.sin(), z]);
    }
    let p = StemParams::default();
    let run = extract_stems(&pts, &p).unwrap();
    assert_eq!(run.extraction.trunks.len(), 1);
    let t = &run.extraction.trunks[0];
    let d = t.dbh.as_ref().unwrap();
    assert!(
        (d.diameter_m - 2.0 * r).abs() < 0.003,
        "DBH {}",
        d.diameter_m
    );
    // The whole stem (to the top of the 4 m band) is refused; its longest lower part
    // within the e_k bound ends 3.5 m up, the line leaning 9° across the bend (e_k
    // measures the spread of the distances to the axis, not the axis's bend), and gives
    // the position at breast height to 1.6 cm.
    assert!(d.position_m.xy().norm() < 0.02, "{:?}", d.position_m);
    assert!(t.top_m.z > bend_m && t.top_m.z < 3.7, "top {}", t.top_m.z);
    assert!(
        t.direction.z > 10f64.to_radians().cos(),
        "{:?}",
        t.direction
    );
    assert!(t.fitting_error_m.abs() <= p.max_fitting_error_m);
}
