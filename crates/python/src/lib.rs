//! Python bindings of trunkline: tree-trunk landmarks from forest LiDAR scans, after
//! Song, Sun & Iagnemma, *Natural Landmark Extraction in Cluttered Forested
//! Environments*.
//!
//! This is the native module `trunkline._trunkline`; the Python package `trunkline`
//! wraps it (results as dicts, pyarrow tables and pandas frames are built there, from the
//! columnar return of `PyExtraction::columns`, so no Arrow crate is compiled here).
//! Extraction runs with the GIL released. NumPy arrays are read in place through their
//! strides (any order, contiguous or not); the pipeline's own points are built from them
//! directly.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::time::Instant;
use trunkline_core::localize::{landmarks_from_scan, register, register_trunks, RegisterParams};
use trunkline_core::params::Params;
use trunkline_core::scan::{
    build_virtual_rows, choose_grid, rows_from_rings, GridRequest, Point, Projection, Row,
    RowSource, Scan,
};
use trunkline_core::trunk::{Extraction, Extractor, Trunk};
use trunkline_core::Error;
use trunkline_io::landmarks::{ScanRecord, SourceRecord, CSV_HEADER};
use trunkline_io::ReadOptions;
use trunkline_io::{open_scans, FileScan, OpenOptions, ScanFormat};

/// The Python exception for a library error: `trunkline.errors.<Class>(message)`, the
/// message as the command line prints it.
fn py_err(py: Python<'_>, e: &Error) -> PyErr {
    let class = match e {
        Error::Io { .. } => "TrunklineIOError",
        Error::Format { .. } => "FormatError",
        Error::Param { .. } => "ParamError",
        _ => "InputError",
    };
    let message = e.to_string();
    match py
        .import("trunkline.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1((message.clone(),)))
    {
        Ok(v) => PyErr::from_value(v),
        Err(_) => PyRuntimeError::new_err(message),
    }
}

/// Runs `f` on a worker of the crate's rayon pool (sized like rayon's global pool, by
/// `RAYON_NUM_THREADS` or the cores). The pipeline's parallel loops then run on the
/// pool's own threads as they do in the command line, instead of a Python thread
/// handing every batch of sections over to the pool and waiting.
fn on_pool<T: Send>(f: impl FnOnce() -> T + Send) -> T {
    static POOL: std::sync::OnceLock<Option<rayon::ThreadPool>> = std::sync::OnceLock::new();
    let pool = POOL.get_or_init(|| {
        rayon::ThreadPoolBuilder::new()
            .thread_name(|i| format!("trunkline-{i}"))
            .build()
            .ok()
    });
    match pool {
        Some(p) if rayon::current_thread_index().is_none() => p.install(f),
        _ => f(),
    }
}

/// Pipeline parameters (TOML in and out), defaults from the paper.
#[pyclass(name = "Params", module = "trunkline._trunkline", from_py_object)]
#[derive(Clone)]
struct PyParams {
    inner: Params,
}

#[pymethods]
impl PyParams {
    /// The defaults.
    #[new]
    fn new() -> Self {
        PyParams {
            inner: Params::default(),
        }
    }

    /// Parses TOML (unknown keys are an error) over the defaults and validates.
    #[staticmethod]
    fn from_toml(py: Python<'_>, text: &str) -> PyResult<Self> {
        Params::from_toml_str(text)
            .map(|inner| PyParams { inner })
            .map_err(|e| py_err(py, &e))
    }

    /// Parses a JSON object (the shape of `to_json`) over the defaults and validates.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        let inner: Params = serde_json::from_str(text)
            .map_err(|e| py_err(py, &Error::param("dict", e.to_string())))?;
        inner.validate().map_err(|e| py_err(py, &e))?;
        Ok(PyParams { inner })
    }

    /// Every value as TOML.
    fn to_toml(&self, py: Python<'_>) -> PyResult<String> {
        self.inner.to_toml_string().map_err(|e| py_err(py, &e))
    }

    /// Every value as a JSON object.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.inner).map_err(|e| PyValueError::new_err(e.to_string()))
    }

    /// Checks every value's range.
    fn validate(&self, py: Python<'_>) -> PyResult<()> {
        self.inner.validate().map_err(|e| py_err(py, &e))
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        format!(
            "Params.from_toml('''{}''')",
            self.inner.to_toml_string().unwrap_or_default()
        )
    }
}

