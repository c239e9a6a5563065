//! `trunkline locate` end to end: a simulated scan against an inventory CSV with a UTM
//! offset, the odometry map, and bad inputs.
use rand::SeedableRng;
use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Output};
use trunkline::io::write_las;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::stand::{inventory, query_pose, stand_scene, InventoryNoise};
use trunkline::sim::{simulate, SceneKind, SimOptions};

fn trunkline(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run trunkline")
}

const OFFSET: [f64; 2] = [500_000.0, 5_000_000.0];

/// A scan in a 1 ha stand and its inventory (5 cm noise, 5 % missing, UTM offset) as CSV
/// with extra columns and one NaN row; returns the true sensor pose.
fn setup(dir: &Path) -> nalgebra::Isometry3<f64> {
    let scene = stand_scene(SceneKind::Normal, 1.0, 77).unwrap();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    let pose = query_pose(&scene, &mut rng, 40.0, 8f64.to_radians());
    let s = simulate(
        &scene,
        &Sensor::Nodding(NoddingSensor::hokuyo_utm30lx()),
        &pose,
        &SimOptions::default(),
        3,
    )
    .unwrap();
    write_las(&dir.join("scan.las"), &s.scan).unwrap();
    let noise = InventoryNoise {
        missing_fraction: 0.05,
        position_sigma_m: 0.05,
        dbh_sigma_m: 0.02,
        offset_m: OFFSET,
        with_z: true,
        ..InventoryNoise::default()
    };
    let (trees, _) = inventory(&scene, &noise, 2);
    let mut csv = String::from("id,species,x,y,z,dbh_cm\n");
    for (i, t) in trees.iter().enumerate() {
        writeln!(
            csv,
            "{i},spruce,{:.3},{:.3},{:.2},{:.1}",
            t.x_m,
            t.y_m,
            t.z_m.unwrap(),
            t.dbh_m.unwrap() * 100.0
        )
        .unwrap();
        if i == 10 {
            csv.push_str("bad,pine,NaN,5000010.0,0,20\n");
        }
    }
    std::fs::write(dir.join("map.csv"), csv).unwrap();
    pose
}

#[test]
fn locate_finds_the_pose_in_an_inventory_and_says_when_it_cannot() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let truth = setup(d);
    let o = trunkline(
        &[
            "locate",
            "scan.las",
            "--map",
            "map.csv",
            "--format",
            "json",
            "-o",
            "pose.json",
        ],
        d,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("skipped 1 row") && err.contains("line 13"),
        "{err}"
    );
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("pose.json")).unwrap()).unwrap();
    assert_eq!(v["confident"], true, "{v}");
    let (x, y) = (v["x"].as_f64().unwrap(), v["y"].as_f64().unwrap());
    let t = truth.translation.vector;
    assert!(
        (x - OFFSET[0] - t.x).hypot(y - OFFSET[1] - t.y) < 0.1,
        "{x} {y} vs {t:?}"
    );
    assert!((v["z"].as_f64().unwrap() - t.z).abs() < 0.1, "{v}");
    let m: Vec<f64> = v["map_from_scan"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(m.len(), 16);
    assert!((m[3] - x).abs() < 1e-6 && m[15] == 1.0);
    assert!(v["inliers"].as_u64().unwrap() >= 10);
    // The table form.
    let o = trunkline(&["locate", "scan.las", "--map", "map.csv"], d);
    assert!(String::from_utf8_lossy(&o.stdout).contains("confident"));

    // Bad maps: a clear error naming the file and the cause.
    std::fs::write(d.join("empty.csv"), "").unwrap();
    std::fs::write(d.join("header.csv"), "x,y,dbh_m\n").unwrap();
    std::fs::write(d.join("nox.csv"), "east,y\n1,2\n").unwrap();
    std::fs::write(d.join("nan.csv"), "x,y\nNaN,1\n2,inf\n").unwrap();
    for (file, cause) in [
        ("empty.csv", "empty"),
        ("header.csv", "no trees"),
        ("nox.csv", "`x` and `y`"),
        ("nan.csv", "no trees"),
        ("missing.csv", "missing.csv"),
    ] {
        let o = trunkline(&["locate", "scan.las", "--map", file], d);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        assert!(err.contains(file) && err.contains(cause), "{file}: {err}");
    }
    // A scan with fewer than 3 trunks: degenerate, said on stderr and in the JSON.
    let bare = trunkline::sim::Scene::new(trunkline::sim::GroundPlane {
        slope_x: 0.0,
        slope_y: 0.0,
        height_m: 0.0,
    });
    let pose = trunkline::sim::pose_on_ground(&bare, 0.0, 0.0, 0.0, 0.0, 0.0);
    let nod = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let few = simulate(&bare, &nod, &pose, &SimOptions::default(), 1).unwrap();
    write_las(&d.join("few.las"), &few.scan).unwrap();
    let o = trunkline(
        &["locate", "few.las", "--map", "map.csv", "--format", "json"],
        d,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no pose"));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (v["degenerate"].as_bool(), v["confident"].as_bool()),
        (Some(true), Some(false))
    );
}

