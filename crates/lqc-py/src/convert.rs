//! Values between Python and the library: numpy arrays and faer matrices, keyword
//! settings and the settings structs (through their serde names).

use faer::Mat;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::errors::Failure;

/// A Python value as JSON (numbers, strings, booleans, None) for settings overrides.
pub(crate) fn json_of(v: &Bound<'_, PyAny>) -> Result<serde_json::Value, Failure> {
    use serde_json::Value;
    if v.is_none() {
        Ok(Value::Null)
    } else if let Ok(b) = v.extract::<bool>() {
        Ok(Value::Bool(b))
    } else if let Ok(i) = v.extract::<u64>() {
        Ok(Value::from(i))
    } else if let Ok(x) = v.extract::<f64>() {
        serde_json::Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| Failure::Input(format!("{x} is not a finite number")))
    } else if let Ok(t) = v.extract::<String>() {
        Ok(Value::String(t))
    } else {
        Err(Failure::Input(format!(
            "setting value {v} must be a number, a string, a boolean or None"
        )))
    }
}

pub(crate) fn to_mat(a: &PyReadonlyArray2<'_, f64>) -> Mat<f64> {
    let v = a.as_array();
    Mat::from_fn(v.nrows(), v.ncols(), |i, j| v[[i, j]])
}

pub(crate) fn to_np<'py>(py: Python<'py>, m: faer::MatRef<'_, f64>) -> PyResult<Bound<'py, PyAny>> {
    let data: Vec<f64> = (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect();
    Ok(PyArray1::from_vec(py, data)
        .reshape([m.nrows(), m.ncols()])?
        .into_any())
}
