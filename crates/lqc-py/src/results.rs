//! Runs as the dicts the Python layer turns into `TrainResult`s: histories as numpy
//! arrays, the policy, the stop and an annealed run's stages (each with its stop).

use lqc::Stop;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::to_np;

/// A run's dict, or the KeyboardInterrupt that stopped it with the run so far attached
/// as `partial`.
pub(crate) fn run_or_partial<'py>(
    py: Python<'py>,
    (out, signal): (PyResult<lqc::Run>, Option<PyErr>),
) -> PyResult<Bound<'py, PyDict>> {
    let dict = |r: &lqc::Run| -> PyResult<Bound<'py, PyDict>> {
        let d = run_dict(py, r)?;
        add_stages(py, &d, r)?;
        Ok(d)
    };
    let r = match (out, signal) {
        (Ok(r), Some(signal)) => {
            signal.value(py).setattr("partial", dict(&r)?)?;
            return Err(signal);
        }
        (_, Some(signal)) => return Err(signal),
        (out, None) => out?,
    };
    dict(&r)
}

/// An annealed run's `stages` (dicts of `gamma`, `iterations`, `spectral_radius_at_end`)
/// and each record's `stage`; nothing for a run without stages.
pub(crate) fn add_stages<'py>(
    py: Python<'py>,
    d: &Bound<'py, PyDict>,
    r: &lqc::Run,
) -> PyResult<()> {
    if r.stages.is_empty() {
        return Ok(());
    }
    let list = pyo3::types::PyList::empty(py);
    for s in &r.stages {
        let o = PyDict::new(py);
        o.set_item("gamma", s.gamma)?;
        o.set_item("iterations", s.iterations)?;
        o.set_item("spectral_radius_at_end", s.spectral_radius_at_end)?;
        o.set_item("stop", stop_dict(py, &s.stop)?)?;
        list.append(o)?;
    }
    d.set_item("stages", list)?;
    let stage: Vec<f64> = r.history.iter().map(|h| h.stage as f64).collect();
    d.set_item("stage", PyArray1::from_vec(py, stage))?;
    Ok(())
}

/// `{"reason": ..., "message": ..., "iteration": ...}` (the last two for a failure only),
/// as `lqc.Stop`.
fn stop_dict<'py>(py: Python<'py>, s: &Stop) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("reason", s.name())?;
    if let Stop::Failed { iteration, cause } = s {
        d.set_item("message", cause.to_string())?;
        d.set_item("iteration", *iteration)?;
    }
    Ok(d)
}

pub(crate) fn run_dict<'py>(py: Python<'py>, r: &lqc::Run) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "costs",
        PyArray1::from_vec(py, r.history.iter().map(|h| h.cost).collect()),
    )?;
    d.set_item(
        "normalized_errors",
        PyArray1::from_vec(py, r.history.iter().map(|h| h.normalized_error).collect()),
    )?;
    d.set_item("K", to_np(py, r.policy.K())?)?;
    d.set_item("Sigma", to_np(py, r.policy.Sigma())?)?;
    d.set_item(
        "grad_norms_K",
        PyArray1::from_vec(
            py,
            r.history
                .iter()
                .map(|h| h.grad_norm_K.unwrap_or(f64::NAN))
                .collect(),
        ),
    )?;
    d.set_item(
        "sigma_halvings",
        PyArray1::from_vec(
            py,
            r.history.iter().map(|h| h.sigma_halvings as f64).collect(),
        ),
    )?;
    d.set_item(
        "samples",
        PyArray1::from_vec(
            py,
            r.history
                .iter()
                .map(|h| h.samples.unwrap_or(0) as f64)
                .collect(),
        ),
    )?;
    d.set_item(
        "estimated_costs",
        PyArray1::from_vec(
            py,
            r.history
                .iter()
                .map(|h| h.estimated_cost.unwrap_or(f64::NAN))
                .collect(),
        ),
    )?;
    d.set_item("optimal_cost", r.optimal_cost)?;
    d.set_item("stop", stop_dict(py, &r.stop)?)?;
    let kept: Vec<Option<&str>> = r
        .history
        .iter()
        .map(|h| h.kept.as_ref().map(|k| k.cause.name()))
        .collect();
    d.set_item("kept", kept)?;
    // Each numeric key of the learner's own record, NaN where an iterate lacks it.
    let diagnostics = PyDict::new(py);
    let mut keys: Vec<&'static str> = Vec::new();
    for h in &r.history {
        for (k, _) in h.diagnostics.iter() {
            if !keys.contains(&k) {
                keys.push(k);
            }
        }
    }
    for key in keys {
        let values: Vec<f64> = r
            .history
            .iter()
            .map(|h| match h.diagnostics.get(key) {
                Some(lqc::KvValue::Float(x)) => *x,
                Some(lqc::KvValue::Int(i)) => *i as f64,
                Some(lqc::KvValue::Bool(b)) => f64::from(u8::from(*b)),
                _ => f64::NAN,
            })
            .collect();
        diagnostics.set_item(key, PyArray1::from_vec(py, values))?;
    }
    d.set_item("diagnostics", diagnostics)?;
    Ok(d)
}