fn params_or_default(p: Option<PyParams>) -> Params {
    p.map(|p| p.inner).unwrap_or_default()
}

/// One extraction result: the records of `trunkline extract` (one per LAS file or per
/// MCAP topic) and the trunks behind them.
#[pyclass(name = "Extraction", module = "trunkline._trunkline", frozen)]
struct PyExtraction {
    records: Vec<SourceRecord>,
    /// Per record, per scan: the trunks (sensor frame) and the scan's origin.
    trunks: Vec<Vec<(Vec<Trunk>, [f64; 3])>>,
    /// Messages that could not be read or extracted, as the command line reports them.
    errors: Vec<String>,
}

#[pymethods]
impl PyExtraction {
    /// The records as the JSON of `trunkline extract` (one document per record).
    fn to_json(&self) -> PyResult<Vec<String>> {
        self.records
            .iter()
            .map(|r| serde_json::to_string(r).map_err(|e| PyValueError::new_err(e.to_string())))
            .collect()
    }

    /// Per-message errors (file, topic, message index and cause).
    #[getter]
    fn errors(&self) -> Vec<String> {
        self.errors.clone()
    }

    /// Number of trunks over every scan.
    fn __len__(&self) -> usize {
        self.records
            .iter()
            .flat_map(|r| &r.scans)
            .map(|s| s.trunks.len())
            .sum()
    }

