//! `trunkline register` and `trunkline odometry` end to end (LAS and MCAP inputs).
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::path::Path;
use std::process::{Command, Output};
use trunkline::io::mcap::PointCloudMcapWriter;
use trunkline::io::pointcloud2::{pointcloud2_from_scan, CloudEncoding};
use trunkline::io::write_las;
use trunkline::localize::pose_error;
use trunkline::localize::simulate::path_poses;
use trunkline::scan::{NoddingSensor, Sensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn trunkline(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run trunkline")
}

fn nodding() -> Sensor {
    Sensor::Nodding(NoddingSensor::hokuyo_utm30lx())
}

#[test]
fn register_writes_its_record_with_sigmas_and_says_a_degenerate_result_once() {
    let dir = tempfile::tempdir().unwrap();
    let scene = generate_scene(SceneKind::Normal, 11);
    let pa = pose_on_ground(&scene, 0.0, 0.0, 0.4, 0.03, -0.02);
    let pb = pose_on_ground(&scene, 1.8, -1.1, 0.9, -0.05, 0.08);
    for (name, pose, seed) in [("a.las", &pa, 1), ("b.las", &pb, 2)] {
        let s = simulate(&scene, &nodding(), pose, &SimOptions::default(), seed).unwrap();
        write_las(&dir.path().join(name), &s.scan).unwrap();
    }
    let o = trunkline(
        &["register", "a.las", "b.las", "--format", "json"],
        dir.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    let mut expect = vec![
        "a_from_b",
        "translation",
        "quaternion_xyzw",
        "rotation_sigma_deg",
        "translation_sigma_m",
        "inliers",
        "matches",
        "rms_m",
        "degenerate",
    ];
    expect.sort();
    let mut got = keys.clone();
    got.sort();
    assert_eq!(got, expect);
    assert_eq!(v["degenerate"], false);
    let m: Vec<f64> = v["a_from_b"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(m.len(), 16);
    assert_eq!(&m[12..], &[0.0, 0.0, 0.0, 1.0]);
    let q: Vec<f64> = v["quaternion_xyzw"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let t: Vec<f64> = v["translation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!([m[3], m[7], m[11]], [t[0], t[1], t[2]]);
    let est = Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])),
    );
    let (rot, tr) = pose_error(&est, &(pa.inverse() * pb));
    assert!(
        rot.to_degrees() < 1.0 && tr < 0.1,
        "rot {rot} rad, trans {tr} m"
    );
    let inliers = v["inliers"].as_u64().unwrap();
    assert!(inliers >= 5);
    for k in ["rotation_sigma_deg", "translation_sigma_m"] {
        let s: Vec<f64> = v[k]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(
            s.len() == 3 && s.iter().all(|x| x.is_finite() && *x >= 0.0),
            "{k}: {s:?}"
        );
    }
    assert_eq!(v["matches"].as_array().unwrap().len() as u64, inliers);

    // The same scan twice: the exact identity.
    let o = trunkline(
        &["register", "a.las", "a.las", "--format", "json"],
        dir.path(),
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let m: Vec<f64> = v["a_from_b"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let id = [
        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
    ];
    assert_eq!(m, id);
    // A readable table by default.
    let o = trunkline(&["register", "a.las", "b.las"], dir.path());
    assert!(String::from_utf8_lossy(&o.stdout).contains("inliers:"));
    // Errors exit 2.
    let o = trunkline(&["register", "a.las", "missing.las"], dir.path());
    assert_eq!(o.status.code(), Some(2));
    // A scan with no tree against one with many: degenerate, written and marked so,
    // its reason said once, exit 1.
    let sparse = trunkline::sim::SceneParams {
        tree_density_per_100m2: 0.0,
        ..trunkline::sim::SceneParams::for_kind(SceneKind::Normal)
    };
    let one = trunkline::sim::generate_scene_with(&sparse, 3).unwrap();
    let s = simulate(&one, &nodding(), &pa, &SimOptions::default(), 3).unwrap();
    write_las(&dir.path().join("bare.las"), &s.scan).unwrap();
    let o = trunkline(
        &[
            "register", "a.las", "bare.las", "--format", "json", "-o", "r.json",
        ],
        dir.path(),
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("r.json")).unwrap()).unwrap();
    assert_eq!(v["degenerate"], true);
    let w = v["warnings"][0].as_str().unwrap();
    assert_eq!(err.matches(w).count(), 1, "{err}");
    assert!(v.get("rotation_sigma_deg").is_none());
}

#[test]
fn odometry_reads_mcap_and_writes_tum_and_map() {
    let dir = tempfile::tempdir().unwrap();
    let scene = generate_scene(SceneKind::Normal, 12);
    let poses = path_poses(&scene, 48, 40.0, 1f64.to_radians());
    let poses = &poses[..6];
    let path = dir.path().join("drive.mcap");
    let mut w = PointCloudMcapWriter::create(&path, Some(mcap::Compression::Zstd), None).unwrap();
    for (k, pose) in poses.iter().enumerate() {
        let s = simulate(&scene, &nodding(), pose, &SimOptions::default(), k as u64).unwrap();
        let enc = CloudEncoding {
            frame_id: "laser".into(),
            stamp_s: 100.0 + 0.5 * k as f64,
            ..Default::default()
        };
        w.write_cloud("/points", &pointcloud2_from_scan(&s.scan, &enc), false)
            .unwrap();
    }
    w.finish().unwrap();
    let o = trunkline(
        &[
            "odometry",
            "drive.mcap",
            "-o",
            "traj.tum",
            "--map",
            "map.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let tum = std::fs::read_to_string(dir.path().join("traj.tum")).unwrap();
    let lines: Vec<Vec<f64>> = tum
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(lines.len(), 6);
    assert!(lines.iter().all(|l| l.len() == 8));
    assert_eq!(lines[0], vec![100.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    assert!((lines[5][0] - 102.5).abs() < 1e-6);
    let l = &lines[5];
    let est = Isometry3::from_parts(
        Translation3::new(l[1], l[2], l[3]),
        UnitQuaternion::from_quaternion(Quaternion::new(l[7], l[4], l[5], l[6])),
    );
    let (rot, tr) = pose_error(&est, &(poses[0].inverse() * poses[5]));
    assert!(
        rot.to_degrees() < 1.0 && tr < 0.1,
        "rot {rot} rad, trans {tr} m"
    );
    let map: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("map.json")).unwrap())
            .unwrap();
    assert!(map["landmarks"].as_array().unwrap().len() >= 10);
}
