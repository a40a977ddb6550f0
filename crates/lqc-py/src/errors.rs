//! The library's typed errors as the exceptions of `lqc._errors`; a panic as `LqcError`.

use lqc::{AlgorithmError, EvalError, OptimalError, ProblemError, RiccatiError, SettingsError};
use pyo3::prelude::*;

fn err_class<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("lqc._errors")?.getattr(name)
}

pub(crate) fn raise(py: Python<'_>, name: &str, msg: String) -> PyErr {
    match err_class(py, name).and_then(|c| c.call1((msg.clone(),))) {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

fn not_stabilizing(py: Python<'_>, msg: String, rho: f64) -> PyErr {
    match err_class(py, "NotStabilizingError").and_then(|c| c.call1((msg, rho))) {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

/// Map the library's errors to Python exceptions.
pub(crate) enum Failure {
    Problem(ProblemError),
    Settings(SettingsError),
    Eval(EvalError),
    Optimal(OptimalError),
    Algorithm(AlgorithmError),
    Input(String),
}

impl Failure {
    pub(crate) fn into_py(self, py: Python<'_>) -> PyErr {
        match self {
            Failure::Problem(e) => raise(py, "InvalidInputError", e.to_string()),
            Failure::Settings(e) => raise(py, "InvalidInputError", e.to_string()),
            Failure::Input(m) => raise(py, "InvalidInputError", m),
            Failure::Eval(EvalError::NotStabilizing { spectral_radius }) => not_stabilizing(
                py,
                EvalError::NotStabilizing { spectral_radius }.to_string(),
                spectral_radius,
            ),
            Failure::Eval(EvalError::Policy(e)) => raise(py, "InvalidInputError", e.to_string()),
            Failure::Eval(e @ EvalError::Overflow { .. }) => {
                raise(py, "InvalidInputError", e.to_string())
            }
            Failure::Optimal(e @ OptimalError::Overflow { .. }) => {
                raise(py, "InvalidInputError", e.to_string())
            }
            Failure::Algorithm(AlgorithmError::Interrupted) => {
                pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted")
            }
            Failure::Algorithm(AlgorithmError::Environment(e)) => {
                raise(py, "EnvError", e.to_string())
            }
            Failure::Eval(e) => raise(py, "LqcError", e.to_string()),
            Failure::Optimal(OptimalError::Riccati(e @ RiccatiError::NotStabilizable { .. })) => {
                raise(py, "NotStabilizableError", e.to_string())
            }
            Failure::Optimal(e) => raise(py, "LqcError", e.to_string()),
            Failure::Algorithm(AlgorithmError::NotStabilizing {
                spectral_radius,
                eta1,
            }) => {
                let m = AlgorithmError::NotStabilizing {
                    spectral_radius,
                    eta1,
                }
                .to_string();
                not_stabilizing(py, m, spectral_radius)
            }
            Failure::Algorithm(AlgorithmError::Optimal(e)) => Failure::Optimal(e).into_py(py),
            Failure::Algorithm(AlgorithmError::Eval(e)) => Failure::Eval(e).into_py(py),
            Failure::Algorithm(AlgorithmError::Settings(e)) => Failure::Settings(e).into_py(py),
            Failure::Algorithm(
                e @ (AlgorithmError::Transfer(_) | AlgorithmError::Precondition { .. }),
            ) => raise(py, "InvalidInputError", e.to_string()),
            Failure::Algorithm(e) => raise(py, "AlgorithmError", e.to_string()),
        }
    }
}

/// The error for a panic in the Rust core.
pub(crate) fn internal(py: Python<'_>) -> PyErr {
    raise(
        py,
        "LqcError",
        "internal error (a panic in the Rust core); please report it".into(),
    )
}
