//! Writes the fuzz seed corpus (`fuzz/seeds/<target>/`) from the project's own writers:
//! tiny LAS/LAZ files, PointCloud2 messages, MCAP files and parameter files.
//!
//! `cargo run --release -p trunkline-dev --example fuzz_seeds -- fuzz/seeds`

use std::path::{Path, PathBuf};
use trunkline::io::extra_bytes::{ExtraBytes, ExtraField, ExtraType};
use trunkline::io::mcap::PointCloudMcapWriter;
use trunkline::io::pointcloud2::{encode_pointcloud2, pointcloud2_from_scan, CloudEncoding};
use trunkline::params::Params;
use trunkline::scan::{Point, RowSource, Scan};

/// A few rings of a 0.3 m trunk 4 m ahead, plus a stray point.
fn tiny_scan() -> Scan {
    let mut pts = Vec::new();
    for r in 0..4u32 {
        for c in 0..12u32 {
            let a = (c as f32 * 0.5 - 3.0).to_radians();
            let e = (r as f32 * 2.0 - 3.0).to_radians();
            let range = 4.0 + 0.3 * (1.0 - (c as f32 - 6.0).abs() / 6.0);
            pts.push(
                Point::new(
                    range * e.cos() * a.cos(),
                    range * e.cos() * a.sin(),
                    range * e.sin(),
                    r,
                    c,
                )
                .with_intensity(Some(10.0 * c as f32))
                .with_time_s(Some(r as f64 * 0.01)),
            );
        }
    }
    Scan::from_points(pts, RowSource::Real).unwrap()
}

fn write(dir: &Path, name: &str, bytes: &[u8]) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join(name), bytes).unwrap();
}

/// A LAS 1.2 file (point format 0 or 1) with only coordinates, or with a `ring` (u16).
fn plain_las(path: &Path, scan: &Scan, ring: bool) {
    let mut b = las::Builder::from((1, 2));
    b.point_format = las::point::Format::new(1).unwrap();
    if ring {
        let eb = ExtraBytes {
            fields: vec![ExtraField::new("ring", ExtraType::U16, 0)],
        };
        b.point_format.extra_bytes = 2;
        b.vlrs.push(eb.to_vlr());
    }
    let header = b.into_header().unwrap();
    let mut w = las::Writer::from_path(path, header).unwrap();
    for p in scan.points() {
        w.write_point(las::Point {
            x: p.x as f64,
            y: p.y as f64,
            z: p.z as f64,
            gps_time: Some(0.5),
            extra_bytes: if ring {
                (p.row as u16).to_le_bytes().to_vec()
            } else {
                Vec::new()
            },
            ..Default::default()
        })
        .unwrap();
    }
    w.close().unwrap();
}

fn main() {
    let root = PathBuf::from(std::env::args().nth(1).unwrap_or("fuzz/seeds".into()));
    let tmp = tempfile::tempdir().unwrap();
    let scan = tiny_scan();

    // LAS / LAZ
    let las_dir = root.join("las");
    for name in ["rows.las", "rows.laz"] {
        let p = tmp.path().join(name);
        trunkline::io::write_las(&p, &scan).unwrap();
        write(&las_dir, name, &std::fs::read(&p).unwrap());
    }
    for (name, ring) in [("plain.las", false), ("ring.las", true)] {
        let p = tmp.path().join(name);
        plain_las(&p, &scan, ring);
        write(&las_dir, name, &std::fs::read(&p).unwrap());
    }

    // Extra-bytes VLR payloads
    let eb_dir = root.join("extra_bytes");
    write(
        &eb_dir,
        "row_column_u32",
        &ExtraBytes::row_column_u32().to_vlr().data,
    );
    let mixed = ExtraBytes {
        fields: [
            ExtraType::U8,
            ExtraType::I16,
            ExtraType::F64,
            ExtraType::U64,
        ]
        .into_iter()
        .enumerate()
        .map(|(i, kind)| ExtraField::new(["ring", "Row", "column", "x"][i], kind, 0))
        .collect(),
    };
    write(&eb_dir, "mixed", &mixed.to_vlr().data);

    // PointCloud2 messages
    let pc_dir = root.join("pointcloud2");
    let encodings = [
        ("organised", CloudEncoding::default(), false),
        (
            "flat_ring_f64_be",
            CloudEncoding {
                organised: false,
                float64: true,
                data_big_endian: true,
                ..Default::default()
            },
            true,
        ),
        (
            "flat_no_ring",
            CloudEncoding {
                organised: false,
                ring: false,
                ..Default::default()
            },
            false,
        ),
    ];
    for (name, enc, cdr_be) in &encodings {
        let msg = encode_pointcloud2(&pointcloud2_from_scan(&scan, enc), *cdr_be);
        write(&pc_dir, name, &msg);
    }

    // MCAP files
    let mcap_dir = root.join("mcap");
    for (name, comp) in [
        ("plain.mcap", None),
        ("zstd.mcap", Some(mcap::Compression::Zstd)),
        ("lz4.mcap", Some(mcap::Compression::Lz4)),
    ] {
        let p = tmp.path().join(name);
        let mut w = PointCloudMcapWriter::create(&p, comp, Some(1)).unwrap();
        for (i, (_, enc, cdr_be)) in encodings.iter().enumerate() {
            let enc = CloudEncoding {
                stamp_s: i as f64,
                ..enc.clone()
            };
            w.write_cloud("/points", &pointcloud2_from_scan(&scan, &enc), *cdr_be)
                .unwrap();
        }
        w.write_raw(
            "/chatter",
            Some(("std_msgs/msg/String", "jsonschema", b"{}")),
            b"{\"data\": \"hi\"}",
            5,
        )
        .unwrap();
        w.finish().unwrap();
        write(&mcap_dir, name, &std::fs::read(&p).unwrap());
    }

    // Parameter files
    let params_dir = root.join("params");
    write(
        &params_dir,
        "defaults.toml",
        Params::default()
            .to_toml_string()
            .expect("defaults serialise")
            .as_bytes(),
    );
    write(
        &params_dir,
        "partial.toml",
        b"max_trunk_radius_m = 0.8\n[axis]\nmax_iterations = 3\n[cluster]\nabove_tolerance_m = 0.5\n[cross]\nenabled = true\n",
    );
    println!("seeds written under {}", root.display());
}
