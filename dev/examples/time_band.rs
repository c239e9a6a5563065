//! Times the stages of the streamed stem pipeline on a LAS/LAZ file: decoding alone
//! (streamed, chunk-parallel), decoding into the band collector, ground model, stems
//! in tiles. Threads: `RAYON_NUM_THREADS`. The collector writes out beyond the default
//! memory budget, as `extract` does.
//!
//! `cargo run --release -p trunkline-dev --example time_band -- PLOT.laz [--decode-only]`
//! (`--decode-only`: stop after decoding, for timing the decoder alone as a process;
//! `--untiled`: also run the in-memory pipeline on the whole cloud and compare).

use std::time::Instant;
use trunkline::stems::{extract_stems, extract_stems_tiled, BandCollector, Quantum, StemParams};

/// Resident and peak resident memory now, MiB (Linux; zeros elsewhere).
fn rss() -> String {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
            .unwrap_or(0)
            / 1024
    };
    format!(
        "[rss {} MiB, peak {} MiB]",
        field("VmRSS:"),
        field("VmHWM:")
    )
}

fn main() -> anyhow::Result<()> {
    let path = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_default());
    let p = StemParams::default();
    let t = Instant::now();
    let mut n = 0u64;
    trunkline::io::las_points::stream_las_xyz(&path, [0.0; 3], &mut |b| {
        n += b.len() as u64;
        Ok(())
    })?;
    println!(
        "decode only      {:.2} s ({n} points)",
        t.elapsed().as_secs_f64()
    );
    if std::env::args().any(|a| a == "--decode-only") {
        return Ok(());
    }
    let t = Instant::now();
    let info = trunkline::io::read_las_info(&path)?;
    let (scale_m, offset_m) = trunkline::io::las_points::read_las_scale_offset(&path)?;
    let b = info.bounds_m;
    let quantum = Quantum {
        scale_m,
        offset_m,
        shift_m: [0.0; 3],
    };
    let store = Box::<trunkline::io::multiview::TempFileStore>::default();
    let mut c = BandCollector::new(&p, [b[0], b[1], b[2]], Some(quantum))?
        .with_spill(u64::from(p.read_memory_mib) << 20, store);
    trunkline::io::las_points::stream_las_points(&path, [0.0; 3], true, &mut |b| {
        trunkline::io::multiview::collect_batch(&mut c, b);
        c.check_budget()
    })?;
    if c.spilled() > 0 {
        c.spill_all()?;
    }
    let spilled = c.spilled();
    let cloud = c.finish();
    println!(
        "decode + band    {:.2} s ({} kept, {:.0} MB in memory, {spilled} written out) {}",
        t.elapsed().as_secs_f64(),
        cloud.kept(),
        cloud.bytes() as f64 / 1e6,
        rss()
    );
    let t = Instant::now();
    let dtm = cloud.dtm(&p)?;
    let ground_s = t.elapsed().as_secs_f64();
    println!("ground model     {ground_s:.2} s {}", rss());
    let t = Instant::now();
    let store = Box::<trunkline::io::multiview::TempFileStore>::default();
    let band = trunkline::stems::HeightBand::new_spilled(&cloud, &dtm, &p, store)?;
    println!(
        "height band      {:.2} s ({} points, {:.0} MB) {}",
        t.elapsed().as_secs_f64(),
        band.len(),
        band.bytes() as f64 / 1e6,
        rss()
    );
    let t = Instant::now();
    let e = band.detect_multiview(&p)?;
    println!(
        "occlusion test   {:.2} s (hidden {:.2})",
        t.elapsed().as_secs_f64(),
        e.hidden_share
    );
    let t = Instant::now();
    let run = extract_stems_tiled(&band, dtm, ground_s, &p, &|_, _| {})?;
    println!(
        "stems in tiles   {:.2} s ({} trunks; slices {:.2} s, stacking {:.2} s summed) {}",
        t.elapsed().as_secs_f64(),
        run.extraction.trunks.len(),
        run.stats.slices_s,
        run.stats.stack_s,
        rss()
    );
    if std::env::args().any(|a| a == "--untiled") {
        let t = Instant::now();
        let (points, _) = trunkline::io::las_points::read_las_xyz(&path, [0.0; 3])?;
        let whole = extract_stems(&points, &p)?;
        println!(
            "untiled          {:.2} s ({} trunks)",
            t.elapsed().as_secs_f64(),
            whole.extraction.trunks.len()
        );
        let pos =
            |t: &trunkline::trunk::Trunk| t.dbh.as_ref().map(|d| (d.position_m, d.diameter_m));
        let (mut same, mut moved) = (0, Vec::new());
        for a in &whole.extraction.trunks {
            let Some((pa, da)) = pos(a) else { continue };
            let near: Vec<_> = run
                .extraction
                .trunks
                .iter()
                .filter_map(pos)
                .filter(|(pb, _)| (pb - pa).xy().norm() < 0.3)
                .collect();
            match near.as_slice() {
                [(pb, db)] if (pb - pa).norm() < 1e-6 && (db - da).abs() < 1e-6 => same += 1,
                _ => moved.push((pa, da, near)),
            }
        }
        println!("same in both     {same}; differing {}", moved.len());
        for m in moved {
            println!("  untiled {:?} dbh {:.4}: tiled {:?}", m.0, m.1, m.2);
        }
    }
    Ok(())
}
