//! One input layer: every command opens files by their first bytes, so an MCAP file keeps
//! working whatever it is named, and `info` lists an MCAP file's topics. Parameters of the
//! camera commands load from TOML like the pipeline's.

use std::path::Path;
use std::process::Command;
use trunkline::io::mcap::PointCloudMcapWriter;
use trunkline::io::pointcloud2::{pointcloud2_from_scan, CloudEncoding};
use trunkline::io::{open_scans, FileScan, OpenOptions, ScanFormat};
use trunkline::scan::{Sensor, SpinningSensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
}

/// An MCAP file of two simulated VLP-16 scans on `/lidar` and one on `/other`, named
/// `name` (no `.mcap` extension needed).
fn drive(dir: &Path, name: &str) -> std::path::PathBuf {
    drive_with(
        dir,
        name,
        &[("/lidar", 100.0), ("/lidar", 101.0), ("/other", 102.0)],
    )
}

/// An MCAP file with one simulated VLP-16 scan per (topic, header time).
fn drive_with(dir: &Path, name: &str, messages: &[(&str, f64)]) -> std::path::PathBuf {
    let path = dir.join(name);
    let scene = generate_scene(SceneKind::Normal, 3);
    let sensor = Sensor::Spinning(SpinningSensor::vlp16());
    let mut w = PointCloudMcapWriter::create(&path, None, None).unwrap();
    for (k, (topic, stamp_s)) in messages.iter().enumerate() {
        let pose = pose_on_ground(&scene, k as f64 * 0.5, 0.0, 0.0, 0.0, 0.0);
        let sim = simulate(&scene, &sensor, &pose, &SimOptions::default(), 3).unwrap();
        let enc = CloudEncoding {
            organised: true,
            ring: true,
            stamp_s: *stamp_s,
            frame_id: "velodyne".into(),
            ..CloudEncoding::default()
        };
        w.write_cloud(topic, &pointcloud2_from_scan(&sim.scan, &enc), false)
            .unwrap();
    }
    w.finish().unwrap();
    path
}

#[test]
fn open_scans_yields_every_message_with_its_topic() {
    let dir = tempfile::tempdir().unwrap();
    let path = drive(dir.path(), "drive.bin");
    let file = open_scans(&path, &OpenOptions::default()).unwrap();
    assert_eq!(file.format(), ScanFormat::Mcap);
    let scans: Vec<FileScan> = file.map(Result::unwrap).collect();
    let topics: Vec<_> = scans
        .iter()
        .map(|s| (s.index(), s.topic().unwrap()))
        .collect();
    assert_eq!(topics, [(0, "/lidar"), (1, "/lidar"), (2, "/other")]);
    assert!(scans.iter().all(|s| s.scan().point_count() > 1000));
    let only = OpenOptions::new(Default::default(), &["/other".to_string()]);
    let picked = trunkline::io::read_scan_at(&path, 0, &only).unwrap();
    assert_eq!(picked.topic(), Some("/other"));
    assert!(trunkline::io::read_scan_at(&path, 1, &only).is_err());
}

