//! `trunkline extract` on MCAP inputs, `--mcap-out` and `--format ply`.

use std::path::Path;
use std::process::{Command, Output};
use trunkline::io::mcap::PointCloudMcapWriter;
use trunkline::io::pointcloud2::{pointcloud2_from_scan, CloudEncoding};
use trunkline::scan::{Scan, Sensor, SpinningSensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};

fn trunkline(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn sim_scan(seed: u64) -> Scan {
    let scene = generate_scene(SceneKind::Normal, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let sensor = Sensor::Spinning(SpinningSensor::vlp16());
    let mut s = simulate(&scene, &sensor, &pose, &SimOptions::default(), seed)
        .unwrap()
        .scan;
    s.timestamp_s = Some(100.0 + seed as f64 * 0.1);
    s
}

/// `n` VLP-16 scans on /points; message `bad` (if any) loses its z field.
fn write_mcap(path: &Path, n: u64, bad: Option<u64>) -> Vec<Scan> {
    let mut w = PointCloudMcapWriter::create(path, Some(mcap::Compression::Zstd), Some(1)).unwrap();
    let mut scans = Vec::new();
    for seed in 1..=n {
        let s = sim_scan(seed);
        let mut c = pointcloud2_from_scan(
            &s,
            &CloudEncoding {
                frame_id: "velodyne".into(),
                stamp_s: s.timestamp_s.unwrap(),
                ..Default::default()
            },
        );
        if bad == Some(seed - 1) {
            c.fields.retain(|f| f.name != "z");
        }
        w.write_cloud("/points", &c, false).unwrap();
        scans.push(s);
    }
    w.finish().unwrap();
    scans
}

fn python_has_mcap() -> bool {
    Command::new("python3")
        .args(["-c", "import mcap, mcap_protobuf"])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn python_check(file: &Path, scans: usize) {
    if !python_has_mcap() {
        eprintln!(
            "skipping the independent MCAP check: python3 with `mcap` and `mcap-protobuf-support` \
             not available (pip install mcap mcap-protobuf-support)"
        );
        return;
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/check_mcap.py");
    let o = Command::new("python3")
        .arg(script)
        .arg(file)
        .arg(scans.to_string())
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "check_mcap.py failed: {}{}",
        String::from_utf8_lossy(&o.stdout),
        stderr(&o)
    );
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["scans"], scans);
}

#[test]
fn mcap_in_json_and_foxglove_out() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scans = write_mcap(&d.join("in.mcap"), 3, None);
    let o = trunkline(
        &[
            "extract",
            "in.mcap",
            "-o",
            "out.json",
            "--mcap-out",
            "scene.mcap",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("out.json")).unwrap()).unwrap();
    assert_eq!(doc["source"], "in.mcap:/points");
    let got = doc["scans"].as_array().unwrap();
    assert_eq!(got.len(), 3);
    for (k, (s, want)) in got.iter().zip(&scans).enumerate() {
        assert_eq!(s["index"], k);
        assert!((s["timestamp_s"].as_f64().unwrap() - want.timestamp_s.unwrap()).abs() < 1e-6);
        let n = trunkline::trunk::extract(want, &Default::default())
            .unwrap()
            .trunks
            .len();
        assert_eq!(s["trunks"].as_array().unwrap().len(), n);
        assert!(n >= 3);
    }
    python_check(&d.join("scene.mcap"), 3);
    // No temporary files left behind.
    let names: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
}

#[test]
fn las_in_foxglove_out_and_ply() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scan = sim_scan(7);
    trunkline::io::write_las(&d.join("a.las"), &scan).unwrap();
    let o = trunkline(
        &[
            "extract",
            "a.las",
            "--format",
            "ply",
            "-o",
            "t.ply",
            "--mcap-out",
            "a.mcap",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let n = trunkline::trunk::extract(&scan, &Default::default())
        .unwrap()
        .trunks
        .len();
    let ply = std::fs::read(d.join("t.ply")).unwrap();
    let head = String::from_utf8_lossy(&ply[..200]);
    assert!(
        head.contains(&format!("element vertex {}", 24 * n)),
        "{head}"
    );
    python_check(&d.join("a.mcap"), 1);
    // ply needs an output file.
    let o = trunkline(&["extract", "a.las", "--format", "ply"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("-o"), "{}", stderr(&o));
}

#[test]
fn bad_message_is_reported_others_processed_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_mcap(&d.join("in.mcap"), 4, Some(2));
    let o = trunkline(
        &[
            "extract",
            "in.mcap",
            "--format",
            "csv",
            "-o",
            "t.csv",
            "--mcap-out",
            "s.mcap",
        ],
        d,
    );
    // One message failed, the others are in the outputs: exit 1.
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("topic /points, message 2") && e.contains("fields lack `z`"),
        "{e}"
    );
    assert!(
        e.contains("3 of 4 selected messages read; skipped 1 messages"),
        "{e}"
    );
    let csv = std::fs::read_to_string(d.join("t.csv")).unwrap();
    let scans: std::collections::BTreeSet<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(scans.into_iter().collect::<Vec<_>>(), ["0", "1", "3"]);
    python_check(&d.join("s.mcap"), 3);
}

#[test]
fn unknown_topic_exits_2_and_truncated_file_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_mcap(&d.join("in.mcap"), 2, None);
    let o = trunkline(&["extract", "in.mcap", "--topic", "/nope"], d);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("topic `/nope` not in the file; topics: /points"),
        "{}",
        stderr(&o)
    );
    let bytes = std::fs::read(d.join("in.mcap")).unwrap();
    std::fs::write(d.join("cut.mcap"), &bytes[..bytes.len() * 3 / 4]).unwrap();
    let o = trunkline(&["extract", "cut.mcap", "--format", "json"], d);
    // The messages before the cut are processed: exit 1, some input failed.
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("truncated"), "{}", stderr(&o));
    assert!(
        !o.stdout.is_empty(),
        "the messages before the cut are reported"
    );
}

