//! ROS 2 PointCloud2 CDR decoder, then layout checks and the cloud-to-scan conversion.
#![no_main]
use libfuzzer_sys::fuzz_target;
use trunkline::io::pointcloud2::{cloud_to_scan, decode_pointcloud2};
use trunkline::io::ReadOptions;

fuzz_target!(|data: &[u8]| {
    let Ok(cloud) = decode_pointcloud2(data) else {
        return;
    };
    for force_virtual in [false, true] {
        let opts = ReadOptions {
            force_virtual,
            ..ReadOptions::default()
        };
        if let Ok(cs) = cloud_to_scan(&cloud, &opts) {
            for p in cs.scan.points() {
                assert!(p.is_finite(), "decoder handed out a non-finite point {p:?}");
            }
        }
    }
});
