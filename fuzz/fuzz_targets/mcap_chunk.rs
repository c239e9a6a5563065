//! MCAP chunk decompression: one chunk record whose payload the input gives, wrapped in a
//! valid file, so the mutations go to the zstd / lz4 frames and the announced size
//! rather than to the framing.
//!
//! Input: byte 0 selects the compression (bits 0–1: none, zstd, lz4, zstd again) and the
//! mode (bit 2): clear, the rest is the records region, compressed here, with its true
//! size (a valid chunk; the fuzzer explores the records); set, the next 8 bytes are the
//! announced uncompressed size and the rest is the compressed payload as is (the
//! fuzzer explores the decoders and the size check). Byte 1 bit 0 sets a CRC.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::io::Write;
use trunkline::io::mcap::{McapReadOptions, McapScanReader};

fn string(out: &mut Vec<u8>, s: &[u8]) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s);
}

fn record(out: &mut Vec<u8>, op: u8, body: &[u8]) {
    out.push(op);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

/// A file of one chunk: magic, header, chunk, data end, footer, magic.
fn file(compression: &str, payload: &[u8], size: u64, crc: u32) -> Vec<u8> {
    let mut f = mcap::MAGIC.to_vec();
    let mut header = Vec::new();
    string(&mut header, b"ros2");
    string(&mut header, b"fuzz");
    record(&mut f, 0x01, &header);
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes());
    chunk.extend_from_slice(&u64::MAX.to_le_bytes());
    chunk.extend_from_slice(&size.to_le_bytes());
    chunk.extend_from_slice(&crc.to_le_bytes());
    string(&mut chunk, compression.as_bytes());
    chunk.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    chunk.extend_from_slice(payload);
    record(&mut f, 0x06, &chunk);
    record(&mut f, 0x0f, &0u32.to_le_bytes());
    let mut footer = Vec::new();
    footer.extend_from_slice(&[0u8; 20]);
    record(&mut f, 0x02, &footer);
    f.extend_from_slice(&mcap::MAGIC);
    f
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 2 {
        return;
    }
    let (sel, flags, rest) = (data[0], data[1], &data[2..]);
    let compression = ["", "zstd", "lz4", "zstd"][(sel & 3) as usize];
    let (payload, size, records) = if sel & 4 == 0 {
        let payload = match compression {
            "zstd" => zstd::bulk::compress(rest, 1).unwrap(),
            "lz4" => {
                let mut e = lz4::EncoderBuilder::new().build(Vec::new()).unwrap();
                e.write_all(rest).unwrap();
                e.finish().0
            }
            _ => rest.to_vec(),
        };
        (payload, rest.len() as u64, Some(rest))
    } else {
        if rest.len() < 8 {
            return;
        }
        let size = u64::from_le_bytes(rest[..8].try_into().unwrap());
        (rest[8..].to_vec(), size, None)
    };
    let crc = match (flags & 1, records) {
        (1, Some(r)) => crc32fast::hash(r),
        (1, None) => 0xdead_beef,
        _ => 0,
    };
    let bytes = file(compression, &payload, size, crc);
    let path = std::env::temp_dir().join(format!(
        "trunkline-fuzz-mcap-chunk-{}.mcap",
        std::process::id()
    ));
    std::fs::write(&path, &bytes).unwrap();
    // A budget of 16 MiB: a chunk announcing more must be refused, not decompressed.
    let opts = McapReadOptions {
        max_chunk_bytes: 16 << 20,
        ..McapReadOptions::default()
    };
    let Ok(mut reader) = McapScanReader::open(&path, &opts) else {
        return;
    };
    for (n, item) in reader.by_ref().enumerate() {
        assert!(n < 1_000_000, "reader does not terminate");
        if let Ok(s) = item {
            for p in s.cloud.scan.points() {
                assert!(p.is_finite(), "reader handed out a non-finite point {p:?}");
            }
        }
    }
    if size > opts.max_chunk_bytes {
        assert_eq!(reader.stats().scans, 0, "a chunk over the budget was read");
    }
});
