//! One LAS/LAZ input of `trunkline extract`: read whole or streamed row by row, its rows
//! recorded, rebuilt from a ring field or virtual, with a note on stderr of how the rows
//! were obtained (and a warning when most points fall out of them).

use super::common::ScanInput;
use anyhow::{Context, Result};
use std::path::Path;
use std::time::Instant;
use trunkline::io::landmarks::{ScanRecord, SourceRecord, VirtualRowsRecord};
use trunkline::io::{open_scans, FileScan, OpenOptions, RowProvenance};
use trunkline::params::Params;
use trunkline::scan::{GridChoice, Projection, Scan};
use trunkline::trunk::Extraction;

/// The projection's name as `--projection` spells it.
pub fn projection_name(p: Projection) -> &'static str {
    match p {
        Projection::Spinning => "spinning",
        Projection::Nodding => "nodding",
    }
}

/// Below this share of the points kept in cells of their own, the virtual rows are
/// reported as doubtful: most of the cloud would not reach the pipeline.
const KEPT_SHARE_WARNING: f64 = 0.5;

/// Prints (stderr) how rows were obtained when the cloud chose any of it: the column
/// step of rows rebuilt from a ring field, or the virtual-row grid (with a warning when
/// most points fall out of the rows).
pub fn note_rows(what: &str, rows: &RowProvenance) {
    match rows {
        RowProvenance::Virtual(choice) => note_virtual(what, choice),
        RowProvenance::Rings {
            col_step_rad,
            col_step_from_cloud: true,
        } => super::output::note!(
            "trunkline: {what}: rows from the ring field, columns by azimuth: column step {:.4}° \
             from the cloud's own spacing (set --col-step-deg to override)",
            col_step_rad.to_degrees()
        ),
        _ => {}
    }
}

/// Prints (stderr) the virtual-row grid when anything of it was chosen from the cloud,
/// and a warning when most points fall out of the rows.
fn note_virtual(what: &str, choice: &GridChoice) {
    let g = &choice.chosen.grid;
    let c = &choice.chosen.coherence;
    if choice.projection_from_cloud || choice.steps_from_cloud {
        let how = if choice.projection_from_cloud {
            match &choice.other {
                Some(o) => format!(
                    "chosen from the cloud; {} would keep {:.1}% of the points, coherence {:.2}",
                    projection_name(o.grid.projection),
                    o.coherence.kept_share * 100.0,
                    o.coherence.score
                ),
                None => "the only one whose steps the cloud gives".to_string(),
            }
        } else {
            "as given".to_string()
        };
        super::output::note!(
            "trunkline: {what}: virtual rows ({}, {how}) from origin {:?}: row step {:.4}°, \
             column step {:.4}°{}; {:.1}% of the points kept one per cell, coherence {:.2} \
             (set --projection, --row-step-deg, --col-step-deg to override)",
            projection_name(g.projection),
            g.origin_m,
            g.row_step_rad.to_degrees(),
            g.col_step_rad.to_degrees(),
            if choice.steps_from_cloud {
                " from the cloud's own spacing"
            } else {
                ""
            },
            c.kept_share * 100.0,
            c.score
        );
    }
    if c.kept_share < KEPT_SHARE_WARNING {
        super::output::warning!(
            "trunkline: warning: {what}: only {:.1}% of the points fall in virtual-row cells of \
             their own; the rest are dropped. The cloud may not be one scan seen from origin {:?} \
             (check --origin), or the grid does not fit it (check --projection and the steps)",
            c.kept_share * 100.0,
            g.origin_m
        );
    }
}

/// Reads and extracts one LAS/LAZ file (opened by [`open_scans`]); returns its record,
/// the scan the trunks were found in, and the extraction.
pub fn extract_las(
    path: &Path,
    input: &ScanInput,
    params: &Params,
) -> Result<(SourceRecord, Scan, Extraction)> {
    if let Some(multiview) = super::stems::extract_multiview(path, input, params)? {
        return Ok(multiview);
    }
    extract_las_rows(path, input, params)
}

/// [`extract_las`] through the row pipeline (rows recorded, from rings, or virtual).
pub fn extract_las_rows(
    path: &Path,
    input: &ScanInput,
    params: &Params,
) -> Result<(SourceRecord, Scan, Extraction)> {
    let opts = OpenOptions::new(input.read_options()?, &[]);
    let read = match open_scans(path, &opts)?.next() {
        Some(Ok(FileScan::Las(read))) => *read,
        Some(Ok(FileScan::Mcap(_))) | None => {
            anyhow::bail!("{}: not a LAS/LAZ file", path.display())
        }
        Some(Err(e)) => return Err(e.into()),
    };
    note_rows(&path.display().to_string(), &read.rows);
    let t0 = Instant::now();
    let ex = trunkline::trunk::extract(&read.scan, params)
        .with_context(|| format!("{}", path.display()))?;
    let elapsed = t0.elapsed().as_secs_f64();
    let mut scan_record =
        ScanRecord::new(0, read.scan.timestamp_s, read.scan.origin_m, &ex, elapsed);
    scan_record.virtual_rows = read.rows.virtual_choice().map(VirtualRowsRecord::new);
    let record = SourceRecord {
        schema_version: trunkline::io::landmarks::SCHEMA_VERSION,
        source: path.display().to_string(),
        scans: vec![scan_record],
    };
    Ok((record, read.scan, ex))
}

/// Extracts one LAS/LAZ file whose points come row by row straight from the decoder,
/// without holding the scan ([`trunkline::io::stream_las_rows`]); multi-view clouds go
/// through the stem pipeline, streamed ([`super::stems::extract_multiview_record`]);
/// files that cannot be streamed (virtual rows, rings, rows out of order) are read whole
/// by [`extract_las`].
/// Both give the same record.
pub fn extract_las_streamed(
    path: &Path,
    input: &ScanInput,
    params: &Params,
) -> Result<SourceRecord> {
    if let Some(record) = super::stems::extract_multiview_record(path, input, params)? {
        return Ok(record);
    }
    let opts = input.read_options()?;
    let mut ex = trunkline::trunk::Extractor::new(params.clone())?;
    // Reader errors name the file; so do the extractor's.
    let streamed = trunkline::io::stream_las_rows(path, &opts, &mut |row| {
        ex.push_row(row)
            .map_err(|e| trunkline::Error::format(path, e.to_string()))
    })?;
    if streamed.is_none() {
        return extract_las_rows(path, input, params).map(|r| r.0);
    }
    let ex = ex.finish();
    let elapsed = ex.stats.timings.total_s();
    Ok(SourceRecord {
        schema_version: trunkline::io::landmarks::SCHEMA_VERSION,
        source: path.display().to_string(),
        scans: vec![ScanRecord::new(0, None, opts.origin_m, &ex, elapsed)],
    })
}
