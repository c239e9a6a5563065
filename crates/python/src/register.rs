//! Scan-to-scan registration from trunk landmarks.

use super::*;

pub(crate) fn shift(origin: [f64; 3]) -> nalgebra::Isometry3<f64> {
    nalgebra::Isometry3::translation(origin[0], origin[1], origin[2])
}

/// Scan `index` of `path` (0 for LAS/LAZ).
pub(crate) fn read_scan(path: &Path, index: usize, opts: &FileOptions) -> Result<Scan, Error> {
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
pub(crate) fn register_scans<'py>(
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
pub(crate) fn default_register_toml() -> PyResult<String> {
    toml::to_string(&RegisterParams::default()).map_err(|e| PyValueError::new_err(e.to_string()))
}
