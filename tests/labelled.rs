//! `extract --labelled-out`: the scan's points with the trunk each was made of, read
//! back with the `las` crate; `info` showing the CRS; `-` for standard input; `-q`/`-v`.

mod support;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use trunkline::io::extra_bytes::ExtraBytes;
use trunkline::io::pointcloud2::{pointcloud2_from_scan, CloudEncoding};
use trunkline::scan::{NoddingSensor, Sensor, SpinningSensor};
use trunkline::sim::{
    generate_scene, generate_scene_with, pose_on_ground, simulate, SceneKind, SceneParams,
    SimOptions,
};

const WKT: &str = r#"PROJCS["WGS 84 / UTM zone 33N",GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563,AUTHORITY["EPSG","7030"]],AUTHORITY["EPSG","6326"]],PRIMEM["Greenwich",0],UNIT["degree",0.0174532925199433],AUTHORITY["EPSG","4326"]],PROJECTION["Transverse_Mercator"],PARAMETER["central_meridian",15],PARAMETER["scale_factor",0.9996],PARAMETER["false_easting",500000],UNIT["metre",1,AUTHORITY["EPSG","9001"]],AUTHORITY["EPSG","32633"]]"#;

fn trunkline(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every point of a LAS file, and its header.
fn read_points(path: &Path) -> (las::Header, Vec<las::Point>) {
    let mut r = las::Reader::from_path(path).unwrap();
    let pts: Vec<las::Point> = r.read_all().unwrap().points().map(Result::unwrap).collect();
    (r.header().clone(), pts)
}

/// `trunk_id` of each point (from the Extra Bytes descriptor).
fn trunk_ids(header: &las::Header, pts: &[las::Point]) -> Vec<i32> {
    let eb = ExtraBytes::from_header(header).unwrap();
    let f = eb.find("trunk_id").expect("a trunk_id dimension");
    assert_eq!(f.kind, trunkline::io::extra_bytes::ExtraType::I32);
    pts.iter()
        .map(|p| i32::from_le_bytes(p.extra_bytes[f.offset..f.offset + 4].try_into().unwrap()))
        .collect()
}

/// Points per trunk id in the labelled file, and per trunk in the JSON of the run.
fn counts(ids: &[i32]) -> BTreeMap<i32, u64> {
    let mut m = BTreeMap::new();
    for &i in ids.iter().filter(|&&i| i >= 0) {
        *m.entry(i).or_insert(0) += 1;
    }
    m
}

fn json_counts(scan: &serde_json::Value) -> BTreeMap<i32, u64> {
    scan["trunks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            (
                t["id"].as_i64().unwrap() as i32,
                t["points"].as_u64().unwrap(),
            )
        })
        .collect()
}

/// scans/normal.laz moved to UTM coordinates (offset 500 000, 4 100 000, 100 m; scale
/// 1 mm) with a WKT CRS: a geo-referenced organised scan.
fn geo_referenced_copy(path: &Path) {
    let mut r = las::Reader::from_path("scans/normal.laz").unwrap();
    let mut b = las::Builder::from(r.header().clone());
    b.vlrs.retain(|v| !las::laz::is_laszip_vlr(v));
    b.point_format.is_compressed = false;
    let t = |offset| las::Transform {
        scale: 1e-3,
        offset,
    };
    b.transforms = las::Vector {
        x: t(500_000.0),
        y: t(4_100_000.0),
        z: t(0.0),
    };
    b.vlrs.push(las::Vlr {
        user_id: "LASF_Projection".into(),
        record_id: 2112,
        description: "OGC WKT".into(),
        data: WKT.as_bytes().to_vec(),
    });
    b.has_wkt_crs = true;
    let mut w = las::Writer::from_path(path, b.into_header().unwrap()).unwrap();
    for p in r.read_all().unwrap().points() {
        let mut p = p.unwrap();
        p.x += 500_000.0;
        p.y += 4_100_000.0;
        p.z += 100.0;
        w.write_point(p).unwrap();
    }
    w.close().unwrap();
}

