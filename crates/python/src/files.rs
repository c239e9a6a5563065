//! Extraction from LAS/LAZ and MCAP files.

use super::*;

/// How a file is read (the command line's `--origin`, `--row-step-deg`, …).
pub(crate) struct FileOptions {
    pub(crate) read: ReadOptions,
    pub(crate) topics: Vec<String>,
    /// Selected MCAP messages to extract, `[start, stop)`.
    pub(crate) messages: Option<(usize, usize)>,
}

/// `None` for `auto`: the more coherent projection for the cloud, as the command line.
pub(crate) fn projection_of(name: &str) -> PyResult<Option<Projection>> {
    match name {
        "auto" => Ok(None),
        "spinning" => Ok(Some(Projection::Spinning)),
        "nodding" => Ok(Some(Projection::Nodding)),
        other => Err(PyValueError::new_err(format!(
            "projection: expected `auto`, `spinning` or `nodding`, got `{other}`"
        ))),
    }
}

pub(crate) fn step_rad(v: Option<f64>, name: &str) -> PyResult<Option<f64>> {
    match v {
        Some(d) if !(d.is_finite() && d > 0.0 && d < 90.0) => Err(PyValueError::new_err(format!(
            "{name}: expected an angle in (0, 90) degrees, got {d}"
        ))),
        other => Ok(other.map(f64::to_radians)),
    }
}

pub(crate) fn origin_of(origin: Option<[f64; 3]>) -> PyResult<[f64; 3]> {
    let o = origin.unwrap_or([0.0; 3]);
    if o.iter().all(|v| v.is_finite()) {
        Ok(o)
    } else {
        Err(PyValueError::new_err(format!(
            "origin: expected three finite numbers, got {o:?}"
        )))
    }
}

/// One LAS/LAZ file as `trunkline extract` runs it: streamed row by row when the file
/// allows, else read whole.
pub(crate) fn extract_las_file(
    path: &Path,
    opts: &ReadOptions,
    params: &Params,
) -> Result<PyExtraction, Error> {
    let source = path.display().to_string();
    let mut ex = Extractor::new(params.clone())?;
    let streamed = trunkline_io::stream_las_rows(path, opts, &mut |row| {
        ex.push_row(row)
            .map_err(|e| Error::format(path, e.to_string()))
    })?;
    if streamed.is_some() {
        let ex = ex.finish();
        let elapsed = ex.stats.timings.total_s();
        let record = ScanRecord::new(0, None, opts.origin_m, &ex, elapsed);
        return Ok(PyExtraction {
            records: vec![SourceRecord {
                schema_version: trunkline_io::landmarks::SCHEMA_VERSION,
                source,
                scans: vec![record],
            }],
            trunks: vec![vec![(ex.trunks, opts.origin_m)]],
            errors: Vec::new(),
        });
    }
    let read = trunkline_io::read_las(path, opts)?;
    let t0 = Instant::now();
    let ex = trunkline_core::trunk::extract(&read.scan, params)
        .map_err(|e| Error::format(path, e.to_string()))?;
    Ok(PyExtraction::single(
        source,
        &read.scan,
        ex,
        t0.elapsed().as_secs_f64(),
        0,
    ))
}

