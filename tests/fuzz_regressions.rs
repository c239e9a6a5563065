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
    assert!(t0.elapsed().as_secs_f64() < 1.0, "took {:?}", t0.elapsed());
}

// ---- LAS ----------------------------------------------------------------------------

fn small_las(dir: &std::path::Path) -> Vec<u8> {
    use trunkline::scan::{Point, RowSource, Scan};
    let pts = (0..20u32)
        .map(|c| Point::new(4.0, c as f32 * 0.01, 0.5, c % 2, c))
        .collect();
    let scan = Scan::from_points(pts, RowSource::Real).unwrap();
    let p = dir.join("small.las");
    trunkline::io::write_las(&p, &scan).unwrap();
    std::fs::read(&p).unwrap()
}

#[test]
fn las_extended_vlr_announcing_a_terabyte_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = small_las(dir.path());
    // LAS 1.4 header: start of first EVLR (u64) at 235, number of EVLRs (u32) at 243.
    let start = bytes.len() as u64;
    bytes[235..243].copy_from_slice(&start.to_le_bytes());
    bytes[243..247].copy_from_slice(&1u32.to_le_bytes());
    let mut evlr = [0u8; 60];
    evlr[2..11].copy_from_slice(b"LASF_Spec");
    evlr[20..28].copy_from_slice(&(1u64 << 40).to_le_bytes());
    bytes.extend_from_slice(&evlr);
    let p = dir.path().join("evlr.las");
    std::fs::write(&p, &bytes).unwrap();
    for e in [
        trunkline::io::read_las(&p, &ReadOptions::default()).unwrap_err(),
        trunkline::io::read_las_info(&p).unwrap_err(),
    ] {
        let m = e.to_string();
        assert!(m.contains("extended VLR") && m.contains("evlr.las"), "{m}");
    }
}

#[test]
fn las_point_count_overflowing_the_file_size_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = small_las(dir.path());
    // Legacy count (u32) at 107 zero, LAS 1.4 count (u64) at 247 so large that times the
    // record length it overflows u64.
    bytes[107..111].copy_from_slice(&0u32.to_le_bytes());
    bytes[247..255].copy_from_slice(&u64::MAX.to_le_bytes());
    let p = dir.path().join("count.las");
    std::fs::write(&p, &bytes).unwrap();
    let m = trunkline::io::read_las(&p, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(m.contains("more than any file can hold"), "{m}");
}

// ---- MCAP ---------------------------------------------------------------------------

#[test]
fn mcap_attachment_shorter_than_its_header_is_skipped() {
    // Magic, then an attachment record (opcode 0x09) whose body ends inside its own
    // header: `mcap::parse_record` panics on it; the reader must not parse it at all.
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/fuzz/mcap_short_attachment.mcap");
    let opts = trunkline::io::mcap::McapReadOptions::default();
    let mut r = trunkline::io::mcap::McapScanReader::open(&p, &opts).unwrap();
    let items: Vec<_> = r.by_ref().collect();
    assert!(items.iter().all(|i| i.is_err()), "no scan in this file");
    assert_eq!(r.stats().scans, 0);
}

fn fuzz_file(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/fuzz")
        .join(name)
}

fn las_errors(name: &str) -> Vec<String> {
    let p = fuzz_file(name);
    vec![
        trunkline::io::read_las_info(&p).unwrap_err().to_string(),
        trunkline::io::read_las(&p, &ReadOptions::default())
            .unwrap_err()
            .to_string(),
    ]
}

#[test]
fn laz_vlr_without_point_items_is_a_clear_error() {
    // A laszip VLR whose item count is 0: `laz` panics building its decompressor.
    for m in las_errors("laz_vlr_without_items.laz") {
        assert!(m.contains("LAZ VLR describes no point items"), "{m}");
    }
}

#[test]
fn laz_chunk_table_announcing_billions_of_chunks_is_a_clear_error() {
    // The chunk table count makes `laz` reserve ~39 GB before reading a byte of it.
    for m in las_errors("laz_chunk_table_billions_of_chunks.laz") {
        assert!(m.contains("chunks, more than the file can hold"), "{m}");
    }
}

#[test]
fn laz_layer_announcing_gigabytes_allocates_no_more_than_the_file() {
    // Point format 6 keeps per-layer byte counts inside each compressed chunk; `laz` 0.13
    // reserves each as announced (4 GiB here) before reading it. The reader walks the
    // chunks first and names the chunk whose layers the file cannot hold.
    assert_layer_check_stops("laz_layer_announcing_4gb.laz");
}

#[test]
fn laz_item_size_lying_about_point14_is_walked_with_the_decoders_sizes() {
    // The laszip VLR gives the Point14 item 1054 bytes; `laz` reads its own 30 regardless,
    // so the layer sizes sit where the decoder looks, not where the VLR says (3.9 GB).
    assert_layer_check_stops("laz_item_size_lying_about_point14.laz");
}

