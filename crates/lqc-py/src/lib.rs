//! Python bindings of `lqc` (module `lqc._lqc`; the public API is `python/lqc/__init__.py`).
//!
//! Arrays come in as float64 2-D numpy arrays (the Python layer converts dtypes and
//! layouts), results go out as numpy arrays in dicts. Every computation runs with the
//! GIL released (`Python::detach`). Library errors become the exceptions of
//! `lqc._errors`; no panic crosses into Python (they become `LqcError`).
#![allow(non_snake_case)]

mod environment;
mod learn;
mod simulator;
mod sweep;

/// mimalloc for the extension's (Rust) allocations, as in the `lqc` binary: with the host
/// process's glibc malloc, a Dask worker's jobs slowed down as its heap aged (and Dask
/// starts workers with `MALLOC_TRIM_THRESHOLD_=65536`, which hands every freed matrix back
/// to the kernel). BENCHMARKS.md, "Sweeps".
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

use faer::Mat;
use lqc::theory::{bounds, RhoChoice};
use lqc::{
    evaluate, random_problem, solve_optimal, Algorithm, AlgorithmError, CancelToken, EvalError,
    GaussNewtonSettings, GaussianPolicy, Init, Job, Lqc, OptimalError, ProblemError, RandomSpec,
    RiccatiError, RpgSettings, SettingsError, Source, StepRule, Stop,
};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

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

/// Run `f` without the GIL on `threads` threads (`None`: `LQC_THREADS`, else every
/// core), handing it this call's cancellation token; panics become `LqcError`. Returns
/// the result and, separately, the `KeyboardInterrupt` that stopped the computation, if
/// one did: a caller that can attach the partial result to it (`e.partial`) does so.
pub(crate) fn compute_raw<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    f: impl FnOnce(CancelToken) -> Result<T, Failure> + Send,
) -> (PyResult<T>, Option<PyErr>) {
    // The computation runs on a worker thread without the GIL; this thread takes the GIL
    // back every 20 ms to let Python's signal handlers run. A KeyboardInterrupt (Ctrl-C)
    // cancels this call's token (the computation stops at its next iteration or rollout
    // step; other calls, in other threads, carry their own tokens and go on); it is
    // returned beside the result once the computation has stopped. A worker that calls
    // back into Python (a user environment) takes the GIL while this thread sleeps.
    let cancel = CancelToken::new();
    let token = cancel.clone();
    let mut signal: Option<PyErr> = None;
    let out = std::thread::scope(|scope| {
        let worker = scope.spawn(move || {
            lqc::with_threads(threads, || {
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(token)))
            })
        });
        loop {
            if worker.is_finished() {
                break worker.join();
            }
            if signal.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel.cancel();
                    signal = Some(e);
                }
            }
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(20)));
        }
    });
    let out = match out {
        Ok(Ok(Ok(Ok(v)))) => Ok(v),
        Ok(Ok(Ok(Err(e)))) => Err(e.into_py(py)),
        Ok(Err(e)) => Err(Failure::Settings(e).into_py(py)),
        Ok(Ok(Err(_))) | Err(_) => Err(internal(py)),
    };
    (out, signal)
}

/// [`compute_raw`], raising the KeyboardInterrupt if there was one.
fn compute_on<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    f: impl FnOnce() -> Result<T, Failure> + Send,
) -> PyResult<T> {
    match compute_raw(py, threads, move |_| f()) {
        (_, Some(signal)) => Err(signal),
        (out, None) => out,
    }
}

/// A run's dict, or the KeyboardInterrupt that stopped it with the run so far attached
/// as `partial`.
fn run_or_partial<'py>(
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
        o.set_item("stop", stop_name(&s.stop))?;
        list.append(o)?;
    }
    d.set_item("stages", list)?;
    let stage: Vec<f64> = r.history.iter().map(|h| h.stage as f64).collect();
    d.set_item("stage", PyArray1::from_vec(py, stage))?;
    Ok(())
}

/// [`compute_on`] with the default thread count.
fn compute<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T, Failure> + Send) -> PyResult<T> {
    compute_on(py, None, f)
}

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

