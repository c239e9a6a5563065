//! Inputs found by fuzzing (`FUZZING.md`), each minimised and named after what it
//! exercises: every one must give an error or a valid result, never a panic, a hang or a
//! non-finite value handed on.

use std::borrow::Cow;
use trunkline::io::pointcloud2::{
    cloud_to_scan, decode_pointcloud2, encode_pointcloud2, Datatype, PointCloud2, PointField,
};
use trunkline::io::ReadOptions;

fn xyz_fields(dt: Datatype) -> Vec<PointField> {
    let size = dt.size() as u32;
    ["x", "y", "z"]
        .iter()
        .enumerate()
        .map(|(i, n)| PointField {
            name: n.to_string(),
            offset: i as u32 * size,
            datatype: dt.code(),
            count: 1,
        })
        .collect()
}

/// A float64 cloud of `height` × `width` points from `xyz`.
fn f64_cloud(height: u32, width: u32, xyz: &[[f64; 3]]) -> PointCloud2<'static> {
    let data: Vec<u8> = xyz
        .iter()
        .flat_map(|p| p.iter().flat_map(|v| v.to_le_bytes()))
        .collect();
    PointCloud2 {
        stamp_sec: 0,
        stamp_nanosec: 0,
        frame_id: "lidar".into(),
        height,
        width,
        fields: xyz_fields(Datatype::Float64),
        is_bigendian: false,
        point_step: 24,
        row_step: 24 * width,
        data: Cow::Owned(data),
        is_dense: true,
    }
}

fn all_opts() -> [ReadOptions; 2] {
    [
        ReadOptions::default(),
        ReadOptions {
            force_virtual: true,
            ..ReadOptions::default()
        },
    ]
}

#[test]
fn pointcloud2_float64_beyond_f32_range_is_rejected() {
    // Finite as f64, infinite once stored as f32 sensor-frame coordinates.
    let mut pts: Vec<[f64; 3]> = (0..24)
        .map(|i| [5.0 + i as f64 * 0.01, i as f64 * 0.1, 1.0])
        .collect();
    pts[3] = [1e300, 0.0, 0.0];
    for (h, w) in [(2, 12), (1, 24)] {
        let cloud = f64_cloud(h, w, &pts);
        // Through the wire format as well as directly.
        let msg = encode_pointcloud2(&cloud, false);
        let decoded = decode_pointcloud2(&msg).unwrap();
        for c in [&cloud, &decoded] {
            for opts in all_opts() {
                match cloud_to_scan(c, &opts) {
                    Ok(s) => panic!(
                        "accepted a point 1e300 m away: {:?}",
                        s.scan.points().find(|p| !p.is_finite())
                    ),
                    Err(e) => assert!(e.to_string().contains("from the sensor origin"), "{e}"),
                }
            }
        }
    }
}

#[test]
fn pointcloud2_zero_width_and_billions_of_rows_is_quick() {
    // width 0 makes row_step × height = 0 bytes, so the size check passes on an empty
    // data array; the reader must not walk four billion empty rows.
    let cloud = f64_cloud(u32::MAX, 0, &[]);
    let t0 = std::time::Instant::now();
    for opts in all_opts() {
        let _ = cloud_to_scan(&cloud, &opts);
    }
    assert!(
        t0.elapsed().as_secs_f64() < 1.0,
        "took {:?}",
        t0.elapsed()
    );
}
