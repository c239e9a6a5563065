//! The result of an extraction as a Python class, with its columnar form.

use super::*;

/// One extraction result: the records of `trunkline extract` (one per LAS file or per
/// MCAP topic) and the trunks behind them.
#[pyclass(name = "Extraction", module = "trunkline._trunkline", frozen)]
pub(crate) struct PyExtraction {
    pub(crate) records: Vec<SourceRecord>,
    /// Per record, per scan: the trunks (sensor frame) and the scan's origin.
    pub(crate) trunks: Vec<Vec<(Vec<Trunk>, [f64; 3])>>,
    /// Messages that could not be read or extracted, as the command line reports them.
    pub(crate) errors: Vec<String>,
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
    pub(crate) fn single(
        source: String,
        scan: &Scan,
        ex: Extraction,
        elapsed_s: f64,
        index: usize,
    ) -> Self {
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