/// One MCAP file: each selected PointCloud2 message a scan, extracted in parallel batches;
/// one record per topic. Messages that fail are listed in `errors`.
pub(crate) fn extract_mcap_file(
    path: &Path,
    opts: &FileOptions,
    params: &Params,
) -> Result<PyExtraction, Error> {
    let mut reader = open_scans(path, &OpenOptions::new(opts.read, &opts.topics))?;
    let (start, stop) = opts.messages.unwrap_or((0, usize::MAX));
    let batch_len = 2 * rayon::current_num_threads().max(1);
    let mut out = PyExtraction {
        records: Vec::new(),
        trunks: Vec::new(),
        errors: Vec::new(),
    };
    loop {
        let mut batch = Vec::with_capacity(batch_len);
        let mut exhausted = false;
        while batch.len() < batch_len {
            match reader.next() {
                None => {
                    exhausted = true;
                    break;
                }
                Some(Ok(s)) if s.index() < start => {}
                Some(Ok(s)) if s.index() >= stop => {
                    exhausted = true;
                    break;
                }
                Some(Ok(FileScan::Mcap(s))) => batch.push(*s),
                Some(Ok(FileScan::Las(_))) => {
                    return Err(Error::format(path, "not an MCAP file"));
                }
                Some(Err(e)) => out.errors.push(e.to_string()),
            }
        }
        let done: Vec<_> = batch
            .into_par_iter()
            .map(|s| {
                let t0 = Instant::now();
                let ex = trunkline_core::trunk::extract(&s.cloud.scan, params);
                (s, ex, t0.elapsed().as_secs_f64())
            })
            .collect();
        for (s, ex, elapsed) in done {
            let ex = match ex {
                Ok(ex) => ex,
                Err(e) => {
                    out.errors.push(format!(
                        "{}: topic {}, message {}: {e}",
                        path.display(),
                        s.topic,
                        s.index
                    ));
                    continue;
                }
            };
            let source = format!("{}:{}", path.display(), s.topic);
            let scan = &s.cloud.scan;
            let record = ScanRecord::new(s.index, scan.timestamp_s, scan.origin_m, &ex, elapsed);
            let k = match out.records.iter().position(|r| r.source == source) {
                Some(k) => k,
                None => {
                    out.records.push(SourceRecord {
                        schema_version: trunkline_io::landmarks::SCHEMA_VERSION,
                        source,
                        scans: Vec::new(),
                    });
                    out.trunks.push(Vec::new());
                    out.records.len() - 1
                }
            };
            out.records[k].scans.push(record);
            out.trunks[k].push((ex.trunks, scan.origin_m));
        }
        if exhausted {
            break;
        }
    }
    Ok(out)
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn file_options(
    origin: Option<[f64; 3]>,
    projection: &str,
    row_step_deg: Option<f64>,
    col_step_deg: Option<f64>,
    virtual_rows: bool,
    topics: Option<Vec<String>>,
    messages: Option<(usize, usize)>,
) -> PyResult<FileOptions> {
    Ok(FileOptions {
        read: ReadOptions {
            origin_m: origin_of(origin)?,
            projection: projection_of(projection)?,
            row_step_rad: step_rad(row_step_deg, "row_step_deg")?,
            col_step_rad: step_rad(col_step_deg, "col_step_deg")?,
            force_virtual: virtual_rows,
        },
        topics: topics.unwrap_or_default(),
        messages,
    })
}

/// Trunks of a LAS/LAZ or MCAP file, read as `trunkline extract` reads it.
#[pyfunction]
#[pyo3(signature = (path, params=None, *, origin=None, projection="auto", row_step_deg=None,
    col_step_deg=None, virtual_rows=false, topics=None, messages=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn extract_file(
    py: Python<'_>,
    path: PathBuf,
    params: Option<PyParams>,
    origin: Option<[f64; 3]>,
    projection: &str,
    row_step_deg: Option<f64>,
    col_step_deg: Option<f64>,
    virtual_rows: bool,
    topics: Option<Vec<String>>,
    messages: Option<(usize, usize)>,
) -> PyResult<PyExtraction> {
    let params = params_or_default(params);
    let opts = file_options(
        origin,
        projection,
        row_step_deg,
        col_step_deg,
        virtual_rows,
        topics,
        messages,
    )?;
    py.detach(|| {
        on_pool(|| match ScanFormat::sniff(&path)? {
            ScanFormat::Mcap => extract_mcap_file(&path, &opts, &params),
            ScanFormat::Las => extract_las_file(&path, &opts.read, &params),
        })
    })
    .map_err(|e| py_err(py, &e))
}

/// Number of PointCloud2 scans of an MCAP file (on the selected topics).
#[pyfunction]
#[pyo3(signature = (path, topics=None))]
pub(crate) fn mcap_scan_count(
    py: Python<'_>,
    path: PathBuf,
    topics: Option<Vec<String>>,
) -> PyResult<usize> {
    let opts = OpenOptions::new(ReadOptions::default(), &topics.unwrap_or_default());
    py.detach(|| -> Result<usize, Error> {
        let mut reader = open_scans(&path, &opts)?;
        let mut last = None;
        for s in reader.by_ref().flatten() {
            last = Some(s.index());
        }
        let st = reader.mcap_stats().cloned().unwrap_or_default();
        Ok(last.map_or(0, |i| i + 1).max(st.messages_selected as usize))
    })
    .map_err(|e| py_err(py, &e))
}
