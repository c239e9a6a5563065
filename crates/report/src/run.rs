//! The batch run: scan files in parallel (rayon), streaming.
//!
//! Each worker opens one input, and for each of its scans reads it, extracts the trunks,
//! reduces the result to a [`ScanSummary`] and drops the scan before reading the next;
//! only summaries are collected. Failures (an input that gave nothing, a scan that could
//! not be read or extracted) become [`ScanFailure`]s and do not stop the others.

use super::source::{collect_inputs, open_plot, open_source};
use super::{
    side_view_key, summarize_plot, summarize_scan, PointSample, Report, ScanFailure, ScanMeta,
    ScanSummary,
};
use crate::io::ReadOptions;
use crate::params::Params;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

/// What the run reports as it goes (for a progress bar).
#[derive(Debug)]
pub enum Progress<'a> {
    /// Inputs expanded: this many scan files will be processed.
    Files(usize),
    /// One scan done.
    Scan(&'a ScanSummary),
    /// One scan or input failed.
    Failed(&'a ScanFailure),
    /// One file finished (all of its scans).
    FileDone,
}

/// Runs the report over `inputs` (files and folders); `progress` is called from the
/// workers. Returns the report, failures included.
pub fn run(
    inputs: &[PathBuf],
    read: &ReadOptions,
    params: &Params,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Report {
    let t0 = Instant::now();
    let (files, problems) = collect_inputs(inputs);
    let mut failures: Vec<ScanFailure> = problems
        .into_iter()
        .map(|p| ScanFailure {
            source: p.path.display().to_string(),
            index: None,
            error: p.message,
        })
        .collect();
    for f in &failures {
        progress(Progress::Failed(f));
    }
    progress(Progress::Files(files.len()));
    // The side view needs one scan's side sample: keep only the best candidate's, here,
    // so that summaries stay small (memory independent of the number of scans).
    type Key = (std::cmp::Reverse<usize>, String, usize);
    let side: Mutex<Option<(Key, PointSample)>> = Mutex::new(None);
    let keep_side = |s: &mut ScanSummary| {
        let sample = std::mem::take(&mut s.side);
        let (r, src, i) = side_view_key(s);
        let key = (r, src.to_string(), i);
        let mut best = side.lock().unwrap_or_else(|e| e.into_inner());
        if best.as_ref().is_none_or(|(k, _)| key < *k) {
            *best = Some((key, sample));
        }
    };
    let per_file: Vec<Vec<Result<ScanSummary, ScanFailure>>> = files
        .par_iter()
        .map(|path| {
            let name = path.display().to_string();
            let mut out = Vec::new();
            let fail = |index: Option<usize>, e: crate::Error| ScanFailure {
                source: name.clone(),
                index,
                error: e.to_string(),
            };
            // A multi-view cloud (a registered plot, a submap) is one stem run.
            match open_plot(path, read, params) {
                Err(e) => {
                    let f = fail(None, e);
                    progress(Progress::Failed(&f));
                    out.push(Err(f));
                    progress(Progress::FileDone);
                    return out;
                }
                Ok(Some(plot)) => {
                    let meta = ScanMeta {
                        source: name.clone(),
                        index: 0,
                        read_s: plot.read_s,
                        extract_s: plot.extract_s,
                    };
                    let breast_height_m = params.stems.breast_height_m;
                    let mut s = summarize_plot(meta, &plot.band, &plot.run, breast_height_m);
                    keep_side(&mut s);
                    progress(Progress::Scan(&s));
                    out.push(Ok(s));
                    progress(Progress::FileDone);
                    return out;
                }
                Ok(None) => {}
            }
            match open_source(path, read) {
                Err(e) => {
                    let f = fail(None, e);
                    progress(Progress::Failed(&f));
                    out.push(Err(f));
                }
                Ok(mut source) => {
                    let mut k = 0usize;
                    while let Some(item) = source.next_scan() {
                        let r = item.map_err(|e| fail(Some(k), e)).and_then(|item| {
                            k = item.index;
                            let t = Instant::now();
                            let ex = crate::trunk::extract(&item.scan, params)
                                .map_err(|e| fail(Some(item.index), e))?;
                            // MCAP scans are named `FILE:TOPIC`, as extract names them.
                            let name = match &item.topic {
                                Some(t) => format!("{}:{t}", source.name()),
                                None => source.name().to_string(),
                            };
                            let meta = ScanMeta {
                                source: name,
                                index: item.index,
                                read_s: item.read_s,
                                extract_s: t.elapsed().as_secs_f64(),
                            };
                            let mut s = summarize_scan(
                                meta,
                                &item.scan,
                                &ex,
                                item.truth.as_ref(),
                                &params.stems,
                            );
                            keep_side(&mut s);
                            Ok(s)
                        });
                        match &r {
                            Ok(s) => progress(Progress::Scan(s)),
                            Err(f) => progress(Progress::Failed(f)),
                        }
                        out.push(r);
                        k += 1;
                    }
                }
            }
            progress(Progress::FileDone);
            out
        })
        .collect();
    let mut scans = Vec::new();
    for r in per_file.into_iter().flatten() {
        match r {
            Ok(s) => scans.push(s),
            Err(f) => failures.push(f),
        }
    }
    if let Some(((_, src, i), sample)) = side.into_inner().unwrap_or_else(|e| e.into_inner()) {
        if let Some(s) = scans
            .iter_mut()
            .find(|s| s.meta.source == src && s.meta.index == i)
        {
            s.side = sample;
        }
    }
    Report::new(scans, failures, t0.elapsed().as_secs_f64())
}
