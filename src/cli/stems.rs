//! The multi-view front of `trunkline extract` for LAS/LAZ clouds without row/column:
//! the occlusion test decides (or `--multiview` / `--single-view`), the choice is printed
//! on stderr, and multi-view clouds go through the stem pipeline.

use super::common::ScanInput;
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::Path;
use std::time::Instant;
use trunkline::io::landmarks::{ScanRecord, SourceRecord};
use trunkline::io::multiview::{self, ViewDecision};
use trunkline::params::Params;
use trunkline::scan::{Point, Row, RowSource, Scan};
use trunkline::trunk::Extraction;

/// Runs the stem pipeline on `path` when it is a multi-view cloud; `Ok(None)` when the
/// file has rows (unless `--multiview`) or is (or is forced) single-view, for the row
/// pipeline to read it. The scan holds the points the pipeline kept (those up to the
/// height band), as one row.
pub fn extract_multiview(
    path: &Path,
    input: &ScanInput,
    params: &Params,
) -> Result<Option<(SourceRecord, Scan, Extraction)>> {
    run_multiview(path, input, params, true, &mut |_| {})
}

/// [`extract_multiview`], handing the stem run (ground model, circles, trunks) to
/// `on_run` (`--labelled-out`).
pub fn extract_multiview_with(
    path: &Path,
    input: &ScanInput,
    params: &Params,
    on_run: &mut dyn FnMut(&trunkline::stems::StemRun),
) -> Result<Option<(SourceRecord, Scan, Extraction)>> {
    run_multiview(path, input, params, true, on_run)
}

/// [`extract_multiview`] for its record alone (the scan is not built).
pub fn extract_multiview_record(
    path: &Path,
    input: &ScanInput,
    params: &Params,
) -> Result<Option<SourceRecord>> {
    Ok(run_multiview(path, input, params, false, &mut |_| {})?.map(|r| r.0))
}

/// A progress bar on stderr when it is a terminal and `-q` is not given (hidden
/// otherwise).
fn bar(len: u64, what: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() || !super::output::informs() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    if let Ok(style) = ProgressStyle::with_template(&format!(
        "{{bar:40.cyan/blue}} {{human_pos}}/{{human_len}} {what}  [{{elapsed_precise}} < {{eta}}]"
    )) {
        pb.set_style(style);
    }
    pb
}

/// For the stem pipeline on a plot. glibc hands the free memory at the top of a heap
/// back to the system once 128 KiB of it are free, and serves large blocks from fresh
/// mappings it unmaps when they are freed. A plot's per-cell point lists grow, are
/// filtered and shrink by the thousand, and a tile's buffers come and go: each block
/// given back is faulted in again at the next growth (on a 20 M-point plot, a quarter of
/// a million page faults, a tenth of the run in the kernel). Keeping up to 64 MiB free,
/// and mapping only blocks of 32 MiB and more, halves those faults for a few MB more
/// peak memory. The decoding and tile threads would each get a heap of their own, which
/// glibc grows one `mprotect` call per extension, page by page (60,000 calls on that
/// plot); one heap for all threads, grown 16 MiB ahead, needs about a thousand, and two
/// threads do not contend for it (their allocations are per batch and per tile). Single
/// scans are left with the defaults (their peak would grow by more than it saves).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_memory() {
    // SAFETY: mallopt only sets allocator thresholds (under the allocator's lock).
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_ARENA_MAX, 1);
        libc::mallopt(libc::M_TOP_PAD, 16 << 20);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() {}

