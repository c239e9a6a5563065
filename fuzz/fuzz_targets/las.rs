//! LAS/LAZ reader end to end (header, VLRs, extra bytes, point records, rows or virtual
//! rows), and the row stream that `extract` uses. The reader takes a path, so each input
//! is written to one temp file per process.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::io::Write;
use trunkline::io::{read_las, read_las_info, stream_las_rows, ReadOptions};

fuzz_target!(|data: &[u8]| {
    // The reader catches the `laz` decoder's panics on corrupt compressed data (it cannot
    // check the stream short of decoding it) and returns an error; any other panic is a
    // crash. libFuzzer's hook aborts on every panic, so replace it once.
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        std::panic::set_hook(Box::new(|info| {
            if !info.location().is_some_and(|l| l.file().contains("/laz-")) {
                eprintln!("{info}");
                std::process::abort();
            }
        }));
    });
    let path = std::env::temp_dir().join(format!("trunkline-fuzz-las-{}.las", std::process::id()));
    {
        let mut f = std::fs::File::create(&path).unwrap();
        f.write_all(data).unwrap();
    }
    let _ = read_las_info(&path);
    // Last byte picks the read mode, so both row sources get exercised.
    let force_virtual = data.last().is_some_and(|b| b & 1 == 1);
    let opts = ReadOptions {
        force_virtual,
        ..ReadOptions::default()
    };
    let whole = read_las(&path, &opts);
    if let Ok(s) = &whole {
        for p in s.scan.points() {
            assert!(p.is_finite(), "reader handed out a non-finite point {p:?}");
        }
    }
    // Streamed rows: finite points in ascending columns, rows in one order, and when the
    // stream completes it holds the same points as the whole read.
    let mut rows = Vec::new();
    let streamed = stream_las_rows(&path, &opts, &mut |row| {
        assert!(row.points.iter().all(|p| p.is_finite()));
        assert!(row.points.windows(2).all(|w| w[0].column < w[1].column));
        rows.push(row.clone());
        Ok(())
    });
    if let (Ok(Some(_)), Ok(s)) = (&streamed, &whole) {
        rows.sort_by_key(|r| r.index);
        assert_eq!(rows, s.scan.rows, "streamed rows differ from the whole read");
    }
});
