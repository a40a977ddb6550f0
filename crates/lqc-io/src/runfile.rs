//! The run output format: JSON (`algorithm`, `settings`, `iterations`, `policy`,
//! `optimal_cost`, `stop`) and CSV beside it.

use std::path::Path;

use lqc::{Run, Stop};
use serde_json::{json, Value};

use crate::error::UserResult;
use crate::output::{matrix, number, Object};

fn opt(v: Option<f64>) -> UserResult<Value> {
    match v {
        Some(x) if x.is_finite() => number(x),
        _ => Ok(Value::Null),
    }
}

/// The JSON of a run, with `settings` as given.
pub fn run_json(run: &Run, settings: Value) -> UserResult<Value> {
    let mut iters = Vec::with_capacity(run.history.len());
    for r in &run.history {
        // The keys below, and room for annealing's `stage` and a sweep's additions.
        let mut o = Object::with_capacity(16);
        o.int("iter", r.iter)
            .num("cost", r.cost)?
            .num("normalized_error", r.normalized_error)?
            .val("grad_norm_K", opt(r.grad_norm_K)?)
            .num("grad_norm_Sigma", r.grad_norm_Sigma)?
            .num("seconds", r.seconds)?
            .val("eta1", opt(r.eta1)?)
            .val("eta2", opt(r.eta2)?)
            .int("sigma_halvings", r.sigma_halvings);
        if let Some(samples) = r.samples {
            // A model-free run: the samples so far, the learner's own cost estimate, and
            // `sigma_shortened`, the earlier name of `sigma_halvings`.
            o.val("samples", json!(samples))
                .val("estimated_cost", opt(r.estimated_cost)?)
                .int("sigma_shortened", r.sigma_halvings);
        }
        if let Some(e) = &r.estimate_errors {
            // A model-based learner's estimates against the true problem.
            let mut errors = Object::new();
            errors
                .num("A", e.A)?
                .num("B", e.B)?
                .num("Q", e.Q)?
                .num("R", e.R)?
                .num("W", e.W)?;
            o.val("estimate_errors", errors.into_value());
        }
        if let Some(note) = &r.note {
            o.val("note", Value::String(note.clone()));
        }
        iters.push(o.into_value());
    }
    let stop = stop_json(&run.stop);
    let mut o = Object::new();
    o.val("algorithm", Value::String(run.algorithm.to_string()))
        .val("settings", settings)
        .val("iterations", Value::Array(iters))
        .val(
            "policy",
            json!({"K": matrix(run.policy.K())?, "Sigma": matrix(run.policy.Sigma())?}),
        )
        .num("optimal_cost", run.optimal_cost)?
        .val("stop", stop);
    Ok(o.into_value())
}

/// The initial policy's description in a run file when none is given.
pub const PAPER_INITIAL: &str = "K0 = 0.01 (every entry), Sigma0 = I";

/// The initial policy's description in a transfer's run file.
pub const TRANSFER_INITIAL: &str = "the source optimum (K*, Sigma*)";

/// `{"reason": ...}` of a run's or a stage's stop; a failure names its iteration and cause.
pub fn stop_json(stop: &Stop) -> Value {
    match stop {
        Stop::Failed { iteration, cause } => {
            json!({"reason": "failed", "iteration": iteration, "message": cause.to_string()})
        }
        other => json!({"reason": other.name()}),
    }
}

/// An annealed run's additions to its JSON: `stages: [{gamma, iterations,
/// spectral_radius_at_end, stop}]` (each stage's own stop, as it happened), each
/// iteration's `stage`, and the schedule's settings as `settings.anneal`.
pub fn add_stages(value: &mut Value, run: &Run, anneal: &lqc::AnnealSettings) -> UserResult<()> {
    let mut list = Vec::with_capacity(run.stages.len());
    for s in &run.stages {
        let mut o = Object::new();
        o.num("gamma", s.gamma)?
            .int("iterations", s.iterations)
            .val(
                "spectral_radius_at_end",
                opt(Some(s.spectral_radius_at_end))?,
            )
            .val("stop", stop_json(&s.stop));
        list.push(o.into_value());
    }
    value["stages"] = Value::Array(list);
    if let Some(iters) = value["iterations"].as_array_mut() {
        for (it, r) in iters.iter_mut().zip(&run.history) {
            it["stage"] = json!(r.stage);
        }
    }
    value["settings"]["anneal"] = serde_json::to_value(anneal).expect("settings serialize");
    Ok(())
}