    /// The trunk table, one entry per column of the CSV schema (`source`, `scan`,
    /// `timestamp` NaN when unknown, `id`, `bottom_x` … `points`): NumPy arrays, and
    /// lists of str for `source` and `label`.
    fn columns<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let rows: Vec<(&str, &ScanRecord, &trunkline_io::landmarks::TrunkRecord)> = self
            .records
            .iter()
            .flat_map(|r| {
                r.scans
                    .iter()
                    .flat_map(move |s| s.trunks.iter().map(move |t| (r.source.as_str(), s, t)))
            })
            .collect();
        let d = PyDict::new(py);
        let f = |g: &dyn Fn(&(&str, &ScanRecord, &trunkline_io::landmarks::TrunkRecord)) -> f64| {
            PyArray1::from_vec(py, rows.iter().map(g).collect())
        };
        let u = |g: &dyn Fn(&(&str, &ScanRecord, &trunkline_io::landmarks::TrunkRecord)) -> i64| {
            PyArray1::from_vec(py, rows.iter().map(g).collect())
        };
        for name in CSV_HEADER {
            match name {
                "source" => d.set_item(name, PyList::new(py, rows.iter().map(|r| r.0))?)?,
                "label" => d.set_item(
                    name,
                    PyList::new(py, rows.iter().map(|r| r.2.label.as_str()))?,
                )?,
                "scan" => d.set_item(name, u(&|r| r.1.index as i64))?,
                "timestamp_s" => d.set_item(name, f(&|r| r.1.timestamp_s.unwrap_or(f64::NAN)))?,
                "id" => d.set_item(name, u(&|r| r.2.id as i64))?,
                "sections" => d.set_item(name, u(&|r| r.2.sections as i64))?,
                "circles" => d.set_item(name, u(&|r| r.2.circles as i64))?,
                "points" => d.set_item(name, u(&|r| r.2.points as i64))?,
                "radius_m" => d.set_item(name, f(&|r| r.2.radius_m))?,
                "fitting_error_m" => d.set_item(name, f(&|r| r.2.fitting_error_m))?,
                "tilt_deg" => d.set_item(name, f(&|r| r.2.tilt_deg))?,
                "length_m" => d.set_item(name, f(&|r| r.2.length_m))?,
                "range_m" => d.set_item(name, f(&|r| r.2.range_m))?,
                // Ground and DBH: NaN where unknown (no ground seen, or no DBH band).
                "dbh_m" => d.set_item(name, f(&|r| r.2.dbh_m.unwrap_or(f64::NAN)))?,
                "dbh_x_m" | "dbh_y_m" | "dbh_z_m" => {
                    let k = match name {
                        "dbh_x_m" => 0,
                        "dbh_y_m" => 1,
                        _ => 2,
                    };
                    d.set_item(name, f(&|r| r.2.dbh_position_m.map_or(f64::NAN, |p| p[k])))?
                }
                "ground_z_m" => d.set_item(name, f(&|r| r.2.ground_z_m.unwrap_or(f64::NAN)))?,
                "ground_seen" => d.set_item(
                    name,
                    f(&|r| r.2.ground_seen.map_or(f64::NAN, |b| f64::from(u8::from(b)))),
                )?,
                "dbh_arc_coverage_deg" => {
                    d.set_item(name, f(&|r| r.2.dbh_arc_coverage_deg.unwrap_or(f64::NAN)))?
                }
                "dbh_circles" => {
                    d.set_item(name, f(&|r| r.2.dbh_circles.map_or(f64::NAN, f64::from)))?
                }
                "dbh_points" => {
                    d.set_item(name, f(&|r| r.2.dbh_points.map_or(f64::NAN, f64::from)))?
                }
                "dbh_residual_m" => {
                    d.set_item(name, f(&|r| r.2.dbh_residual_m.unwrap_or(f64::NAN)))?
                }
                _ => {
                    // bottom_x_m … top_z_m, direction_x … direction_z.
                    let (vec, axis) = name.split_once('_').expect("CSV column names vec_axis");
                    let k = match axis.trim_end_matches("_m") {
                        "x" => 0,
                        "y" => 1,
                        _ => 2,
                    };
                    let col: Vec<f64> = rows
                        .iter()
                        .map(|r| match vec {
                            "bottom" => r.2.bottom_m[k],
                            "top" => r.2.top_m[k],
                            _ => r.2.direction[k],
                        })
                        .collect();
                    d.set_item(name, PyArray1::from_vec(py, col))?
                }
            }
        }
        Ok(d)
    }
}

impl PyExtraction {
    fn single(source: String, scan: &Scan, ex: Extraction, elapsed_s: f64, index: usize) -> Self {
        let record = ScanRecord::new(index, scan.timestamp_s, scan.origin_m, &ex, elapsed_s);
        PyExtraction {
            records: vec![SourceRecord {
                schema_version: trunkline_io::landmarks::SCHEMA_VERSION,
                source,
                scans: vec![record],
            }],
            trunks: vec![vec![(ex.trunks, scan.origin_m)]],
            errors: Vec::new(),
        }
    }
}

/// How a file is read (the command line's `--origin`, `--row-step-deg`, …).
struct FileOptions {
    read: ReadOptions,
    topics: Vec<String>,
    /// Selected MCAP messages to extract, `[start, stop)`.
    messages: Option<(usize, usize)>,
}

/// `None` for `auto`: the more coherent projection for the cloud, as the command line.
fn projection_of(name: &str) -> PyResult<Option<Projection>> {
    match name {
        "auto" => Ok(None),
        "spinning" => Ok(Some(Projection::Spinning)),
        "nodding" => Ok(Some(Projection::Nodding)),
        other => Err(PyValueError::new_err(format!(
            "projection: expected `auto`, `spinning` or `nodding`, got `{other}`"
        ))),
    }
}

fn step_rad(v: Option<f64>, name: &str) -> PyResult<Option<f64>> {
    match v {
        Some(d) if !(d.is_finite() && d > 0.0 && d < 90.0) => Err(PyValueError::new_err(format!(
            "{name}: expected an angle in (0, 90) degrees, got {d}"
        ))),
        other => Ok(other.map(f64::to_radians)),
    }
}