/// The file streamed once (chunks decoded in parallel) into the points the stem
/// pipeline can use ([`BandCollector`]); ground model, occlusion test and stems tile by
/// tile on them ([`extract_stems_tiled`]).
fn run_multiview(
    path: &Path,
    input: &ScanInput,
    params: &Params,
    keep_scan: bool,
    on_run: &mut dyn FnMut(&trunkline::stems::StemRun),
) -> Result<Option<(SourceRecord, Scan, Extraction)>> {
    let mode = input.view_mode(params.stems.view);
    if !multiview::wants_band(path, mode)? {
        return Ok(None);
    }
    keep_freed_memory();
    let name = path.display().to_string();
    let origin_m = super::common::parse_xyz(&input.origin).context("--origin")?;
    let t0 = Instant::now();
    let p = &params.stems;
    let header = trunkline::io::read_las_info(path)?;
    let reading = bar(header.points, "points read");
    let band = multiview::read_band(path, origin_m, p, keep_scan, &mut |n| reading.inc(n))
        .with_context(|| name.clone())?;
    reading.finish_and_clear();
    if band.spilled > 0 {
        super::output::note!(
            "trunkline: {name}: the kept points outgrew {} MiB (stems.read_memory_mib): {} of \
             them went through a temporary file{}",
            p.read_memory_mib,
            band.spilled,
            if keep_scan {
                "; the point cloud written holds the stem band's points only"
            } else {
                ""
            }
        );
    }
    if band.origin_moved {
        super::output::note!(
            "trunkline: {name}: the cloud lies more than 10 km from the origin {origin_m:?} (a \
             geo-referenced file): the stem pipeline works relative to the centre of its bounds \
             {:?}; coordinates are reported in the file's",
            band.origin_m
        );
    }
    let origin_m = band.origin_m;
    let band_words = |e: &trunkline::stems::ViewEvidence| {
        format!(
            "{:.0}% of the {} points {}–{} m above the ground lie behind a nearer point seen from the origin {:?}",
            100.0 * e.hidden_share,
            e.points,
            p.min_height_m,
            p.max_height_m,
            origin_m
        )
    };
    match band.decide(mode, p).with_context(|| name.clone())? {
        ViewDecision::NoEvidence => {
            super::output::warning!(
                "trunkline: warning: {name}: no point lies {}–{} m above the ground model (the \
                 cloud spans {:.2} m in height): no evidence for the occlusion test; read as a \
                 single view (--multiview forces the stem pipeline)",
                p.min_height_m,
                p.max_height_m,
                band.height_span_m
            );
            return Ok(None);
        }
        ViewDecision::SingleView(e) => {
            super::output::note!(
                "trunkline: {name}: single-view cloud ({}; multi-view from {:.0}%): virtual rows \
                 (--multiview forces the stem pipeline)",
                band_words(&e),
                100.0 * p.detect_min_hidden_share
            );
            return Ok(None);
        }
        ViewDecision::Multiview(Some(e)) => super::output::note!(
            "trunkline: {name}: multi-view cloud ({}; multi-view from {:.0}%): stem pipeline \
             (ground, slices, stacking, DBH at {} m; --single-view forces virtual rows)",
            band_words(&e),
            100.0 * p.detect_min_hidden_share,
            p.breast_height_m
        ),
        ViewDecision::Multiview(None) => super::output::note!(
            "trunkline: {name}: multi-view forced: stem pipeline (ground, slices, stacking, DBH at {} m)",
            p.breast_height_m
        ),
    }
    let tiling = bar(0, "tiles");
    let run = band
        .stems(p, &|done, total| {
            tiling.set_length(total as u64);
            tiling.set_position(done as u64);
        })
        .with_context(|| name.clone())?;
    tiling.finish_and_clear();
    let cloud = band.kept_cloud();
    on_run(&run);
    let elapsed = t0.elapsed().as_secs_f64();
    let record = SourceRecord {
        schema_version: trunkline::io::landmarks::SCHEMA_VERSION,
        source: name,
        scans: vec![ScanRecord::new(0, None, origin_m, &run.extraction, elapsed)],
    };
    // The kept points as one row (for `--mcap-out`, which reads them kept), in the frame
    // of the origin.
    let rows = if keep_scan {
        vec![Row {
            index: 0,
            points: cloud
                .into_iter()
                .flat_map(|c| c.points())
                .enumerate()
                .map(|(i, q)| Point::new(q[0] as f32, q[1] as f32, q[2] as f32, 0, i as u32))
                .collect(),
        }]
    } else {
        Vec::new()
    };
    let scan = Scan {
        rows,
        timestamp_s: None,
        row_source: RowSource::Virtual,
        origin_m,
    };
    Ok(Some((record, scan, run.extraction)))
}