/// The `settings` object of a run file: the algorithm's settings (tagged by its name),
/// the driver's, the problem's description, the initial policy's, and for a model-free
/// run how its random streams derive from the seed.
pub fn settings_json(
    algorithm: &lqc::Algorithm,
    run: &lqc::RunSettings,
    problem: &str,
    initial_policy: Value,
) -> Value {
    let mut s = serde_json::to_value(algorithm).expect("settings serialize");
    if let (Value::Object(dst), Value::Object(src)) = (
        &mut s,
        serde_json::to_value(run).expect("settings serialize"),
    ) {
        dst.extend(src);
    }
    s["problem"] = Value::String(problem.to_string());
    s["initial_policy"] = initial_policy;
    if algorithm.is_model_free() {
        s["rng"] = json!(lqc::model_free::seeds::description());
    }
    s
}

/// The run file of a job's outcome: [`run_json`] with `settings`, the stages of an
/// annealed run (`anneal`: the schedule's settings) and a transfer's `transfer` object.
pub fn outcome_json(
    out: &lqc::Outcome,
    anneal: Option<&lqc::AnnealSettings>,
    settings: Value,
) -> UserResult<Value> {
    let mut value = run_json(&out.run, settings)?;
    if let Some(a) = anneal {
        add_stages(&mut value, &out.run, a)?;
    }
    if let Some(t) = &out.transfer {
        value["transfer"] = transfer_json(t)?;
    }
    Ok(value)
}

fn opt_null(v: Option<f64>) -> UserResult<Value> {
    v.map(number).transpose().map(|o| o.unwrap_or(Value::Null))
}

/// A transfer's `transfer` object: both optimal costs and Theorem 6.1's bound.
pub fn transfer_json(t: &lqc::TransferReport) -> UserResult<Value> {
    let b = &t.bound;
    Ok(json!({
        "source_optimal_cost": number(t.source.optimum.cost)?,
        "target_optimal_cost": number(t.target.optimum.cost)?,
        "theorem_6_1": {
            "rho": number(b.rho)?,
            "rho_source": b.rho_source,
            "c_gamma_rho": opt_null(b.c_gamma_rho)?,
            "delta_prime": opt_null(b.delta_prime)?,
            "threshold": opt_null(b.threshold)?,
            "distance": number(b.distance)?,
            "satisfied": b.satisfied,
            "assumptions_hold": b.assumptions_hold,
        }
    }))
}

/// The history as CSV: `iter,cost,normalized_error,grad_norm_K,grad_norm_Sigma,seconds,eta1,eta2`;
/// for a model-free run `iter,cost,normalized_error,samples,seconds,sigma_shortened`.
pub fn write_csv(path: &Path, run: &Run) -> UserResult<()> {
    let f = |v: Option<f64>| v.map(|x| format!("{x:e}")).unwrap_or_default();
    let model_free = run.history.first().is_some_and(|r| r.samples.is_some());
    let mut s = String::from(if model_free {
        "iter,cost,normalized_error,samples,seconds,sigma_shortened\n"
    } else {
        "iter,cost,normalized_error,grad_norm_K,grad_norm_Sigma,seconds,eta1,eta2\n"
    });
    for r in &run.history {
        s.push_str(&match r.samples {
            Some(samples) => format!(
                "{},{:e},{:e},{},{:.6},{}\n",
                r.iter, r.cost, r.normalized_error, samples, r.seconds, r.sigma_halvings
            ),
            None => format!(
                "{},{:e},{:e},{},{:e},{:.6},{},{}\n",
                r.iter,
                r.cost,
                r.normalized_error,
                f(r.grad_norm_K),
                r.grad_norm_Sigma,
                r.seconds,
                f(r.eta1),
                f(r.eta2)
            ),
        });
    }
    crate::atomic::write_atomic(path, s.as_bytes())
}
