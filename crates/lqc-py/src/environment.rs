//! A Python object with the batched protocol, seen by the Rust core as an
//! [`Environment`]: attributes `state_dim` (n) and `action_dim` (k), optionally
//! `batch_size`; `reset(m, seed) -> X` (m×n float64) and `step(X, U) -> (X_next, costs)`
//! or `(X_next, costs, terminated)`. Rows are rollouts (numpy's convention), so an m×n
//! C-ordered array is the core's n×m column-major matrix.
//!
//! The core calls Python once per batched step, taking the GIL for the call only. Bad
//! answers (a wrong shape or dtype, an exception) become [`EnvError::Failed`] naming the
//! method, the shape returned and the one expected; the exception itself is kept in
//! [`PyEnvironment::raised`] so that the error raised to the user has it as its cause.

use faer::{Mat, MatRef};
use lqc::model_free::{EnvError, Environment};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// A user's Python environment (see the module documentation).
pub(crate) struct PyEnvironment {
    env: Py<PyAny>,
    n: usize,
    k: usize,
    batch: Option<usize>,
    samples: u64,
    terminated: Option<Vec<bool>>,
    /// The Python exception behind the last [`EnvError::Failed`], if one was raised.
    pub(crate) raised: Option<PyErr>,
}

/// A short description of what a method returned: numpy's shape and dtype, or the type.
fn describe(obj: &Bound<'_, PyAny>) -> String {
    match (obj.getattr("shape"), obj.getattr("dtype")) {
        (Ok(shape), Ok(dtype)) => format!("an array of shape {shape} and dtype {dtype}"),
        _ => format!(
            "a {}",
            obj.get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_else(|_| "value".into())
        ),
    }
}

/// An m×n float64 numpy array as the n×m matrix of its rows.
fn read_rows(
    obj: &Bound<'_, PyAny>,
    method: &'static str,
    what: &str,
    m: usize,
    n: usize,
) -> Result<Mat<f64>, EnvError> {
    let wrong = || {
        EnvError::Failed {
        method,
        message: format!(
            "returned {what} as {}; expected a float64 numpy array of shape ({m}, {n}) (rows are rollouts)",
            describe(obj)
        ),
    }
    };
    let array = obj.cast::<PyArray2<f64>>().map_err(|_| wrong())?;
    if array.shape() != [m, n] {
        return Err(wrong());
    }
    let view = array.readonly();
    // A C-ordered m×n array is the n×m column-major matrix: copy its rows as columns.
    if let Ok(data) = view.as_slice() {
        let mut X = Mat::<f64>::zeros(n, m);
        for j in 0..m {
            X.col_as_slice_mut(j)
                .copy_from_slice(&data[j * n..(j + 1) * n]);
        }
        return Ok(X);
    }
    let v = view.as_array();
    Ok(Mat::from_fn(n, m, |i, j| v[[j, i]]))
}

/// A length-m float64 (or bool) numpy vector.
fn read_vector<T: numpy::Element + Copy>(
    obj: &Bound<'_, PyAny>,
    method: &'static str,
    what: &str,
    dtype: &str,
    m: usize,
) -> Result<Vec<T>, EnvError> {
    let wrong = || EnvError::Failed {
        method,
        message: format!(
            "returned {what} as {}; expected a {dtype} numpy array of shape ({m},)",
            describe(obj)
        ),
    };
    let array = obj.cast::<PyArray1<T>>().map_err(|_| wrong())?;
    if array.shape() != [m] {
        return Err(wrong());
    }
    let view = array.readonly();
    Ok(view.as_array().iter().copied().collect())
}

/// The n×m matrix `X` as an m×n numpy array (its rows are the rollouts).
pub(crate) fn rows_to_np<'py>(py: Python<'py>, X: MatRef<'_, f64>) -> PyResult<Bound<'py, PyAny>> {
    let (n, m) = (X.nrows(), X.ncols());
    let mut data = Vec::with_capacity(n * m);
    for j in 0..m {
        data.extend(X.col(j).iter().copied());
    }
    Ok(PyArray1::from_vec(py, data).reshape([m, n])?.into_any())
}