#[test]
fn unorganised_cloud_prints_the_derived_grid() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s = sim_scan(2);
    let mut w = PointCloudMcapWriter::create(&d.join("u.mcap"), None, None).unwrap();
    let c = pointcloud2_from_scan(
        &s,
        &CloudEncoding {
            organised: false,
            ring: false,
            ..Default::default()
        },
    );
    w.write_cloud("/cloud", &c, false).unwrap();
    w.finish().unwrap();
    let o = trunkline(&["extract", "u.mcap"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("virtual rows (spinning, chosen from the cloud")
            && e.contains("from the cloud's own spacing"),
        "{e}"
    );
}

#[test]
fn mcap_out_has_one_landmark_topic_per_input_topic() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Two lidars: /front/points and /rear/points, two scans each, interleaved in time.
    let mut w = PointCloudMcapWriter::create(&d.join("two.mcap"), None, Some(1)).unwrap();
    for (k, seed) in (1..=4u64).enumerate() {
        let s = sim_scan(seed);
        let topic = if k % 2 == 0 {
            "/front/points"
        } else {
            "/rear/points"
        };
        let c = pointcloud2_from_scan(
            &s,
            &CloudEncoding {
                frame_id: "velodyne".into(),
                stamp_s: 100.0 + k as f64 * 0.1,
                ..Default::default()
            },
        );
        w.write_cloud(topic, &c, false).unwrap();
    }
    w.finish().unwrap();
    let o = trunkline(
        &[
            "extract",
            "two.mcap",
            "-o",
            "t.json",
            "--mcap-out",
            "out.mcap",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(d.join("out.mcap")).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    topics.sort_unstable();
    assert_eq!(
        topics,
        [
            "/front/points",
            "/rear/points",
            "/trunkline/front/points/scene",
            "/trunkline/front/points/trunks",
            "/trunkline/rear/points/scene",
            "/trunkline/rear/points/trunks",
        ]
    );
    // Each scene goes to its input's landmark topic; the entity ids hold no path.
    let dir_name = d.display().to_string();
    let mut per_topic = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        if m.channel.topic.ends_with("/trunks") {
            let arr: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert!(!arr.to_string().contains("trunks:/tmp"));
            *per_topic.entry(m.channel.topic.clone()).or_insert(0) += 1;
        }
        if m.channel.topic.ends_with("/scene") {
            let text = String::from_utf8_lossy(&m.data);
            let prefix = m.channel.topic.trim_end_matches("/scene");
            assert!(
                text.contains(&format!("trunks:{prefix}")),
                "entity id on {prefix}"
            );
            assert!(!text.contains(&dir_name), "a file path in an entity id");
        }
    }
    assert_eq!(per_topic.values().copied().collect::<Vec<_>>(), [2, 2]);
    python_check(&d.join("out.mcap"), 4);
}

#[test]
fn report_rows_of_an_mcap_name_their_topic() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_mcap(&d.join("in.mcap"), 2, None);
    let o = trunkline(
        &[
            "report", "in.mcap", "-o", "r.html", "--json", "r.json", "--csv", "r.csv",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("r.json")).unwrap()).unwrap();
    let sources: Vec<&str> = r["scans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["source"].as_str().unwrap())
        .collect();
    assert_eq!(sources, ["in.mcap:/points", "in.mcap:/points"]);
    let page = std::fs::read_to_string(d.join("r.html")).unwrap();
    assert!(
        page.contains("in.mcap:/points scan 1"),
        "map caption without the topic"
    );
    let csv = std::fs::read_to_string(d.join("r.csv")).unwrap();
    assert!(csv
        .lines()
        .skip(1)
        .all(|l| l.starts_with("in.mcap:/points,")));
}