fn assert_layer_check_stops(name: &str) {
    assert_layer_check_stops_with(name, "bytes of layers");
}

/// Both readers fail with `cause`, and no allocation on the way reaches 1 MiB.
fn assert_layer_check_stops_with(name: &str, cause: &str) {
    LARGEST_ALLOC.with(|m| m.set(0));
    for m in las_errors(name) {
        assert!(m.contains(cause), "{m}");
    }
    let largest = LARGEST_ALLOC.with(|m| m.get());
    assert!(
        largest < 1 << 20,
        "largest allocation {largest} bytes for {name}"
    );
}

/// Largest single allocation made by this thread: what a hostile size would show up as.
#[global_allocator]
static ALLOC: LargestAlloc = LargestAlloc;

thread_local! {
    static LARGEST_ALLOC: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

struct LargestAlloc;

unsafe impl std::alloc::GlobalAlloc for LargestAlloc {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        let _ = LARGEST_ALLOC.try_with(|m| m.set(m.get().max(layout.size())));
        std::alloc::System.alloc(layout)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        std::alloc::System.dealloc(ptr, layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new: usize) -> *mut u8 {
        let _ = LARGEST_ALLOC.try_with(|m| m.set(m.get().max(new)));
        std::alloc::System.realloc(ptr, layout, new)
    }
}

#[test]
fn laz_corrupt_arithmetic_stream_is_a_clear_error() {
    // `laz` 0.13 indexes a decoding table with a value from a corrupt stream and panics;
    // the reader catches it where it calls the decoder (the stream cannot be checked
    // short of decoding it) and names the file. Its header is fine, so `info` works.
    let p = fuzz_file("laz_corrupt_arithmetic_stream.laz");
    assert!(trunkline::io::read_las_info(&p).is_ok());
    for opts in all_opts() {
        let m = trunkline::io::read_las(&p, &opts).unwrap_err().to_string();
        assert!(m.contains("corrupt compressed LAZ data"), "{m}");
        assert!(m.contains("laz_corrupt_arithmetic_stream.laz"), "{m}");
    }
}

#[test]
fn laz_chunk_table_with_a_corrupt_arithmetic_stream_is_a_clear_error() {
    // The chunk table is arithmetic-coded too: `laz` panicked decoding it inside the
    // reader's own size checks, before the reader opened the file (las run 10).
    let name = "laz_chunk_table_corrupt_arithmetic_stream.laz";
    let p = fuzz_file(name);
    let mut errors = las_errors(name);
    for opts in all_opts() {
        let streamed = trunkline::io::stream_las_rows(&p, &opts, &mut |_| Ok(()));
        errors.push(streamed.unwrap_err().to_string());
    }
    for m in errors {
        assert!(m.contains("corrupt compressed LAZ data"), "{m}");
        assert!(m.contains(name), "{m}");
    }
}

#[test]
fn laz_header_size_shorter_than_its_version_is_checked_like_las_reads_it() {
    // `header_size` 374 in a LAS 1.4 file: `las` reads the VLRs after its own 375-byte
    // header, so the checks must look there too, or they miss the laszip VLR and `laz`
    // reserves a chunk table of 3.5 billion entries (57 GB).
    assert_layer_check_stops_with(
        "laz_header_size_shorter_than_its_version.laz",
        "LAZ chunk table announces",
    );
}

#[test]
fn laz_layered_chunk_table_unreadable_is_a_clear_error() {
    // The chunk table offset points beyond any file: `laz` fails to read the table, then
    // skips 8 more bytes and decodes from there, so the layer sizes it trusts (4 GB) sit
    // 8 bytes later than a well-formed file's. A layered file whose table cannot be read
    // is refused before `laz` decodes.
    assert_layer_check_stops_with(
        "laz_layered_chunk_table_unreadable.laz",
        "chunk table missing or unreadable",
    );
}

#[test]
fn laz_gps_time_recursion_on_corrupt_streams_does_not_overflow_the_stack() {
    // `laz` decodes GPS times recursively; these corrupt streams recurse 12–40 MB deep,
    // past a main thread's 8 MB (a stack overflow aborts the process). The reader decodes
    // on a thread with a large stack; each input reads or gives an error.
    for name in [
        "laz_gps_time_recursing_40mb_deep.laz",
        "laz_gps_time_recursing_decodes.laz",
    ] {
        let p = fuzz_file(name);
        let _ = trunkline::io::read_las_info(&p);
        for opts in all_opts() {
            if let Ok(s) = trunkline::io::read_las(&p, &opts) {
                assert!(s.scan.points().all(|p| p.is_finite()));
            }
        }
    }
}

#[test]
fn laz_variable_chunks_with_an_empty_table_still_checks_the_first_chunk() {
    // Variable-size chunks and a chunk table of 0 entries: `laz` decodes the first
    // chunk anyway, whose layers announce 4 GB.
    assert_layer_check_stops("laz_variable_chunks_with_an_empty_table.laz");
}
