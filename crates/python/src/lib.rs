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
//!
//! The parts: `params` (the parameters class), `extraction` (the result class),
//! `files` (LAS/LAZ and MCAP files), `arrays` (NumPy arrays in and out), `extractor`
//! (the streaming class) and `register` (scan-to-scan registration).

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

mod arrays;
mod extraction;
mod extractor;
mod files;
mod params;
mod register;

// Each part sees the others' items (and the imports above) through `use super::*`.
use {arrays::*, extraction::*, extractor::*, files::*, params::*, register::*};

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