impl PyEnvironment {
    /// Check the protocol's attributes and methods of `env`.
    pub(crate) fn new(env: &Bound<'_, PyAny>) -> Result<Self, String> {
        let dim = |name: &str| -> Result<usize, String> {
            let v = env
                .getattr(name)
                .map_err(|_| format!("the environment has no attribute {name} (the batched protocol needs state_dim, action_dim, reset(m, seed) and step(X, U))"))?;
            match v.extract::<usize>() {
                Ok(d) if d > 0 => Ok(d),
                _ => Err(format!(
                    "the environment's {name} must be a positive integer, got {v}"
                )),
            }
        };
        let (n, k) = (dim("state_dim")?, dim("action_dim")?);
        for method in ["reset", "step"] {
            let callable = env
                .getattr(method)
                .map(|f| f.is_callable())
                .unwrap_or(false);
            if !callable {
                return Err(format!(
                    "the environment has no method {method} (the batched protocol needs reset(m, seed) -> X and step(X, U) -> (X_next, costs))"
                ));
            }
        }
        let batch = match env.getattr("batch_size") {
            Ok(b) if !b.is_none() => match b.extract::<usize>() {
                Ok(b) if b > 0 => Some(b),
                _ => {
                    return Err(format!(
                        "the environment's batch_size must be a positive integer or None, got {b}"
                    ))
                }
            },
            _ => None,
        };
        Ok(Self {
            env: env.clone().unbind(),
            n,
            k,
            batch,
            samples: 0,
            terminated: None,
            raised: None,
        })
    }

    /// `f` with the GIL; an exception it raises is kept and becomes [`EnvError::Failed`].
    fn with_python<T>(
        &mut self,
        method: &'static str,
        f: impl FnOnce(Python<'_>, &Bound<'_, PyAny>) -> PyResult<Result<T, EnvError>>,
    ) -> Result<T, EnvError> {
        let env = &self.env;
        let out = Python::attach(|py| match f(py, env.bind(py)) {
            Ok(r) => Ok(r),
            Err(e) => {
                let message = format!("raised {e}");
                Err((e, message))
            }
        });
        match out {
            Ok(r) => r,
            Err((e, message)) => {
                self.raised = Some(e);
                Err(EnvError::Failed { method, message })
            }
        }
    }
}

impl Environment for PyEnvironment {
    fn state_dim(&self) -> usize {
        self.n
    }

    fn action_dim(&self) -> usize {
        self.k
    }

    fn batch_size(&self) -> Option<usize> {
        self.batch
    }

    fn reset(&mut self, m: usize, seed: u64) -> Result<Mat<f64>, EnvError> {
        let n = self.n;
        self.terminated = None;
        self.with_python("reset", |_, env| {
            let X = env.call_method1("reset", (m, seed))?;
            Ok(read_rows(&X, "reset", "the initial states", m, n))
        })
    }

    fn step(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
    ) -> Result<(Mat<f64>, Vec<f64>), EnvError> {
        let (n, m) = (self.n, X.ncols());
        let out = self.with_python("step", |py, env| {
            let out = env.call_method1("step", (rows_to_np(py, X)?, rows_to_np(py, U)?))?;
            let Ok(items) = out.cast::<PyTuple>() else {
                return Ok(Err(EnvError::Failed {
                    method: "step",
                    message: format!(
                        "returned {}; expected a tuple (X_next, costs) or (X_next, costs, terminated)",
                        describe(&out)
                    ),
                }));
            };
            if !(2..=3).contains(&items.len()) {
                return Ok(Err(EnvError::Failed {
                    method: "step",
                    message: format!(
                        "returned a tuple of {} items; expected (X_next, costs) or (X_next, costs, terminated)",
                        items.len()
                    ),
                }));
            }
            let (Xn, c) = (items.get_item(0)?, items.get_item(1)?);
            let done = (items.len() == 3).then(|| items.get_item(2)).transpose()?;
            let read = || -> Result<_, EnvError> {
                let Xn = read_rows(&Xn, "step", "the next states", m, n)?;
                let c = read_vector::<f64>(&c, "step", "the costs", "float64", m)?;
                let done = match &done {
                    Some(done) => Some(read_vector::<bool>(
                        done,
                        "step",
                        "the terminated flags",
                        "bool",
                        m,
                    )?),
                    None => None,
                };
                Ok((Xn, c, done))
            };
            Ok(read())
        });
        let (Xn, c, done) = out?;
        self.terminated = done;
        self.samples += m as u64;
        Ok((Xn, c))
    }

    fn terminated(&self) -> Option<&[bool]> {
        self.terminated.as_deref()
    }

    fn samples(&self) -> u64 {
        self.samples
    }
}
