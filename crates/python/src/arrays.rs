//! Points from NumPy arrays: reading files into them, and extraction from them.

use super::*;

/// Reads a LAS/LAZ file's points: `(xyz float64 (N, 3) in the sensor frame, rows uint32,
/// columns uint32, origin)`, rows as the pipeline sees them (virtual rows built when the
/// file has none).
#[pyfunction]
#[pyo3(signature = (path, *, origin=None, projection="auto", row_step_deg=None,
    col_step_deg=None, virtual_rows=false))]
#[allow(clippy::type_complexity)]
pub(crate) fn read_points<'py>(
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
pub(crate) enum Xyz<'py> {
    F64(PyReadonlyArray2<'py, f64>),
    F32(PyReadonlyArray2<'py, f32>),
}

impl<'py> Xyz<'py> {
    pub(crate) fn of(xyz: &Bound<'py, PyAny>) -> PyResult<Self> {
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

    pub(crate) fn len(&self) -> usize {
        match self {
            Xyz::F64(a) => a.as_array().nrows(),
            Xyz::F32(a) => a.as_array().nrows(),
        }
    }

    pub(crate) fn check(&self) -> PyResult<()> {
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
    pub(crate) fn for_each(&self, origin: [f64; 3], f: impl FnMut(usize, f64, f64, f64)) {
        match self {
            Xyz::F64(a) => each_point(a.as_array(), origin, f),
            Xyz::F32(a) => each_point(a.as_array(), origin, f),
        }
    }
}

/// The rows of an (N, 3) view in order: one pass over a C-contiguous buffer, else
/// element by element through the strides (no copy either way).
pub(crate) fn each_point<T: Copy + Into<f64>>(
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
pub(crate) enum Index<'py> {
    U32(PyReadonlyArray1<'py, u32>),
    I64(PyReadonlyArray1<'py, i64>),
    I32(PyReadonlyArray1<'py, i32>),
    U16(PyReadonlyArray1<'py, u16>),
    U64(PyReadonlyArray1<'py, u64>),
}

impl<'py> Index<'py> {
    pub(crate) fn of(a: &Bound<'py, PyAny>, name: &str) -> PyResult<Self> {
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
    pub(crate) fn values(&self, name: &str) -> PyResult<Vec<u32>> {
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
pub(crate) fn scan_of_arrays(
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
pub(crate) fn extract_points(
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