#[test]
fn an_mcap_file_without_its_extension_works_in_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let path = drive(dir.path(), "drive.log");
    // extract
    let o = bin()
        .args(["extract", "--format", "csv", "--topic", "/lidar"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = String::from_utf8_lossy(&o.stdout);
    assert!(csv.lines().count() > 5, "{csv}");
    assert!(csv.contains("drive.log:/lidar"), "{csv}");
    // report: a file named explicitly is read by its content, not its name
    let json = dir.path().join("r.json");
    let o = bin()
        .arg("report")
        .arg(&path)
        .arg("-o")
        .arg(dir.path().join("r.html"))
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(doc["scans"].as_array().unwrap().len(), 3, "{doc}");
    // register: messages 0 and 1 of /lidar
    let o = bin()
        .args([
            "register",
            "--format",
            "json",
            "--topic",
            "/lidar",
            "--b-index",
            "1",
        ])
        .arg(&path)
        .arg(&path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let reg: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(reg["degenerate"], false, "{reg}");
    // odometry over the /lidar messages
    let tum = dir.path().join("t.tum");
    let o = bin()
        .args(["odometry", "--topic", "/lidar", "-o"])
        .arg(&tum)
        .arg(&path)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(&tum)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .count(),
        2
    );
}

#[test]
fn info_lists_the_topics_of_an_mcap_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = drive(dir.path(), "drive.mcap");
    let o = bin().arg("info").arg(&path).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("MCAP, 3 messages on 2 topics"), "{out}");
    let lidar = out.lines().find(|l| l.contains("/lidar ")).unwrap();
    assert!(
        lidar.contains("sensor_msgs/msg/PointCloud2: 2 scans"),
        "{lidar}"
    );
    assert!(lidar.contains("frame velodyne"), "{lidar}");
    assert!(lidar.contains("time 100.000..101.000 s"), "{lidar}");
    assert!(lidar.contains("rows organised"), "{lidar}");
    assert!(
        out.contains("/other  sensor_msgs/msg/PointCloud2: 1 scans"),
        "{out}"
    );
}

#[test]
fn pipes_are_refused_with_a_message_not_a_hang() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("f.laz");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("SKIPPED: mkfifo is not available");
        return;
    }
    // Nothing ever writes to the FIFO: opening it for reading would block for ever, so
    // the check must come from its metadata.
    let o = bin().arg("info").arg(&fifo).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a regular file"), "{err}");
}

#[test]
fn camera_commands_load_and_print_their_parameters() {
    let dir = tempfile::tempdir().unwrap();
    for (cmd, key, flag, shown) in [
        (
            "crown",
            "[matching]\nratio_max = 0.8\n",
            "--dmax=40",
            "disparity_max_px = 40",
        ),
        (
            "branch",
            "[disparity]\nwindow = 9\n",
            "--dmin=12",
            "d_min = 12",
        ),
    ] {
        let toml = dir.path().join(format!("{cmd}.toml"));
        std::fs::write(&toml, key).unwrap();
        let o = bin()
            .args([cmd, "--print-params", flag, "--params"])
            .arg(&toml)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let printed = String::from_utf8_lossy(&o.stdout);
        let value = key.lines().nth(1).unwrap();
        assert!(
            printed.contains(value) && printed.contains(shown),
            "{cmd}: {printed}"
        );
        // What it prints loads back.
        let again = dir.path().join(format!("{cmd}-again.toml"));
        std::fs::write(&again, printed.as_bytes()).unwrap();
        let o = bin()
            .args([cmd, "--print-params", "--params"])
            .arg(&again)
            .output()
            .unwrap();
        assert_eq!(String::from_utf8_lossy(&o.stdout), printed, "{cmd}");
        // Unknown keys and out-of-range values are errors naming the file.
        std::fs::write(
            &toml,
            "[matching]\nratio_mx = 0.8\n[disparity]\nwindw = 3\n",
        )
        .unwrap();
        let o = bin()
            .args([cmd, "--print-params", "--params"])
            .arg(&toml)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(2), "{cmd}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&toml.display().to_string()) && err.contains("unknown field"),
            "{cmd}: {err}"
        );
    }
}

#[test]
fn odometry_follows_one_sensor_in_time_order() {
    let dir = tempfile::tempdir().unwrap();
    let run = |path: &Path, extra: &[&str]| {
        let o = bin()
            .arg("odometry")
            .args(extra)
            .arg(path)
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    // Two topics and no --topic: refused, naming both.
    let (code, err) = run(&drive(dir.path(), "two.mcap"), &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("several topics (/lidar, /other)") && err.contains("--topic"),
        "{err}"
    );
    // Time going backwards on one topic: an error, not a trajectory.
    let back = drive_with(
        dir.path(),
        "back.mcap",
        &[("/lidar", 101.0), ("/lidar", 100.0)],
    );
    let (code, err) = run(&back, &[]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("scan 1 has time 100.000000 s, earlier than the scan before it"),
        "{err}"
    );
}
