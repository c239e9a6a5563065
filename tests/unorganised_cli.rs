//! `trunkline extract` on unorganised LAS files (no row/column, points shuffled), with
//! no flags: the virtual-row projection and steps come from the cloud, are printed, and
//! the recall is the organised scan's.

mod support;
use support::write_plain_las;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use trunkline::eval::{evaluate, DETECTABLE_MIN_ROWS};
use trunkline::scan::{NoddingSensor, Sensor, SpinningSensor};
use trunkline::sim::{
    generate_scene, pose_on_ground, simulate, SceneKind, SimOptions, SimulatedScan as Simulated,
};

fn trunkline(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(args)
        .output()
        .unwrap()
}

fn sim(sensor: Sensor, seed: u64) -> Simulated {
    let scene = generate_scene(SceneKind::Normal, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    simulate(&scene, &sensor, &pose, &SimOptions::default(), seed).unwrap()
}

fn shuffled_file(dir: &Path, name: &str, s: &Simulated, seed: u64) -> PathBuf {
    let mut xyz: Vec<[f64; 3]> = s
        .scan
        .points()
        .map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect();
    xyz.shuffle(&mut rand_pcg::Pcg64::seed_from_u64(seed));
    let path = dir.join(name);
    write_plain_las(&path, &xyz);
    path
}

fn json_of(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

/// Recall of the library on the file as the CLI reads it (no flags).
fn recall_of_file(path: &Path, s: &Simulated) -> (f64, usize) {
    let read = trunkline::io::read_las(path, &Default::default()).unwrap();
    let ex = trunkline::trunk::extract(&read.scan, &Default::default()).unwrap();
    (
        evaluate(&ex.trunks, &s.truth, DETECTABLE_MIN_ROWS).recall(),
        ex.trunks.len(),
    )
}

#[test]
fn a_shuffled_nodding_scan_gets_the_nodding_grid_without_flags() {
    let dir = tempfile::tempdir().unwrap();
    let s = sim(Sensor::Nodding(NoddingSensor::hokuyo_utm30lx()), 4);
    let path = shuffled_file(dir.path(), "nod.las", &s, 4);
    let p = path.to_str().unwrap();
    let o = trunkline(&["extract", p, "--format", "json"]);
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        e.contains("virtual rows (nodding, chosen from the cloud") && e.contains("row step 1.00"),
        "{e}"
    );
    assert!(!e.contains("warning"), "{e}");
    let doc = json_of(&o);
    let v = &doc["scans"][0]["virtual_rows"];
    assert_eq!(v["projection"], "nodding");
    assert_eq!(v["projection_from_cloud"], true);
    assert!(v["kept_share"].as_f64().unwrap() > 0.98, "{v}");
    assert!(
        (v["col_step_deg"].as_f64().unwrap() - 0.25).abs() < 0.002,
        "{v}"
    );
    // The organised scan's recall, within one tree in twenty.
    let organised = trunkline::trunk::extract(&s.scan, &Default::default()).unwrap();
    let r_org = evaluate(&organised.trunks, &s.truth, DETECTABLE_MIN_ROWS).recall();
    let (r_virt, n) = recall_of_file(&path, &s);
    assert_eq!(n, doc["scans"][0]["trunks"].as_array().unwrap().len());
    assert!(
        (r_org - r_virt).abs() <= 0.05,
        "recall organised {r_org:.3}, unorganised {r_virt:.3}"
    );
    // Forcing the other projection keeps few points, and says so.
    let o = trunkline(&["extract", p, "--format", "json", "--projection", "spinning"]);
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        e.contains("warning") && e.contains("fall in virtual-row cells"),
        "{e}"
    );
    let doc = json_of(&o);
    assert_eq!(doc["scans"][0]["virtual_rows"]["projection"], "spinning");
    assert!(
        doc["scans"][0]["virtual_rows"]["kept_share"]
            .as_f64()
            .unwrap()
            < 0.5
    );
}

#[test]
fn a_shuffled_spinning_scan_gets_the_spinning_grid_without_flags() {
    let dir = tempfile::tempdir().unwrap();
    let s = sim(Sensor::Spinning(SpinningSensor::vlp16()), 5);
    let path = shuffled_file(dir.path(), "vlp.las", &s, 5);
    let o = trunkline(&["extract", path.to_str().unwrap(), "--format", "json"]);
    let e = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(
        e.contains("virtual rows (spinning, chosen from the cloud"),
        "{e}"
    );
    let doc = json_of(&o);
    let v = &doc["scans"][0]["virtual_rows"];
    assert!(
        (v["row_step_deg"].as_f64().unwrap() - 2.0).abs() < 0.01,
        "{v}"
    );
    assert!(v["kept_share"].as_f64().unwrap() > 0.98, "{v}");
}

#[test]
fn degenerate_unorganised_files_are_clear_errors_or_empty() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: Vec<(&str, Vec<[f64; 3]>)> = vec![
        ("one.las", vec![[3.0, 1.0, 0.5]]),
        ("origin.las", vec![[0.0; 3]; 40]),
        (
            "ray.las",
            (1..200)
                .map(|i| [0.1 * i as f64, 0.05 * i as f64, 0.02 * i as f64])
                .collect(),
        ),
    ];
    for (name, xyz) in cases {
        let path = d.join(name);
        write_plain_las(&path, &xyz);
        let o = trunkline(&["extract", path.to_str().unwrap(), "--format", "json"]);
        let e = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!e.contains("panicked"), "{name}: {e}");
        if o.status.success() {
            let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
            assert_eq!(
                doc["scans"][0]["trunks"].as_array().unwrap().len(),
                0,
                "{name}"
            );
        } else {
            assert!(e.contains(name) && e.contains("too few"), "{name}: {e}");
        }
    }
}
