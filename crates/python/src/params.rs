//! Pipeline parameters as a Python class (TOML in and out).

use super::*;

/// Pipeline parameters (TOML in and out), defaults from the paper.
#[pyclass(name = "Params", module = "trunkline._trunkline", from_py_object)]
#[derive(Clone)]
pub(crate) struct PyParams {
    pub(crate) inner: Params,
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

pub(crate) fn params_or_default(p: Option<PyParams>) -> Params {
    p.map(|p| p.inner).unwrap_or_default()
}