/// `defaults` with the fields named in `overrides` replaced, validated by the settings'
/// own deserializer (an unknown name or a wrong type is an error that names it).
pub(crate) fn with_overrides<T: serde::Serialize + serde::de::DeserializeOwned>(
    defaults: &T,
    overrides: &[(String, serde_json::Value)],
) -> Result<T, Failure> {
    let mut v = serde_json::to_value(defaults).map_err(|e| Failure::Input(e.to_string()))?;
    for (key, value) in overrides {
        v[key.as_str()] = value.clone();
    }
    serde_json::from_value(v)
        .map_err(|e| Failure::Settings(SettingsError::Malformed(e.to_string())))
}

pub(crate) fn to_mat(a: &PyReadonlyArray2<'_, f64>) -> Mat<f64> {
    let v = a.as_array();
    Mat::from_fn(v.nrows(), v.ncols(), |i, j| v[[i, j]])
}

fn to_np<'py>(py: Python<'py>, m: faer::MatRef<'_, f64>) -> PyResult<Bound<'py, PyAny>> {
    let data: Vec<f64> = (0..m.nrows())
        .flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)]))
        .collect();
    Ok(PyArray1::from_vec(py, data)
        .reshape([m.nrows(), m.ncols()])?
        .into_any())
}

/// A validated entropy-regularized LQC problem (see `lqc.Problem`).
#[pyclass(module = "lqc._lqc", frozen)]
pub(crate) struct Problem {
    pub(crate) inner: Lqc,
}

fn policy_from(
    p: &Lqc,
    K: Option<PyReadonlyArray2<'_, f64>>,
    Sigma: Option<PyReadonlyArray2<'_, f64>>,
) -> Result<GaussianPolicy, Failure> {
    let init = GaussianPolicy::paper_initial(p);
    let K = K.map(|k| to_mat(&k)).unwrap_or_else(|| init.K().to_owned());
    let Sigma = Sigma
        .map(|s| to_mat(&s))
        .unwrap_or_else(|| init.Sigma().to_owned());
    GaussianPolicy::new_for(p, K, Sigma).map_err(Failure::Problem)
}