/// `odometry --relocate-map` reports the trajectory in the map's coordinates, and the
/// JSON map `odometry --map` writes serves as a map for `locate`.
#[test]
fn odometry_starts_on_the_map_and_its_map_locates_scans() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = stand_scene(SceneKind::Normal, 1.0, 77).unwrap();
    let map_csv = {
        let noise = InventoryNoise {
            position_sigma_m: 0.03,
            offset_m: OFFSET,
            ..InventoryNoise::default()
        };
        let (trees, _) = inventory(&scene, &noise, 4);
        let mut csv = String::from("x,y,dbh_m\n");
        for t in &trees {
            writeln!(csv, "{:.3},{:.3},{:.3}", t.x_m, t.y_m, t.dbh_m.unwrap()).unwrap();
        }
        csv
    };
    std::fs::write(d.join("map.csv"), map_csv).unwrap();
    let nod = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let mut truth = Vec::new();
    for k in 0..3 {
        let x = 10.0 + 0.6 * k as f64;
        let pose =
            trunkline::sim::pose_on_ground(&scene, x, -7.0, 0.3 + 0.05 * k as f64, 0.02, -0.03);
        let s = simulate(&scene, &nod, &pose, &SimOptions::default(), 10 + k).unwrap();
        write_las(&d.join(format!("seq_{k}.las")), &s.scan).unwrap();
        truth.push(pose);
    }
    let o = trunkline(
        &[
            "odometry",
            "seq_0.las",
            "seq_1.las",
            "seq_2.las",
            "-o",
            "traj.tum",
            "--map",
            "odo.json",
            "--relocate-map",
            "map.csv",
        ],
        d,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        o.status.success() && err.contains("placed in the map"),
        "{err}"
    );
    let tum = std::fs::read_to_string(d.join("traj.tum")).unwrap();
    let rows: Vec<Vec<f64>> = tum
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 3);
    for (r, p) in rows.iter().zip(&truth) {
        let t = p.translation.vector;
        let e = (r[1] - OFFSET[0] - t.x).hypot(r[2] - OFFSET[1] - t.y);
        assert!(e < 0.1, "{e} m: {r:?} vs {t:?}");
    }
    // The odometry map (first scan's frame) locates the last scan where odometry put it.
    let o = trunkline(
        &[
            "odometry",
            "seq_0.las",
            "seq_1.las",
            "seq_2.las",
            "-o",
            "plain.tum",
            "--map",
            "odo.json",
        ],
        d,
    );
    assert!(o.status.success());
    let o = trunkline(
        &[
            "locate",
            "seq_2.las",
            "--map",
            "odo.json",
            "--format",
            "json",
        ],
        d,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let plain = std::fs::read_to_string(d.join("plain.tum")).unwrap();
    let last: Vec<f64> = plain
        .lines()
        .last()
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(v["confident"], true, "{v}");
    let e = (v["x"].as_f64().unwrap() - last[1]).hypot(v["y"].as_f64().unwrap() - last[2]);
    assert!(e < 0.05, "{e} m: {v} vs {last:?}");
}

/// Writes inputs for timing `trunkline locate` as a whole process (`--ignored`, directory
/// in `RELOCATE_DEMO_DIR`): scans of both scanners in a 1 ha stand and its inventory, and
/// the same for a 16 ha stand.
#[test]
#[ignore]
fn write_timing_inputs() {
    let dir = std::path::PathBuf::from(
        std::env::var("RELOCATE_DEMO_DIR").unwrap_or("/tmp/relocate_demo".into()),
    );
    std::fs::create_dir_all(&dir).unwrap();
    for ha in [1.0, 16.0] {
        let scene = stand_scene(SceneKind::Normal, ha, 77).unwrap();
        let noise = InventoryNoise {
            missing_fraction: 0.05,
            position_sigma_m: 0.05,
            dbh_sigma_m: 0.02,
            offset_m: OFFSET,
            with_z: true,
            ..InventoryNoise::default()
        };
        let (trees, _) = inventory(&scene, &noise, 2);
        let mut csv = String::from("x,y,z,dbh_m\n");
        for t in &trees {
            writeln!(
                csv,
                "{:.3},{:.3},{:.2},{:.3}",
                t.x_m,
                t.y_m,
                t.z_m.unwrap(),
                t.dbh_m.unwrap()
            )
            .unwrap();
        }
        std::fs::write(dir.join(format!("map_{ha}ha.csv")), csv).unwrap();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        for k in 0..if ha > 1.0 { 2 } else { 4 } {
            let pose = query_pose(&scene, &mut rng, 40.0, 8f64.to_radians());
            for (name, sensor) in [
                ("nodding", Sensor::Nodding(NoddingSensor::hokuyo_utm30lx())),
                (
                    "os1",
                    Sensor::Spinning(trunkline::scan::SpinningSensor::os1_64()),
                ),
            ] {
                let s = simulate(&scene, &sensor, &pose, &SimOptions::default(), k).unwrap();
                write_las(&dir.join(format!("{name}_{ha}ha_{k}.las")), &s.scan).unwrap();
            }
            let t = pose.translation.vector;
            eprintln!(
                "{ha} ha scan {k}: x {:.3} y {:.3}",
                t.x + OFFSET[0],
                t.y + OFFSET[1]
            );
        }
    }
}
