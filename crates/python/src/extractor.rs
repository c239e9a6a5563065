//! The streaming extractor as a Python class: rows in, trunks out.

use super::*;

/// The streaming extractor: rows one at a time (a ROS 2 callback), then `finish`.
#[pyclass(name = "Extractor", module = "trunkline._trunkline")]
pub(crate) struct PyExtractor {
    pub(crate) inner: Option<Extractor>,
    pub(crate) origin_m: [f64; 3],
    pub(crate) next_row: u32,
    pub(crate) source: String,
    pub(crate) timestamp_s: Option<f64>,
    pub(crate) row: Row,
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