#[test]
fn an_organised_scan_labels_exactly_each_trunks_points_and_keeps_scale_offset_crs() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("utm.las");
    geo_referenced_copy(&input);
    let out = dir.path().join("labelled.laz");
    let json = dir.path().join("trunks.json");
    let o = trunkline(&[
        "extract",
        s(&input),
        "--origin",
        "500000,4100000,100",
        "--format",
        "json",
        "-o",
        s(&json),
        "--labelled-out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let (hin, pin) = read_points(&input);
    let (hout, pout) = read_points(&out);
    assert!(hout.point_format().is_compressed);
    assert_eq!(pout.len(), pin.len());
    assert_eq!(hout.number_of_points(), hin.number_of_points());
    assert_eq!(hout.transforms(), hin.transforms());
    assert_eq!(hout.get_wkt_crs_bytes(), Some(WKT.as_bytes()));
    assert!(hout.has_wkt_crs());
    // The input's own dimensions are kept, trunk_id after them.
    let eb = ExtraBytes::from_header(&hout).unwrap();
    let names: Vec<&str> = eb.fields.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["row", "column", "trunk_id"]);
    let ids = trunk_ids(&hout, &pout);
    let want = json_counts(&doc["scans"][0]);
    assert!(want.len() >= 8, "{want:?}"); // 9 measured
    assert_eq!(counts(&ids), want);
    assert_eq!(
        ids.iter().filter(|&&i| i >= 0).count() as u64,
        want.values().sum::<u64>()
    );
    for ((a, b), id) in pin.iter().zip(&pout).zip(&ids) {
        assert_eq!((a.x, a.y, a.z), (b.x, b.y, b.z));
        assert_eq!(a.intensity, b.intensity);
        assert_eq!(a.gps_time, b.gps_time);
        assert_eq!(&b.extra_bytes[..8], &a.extra_bytes[..8]);
        let class = u8::from(b.classification);
        assert_eq!(class, if *id >= 0 { 5 } else { 1 }, "{id}");
    }
    // `info` names the CRS of both.
    for f in [&input, &out] {
        let o = trunkline(&["info", s(f), "--origin", "500000,4100000,100"]);
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("crs         WKT \"WGS 84 / UTM zone 33N\" (EPSG:32633)"),
            "{text}"
        );
    }
    // The labelled file is no input of a second run's outputs.
    let o = trunkline(&[
        "extract",
        s(&out),
        "--origin",
        "500000,4100000,100",
        "--labelled-out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("is also the input"), "{}", stderr(&o));
}

/// A 9 m plot on a 25° slope seen from four stations, merged in world coordinates.
fn merged_plot() -> Vec<[f64; 3]> {
    let p = SceneParams {
        tree_density_per_100m2: 6.0,
        max_tree_distance_m: 9.0,
        clear_radius_m: 0.5,
        ground_slope_rad: 25f64.to_radians(),
        ..SceneParams::for_kind(SceneKind::Sloped)
    };
    let scene = generate_scene_with(&p, 2).unwrap();
    let sensor = Sensor::Nodding(NoddingSensor::hokuyo_utm30lx());
    let mut out = Vec::new();
    for (k, &(x, y, yaw)) in [
        (0.0, 0.0, 0.0),
        (5.5, 0.0, 2.0),
        (0.0, 5.5, -1.0),
        (-5.5, 0.0, 0.7),
    ]
    .iter()
    .enumerate()
    {
        let pose = pose_on_ground(&scene, x, y, yaw, 0.0, 0.0);
        let sim = simulate(
            &scene,
            &sensor,
            &pose,
            &SimOptions::default(),
            11 + k as u64,
        )
        .unwrap();
        for p in sim.scan.points() {
            let w = pose * nalgebra::Point3::new(p.x as f64, p.y as f64, p.z as f64);
            out.push([w.x, w.y, w.z]);
        }
    }
    out
}

/// GeoTIFF keys: projected CRS EPSG:32633, citation in the ASCII record.
fn geotiff_vlrs() -> Vec<las::Vlr> {
    let keys: [u16; 16] = [
        1, 1, 0, 3, 1024, 0, 1, 1, 3072, 0, 1, 32633, 1026, 34737, 22, 0,
    ];
    let vlr = |record_id, data: Vec<u8>| las::Vlr {
        user_id: "LASF_Projection".into(),
        record_id,
        description: String::new(),
        data,
    };
    vec![
        vlr(34735, keys.iter().flat_map(|k| k.to_le_bytes()).collect()),
        vlr(34737, b"WGS 84 / UTM zone 33N|\0".to_vec()),
    ]
}

fn write_plot(path: &Path, xyz: &[[f64; 3]]) {
    let mut b = las::Builder::from((1, 2));
    b.point_format = las::point::Format::new(1).unwrap();
    let t = las::Transform {
        scale: 1e-4,
        offset: 0.0,
    };
    b.transforms = las::Vector { x: t, y: t, z: t };
    b.vlrs = geotiff_vlrs();
    let mut w = las::Writer::from_path(path, b.into_header().unwrap()).unwrap();
    for (k, p) in xyz.iter().enumerate() {
        w.write_point(las::Point {
            x: p[0],
            y: p[1],
            z: p[2],
            intensity: (k % 4000) as u16,
            gps_time: Some(k as f64 * 1e-3),
            ..Default::default()
        })
        .unwrap();
    }
    w.close().unwrap();
}

#[test]
fn a_multiview_plot_labels_stem_inliers_and_ground_of_its_ground_model() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("plot.las");
    write_plot(&input, &merged_plot());
    let out = dir.path().join("plot_labelled.las");
    let o = trunkline(&[
        "extract",
        s(&input),
        "--format",
        "json",
        "--labelled-out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("stem pipeline"), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("CRS copied: GeoTIFF keys: EPSG:32633"),
        "{}",
        stderr(&o)
    );
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (hin, pin) = read_points(&input);
    let (hout, pout) = read_points(&out);
    assert_eq!(pout.len(), pin.len());
    assert_eq!(hout.version(), hin.version());
    assert_eq!(hout.point_format().to_u8().unwrap(), 1);
    assert_eq!(hout.transforms(), hin.transforms());
    let crs = |h: &las::Header| -> Vec<(u16, Vec<u8>)> {
        h.all_vlrs()
            .filter(|v| v.user_id == "LASF_Projection")
            .map(|v| (v.record_id, v.data.clone()))
            .collect()
    };
    assert_eq!(crs(&hout), crs(&hin));
    assert_eq!(crs(&hout).len(), 2);
    let ids = trunk_ids(&hout, &pout);
    let want = json_counts(&doc["scans"][0]);
    assert!(want.len() >= 12, "{want:?}"); // 14 measured
    assert_eq!(counts(&ids), want);
    // Brute force against the library on the same points: members are the inliers of
    // each stem's circles; ground is what its ground model marks (0.1 m band, measured
    // cell); the rest unclassified.
    let xyz: Vec<[f64; 3]> = pin.iter().map(|p| [p.x, p.y, p.z]).collect();
    let run =
        trunkline::stems::extract_stems(&xyz, &trunkline::stems::StemParams::default()).unwrap();
    let members = trunkline::trunk::TrunkMembership::from_stems(&run);
    let mut ground = 0;
    for (((q, p), id), a) in xyz.iter().zip(&pout).zip(&ids).zip(&pin) {
        assert_eq!((a.x, a.y, a.z), (p.x, p.y, p.z));
        assert_eq!((a.intensity, a.gps_time), (p.intensity, p.gps_time));
        let m = members.trunk_of([q[0] as f32, q[1] as f32, q[2] as f32]);
        assert_eq!(m.map_or(-1, |m| m as i32), *id);
        let h = q[2] - run.dtm.height_at(q[0], q[1]);
        let is_ground = h.abs() <= 0.1 && run.dtm.measured_at(q[0], q[1]);
        let class = u8::from(p.classification);
        let expect = match (*id >= 0, is_ground) {
            (true, _) => 5,
            (false, true) => 2,
            _ => 1,
        };
        assert_eq!(class, expect);
        ground += usize::from(class == 2);
    }
    // The plot is mostly ground seen from four stations: 72% measured.
    assert!(ground * 100 > xyz.len() * 65, "{ground} of {}", xyz.len());
    let o = trunkline(&["info", s(&out)]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("crs         GeoTIFF keys: EPSG:32633 \"WGS 84 / UTM zone 33N\""),
        "{text}"
    );
    // -q: a clean run prints nothing on stderr (the multi-view choice is a note).
    let o = trunkline(&["extract", s(&input), "--format", "json"]);
    assert!(stderr(&o).contains("multi-view cloud"), "{}", stderr(&o));
    let o = trunkline(&["-q", "extract", s(&input), "--format", "json"]);
    assert!(o.status.success());
    assert_eq!(stderr(&o), "");
}

#[test]
fn quiet_still_prints_warnings() {
    // A tree map with a row without coordinates: `locate` warns, `-q` or not.
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("map.csv");
    let o = trunkline(&[
        "extract",
        "scans/normal.laz",
        "--format",
        "trees",
        "-o",
        s(&map),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&map).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let mut row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    row[header.iter().position(|h| *h == "x").unwrap()] = "nan";
    std::fs::write(&map, format!("{text}{}\n", row.join(","))).unwrap();
    for quiet in [false, true] {
        let mut args = vec!["locate", "scans/normal.laz", "--map", s(&map)];
        if quiet {
            args.insert(0, "-q");
        }
        let o = trunkline(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(err.starts_with("trunkline: warning: "), "{err}");
        assert!(
            err.contains("skipped 1 row(s) without finite x and y"),
            "{err}"
        );
        assert_eq!(err.lines().count(), 1, "{err}");
    }
}

#[test]
fn standard_input_gives_the_json_of_the_file() {
    let strip = |v: &mut serde_json::Value| {
        let scan = &mut v["scans"][0];
        scan["elapsed_s"] = 0.into();
        scan["stats"]["timings"] = 0.into();
        v["source"].take()
    };
    let mut file: serde_json::Value = serde_json::from_slice(
        &trunkline(&["extract", "scans/normal.laz", "--format", "json"]).stdout,
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["extract", "-", "--format", "json"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(&std::fs::read("scans/normal.laz").unwrap())
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let mut piped: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(strip(&mut file), "scans/normal.laz");
    assert_eq!(strip(&mut piped), "-");
    assert_eq!(piped, file);
    // An empty standard input is a usage error.
    let o = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["extract", "-"])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("standard input (`-`) is empty"),
        "{}",
        stderr(&o)
    );
    // `info -` reads it too, and says there is no CRS.
    let o = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["info", "-"])
        .stdin(std::fs::File::open("scans/normal.laz").unwrap())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.starts_with("-\n"), "{text}");
    assert!(text.contains("crs         none declared"), "{text}");
    // `register A -` reads it as well (as does `locate -`).
    let file = trunkline(&[
        "register",
        "scans/normal.laz",
        "scans/sloped.laz",
        "--format",
        "json",
    ]);
    let o = Command::new(env!("CARGO_BIN_EXE_trunkline"))
        .args(["register", "scans/normal.laz", "-", "--format", "json"])
        .stdin(std::fs::File::open("scans/sloped.laz").unwrap())
        .output()
        .unwrap();
    // Two different scenes: a degenerate result, exit 1 both ways, the same record.
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(o.status.code(), file.status.code());
    assert_eq!(o.stdout, file.stdout);
}

#[test]
fn verbose_prints_the_stages_and_quiet_keeps_errors() {
    let o = trunkline(&["extract", "scans/normal.laz", "-v"]);
    assert!(o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("trunkline: scans/normal.laz (scan 0): ")
            && err.contains("segment+assemble")
            && err.contains("trunkline: done in"),
        "{err}"
    );
    // -q hides no error.
    let o = trunkline(&["-q", "extract", "scans/normal.laz", "no-such.laz"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("trunkline: error: "), "{}", stderr(&o));
    let o = trunkline(&["extract", "-q", "-v", "scans/normal.laz"]);
    assert_eq!(o.status.code(), Some(2));
}

/// One simulated scan of a normal scene.
fn one_scan(sensor: Sensor, seed: u64) -> trunkline::scan::Scan {
    let scene = generate_scene(SceneKind::Normal, seed);
    let pose = pose_on_ground(&scene, 0.0, 0.0, 0.0, 0.0, 0.0);
    simulate(&scene, &sensor, &pose, &SimOptions::default(), seed)
        .unwrap()
        .scan
}

#[test]
fn an_unorganised_scan_labels_the_points_its_virtual_rows_gave_the_trunks() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("cloud.las");
    let scan = one_scan(Sensor::Nodding(NoddingSensor::hokuyo_utm30lx()), 4);
    let xyz: Vec<[f64; 3]> = scan
        .points()
        .map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect();
    support::write_plain_las(&input, &xyz);
    let out = dir.path().join("cloud_labelled.laz");
    let o = trunkline(&[
        "extract",
        s(&input),
        "--format",
        "json",
        "--labelled-out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("virtual rows"), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (hout, pout) = read_points(&out);
    assert_eq!(pout.len(), xyz.len());
    let ids = trunk_ids(&hout, &pout);
    let want = json_counts(&doc["scans"][0]);
    assert!(want.len() >= 13, "{want:?}"); // 15 measured
    assert_eq!(counts(&ids), want);
    assert!(hout.all_vlrs().all(|v| v.user_id != "LASF_Projection"));
}

#[test]
fn mcap_scans_are_labelled_scan_by_scan_without_a_crs() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("drive.mcap");
    let mut w = trunkline::io::mcap::PointCloudMcapWriter::create(&input, None, None).unwrap();
    let mut total = 0;
    for seed in [6, 7] {
        let scan = one_scan(Sensor::Spinning(SpinningSensor::os1_64()), seed);
        total += scan.point_count();
        let enc = CloudEncoding {
            stamp_s: 100.0 + seed as f64,
            ..CloudEncoding::default()
        };
        w.write_cloud("/points", &pointcloud2_from_scan(&scan, &enc), false)
            .unwrap();
    }
    w.finish().unwrap();
    let out = dir.path().join("drive.las");
    let o = trunkline(&[
        "extract",
        s(&input),
        "--format",
        "json",
        "--labelled-out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("no CRS"), "{}", stderr(&o));
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (hout, pout) = read_points(&out);
    assert_eq!(pout.len(), total);
    assert!(hout.all_vlrs().all(|v| v.user_id != "LASF_Projection"));
    let ids = trunk_ids(&hout, &pout);
    let eb = ExtraBytes::from_header(&hout).unwrap();
    let scan_of = eb.find("scan").unwrap().offset;
    let scans = doc["scans"].as_array().unwrap();
    assert_eq!(scans.len(), 2);
    let mut trunks = 0;
    for sc in scans {
        let k = sc["index"].as_u64().unwrap() as u32;
        let mine: Vec<i32> = pout
            .iter()
            .zip(&ids)
            .filter(|(p, _)| {
                u32::from_le_bytes(p.extra_bytes[scan_of..scan_of + 4].try_into().unwrap()) == k
            })
            .map(|(_, &i)| i)
            .collect();
        assert_eq!(mine.len() as u64, sc["points"].as_u64().unwrap());
        assert_eq!(counts(&mine), json_counts(sc));
        trunks += json_counts(sc).len();
    }
    assert!(trunks >= 22, "{trunks} trunks"); // 26 measured
}