fn origin_of(origin: Option<[f64; 3]>) -> PyResult<[f64; 3]> {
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
fn extract_las_file(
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
fn extract_mcap_file(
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
fn file_options(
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
fn extract_file(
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
fn mcap_scan_count(py: Python<'_>, path: PathBuf, topics: Option<Vec<String>>) -> PyResult<usize> {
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

/// Reads a LAS/LAZ file's points: `(xyz float64 (N, 3) in the sensor frame, rows uint32,
/// columns uint32, origin)`, rows as the pipeline sees them (virtual rows built when the
/// file has none).
#[pyfunction]
#[pyo3(signature = (path, *, origin=None, projection="auto", row_step_deg=None,
    col_step_deg=None, virtual_rows=false))]
#[allow(clippy::type_complexity)]
fn read_points<'py>(
    py: Python<'py>,
    path: PathBuf,
    origin: Option<[f64; 3]>,
    projection: &str,
    row_step_deg: Option<f64>,
    col_step_deg: Option<f64>,
    virtual_rows: bool,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<u32>>,
    [f64; 3],
)> {
    let opts = file_options(
        origin,
        projection,
        row_step_deg,
        col_step_deg,
        virtual_rows,
        None,
        None,
    )?;
    let scan = py
        .detach(|| trunkline_io::read_las(&path, &opts.read).map(|r| r.scan))
        .map_err(|e| py_err(py, &e))?;
    let n = scan.point_count();
    let mut xyz = Vec::with_capacity(3 * n);
    let mut rows = Vec::with_capacity(n);
    let mut cols = Vec::with_capacity(n);
    for p in scan.points() {
        xyz.extend([p.x as f64, p.y as f64, p.z as f64]);
        rows.push(p.row);
        cols.push(p.column);
    }
    let xyz = PyArray1::from_vec(py, xyz).reshape([n, 3])?;
    Ok((
        xyz,
        PyArray1::from_vec(py, rows),
        PyArray1::from_vec(py, cols),
        scan.origin_m,
    ))
}

/// An (N, 3) float array read in place (any strides), origin subtracted.
enum Xyz<'py> {
    F64(PyReadonlyArray2<'py, f64>),
    F32(PyReadonlyArray2<'py, f32>),
}

impl<'py> Xyz<'py> {
    fn of(xyz: &Bound<'py, PyAny>) -> PyResult<Self> {
        if let Ok(a) = xyz.cast::<PyArray2<f64>>() {
            return Ok(Xyz::F64(a.try_readonly()?));
        }
        if let Ok(a) = xyz.cast::<PyArray2<f32>>() {
            return Ok(Xyz::F32(a.try_readonly()?));
        }
        Err(PyTypeError::new_err(
            "xyz: expected a 2-D numpy array of float32 or float64 with 3 columns",
        ))
    }

    fn len(&self) -> usize {
        match self {
            Xyz::F64(a) => a.as_array().nrows(),
            Xyz::F32(a) => a.as_array().nrows(),
        }
    }

    fn check(&self) -> PyResult<()> {
        let cols = match self {
            Xyz::F64(a) => a.as_array().ncols(),
            Xyz::F32(a) => a.as_array().ncols(),
        };
        if cols == 3 {
            Ok(())
        } else {
            Err(PyValueError::new_err(format!(
                "xyz: expected shape (N, 3), got (N, {cols})"
            )))
        }
    }

    /// Calls `f(i, x, y, z)` per point, coordinates relative to `origin`, in f64.
    fn for_each(&self, origin: [f64; 3], f: impl FnMut(usize, f64, f64, f64)) {
        match self {
            Xyz::F64(a) => each_point(a.as_array(), origin, f),
            Xyz::F32(a) => each_point(a.as_array(), origin, f),
        }
    }
}

/// The rows of an (N, 3) view in order: one pass over a C-contiguous buffer, else
/// element by element through the strides (no copy either way).
fn each_point<T: Copy + Into<f64>>(
    v: numpy::ndarray::ArrayView2<'_, T>,
    [ox, oy, oz]: [f64; 3],
    mut f: impl FnMut(usize, f64, f64, f64),
) {
    if let Some(s) = v.as_slice() {
        for (i, p) in s.chunks_exact(3).enumerate() {
            f(i, p[0].into() - ox, p[1].into() - oy, p[2].into() - oz);
        }
        return;
    }
    let (cx, cy, cz) = (v.column(0), v.column(1), v.column(2));
    for (i, ((x, y), z)) in cx.iter().zip(cy.iter()).zip(cz.iter()).enumerate() {
        f(i, (*x).into() - ox, (*y).into() - oy, (*z).into() - oz);
    }
}

/// A 1-D integer index array (row or column) of any common integer type, read in place.
enum Index<'py> {
    U32(PyReadonlyArray1<'py, u32>),
    I64(PyReadonlyArray1<'py, i64>),
    I32(PyReadonlyArray1<'py, i32>),
    U16(PyReadonlyArray1<'py, u16>),
    U64(PyReadonlyArray1<'py, u64>),
}

impl<'py> Index<'py> {
    fn of(a: &Bound<'py, PyAny>, name: &str) -> PyResult<Self> {
        macro_rules! try_as {
            ($t:ty, $v:ident) => {
                if let Ok(x) = a.cast::<PyArray1<$t>>() {
                    return Ok(Index::$v(x.try_readonly()?));
                }
            };
        }
        try_as!(u32, U32);
        try_as!(i64, I64);
        try_as!(i32, I32);
        try_as!(u16, U16);
        try_as!(u64, U64);
        Err(PyTypeError::new_err(format!(
            "{name}: expected a 1-D numpy array of uint16, uint32, uint64, int32 or int64"
        )))
    }

    /// The values as u32, or the first one out of range.
    fn values(&self, name: &str) -> PyResult<Vec<u32>> {
        fn conv<T: Copy + TryInto<u32> + std::fmt::Display>(
            v: numpy::ndarray::ArrayView1<'_, T>,
            name: &str,
        ) -> PyResult<Vec<u32>> {
            v.iter()
                .enumerate()
                .map(|(i, &x)| {
                    x.try_into().map_err(|_| {
                        PyValueError::new_err(format!("{name}[{i}] = {x} is out of range"))
                    })
                })
                .collect()
        }
        match self {
            Index::U32(a) => Ok(a.as_array().to_vec()),
            Index::I64(a) => conv(a.as_array(), name),
            Index::I32(a) => conv(a.as_array(), name),
            Index::U16(a) => conv(a.as_array(), name),
            Index::U64(a) => conv(a.as_array(), name),
        }
    }
}

/// Builds the scan of `extract_points` (see the Python docs) from arrays.
#[allow(clippy::too_many_arguments)]
fn scan_of_arrays(
    py: Python<'_>,
    xyz: &Bound<'_, PyAny>,
    rows: Option<&Bound<'_, PyAny>>,
    columns: Option<&Bound<'_, PyAny>>,
    origin: [f64; 3],
    projection: Option<Projection>,
    row_step_rad: Option<f64>,
    col_step_rad: Option<f64>,
) -> PyResult<Scan> {
    let xyz = Xyz::of(xyz)?;
    xyz.check()?;
    let n = xyz.len();
    let index = |a: Option<&Bound<'_, PyAny>>, name: &str| -> PyResult<Option<Vec<u32>>> {
        let Some(a) = a.filter(|a| !a.is_none()) else {
            return Ok(None);
        };
        let v = Index::of(a, name)?.values(name)?;
        if v.len() != n {
            return Err(PyValueError::new_err(format!(
                "{name}: {} values for {n} points",
                v.len()
            )));
        }
        Ok(Some(v))
    };
    let rows = index(rows, "rows")?;
    let cols = index(columns, "columns")?;
    let mut scan = match (rows, cols) {
        (None, Some(_)) => {
            return Err(PyValueError::new_err(
                "columns without rows: give rows too (or neither, for virtual rows)",
            ))
        }
        (Some(rows), cols) => {
            let mut pts = Vec::with_capacity(n);
            xyz.for_each(origin, |i, x, y, z| {
                let c = cols.as_ref().map_or(0, |c| c[i]);
                pts.push(Point::new(x as f32, y as f32, z as f32, rows[i], c));
            });
            let r = py.detach(|| match cols {
                Some(_) => Scan::from_points(pts, RowSource::Real),
                None => rows_from_rings(pts, col_step_rad).map(|r| r.0),
            });
            r.map_err(|e| py_err(py, &e))?
        }
        (None, None) => {
            let mut pts = Vec::with_capacity(n);
            xyz.for_each(origin, |_, x, y, z| pts.push([x, y, z]));
            py.detach(|| -> Result<Scan, Error> {
                let choice = choose_grid(
                    &pts,
                    [0.0; 3],
                    &GridRequest {
                        projection,
                        row_step_rad,
                        col_step_rad,
                    },
                )?;
                build_virtual_rows(&pts, &choice.chosen.grid)
            })
            .map_err(|e| py_err(py, &e))?
        }
    };
    scan.origin_m = origin;
    Ok(scan)
}

/// Trunks of points given as NumPy arrays.
#[pyfunction]
#[pyo3(signature = (xyz, rows=None, columns=None, origin=None, params=None, *,
    projection="auto", row_step_deg=None, col_step_deg=None, timestamp=None, source="<array>"))]
#[allow(clippy::too_many_arguments)]
fn extract_points(
    py: Python<'_>,
    xyz: &Bound<'_, PyAny>,
    rows: Option<&Bound<'_, PyAny>>,
    columns: Option<&Bound<'_, PyAny>>,
    origin: Option<[f64; 3]>,
    params: Option<PyParams>,
    projection: &str,
    row_step_deg: Option<f64>,
    col_step_deg: Option<f64>,
    timestamp: Option<f64>,
    source: &str,
) -> PyResult<PyExtraction> {
    let params = params_or_default(params);
    params.validate().map_err(|e| py_err(py, &e))?;
    let mut scan = scan_of_arrays(
        py,
        xyz,
        rows,
        columns,
        origin_of(origin)?,
        projection_of(projection)?,
        step_rad(row_step_deg, "row_step_deg")?,
        step_rad(col_step_deg, "col_step_deg")?,
    )?;
    scan.timestamp_s = timestamp;
    let (ex, elapsed) = py
        .detach(|| {
            on_pool(|| {
                let t0 = Instant::now();
                trunkline_core::trunk::extract(&scan, &params)
                    .map(|ex| (ex, t0.elapsed().as_secs_f64()))
            })
        })
        .map_err(|e| py_err(py, &e))?;
    Ok(PyExtraction::single(
        source.to_string(),
        &scan,
        ex,
        elapsed,
        0,
    ))
}

/// The streaming extractor: rows one at a time (a ROS 2 callback), then `finish`.
#[pyclass(name = "Extractor", module = "trunkline._trunkline")]
struct PyExtractor {
    inner: Option<Extractor>,
    origin_m: [f64; 3],
    next_row: u32,
    source: String,
    timestamp_s: Option<f64>,
    row: Row,
}

#[pymethods]
impl PyExtractor {
    #[new]
    #[pyo3(signature = (params=None, columns=None, origin=None, source="<stream>", timestamp=None))]
    fn new(
        py: Python<'_>,
        params: Option<PyParams>,
        columns: Option<u32>,
        origin: Option<[f64; 3]>,
        source: &str,
        timestamp: Option<f64>,
    ) -> PyResult<Self> {
        let mut ex = Extractor::new(params_or_default(params)).map_err(|e| py_err(py, &e))?;
        ex.set_columns(columns);
        Ok(PyExtractor {
            inner: Some(ex),
            origin_m: origin_of(origin)?,
            next_row: 0,
            source: source.to_string(),
            timestamp_s: timestamp,
            row: Row::default(),
        })
    }

    /// Stages 1–2 on one row.
    #[pyo3(signature = (xyz, columns=None, index=None))]
    fn push_row(
        &mut self,
        py: Python<'_>,
        xyz: &Bound<'_, PyAny>,
        columns: Option<&Bound<'_, PyAny>>,
        index: Option<u32>,
    ) -> PyResult<()> {
        let Some(ex) = self.inner.as_mut() else {
            return Err(PyRuntimeError::new_err("push_row after finish"));
        };
        let xyz = Xyz::of(xyz)?;
        xyz.check()?;
        let n = xyz.len();
        let cols = match columns.filter(|c| !c.is_none()) {
            Some(c) => {
                let v = Index::of(c, "columns")?.values("columns")?;
                if v.len() != n {
                    return Err(PyValueError::new_err(format!(
                        "columns: {} values for {n} points",
                        v.len()
                    )));
                }
                Some(v)
            }
            None => None,
        };
        let index = index.unwrap_or(self.next_row);
        self.row.index = index;
        self.row.points.clear();
        self.row.points.reserve(n);
        let row = &mut self.row;
        xyz.for_each(self.origin_m, |i, x, y, z| {
            let c = cols.as_ref().map_or(i as u32, |c| c[i]);
            row.points
                .push(Point::new(x as f32, y as f32, z as f32, index, c));
        });
        let row = &self.row;
        py.detach(|| on_pool(|| ex.push_row(row)))
            .map_err(|e| py_err(py, &e))?;
        self.next_row = index.wrapping_add(1);
        Ok(())
    }

    /// Closes the scan (stages 3–6) and returns its trunks.
    fn finish(&mut self, py: Python<'_>) -> PyResult<PyExtraction> {
        let Some(ex) = self.inner.take() else {
            return Err(PyRuntimeError::new_err("finish called twice"));
        };
        let ex = py.detach(|| on_pool(|| ex.finish()));
        let elapsed = ex.stats.timings.total_s();
        let record = ScanRecord::new(0, self.timestamp_s, self.origin_m, &ex, elapsed);
        Ok(PyExtraction {
            records: vec![SourceRecord {
                schema_version: trunkline_io::landmarks::SCHEMA_VERSION,
                source: self.source.clone(),
                scans: vec![record],
            }],
            trunks: vec![vec![(ex.trunks, self.origin_m)]],
            errors: Vec::new(),
        })
    }
}

fn shift(origin: [f64; 3]) -> nalgebra::Isometry3<f64> {
    nalgebra::Isometry3::translation(origin[0], origin[1], origin[2])
}

/// Scan `index` of `path` (0 for LAS/LAZ).
fn read_scan(path: &Path, index: usize, opts: &FileOptions) -> Result<Scan, Error> {
    let opts = OpenOptions::new(opts.read, &opts.topics);
    trunkline_io::read_scan_at(path, index, &opts).map(FileScan::into_scan)
}

/// Registration of B onto A as `trunkline register` does it: from files (`(path, index)`)
/// with ground feet, or from extracted trunks (first scan of each extraction).
#[pyfunction]
#[pyo3(signature = (a, b, params=None, register_toml=None, *, a_index=0, b_index=0,
    origin=None, projection="auto", row_step_deg=None, col_step_deg=None,
    virtual_rows=false, topics=None))]
