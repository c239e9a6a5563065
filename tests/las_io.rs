//! LAS/LAZ round trips and bad input, through the library and the binary.

use std::path::{Path, PathBuf};
use std::process::Command;
use trunkline::io::{read_las, write_las, ReadOptions};
use trunkline::scan::{Point, RowSource, Scan};

fn sample_scan() -> Scan {
    let mut pts = Vec::new();
    for row in 0..7u32 {
        for col in (0..50u32).filter(|c| c % 7 != 3) {
            let a = col as f64 * 0.01 + row as f64 * 0.1;
            let r = 3.0 + 0.37 * row as f64;
            let mut p = Point::new(
                (r * a.cos()) as f32,
                (r * a.sin()) as f32,
                (0.1 * row as f64 - 0.5) as f32,
                row,
                col,
            );
            p.set_intensity(Some((row * 100 + col) as f32));
            p.set_time_s(Some(1.5 + row as f64 * 0.01));
            pts.push(p);
        }
    }
    let mut s = Scan::from_points(pts, RowSource::Real).unwrap();
    s.origin_m = [350_000.0, 5_000_000.0, 120.0]; // UTM-like: exercises offsets
    s
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_trunkline"))
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn las_and_laz_round_trip_keep_coordinates_rows_and_columns() {
    let dir = tmp();
    let scan = sample_scan();
    for name in ["s.las", "s.laz"] {
        let path = dir.path().join(name);
        write_las(&path, &scan).unwrap();
        let opts = ReadOptions {
            origin_m: scan.origin_m,
            ..ReadOptions::default()
        };
        let back = read_las(&path, &opts).unwrap();
        assert_eq!(back.info.compressed, name.ends_with(".laz"));
        assert_eq!(back.info.version, "1.4");
        assert_eq!(back.scan.row_source, RowSource::Real);
        assert_eq!(back.scan.point_count(), scan.point_count());
        for (a, b) in scan.points().zip(back.scan.points()) {
            assert_eq!((a.row, a.column), (b.row, b.column));
            for (x, y) in [(a.x, b.x), (a.y, b.y), (a.z, b.z)] {
                assert!((x - y).abs() <= 1e-4, "{x} vs {y}"); // scale 0.1 mm
            }
            assert_eq!(a.intensity(), b.intensity());
            assert!((a.time_s().unwrap() - b.time_s().unwrap()).abs() < 1e-9);
        }
    }
}

#[test]
fn virtual_rows_of_a_shuffled_file() {
    let dir = tmp();
    let mut scan = sample_scan();
    scan.origin_m = [0.0; 3];
    // Shuffle by writing through a scan whose rows are all 0 and columns unique.
    let pts: Vec<Point> = scan
        .points()
        .enumerate()
        .map(|(i, p)| Point::new(p.x, p.y, p.z, 0, (i * 7919 % 10_007) as u32))
        .collect();
    let flat = Scan::from_points(pts, RowSource::Real).unwrap();
    let path = dir.path().join("flat.laz");
    write_las(&path, &flat).unwrap();
    let opts = ReadOptions {
        force_virtual: true,
        ..ReadOptions::default()
    };
    let back = read_las(&path, &opts).unwrap();
    assert_eq!(back.scan.row_source, RowSource::Virtual);
    assert!(back.rows.virtual_choice().is_some());
    assert!(back.scan.point_count() > scan.point_count() * 9 / 10);
}

fn write_bytes(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Runs `trunkline extract FILE -o OUT` and checks: exit 2, the message names the file
/// and contains `cause`, and no output file is left behind.
fn assert_clean_failure(file: &Path, cause: &str) {
    let dir = file.parent().unwrap();
    let out = dir.join("out.json");
    let o = bin()
        .arg("extract")
        .arg(file)
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(
        err.contains(&file.display().to_string()),
        "no file name in: {err}"
    );
    assert!(err.to_lowercase().contains(cause), "no `{cause}` in: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(!out.exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn not_las_is_a_clear_error() {
    let dir = tmp();
    let p = write_bytes(
        dir.path(),
        "notes.laz",
        b"hello, this is not a point cloud at all",
    );
    assert_clean_failure(&p, "not a readable las");
}

#[test]
fn missing_file_is_a_clear_error() {
    let dir = tmp();
    assert_clean_failure(&dir.path().join("absent.laz"), "no such file");
}

#[test]
fn truncated_las_and_laz_are_clear_errors() {
    let dir = tmp();
    let mut scan = sample_scan();
    scan.origin_m = [0.0; 3];
    for name in ["t.las", "t.laz"] {
        let full = dir.path().join(format!("full-{name}"));
        write_las(&full, &scan).unwrap();
        let bytes = std::fs::read(&full).unwrap();
        let cut = write_bytes(dir.path(), name, &bytes[..bytes.len() * 2 / 3]);
        std::fs::remove_file(&full).unwrap();
        let e = read_las(&cut, &ReadOptions::default())
            .map(|_| ())
            .unwrap_err()
            .to_string();
        assert!(e.contains(name), "{e}");
        assert_clean_failure(
            &cut,
            if name.ends_with("las") {
                "truncated"
            } else {
                ""
            },
        );
        std::fs::remove_file(&cut).unwrap();
    }
}

#[test]
fn header_promising_more_points_is_a_clear_error() {
    let dir = tmp();
    let full = dir.path().join("full.las");
    let mut scan = sample_scan();
    scan.origin_m = [0.0; 3];
    write_las(&full, &scan).unwrap();
    let mut bytes = std::fs::read(&full).unwrap();
    std::fs::remove_file(&full).unwrap();
    // Claim four billion points: legacy 32-bit count at offset 107, LAS 1.4 count at 247.
    bytes[107..111].copy_from_slice(&4_000_000_000u32.to_le_bytes());
    bytes[247..255].copy_from_slice(&4_000_000_000u64.to_le_bytes());
    let p = write_bytes(dir.path(), "liar.las", &bytes);
    let e = read_las(&p, &ReadOptions::default())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("liar.las") && (e.contains("truncated") || e.contains("promises")),
        "{e}"
    );
    assert_clean_failure(&p, "");
}

#[test]
fn nan_scale_is_a_non_finite_coordinate_error() {
    let dir = tmp();
    let full = dir.path().join("full.las");
    let mut scan = sample_scan();
    scan.origin_m = [0.0; 3];
    write_las(&full, &scan).unwrap();
    let mut bytes = std::fs::read(&full).unwrap();
    std::fs::remove_file(&full).unwrap();
    bytes[131..139].copy_from_slice(&f64::NAN.to_le_bytes()); // x scale factor
    let p = write_bytes(dir.path(), "nan.las", &bytes);
    assert_clean_failure(&p, "non-finite");
    bytes[131..139].copy_from_slice(&f64::INFINITY.to_le_bytes());
    let p = write_bytes(dir.path(), "inf.las", &bytes);
    assert_clean_failure(&p, "non-finite");
}

#[test]
fn fractional_row_extra_bytes_are_a_clear_error() {
    use trunkline::io::extra_bytes::{ExtraBytes, ExtraField, ExtraType};
    let dir = tmp();
    let path = dir.path().join("floatrow.las");
    let eb = ExtraBytes {
        fields: vec![
            ExtraField::new("row", ExtraType::F64, 0),
            ExtraField::new("column", ExtraType::U16, 8),
        ],
    };
    let mut builder = las::Builder::from((1, 4));
    let mut format = las::point::Format::new(6).unwrap();
    format.extra_bytes = 10;
    builder.point_format = format;
    builder.vlrs.push(eb.to_vlr());
    let header = builder.into_header().unwrap();
    let mut w = las::Writer::from_path(&path, header).unwrap();
    for (i, row) in [1.0f64, 2.5].iter().enumerate() {
        let mut extra = row.to_le_bytes().to_vec();
        extra.extend_from_slice(&(i as u16).to_le_bytes());
        w.write_point(las::Point {
            x: 1.0,
            y: i as f64,
            z: 0.0,
            gps_time: Some(0.0),
            extra_bytes: extra,
            ..Default::default()
        })
        .unwrap();
    }
    w.close().unwrap();
    drop(w);
    let e = read_las(&path, &ReadOptions::default())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("floatrow.las") && e.contains("not an integer"),
        "{e}"
    );
    assert_clean_failure(&path, "not an integer");
}

#[test]
fn geo_referenced_file_without_origin_asks_for_one() {
    let dir = tmp();
    let p = dir.path().join("utm.laz");
    write_las(&p, &sample_scan()).unwrap();
    assert_clean_failure(&p, "--origin");
    let o = bin()
        .arg("extract")
        .arg(&p)
        .args(["--origin", "350000,5000000,120"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn info_reports_rows_and_format() {
    let dir = tmp();
    let p = dir.path().join("s.laz");
    let mut scan = sample_scan();
    scan.origin_m = [0.0; 3];
    write_las(&p, &scan).unwrap();
    let o = bin().arg("info").arg(&p).output().unwrap();
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("LAS 1.4 point format 6 (LAZ)"), "{text}");
    assert!(text.contains("rows        7 (real"), "{text}");
}

#[test]
fn laz_formats_6_to_10_with_many_chunks_pass_the_layer_check() {
    // The reader walks every layered chunk before `laz` decodes (FUZZING.md); valid files
    // of each layered format, with extra bytes and more than one chunk, must still read.
    let dir = tmp();
    for id in 6..=10u8 {
        let path = dir.path().join(format!("f{id}.laz"));
        let mut builder = las::Builder::from((1, 4));
        let mut format = las::point::Format::new(id).unwrap();
        format.extra_bytes = 3;
        format.is_compressed = true;
        builder.point_format = format;
        let header = builder.into_header().unwrap();
        let mut w = las::Writer::from_path(&path, header).unwrap();
        let n = 120_000u32; // three chunks of 50,000
        for i in 0..n {
            // A 300 × 400 grid of directions on a wall 10 m away: one point per beam.
            w.write_point(las::Point {
                x: 10.0,
                y: (i % 400) as f64 * 0.02 - 4.0,
                z: (i / 400) as f64 * 0.02 - 3.0,
                gps_time: Some(i as f64 * 1e-5),
                color: format.has_color.then_some(las::Color::new(1, 2, 3)),
                nir: format.has_nir.then_some(7),
                waveform: format.has_waveform.then(Default::default),
                extra_bytes: vec![i as u8, 1, 2],
                ..Default::default()
            })
            .unwrap();
        }
        w.close().unwrap();
        drop(w);
        let scan =
            read_las(&path, &ReadOptions::default()).unwrap_or_else(|e| panic!("format {id}: {e}"));
        // Every point decoded (a short read is an error); virtual rows merge a few beams.
        assert_eq!(scan.info.points, n as u64, "format {id}");
        assert!(scan.scan.point_count() > n as usize * 9 / 10, "format {id}");
    }
}
