//! MCAP / PointCloud2 input: round trips against LAS, and bad input.

use std::path::{Path, PathBuf};
use trunkline::io::mcap::{McapReadOptions, McapScan, McapScanReader, PointCloudMcapWriter};
use trunkline::io::pointcloud2::{pointcloud2_from_scan, CloudEncoding, PointCloud2};
use trunkline::io::RowProvenance;
use trunkline::io::{read_las, write_las, ReadOptions};
use trunkline::params::Params;
use trunkline::scan::{Scan, Sensor, SpinningSensor};
use trunkline::sim::{generate_scene, pose_on_ground, simulate, SceneKind, SimOptions};
use trunkline::trunk::{extract, Trunk};

fn spinning_scan(sensor: SpinningSensor, kind: SceneKind, seed: u64) -> Scan {
    let scene = generate_scene(kind, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    let mut sim = simulate(
        &scene,
        &Sensor::Spinning(sensor),
        &pose,
        &SimOptions::default(),
        seed,
    )
    .unwrap();
    sim.scan.timestamp_s = Some(1_700_000_000.25 + seed as f64);
    sim.scan
}

fn read_all(path: &Path, opts: &McapReadOptions) -> (Vec<McapScan>, Vec<String>) {
    let mut ok = Vec::new();
    let mut errs = Vec::new();
    for item in McapScanReader::open(path, opts).unwrap() {
        match item {
            Ok(s) => ok.push(s),
            Err(e) => errs.push(e.to_string()),
        }
    }
    (ok, errs)
}

fn assert_same_trunks(a: &[Trunk], b: &[Trunk], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: trunk counts");
    for (x, y) in a.iter().zip(b) {
        assert!(
            (x.bottom_m - y.bottom_m).norm() < 2e-3 && (x.top_m - y.top_m).norm() < 2e-3,
            "{what}: axis {x:?} vs {y:?}"
        );
        assert!((x.radius_m - y.radius_m).abs() < 1e-3, "{what}: radius");
        assert_eq!(x.label, y.label, "{what}: label");
    }
}

struct Variant {
    name: &'static str,
    organised: bool,
    float64: bool,
    cdr_be: bool,
    data_be: bool,
}

const VARIANTS: [Variant; 6] = [
    Variant {
        name: "/organised_f32_le",
        organised: true,
        float64: false,
        cdr_be: false,
        data_be: false,
    },
    Variant {
        name: "/organised_f64_be",
        organised: true,
        float64: true,
        cdr_be: true,
        data_be: true,
    },
    Variant {
        name: "/organised_f32_mixed",
        organised: true,
        float64: false,
        cdr_be: true,
        data_be: false,
    },
    Variant {
        name: "/rings_f32_be",
        organised: false,
        float64: false,
        cdr_be: true,
        data_be: true,
    },
    Variant {
        name: "/rings_f64_le",
        organised: false,
        float64: true,
        cdr_be: false,
        data_be: false,
    },
    Variant {
        name: "/rings_f64_mixed",
        organised: false,
        float64: true,
        cdr_be: false,
        data_be: true,
    },
];

fn write_variants(path: &Path, scan: &Scan, compression: Option<mcap::Compression>) {
    let mut w = PointCloudMcapWriter::create(path, compression, None).unwrap();
    for v in &VARIANTS {
        let enc = CloudEncoding {
            organised: v.organised,
            ring: true,
            float64: v.float64,
            data_big_endian: v.data_be,
            frame_id: "os_sensor".into(),
            stamp_s: scan.timestamp_s.unwrap(),
        };
        w.write_cloud(v.name, &pointcloud2_from_scan(scan, &enc), v.cdr_be)
            .unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn round_trips_give_the_trunks_of_las() {
    let dir = tempfile::tempdir().unwrap();
    let params = Params::default();
    for (sensor, seed) in [(SpinningSensor::vlp16(), 3), (SpinningSensor::os1_64(), 4)] {
        let name = sensor.name.clone();
        let scan = spinning_scan(sensor, SceneKind::Normal, seed);
        let las = dir.path().join(format!("{name}.las"));
        write_las(&las, &scan).unwrap();
        let from_las = read_las(&las, &ReadOptions::default()).unwrap().scan;
        let want = extract(&from_las, &params).unwrap().trunks;
        assert!(want.len() >= 3, "{name}: only {} trunks", want.len());

        let mcap = dir.path().join(format!("{name}.mcap"));
        write_variants(&mcap, &scan, Some(mcap::Compression::Zstd));
        let (scans, errs) = read_all(&mcap, &McapReadOptions::default());
        assert!(errs.is_empty(), "{errs:?}");
        assert_eq!(scans.len(), VARIANTS.len());
        for (s, v) in scans.iter().zip(&VARIANTS) {
            assert_eq!(s.topic, v.name);
            assert_eq!(s.cloud.frame_id, "os_sensor");
            assert_eq!(s.cloud.scan.timestamp_s, scan.timestamp_s);
            assert_eq!(s.cloud.scan.point_count(), scan.point_count(), "{}", v.name);
            if v.organised {
                assert_eq!(s.cloud.rows, RowProvenance::Recorded);
            } else {
                assert!(matches!(s.cloud.rows, RowProvenance::Rings { .. }));
            }
            let got = extract(&s.cloud.scan, &params).unwrap().trunks;
            assert_same_trunks(&want, &got, &format!("{name} {}", v.name));
        }
    }
}

#[test]
fn uncompressed_and_lz4_files_read_alike() {
    let dir = tempfile::tempdir().unwrap();
    let scan = spinning_scan(SpinningSensor::vlp16(), SceneKind::Normal, 5);
    let mut counts = Vec::new();
    for (k, c) in [
        None,
        Some(mcap::Compression::Lz4),
        Some(mcap::Compression::Zstd),
    ]
    .into_iter()
    .enumerate()
    {
        let p = dir.path().join(format!("c{k}.mcap"));
        write_variants(&p, &scan, c);
        let (scans, errs) = read_all(&p, &McapReadOptions::default());
        assert!(errs.is_empty(), "{errs:?}");
        counts.push(
            scans
                .iter()
                .map(|s| s.cloud.scan.point_count())
                .collect::<Vec<_>>(),
        );
    }
    assert_eq!(counts[0], counts[1]);
    assert_eq!(counts[0], counts[2]);
}

#[test]
fn topic_filter_picks_topics() {
    let dir = tempfile::tempdir().unwrap();
    let scan = spinning_scan(SpinningSensor::vlp16(), SceneKind::Normal, 6);
    let p = dir.path().join("t.mcap");
    write_variants(&p, &scan, None);
    let opts = McapReadOptions {
        topics: vec!["/rings_f64_le".into(), "/organised_f32_le".into()],
        ..Default::default()
    };
    let (scans, errs) = read_all(&p, &opts);
    assert!(errs.is_empty(), "{errs:?}");
    let topics: Vec<&str> = scans.iter().map(|s| s.topic.as_str()).collect();
    assert_eq!(topics, ["/organised_f32_le", "/rings_f64_le"]);
    assert_eq!(
        scans.iter().map(|s| s.index).collect::<Vec<_>>(),
        vec![0, 1]
    );
    let opts = McapReadOptions {
        topics: vec!["/nope".into()],
        ..Default::default()
    };
    let (scans, errs) = read_all(&p, &opts);
    assert!(scans.is_empty());
    assert_eq!(errs.len(), 1);
    assert!(
        errs[0].contains("topic `/nope` not in the file") && errs[0].contains("/rings_f32_be"),
        "{}",
        errs[0]
    );
}

// ---- bad input ----------------------------------------------------------------------

/// A small organised cloud (a cylinder seen by 16 rings), cheap to write many times.
fn small_cloud(stamp_s: f64) -> PointCloud2<'static> {
    use trunkline::scan::{Point, RowSource};
    let mut pts = Vec::new();
    for r in 0..16u32 {
        for c in 0..200u32 {
            let a = (c as f32 * 0.2 - 20.0).to_radians();
            let e = (r as f32 * 2.0 - 15.0).to_radians();
            pts.push(Point::new(
                8.0 * e.cos() * a.cos(),
                8.0 * e.cos() * a.sin(),
                8.0 * e.sin(),
                r,
                c,
            ));
        }
    }
    let scan = Scan::from_points(pts, RowSource::Real).unwrap();
    pointcloud2_from_scan(
        &scan,
        &CloudEncoding {
            stamp_s,
            ..Default::default()
        },
    )
}

/// Writes 5 messages on /points (message `bad` replaced by `broken`) plus one String
/// message on /chatter, one message per chunk.
fn file_with(
    path: &Path,
    bad: usize,
    broken: impl Fn(PointCloud2<'static>) -> PointCloud2<'static>,
) {
    let mut w = PointCloudMcapWriter::create(path, Some(mcap::Compression::Zstd), Some(1)).unwrap();
    for i in 0..5 {
        let c = small_cloud(10.0 + i as f64);
        let c = if i == bad { broken(c) } else { c };
        w.write_cloud("/points", &c, false).unwrap();
    }
    w.write_raw(
        "/chatter",
        Some(("std_msgs/msg/String", "jsonschema", b"{}")),
        b"{\"data\": \"hi\"}",
        20,
    )
    .unwrap();
    w.finish().unwrap();
}

fn tmp(name: &str) -> (tempfile::TempDir, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join(name);
    (d, p)
}

fn check_one_bad(path: &Path, cause: &str) {
    let mut r = McapScanReader::open(path, &McapReadOptions::default()).unwrap();
    let items: Vec<_> = r.by_ref().collect();
    let errs: Vec<String> = items
        .iter()
        .filter_map(|i| i.as_ref().err().map(|e| e.to_string()))
        .collect();
    assert_eq!(errs.len(), 1, "{errs:?}");
    let e = &errs[0];
    assert!(
        e.contains("topic /points, message 2") && e.contains(cause),
        "{e}"
    );
    let ok: Vec<usize> = items
        .iter()
        .filter_map(|i| i.as_ref().ok().map(|s| s.index))
        .collect();
    assert_eq!(ok, vec![0, 1, 3, 4]);
    assert_eq!(r.stats().messages_skipped, 1);
    assert_eq!(r.stats().scans, 4);
}

#[test]
fn fields_lacking_xyz() {
    let (_d, p) = tmp("f.mcap");
    file_with(&p, 2, |mut c| {
        c.fields.retain(|f| f.name != "z");
        c
    });
    check_one_bad(&p, "fields lack `z`");
}

#[test]
fn point_step_smaller_than_the_fields() {
    let (_d, p) = tmp("s.mcap");
    file_with(&p, 2, |mut c| {
        c.point_step = 10;
        c.row_step = 10 * c.width;
        c
    });
    check_one_bad(&p, "point_step 10 is smaller than the fields");
}

#[test]
fn data_shorter_than_row_step_times_height() {
    let (_d, p) = tmp("d.mcap");
    file_with(&p, 2, |mut c| {
        let n = c.data.len();
        c.data.to_mut().truncate(n - 100);
        c
    });
    check_one_bad(&p, "shorter than row_step × height");
}

#[test]
fn billions_of_points_allocate_nothing() {
    let (_d, p) = tmp("b.mcap");
    file_with(&p, 2, |mut c| {
        c.height = 1 << 20;
        c.width = 1 << 12;
        c.point_step = 24;
        c.row_step = 24 << 12;
        c
    });
    check_one_bad(&p, "shorter than row_step × height");
    let (_d, p) = tmp("b2.mcap");
    file_with(&p, 2, |mut c| {
        c.row_step = u32::MAX;
        c
    });
    check_one_bad(&p, "shorter than row_step × height");
}

#[test]
fn non_pointcloud2_schema_on_the_chosen_topic() {
    let (_d, p) = tmp("n.mcap");
    file_with(&p, 99, |c| c);
    let opts = McapReadOptions {
        topics: vec!["/chatter".into()],
        ..Default::default()
    };
    let (scans, errs) = read_all(&p, &opts);
    assert!(scans.is_empty());
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert!(
        errs[0].contains("topic /chatter, message 0")
            && errs[0].contains("schema `std_msgs/msg/String`")
            && errs[0].contains("not a ROS 2 sensor_msgs/msg/PointCloud2"),
        "{}",
        errs[0]
    );
}

/// Byte ranges of the records of an MCAP file: (opcode, body start, body length).
fn records(bytes: &[u8]) -> Vec<(u8, usize, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((op, at + 9, len));
        if op == 0x02 {
            break; // footer
        }
        at += 9 + len;
    }
    out
}

fn nth_chunk(bytes: &[u8], n: usize) -> (usize, usize) {
    let c: Vec<_> = records(bytes).into_iter().filter(|r| r.0 == 0x06).collect();
    (c[n].1, c[n].2)
}

fn check_chunk_skipped(path: &Path, cause: &str) {
    let mut r = McapScanReader::open(path, &McapReadOptions::default()).unwrap();
    let items: Vec<_> = r.by_ref().collect();
    let errs: Vec<String> = items
        .iter()
        .filter_map(|i| i.as_ref().err().map(|e| e.to_string()))
        .collect();
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert!(
        errs[0].contains("chunk 2") && errs[0].contains(cause) && errs[0].contains("skipped"),
        "{}",
        errs[0]
    );
    let ok = items.iter().filter(|i| i.is_ok()).count();
    assert_eq!(ok, 4);
    assert_eq!(r.stats().chunks_skipped, 1);
    assert_eq!(r.stats().messages_in_skipped_chunks, 1);
}

#[test]
fn chunk_with_a_bad_crc_is_skipped() {
    let (_d, p) = tmp("crc.mcap");
    file_with(&p, 99, |c| c);
    let mut bytes = std::fs::read(&p).unwrap();
    // Chunk 0 holds the schema and channel; chunk 2 holds message 1... find the chunk of
    // message index 1 by counting: chunk k (k ≥ 1) holds message k − 1 when the first
    // chunk holds schema + channel + message 0. Corrupt chunk 2's stored CRC.
    let (body, _) = nth_chunk(&bytes, 2);
    bytes[body + 24] ^= 0xff;
    std::fs::write(&p, &bytes).unwrap();
    check_chunk_skipped(&p, "CRC mismatch");
}

#[test]
fn chunk_with_bad_compression_is_skipped() {
    let (_d, p) = tmp("z.mcap");
    file_with(&p, 99, |c| c);
    let mut bytes = std::fs::read(&p).unwrap();
    let (body, len) = nth_chunk(&bytes, 2);
    // Chunk header: 8 + 8 + 8 + 4 + (4 + "zstd") + 8 = 44 bytes; scramble the data.
    for b in &mut bytes[body + 44 + 4..body + len.min(400)] {
        *b = b.wrapping_mul(31).wrapping_add(7);
    }
    std::fs::write(&p, &bytes).unwrap();
    let mut r = McapScanReader::open(&p, &McapReadOptions::default()).unwrap();
    let items: Vec<_> = r.by_ref().collect();
    let errs: Vec<String> = items
        .iter()
        .filter_map(|i| i.as_ref().err().map(|e| e.to_string()))
        .collect();
    assert_eq!(errs.len(), 1, "{errs:?}");
    assert!(
        errs[0].contains("chunk 2") && errs[0].contains("skipped"),
        "{}",
        errs[0]
    );
    assert_eq!(items.iter().filter(|i| i.is_ok()).count(), 4);
}

#[test]
fn chunk_announcing_a_huge_size_is_skipped() {
    let (_d, p) = tmp("h.mcap");
    file_with(&p, 99, |c| c);
    let mut bytes = std::fs::read(&p).unwrap();
    let (body, _) = nth_chunk(&bytes, 2);
    bytes[body + 16..body + 24].copy_from_slice(&(1u64 << 50).to_le_bytes());
    std::fs::write(&p, &bytes).unwrap();
    check_chunk_skipped(&p, "more than the");
}

#[test]
fn truncated_file_is_a_clear_error_after_the_good_messages() {
    let (_d, p) = tmp("t.mcap");
    file_with(&p, 99, |c| c);
    let bytes = std::fs::read(&p).unwrap();
    let (body, len) = nth_chunk(&bytes, 3);
    for cut in [body + len / 2, bytes.len() - 3, 12] {
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let (scans, errs) = read_all(&p, &McapReadOptions::default());
        assert_eq!(errs.len(), 1, "cut {cut}: {errs:?}");
        assert!(errs[0].contains("truncated"), "{}", errs[0]);
        if cut > 100 {
            assert!(scans.len() >= 2, "cut {cut}: {} scans", scans.len());
        }
    }
    // A record length pointing far past the end of the file.
    let mut bad = bytes.clone();
    let (body, _) = nth_chunk(&bytes, 1);
    bad[body - 8..body].copy_from_slice(&(u64::MAX / 2).to_le_bytes());
    std::fs::write(&p, &bad).unwrap();
    let (_, errs) = read_all(&p, &McapReadOptions::default());
    assert!(
        errs.last().unwrap().contains("more than the file holds"),
        "{errs:?}"
    );
}

#[test]
fn not_an_mcap_and_random_bytes_never_panic() {
    let (_d, p) = tmp("x.mcap");
    std::fs::write(&p, b"LASF not an mcap at all, just some bytes").unwrap();
    let (_, errs) = read_all(&p, &McapReadOptions::default());
    assert!(errs[0].contains("bad magic"), "{errs:?}");
    // Flip bytes all over a valid file: errors, never a panic.
    file_with(&p, 99, |c| c);
    let good = std::fs::read(&p).unwrap();
    let mut state = 0x2545_f491_u64;
    for _ in 0..200 {
        let mut b = good.clone();
        for _ in 0..4 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let i = (state % b.len() as u64) as usize;
            b[i] ^= (state >> 32) as u8 | 1;
        }
        std::fs::write(&p, &b).unwrap();
        let _ = read_all(&p, &McapReadOptions::default());
    }
}