#[pymethods]
impl Problem {
    #[new]
    #[pyo3(signature = (A, B, Q, R, gamma, tau, W=None, D0=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        A: PyReadonlyArray2<'_, f64>,
        B: PyReadonlyArray2<'_, f64>,
        Q: PyReadonlyArray2<'_, f64>,
        R: PyReadonlyArray2<'_, f64>,
        gamma: f64,
        tau: f64,
        W: Option<PyReadonlyArray2<'_, f64>>,
        D0: Option<PyReadonlyArray2<'_, f64>>,
        py: Python<'_>,
    ) -> PyResult<Self> {
        let (A, B, Q, R) = (to_mat(&A), to_mat(&B), to_mat(&Q), to_mat(&R));
        let (W, D0) = (W.map(|w| to_mat(&w)), D0.map(|d| to_mat(&d)));
        let inner = compute(py, move || {
            let mut p = Lqc::new(A, B, Q, R, gamma, tau).map_err(Failure::Problem)?;
            if let Some(W) = W {
                p = p.with_W(W).map_err(Failure::Problem)?;
            }
            if let Some(D0) = D0 {
                p = p.with_D0(D0).map_err(Failure::Problem)?;
            }
            Ok(p)
        })?;
        Ok(Self { inner })
    }

    #[getter]
    fn n(&self) -> usize {
        self.inner.n()
    }
    #[getter]
    fn k(&self) -> usize {
        self.inner.k()
    }
    #[getter]
    fn gamma(&self) -> f64 {
        self.inner.gamma()
    }
    #[getter]
    fn tau(&self) -> f64 {
        self.inner.tau()
    }
    #[getter]
    fn A<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_np(py, self.inner.A())
    }
    #[getter]
    fn B<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_np(py, self.inner.B())
    }
    #[getter]
    fn Q<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_np(py, self.inner.Q())
    }
    #[getter]
    fn R<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_np(py, self.inner.R())
    }
    #[getter]
    fn W<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_np(py, self.inner.W())
    }
    #[getter]
    fn D0<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_np(py, self.inner.D0())
    }

    /// Theorem 2.1 as a dict.
    fn solve<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.clone();
        let o = compute(py, move || solve_optimal(&p).map_err(Failure::Optimal))?;
        let d = PyDict::new(py);
        d.set_item("K", to_np(py, o.policy.K())?)?;
        d.set_item("Sigma", to_np(py, o.policy.Sigma())?)?;
        d.set_item("P", to_np(py, o.P.as_ref())?)?;
        d.set_item("q", o.q)?;
        d.set_item("cost", o.cost)?;
        d.set_item("riccati_residual", o.riccati_residual)?;
        d.set_item("spectral_radius", o.spectral_radius)?;
        Ok(d)
    }

    /// Exact evaluation of N(-K x, Sigma) as a dict.
    fn evaluate<'py>(
        &self,
        K: PyReadonlyArray2<'_, f64>,
        Sigma: PyReadonlyArray2<'_, f64>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.clone();
        let pol = policy_from(&p, Some(K), Some(Sigma)).map_err(|e| e.into_py(py))?;
        let e = compute(py, move || evaluate(&p, &pol).map_err(Failure::Eval))?;
        let d = PyDict::new(py);
        d.set_item("cost", e.value.cost)?;
        d.set_item("P", to_np(py, e.value.P.as_ref())?)?;
        d.set_item("q", e.value.q)?;
        d.set_item("S", to_np(py, e.S.as_ref())?)?;
        d.set_item("grad_K", to_np(py, e.grad_K.as_ref())?)?;
        d.set_item("grad_Sigma", to_np(py, e.grad_Sigma.as_ref())?)?;
        d.set_item("spectral_radius", e.spectral_radius)?;
        Ok(d)
    }

    /// Train with "rpg" | "ipo" | "gauss-newton"; a dict with the history and the policy.
    #[pyo3(signature = (algorithm, iterations=None, tolerance=None, eta1=None, eta2=None, step=None, sigma=None, K0=None, Sigma0=None, threads=None, anneal=false))]
    #[allow(clippy::too_many_arguments)]
    fn train<'py>(
        &self,
        algorithm: &str,
        iterations: Option<usize>,
        tolerance: Option<f64>,
        eta1: Option<f64>,
        eta2: Option<f64>,
        step: Option<&str>,
        sigma: Option<f64>,
        K0: Option<PyReadonlyArray2<'_, f64>>,
        Sigma0: Option<PyReadonlyArray2<'_, f64>>,
        threads: Option<usize>,
        anneal: bool,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.clone();
        let init = policy_from(&p, K0, Sigma0).map_err(|e| e.into_py(py))?;
        let fail = |e: SettingsError| Failure::Settings(e).into_py(py);
        let inapplicable = |setting: &str| {
            fail(SettingsError::NotApplicable {
                setting: setting.to_string(),
                algorithm: "this algorithm",
            })
        };
        if algorithm != "rpg" && (eta1.is_some() || eta2.is_some() || step.is_some()) {
            return Err(inapplicable("eta1/eta2/step (rpg only)"));
        }
        if algorithm != "gauss-newton" && sigma.is_some() {
            return Err(inapplicable("sigma (gauss-newton only)"));
        }
        let algorithm = match algorithm {
            "ipo" => Algorithm::Ipo(lqc::IpoSettings::default()),
            "gauss-newton" => {
                let mut s = GaussNewtonSettings::default();
                if let Some(sigma) = sigma {
                    s.sigma = sigma;
                }
                Algorithm::GaussNewton(s)
            }
            "rpg" => Algorithm::Rpg(RpgSettings {
                step: StepRule::from_options(eta1, eta2, step).map_err(fail)?,
                ..RpgSettings::default()
            }),
            other => {
                return Err(raise(
                    py,
                    "InvalidInputError",
                    format!("algorithm '{other}': expected 'rpg', 'ipo' or 'gauss-newton'"),
                ))
            }
        };
        let algorithm = algorithm.validated(p.gamma()).map_err(fail)?;
        let mut job = Job::new(algorithm);
        job.run.max_iterations = iterations.unwrap_or(job.run.max_iterations);
        job.run.target_error = tolerance;
        job.run.validate().map_err(fail)?;
        job.anneal = anneal.then(lqc::AnnealSettings::default);
        job.init = Init::Policy(init);
        let out = compute_raw(py, threads, move |cancel| {
            job.run.cancel = cancel;
            lqc::learn(Source::Problem(&p), &job, &mut lqc::Silent)
                .map(|o| o.run)
                .map_err(Failure::Algorithm)
        });
        run_or_partial(py, out)
    }

    /// Transfer: IPO on `target` from this problem's optimum.
    #[pyo3(signature = (target, iterations=None, threads=None))]
    fn transfer<'py>(
        &self,
        target: &Problem,
        iterations: Option<usize>,
        threads: Option<usize>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (s, t) = (self.inner.clone(), target.inner.clone());
        let mut job = Job {
            init: Init::OptimumOf(std::sync::Arc::new(s)),
            ..Job::new(Algorithm::Transfer(lqc::TransferSettings::default()))
        };
        if let Some(n) = iterations {
            job.run.max_iterations = n;
        }
        let (out, signal) = compute_raw(py, threads, move |cancel| {
            job.run.cancel = cancel;
            lqc::learn(Source::Problem(&t), &job, &mut lqc::Silent).map_err(Failure::Algorithm)
        });
        if let Some(signal) = signal {
            return Err(signal);
        }
        let out = out?;
        let d = run_dict(py, &out.run)?;
        let bound = &out
            .transfer
            .as_ref()
            .expect("a transfer reports its bound")
            .bound;
        d.set_item("threshold", bound.threshold)?;
        d.set_item("distance", bound.distance)?;
        d.set_item("satisfied", bound.satisfied)?;
        Ok(d)
    }

    /// Constants of Theorems 4.1, 5.1, 5.3 and Lemma 4.3 at the paper's initial policy.
    fn bounds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.clone();
        let b = compute(py, move || {
            let init = GaussianPolicy::paper_initial(&p);
            bounds(&p, &init, RhoChoice::Best, 1e-8).map_err(Failure::Algorithm)
        })?;
        let (t41, l43, zeta, rate, t53, gap0) = (
            &b.theorem_4_1,
            &b.lemma_4_3,
            b.lemma_4_3_zeta,
            b.theorem_5_1.rate,
            &b.theorem_5_3,
            b.initial_gap,
        );
        let d = PyDict::new(py);
        let t = PyDict::new(py);
        t.set_item("M_tau", t41.M_tau)?;
        t.set_item("r0", t41.r0)?;
        t.set_item("eta1", t41.eta1)?;
        t.set_item("eta2", t41.eta2)?;
        t.set_item("tau_le_2_sigma_min_R", t41.tau_condition)?;
        d.set_item("theorem_4_1", t)?;
        let l = PyDict::new(py);
        l.set_item("eta1", l43.eta1)?;
        l.set_item("a", l43.a)?;
        l.set_item("eta2", l43.eta2)?;
        l.set_item("zeta", zeta)?;
        d.set_item("lemma_4_3", l)?;
        d.set_item("theorem_5_1_rate", rate)?;
        let s = PyDict::new(py);
        s.set_item("rho", t53.rho)?;
        s.set_item("delta", t53.delta)?;
        s.set_item("region", t53.region)?;
        s.set_item("rate_constant", t53.rate_constant)?;
        d.set_item("theorem_5_3", s)?;
        d.set_item("initial_gap", gap0)?;
        Ok(d)
    }
}