#[allow(clippy::too_many_arguments)]
fn register_scans<'py>(
    py: Python<'py>,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    params: Option<PyParams>,
    register_toml: Option<&str>,
    a_index: usize,
    b_index: usize,
    origin: Option<[f64; 3]>,
    projection: &str,
    row_step_deg: Option<f64>,
    col_step_deg: Option<f64>,
    virtual_rows: bool,
    topics: Option<Vec<String>>,
) -> PyResult<Bound<'py, PyDict>> {
    let params = params_or_default(params);
    let rp: RegisterParams = match register_toml {
        None => RegisterParams::default(),
        Some(t) => {
            let p: RegisterParams =
                toml::from_str(t).map_err(|e| py_err(py, &Error::param("toml", e.to_string())))?;
            p.validate().map_err(|e| py_err(py, &e))?;
            p
        }
    };
    let reg = if let (Ok(ea), Ok(eb)) = (a.cast::<PyExtraction>(), b.cast::<PyExtraction>()) {
        let first =
            |e: &PyExtraction, name: &str| -> PyResult<(Vec<Trunk>, [f64; 3])> {
                e.trunks.iter().flatten().next().cloned().ok_or_else(|| {
                    PyValueError::new_err(format!("{name}: the extraction has no scan"))
                })
            };
        let (ta, oa) = first(ea.get(), "a")?;
        let (tb, ob) = first(eb.get(), "b")?;
        let mut r = py
            .detach(|| register_trunks(&ta, &tb, &rp))
            .map_err(|e| py_err(py, &e))?;
        r.a_from_b = shift(oa) * r.a_from_b * shift(ob).inverse();
        r
    } else {
        let pa: PathBuf = a.extract().map_err(|_| {
            PyTypeError::new_err("register: give two paths or two results of extract")
        })?;
        let pb: PathBuf = b.extract().map_err(|_| {
            PyTypeError::new_err("register: give two paths or two results of extract")
        })?;
        let opts = file_options(
            origin,
            projection,
            row_step_deg,
            col_step_deg,
            virtual_rows,
            topics,
            None,
        )?;
        py.detach(|| {
            on_pool(|| -> Result<_, Error> {
                let sa = read_scan(&pa, a_index, &opts)?;
                let sb = read_scan(&pb, b_index, &opts)?;
                let ea = trunkline_core::trunk::extract(&sa, &params)
                    .map_err(|e| Error::format(&pa, e.to_string()))?;
                let eb = trunkline_core::trunk::extract(&sb, &params)
                    .map_err(|e| Error::format(&pb, e.to_string()))?;
                let la = landmarks_from_scan(&sa, &ea.trunks);
                let lb = landmarks_from_scan(&sb, &eb.trunks);
                let mut r = register(&la, &lb, &rp)?;
                r.a_from_b = shift(sa.origin_m) * r.a_from_b * shift(sb.origin_m).inverse();
                Ok(r)
            })
        })
        .map_err(|e| py_err(py, &e))?
    };
    let d = PyDict::new(py);
    let m = reg.matrix_row_major();
    d.set_item("a_from_b", PyArray1::from_slice(py, &m).reshape([4, 4])?)?;
    d.set_item("translation", reg.translation_m())?;
    d.set_item("quaternion_wxyz", reg.quaternion_wxyz())?;
    d.set_item("inliers", reg.inliers())?;
    d.set_item(
        "matches",
        reg.matches.iter().map(|m| (m.a, m.b)).collect::<Vec<_>>(),
    )?;
    d.set_item("rms_m", reg.rms_m)?;
    d.set_item("degenerate", reg.is_degenerate())?;
    d.set_item("degeneracy", reg.degeneracy.as_ref().map(|g| g.to_string()))?;
    Ok(d)
}

/// Default registration parameters as TOML.
#[pyfunction]
fn default_register_toml() -> PyResult<String> {
    toml::to_string(&RegisterParams::default()).map_err(|e| PyValueError::new_err(e.to_string()))
}

#[pymodule]
fn _trunkline(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParams>()?;
    m.add_class::<PyExtraction>()?;
    m.add_class::<PyExtractor>()?;
    m.add_function(wrap_pyfunction!(extract_file, m)?)?;
    m.add_function(wrap_pyfunction!(extract_points, m)?)?;
    m.add_function(wrap_pyfunction!(read_points, m)?)?;
    m.add_function(wrap_pyfunction!(mcap_scan_count, m)?)?;
    m.add_function(wrap_pyfunction!(register_scans, m)?)?;
    m.add_function(wrap_pyfunction!(default_register_toml, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // The trunk table's columns are the CSV's, from the one definition.
    m.add("CSV_COLUMNS", trunkline_io::landmarks::CSV_HEADER.to_vec())?;
    Ok(())
}
