//! Read ROS 2 PointCloud2 messages from an MCAP file, extract the trunks of each, and
//! write an MCAP file Foxglove shows: per scan a `foxglove.SceneUpdate` with one cylinder
//! per trunk, the landmarks as JSON, and the input cloud passed through.
//!
//! `cargo run --release --example mcap_to_foxglove -- drive.mcap landmarks.mcap [TOPIC]`

use std::path::PathBuf;
use trunkline::io::foxglove::{LandmarkMcapWriter, SceneScan};
use trunkline::io::mcap::{McapReadOptions, McapScanReader};
use trunkline::params::Params;
use trunkline::trunk::extract;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let (Some(input), Some(output)) = (args.next(), args.next()) else {
        anyhow::bail!("usage: mcap_to_foxglove IN.mcap OUT.mcap [TOPIC]");
    };
    let (input, output) = (PathBuf::from(input), PathBuf::from(output));
    let opts = McapReadOptions {
        // No topic: every topic whose schema is sensor_msgs/msg/PointCloud2.
        topics: args.collect(),
        ..McapReadOptions::default()
    };
    let params = Params::default();
    // The output is written to a temporary file and renamed by `finish`: a failure
    // leaves nothing behind.
    let mut writer = LandmarkMcapWriter::create(&output)?;
    for message in McapScanReader::open(&input, &opts)? {
        let m = message?;
        let scan = &m.cloud.scan;
        let ex = extract(scan, &params)?;
        println!("{} #{}: {} trunks", m.topic, m.index, ex.trunks.len());
        writer.write_scan(&SceneScan {
            stamp_ns: (scan.timestamp_s.unwrap_or(0.0) * 1e9).round() as u64,
            log_time_ns: m.log_time_ns,
            frame_id: &m.cloud.frame_id,
            source: &m.topic,
            scan: m.index,
            origin_m: scan.origin_m,
            trunks: &ex.trunks,
            cloud: Some(m.pass_through()),
        })?;
    }
    writer.finish()?;
    println!("wrote {}", output.display());
    Ok(())
}