fn stop_name(s: &Stop) -> String {
    match s {
        Stop::Failed { iteration, cause } => format!("failed at iteration {iteration}: {cause}"),
        other => other.name().to_string(),
    }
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
    d.set_item("stop", stop_name(&r.stop))?;
    Ok(d)
}

/// A random problem in the paper's setup (Section 7), seeded.
#[pyfunction]
#[pyo3(signature = (n, k, seed=0, gamma=0.9, tau=None))]
fn generate(
    n: usize,
    k: usize,
    seed: u64,
    gamma: f64,
    tau: Option<f64>,
    py: Python<'_>,
) -> PyResult<Problem> {
    let inner = compute(py, move || {
        random_problem(&RandomSpec {
            gamma,
            tau,
            ..RandomSpec::new(n, k, seed)
        })
        .map_err(Failure::Problem)
    })?;
    Ok(Problem { inner })
}

/// Input validation error helper for the Python layer.
#[pyfunction]
fn _invalid(msg: String, py: Python<'_>) -> PyErr {
    Failure::Input(msg).into_py(py)
}

#[pymodule]
fn _lqc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Problem>()?;
    m.add_function(wrap_pyfunction!(generate, m)?)?;
    m.add_function(wrap_pyfunction!(_invalid, m)?)?;
    m.add_class::<simulator::PySimulator>()?;
    m.add_function(wrap_pyfunction!(learn::model_free, m)?)?;
    m.add_function(wrap_pyfunction!(learn::default_horizon, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_local, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_plan, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_job, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_store, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_tables, m)?)?;
    Ok(())
}
