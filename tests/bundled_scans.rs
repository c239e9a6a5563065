//! The bundled scans are what `scans/README.md` says made them, and the README's main
//! command works on them.

use std::path::Path;
use trunkline::io::{read_las, truth::find_truth, ReadOptions};
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

#[test]
fn bundled_scans_match_their_commands() {
    for kind in [SceneKind::Normal, SceneKind::Cluttered, SceneKind::Sloped] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scans/{kind}.laz"));
        assert!(
            std::fs::metadata(&path).unwrap().len() < 2_000_000,
            "{kind}: keep under 2 MB"
        );
        let read = read_las(&path, &ReadOptions::default()).unwrap();
        let truth = find_truth(&path).unwrap().expect("truth sidecar");
        let scene = generate_scene(kind, 1);
        let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
        let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
        let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), 1).unwrap();
        assert_eq!(read.scan.point_count(), sim.scan.point_count(), "{kind}");
        assert_eq!(truth.hit_ids.len(), sim.scan.point_count());
        for (a, b) in read.scan.points().zip(sim.scan.points()) {
            assert_eq!((a.row, a.column), (b.row, b.column));
            assert!(
                (a.x - b.x).abs() <= 1e-4 && (a.y - b.y).abs() <= 1e-4 && (a.z - b.z).abs() <= 1e-4
            );
        }
        assert_eq!(truth.trees.len(), sim.truth.trees.len());
    }
}

#[test]
fn readme_main_command_prints_a_table() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["extract", "scans/normal.laz"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("trunks in") && text.contains("radius_m") && text.contains("WHOLE"),
        "{text}"
    );
}

#[test]
fn extract_json_and_csv_agree() {
    let run = |fmt: &str| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["extract", "scans/sloped.laz", "--format", fmt])
            .output()
            .unwrap();
        assert!(o.status.success());
        String::from_utf8(o.stdout).unwrap()
    };
    let json: serde_json::Value = serde_json::from_str(&run("json")).unwrap();
    let trunks = json["scans"][0]["trunks"].as_array().unwrap();
    assert_eq!(json["source"], "scans/sloped.laz");
    assert_eq!(
        json["schema_version"],
        trunkline::io::landmarks::SCHEMA_VERSION
    );
    assert_eq!(json["scans"][0]["rows"], 180);
    let csv = run("csv");
    assert_eq!(csv.lines().count(), trunks.len() + 1);
    for (t, line) in trunks.iter().zip(csv.lines().skip(1)) {
        let f: Vec<&str> = line.split(',').collect();
        let col = |name: &str| {
            f[trunkline::io::landmarks::CSV_HEADER
                .iter()
                .position(|h| *h == name)
                .unwrap()]
        };
        let r: f64 = col("radius_m").parse().unwrap();
        assert!((r - t["radius_m"].as_f64().unwrap()).abs() < 1e-6);
        assert_eq!(col("label"), t["label"].as_str().unwrap());
        let tilt: f64 = col("tilt_deg").parse().unwrap();
        assert!((tilt - t["tilt_deg"].as_f64().unwrap()).abs() < 1e-3);
        let d = &t["direction"];
        let norm = (0..3)
            .map(|i| d[i].as_f64().unwrap().powi(2))
            .sum::<f64>()
            .sqrt();
        assert!((norm - 1.0).abs() < 1e-9 && d[2].as_f64().unwrap() > 0.0);
        assert!(t["bottom_m"][2].as_f64().unwrap() <= t["top_m"][2].as_f64().unwrap());
    }
}

#[test]
fn print_params_needs_no_input_and_merges_the_params_file() {
    let bin = env!("CARGO_BIN_EXE_trunkline");
    let out = std::process::Command::new(bin)
        .args(["extract", "--print-params"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let defaults = String::from_utf8(out.stdout).unwrap();
    let parsed = trunkline::params::Params::from_toml_str(&defaults).unwrap();
    assert_eq!(parsed, trunkline::params::Params::default());
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("p.toml");
    std::fs::write(&file, "[section]\nmin_height_m = 0.5\n").unwrap();
    let out = std::process::Command::new(bin)
        .args(["extract", "--print-params", "--params"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(out.status.success());
    let merged =
        trunkline::params::Params::from_toml_str(&String::from_utf8(out.stdout).unwrap()).unwrap();
    assert_eq!(merged.section.min_height_m, 0.5);
    assert_eq!(merged.max_trunk_radius_m, parsed.max_trunk_radius_m);
}

#[test]
fn a_bad_file_among_good_ones_is_named_once_and_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let cut = dir.path().join("cut.laz");
    let bytes = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/scans/normal.laz")).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() / 3]).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["extract", "scans/normal.laz"])
        .arg(&cut)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    // Some inputs failed, the good one is in the output: exit 1.
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("cut.laz").count(), 1, "{err}");
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("scans/normal.laz (scan 0)"), "{table}");
}

#[test]
fn cross_lines_flag_runs_the_pass_and_keeps_the_row_trunks() {
    let run = |extra: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
            .args(["extract", "scans/normal.laz", "--format", "json"])
            .args(extra)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let rows = run(&[]);
    let cross = run(&["--cross-lines"]);
    let scan = |v: &serde_json::Value| v["scans"][0].clone();
    assert_eq!(scan(&rows)["stats"]["cross"]["points"], 0);
    assert!(scan(&cross)["stats"]["cross"]["points"].as_u64().unwrap() > 10_000);
    // The bundled scan has no tree that only the cross lines find: same trunks.
    assert_eq!(scan(&rows)["trunks"], scan(&cross)["trunks"]);
    let toml = std::process::Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["extract", "--print-params", "--cross-lines"])
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&toml.stdout).contains("[cross]\nenabled = true"));
}
