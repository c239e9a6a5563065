//! The multi-view front of `trunkline extract` for LAS/LAZ clouds without row/column:
//! the occlusion test decides (or `--multiview` / `--single-view`), the choice is printed
//! on stderr, and multi-view clouds go through the stem pipeline.

use super::common::ScanInput;
use anyhow::{Context, Result};
use std::path::Path;
use std::time::Instant;
use trunkline::io::landmarks::{ScanRecord, SourceRecord};
use trunkline::params::Params;
use trunkline::scan::{Point, Row, RowSource, Scan};
use trunkline::stems::{build_dtm, detect_multiview, extract_stems, heights_above, ViewMode};
use trunkline::trunk::Extraction;

/// Runs the stem pipeline on `path` when it is a multi-view cloud; `Ok(None)` when the
/// file has rows (unless `--multiview`) or is (or is forced) single-view, for the row
/// pipeline to read it.
pub fn extract_multiview(
    path: &Path,
    input: &ScanInput,
    params: &Params,
) -> Result<Option<(SourceRecord, Scan, Extraction)>> {
    extract_multiview_with(path, input, params, &mut |_, _| {})
}

/// [`extract_multiview`], handing the stem run (ground model, circles, trunks) to
/// `on_run` with the points it was made from (`--labelled-out`).
pub fn extract_multiview_with(
    path: &Path,
    input: &ScanInput,
    params: &Params,
    on_run: &mut dyn FnMut(&[[f64; 3]], &trunkline::stems::StemRun),
) -> Result<Option<(SourceRecord, Scan, Extraction)>> {
    let mode = input.view_mode(params.stems.view);
    let header = trunkline::io::read_las_info(path)?;
    if mode == ViewMode::SingleView || (header.has_rows && mode != ViewMode::Multiview) {
        return Ok(None);
    }
    let name = path.display().to_string();
    let origin_m = super::common::parse_xyz(&input.origin).context("--origin")?;
    let t0 = Instant::now();
    let (points, _info) = trunkline::io::las_points::read_las_xyz(path, origin_m)?;
    let p = &params.stems;
    if mode == ViewMode::Auto {
        let dtm = build_dtm(&points, p).with_context(|| name.clone())?;
        let e = detect_multiview(&points, &heights_above(&points, &dtm), p);
        let band = format!(
            "{:.0}% of the {} points {}–{} m above the ground lie behind a nearer point seen from the origin {:?}",
            100.0 * e.hidden_share,
            e.points,
            p.min_height_m,
            p.max_height_m,
            origin_m
        );
        if !e.multiview {
            super::output::note!(
                "trunkline: {name}: single-view cloud ({band}; multi-view from {:.0}%): virtual rows \
                 (--multiview forces the stem pipeline)",
                100.0 * p.detect_min_hidden_share
            );
            return Ok(None);
        }
        super::output::note!(
            "trunkline: {name}: multi-view cloud ({band}; multi-view from {:.0}%): stem pipeline \
             (ground, slices, stacking, DBH at {} m; --single-view forces virtual rows)",
            100.0 * p.detect_min_hidden_share,
            p.breast_height_m
        );
    } else {
        super::output::note!(
            "trunkline: {name}: multi-view forced: stem pipeline (ground, slices, stacking, DBH at {} m)",
            p.breast_height_m
        );
    }
    let run = extract_stems(&points, p).with_context(|| name.clone())?;
    on_run(&points, &run);
    let elapsed = t0.elapsed().as_secs_f64();
    let record = SourceRecord {
        schema_version: trunkline::io::landmarks::SCHEMA_VERSION,
        source: name,
        scans: vec![ScanRecord::new(0, None, origin_m, &run.extraction, elapsed)],
    };
    // The cloud as one row (for `--mcap-out`), in the frame of the origin.
    let row = Row {
        index: 0,
        points: points
            .iter()
            .enumerate()
            .map(|(i, q)| Point::new(q[0] as f32, q[1] as f32, q[2] as f32, 0, i as u32))
            .collect(),
    };
    let scan = Scan {
        rows: vec![row],
        timestamp_s: None,
        row_source: RowSource::Virtual,
        origin_m,
    };
    Ok(Some((record, scan, run.extraction)))
}
