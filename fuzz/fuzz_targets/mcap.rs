//! MCAP reading end to end: records, chunks (zstd/lz4), channels, PointCloud2 messages.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::io::Write;
use trunkline::io::mcap::{McapReadOptions, McapScanReader};

fuzz_target!(|data: &[u8]| {
    let path =
        std::env::temp_dir().join(format!("trunkline-fuzz-mcap-{}.mcap", std::process::id()));
    {
        let mut f = std::fs::File::create(&path).unwrap();
        f.write_all(data).unwrap();
    }
    let Ok(mut reader) = McapScanReader::open(&path, &McapReadOptions::default()) else {
        return;
    };
    // Every item is a scan or an error; the iterator must end.
    for (n, item) in reader.by_ref().enumerate() {
        assert!(n < 1_000_000, "reader does not terminate");
        if let Ok(s) = item {
            for p in s.cloud.scan.points() {
                assert!(p.is_finite(), "reader handed out a non-finite point {p:?}");
            }
        }
    }
    let _ = reader.stats();
});
