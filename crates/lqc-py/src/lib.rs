//! Python bindings of `lqc` (module `lqc._lqc`; the public API is `python/lqc/__init__.py`).
//!
//! Arrays come in as float64 2-D numpy arrays (the Python layer converts dtypes and
//! layouts), results go out as numpy arrays in dicts. Every computation runs with the
//! GIL released (`Python::detach`). Library errors become the exceptions of
//! `lqc._errors`; no panic crosses into Python (they become `LqcError`).
#![allow(non_snake_case)]

use faer::Mat;
use lqc::model_free::{learn, EntropyMode, LearnSettings, ModelFreeIpo, ModelFreeLearner, ModelFreeRpg, Objective, Simulator, Smoothing};
use lqc::theory::{lemma_4_3_steps, optimum_summary, theorem_4_1_constants, theorem_5_1, theorem_5_3, RhoChoice};
use lqc::{
    evaluate, evaluate_value, random_problem, run, solve_optimal, AlgorithmError, EvalError, GaussNewton, GaussianPolicy, Ipo, Lqc,
    OptimalError, ProblemError, RandomSpec, RiccatiError, Rpg, Settings, StepRule, Stop, Update,
};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn err_class<'py>(py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("lqc._errors")?.getattr(name)
}

fn raise(py: Python<'_>, name: &str, msg: String) -> PyErr {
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
enum Failure {
    Problem(ProblemError),
    Eval(EvalError),
    Optimal(OptimalError),
    Algorithm(AlgorithmError),
    Input(String),
}

impl Failure {
    fn into_py(self, py: Python<'_>) -> PyErr {
        match self {
            Failure::Problem(e) => raise(py, "InvalidInputError", e.to_string()),
            Failure::Input(m) => raise(py, "InvalidInputError", m),
            Failure::Eval(EvalError::NotStabilizing { spectral_radius }) => {
                not_stabilizing(py, EvalError::NotStabilizing { spectral_radius }.to_string(), spectral_radius)
            }
            Failure::Eval(EvalError::Policy(e)) => raise(py, "InvalidInputError", e.to_string()),
            Failure::Eval(e) => raise(py, "LqcError", e.to_string()),
            Failure::Optimal(OptimalError::Riccati(e @ RiccatiError::NotStabilizable { .. })) => raise(py, "NotStabilizableError", e.to_string()),
            Failure::Optimal(OptimalError::Eval(e)) => Failure::Eval(e).into_py(py),
            Failure::Optimal(e) => raise(py, "LqcError", e.to_string()),
            Failure::Algorithm(AlgorithmError::NotStabilizing { spectral_radius, eta1 }) => {
                let m = AlgorithmError::NotStabilizing { spectral_radius, eta1 }.to_string();
                not_stabilizing(py, m, spectral_radius)
            }
            Failure::Algorithm(AlgorithmError::Optimal(e)) => Failure::Optimal(e).into_py(py),
            Failure::Algorithm(AlgorithmError::Eval(e)) => Failure::Eval(e).into_py(py),
            Failure::Algorithm(e @ (AlgorithmError::InvalidSetting { .. } | AlgorithmError::Precondition { .. })) => {
                raise(py, "InvalidInputError", e.to_string())
            }
            Failure::Algorithm(e) => raise(py, "AlgorithmError", e.to_string()),
        }
    }
}

/// Run `f` without the GIL; panics become `LqcError`.
fn compute<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T, Failure> + Send) -> PyResult<T> {
    let out = py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)));
    match out {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(e.into_py(py)),
        Err(_) => Err(raise(py, "LqcError", "internal error (a panic in the Rust core); please report it".into())),
    }
}

fn to_mat(a: &PyReadonlyArray2<'_, f64>) -> Mat<f64> {
    let v = a.as_array();
    Mat::from_fn(v.nrows(), v.ncols(), |i, j| v[[i, j]])
}

fn to_np<'py>(py: Python<'py>, m: faer::MatRef<'_, f64>) -> PyResult<Bound<'py, PyAny>> {
    let data: Vec<f64> = (0..m.nrows()).flat_map(|i| (0..m.ncols()).map(move |j| m[(i, j)])).collect();
    Ok(PyArray1::from_vec(py, data).reshape([m.nrows(), m.ncols()])?.into_any())
}

/// A validated entropy-regularized LQC problem (see `lqc.Problem`).
#[pyclass(module = "lqc._lqc", frozen)]
struct Problem {
    inner: Lqc,
}

fn policy_from(p: &Lqc, K: Option<PyReadonlyArray2<'_, f64>>, Sigma: Option<PyReadonlyArray2<'_, f64>>) -> Result<GaussianPolicy, Failure> {
    let init = GaussianPolicy::paper_initial(p);
    let K = K.map(|k| to_mat(&k)).unwrap_or_else(|| init.K().to_owned());
    let Sigma = Sigma.map(|s| to_mat(&s)).unwrap_or_else(|| init.Sigma().to_owned());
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
    fn evaluate<'py>(&self, K: PyReadonlyArray2<'_, f64>, Sigma: PyReadonlyArray2<'_, f64>, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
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
    #[pyo3(signature = (algorithm, iterations=100, tolerance=None, eta1=None, eta2=None, step=None, sigma=None, K0=None, Sigma0=None))]
    #[allow(clippy::too_many_arguments)]
    fn train<'py>(
        &self,
        algorithm: &str,
        iterations: usize,
        tolerance: Option<f64>,
        eta1: Option<f64>,
        eta2: Option<f64>,
        step: Option<&str>,
        sigma: Option<f64>,
        K0: Option<PyReadonlyArray2<'_, f64>>,
        Sigma0: Option<PyReadonlyArray2<'_, f64>>,
        py: Python<'py>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.clone();
        let init = policy_from(&p, K0, Sigma0).map_err(|e| e.into_py(py))?;
        let mut update: Box<dyn Update + Send> = match algorithm {
            "ipo" => Box::new(Ipo),
            "gauss-newton" => Box::new(GaussNewton::new(sigma.unwrap_or(1.0)).map_err(|e| Failure::Algorithm(e).into_py(py))?),
            "rpg" => {
                let rule = match (eta1, eta2, step) {
                    (Some(a), Some(b), None) => StepRule::Constant { eta1: a, eta2: b },
                    (None, None, None) | (None, None, Some("lemma")) => StepRule::Lemma,
                    (None, None, Some("theorem")) => StepRule::Theorem,
                    (None, None, Some("backtracking")) => StepRule::Backtracking,
                    _ => return Err(raise(py, "InvalidInputError", "rpg takes eta1 and eta2 together, or step = 'theorem' | 'lemma' | 'backtracking'".into())),
                };
                Box::new(Rpg::new(rule).map_err(|e| Failure::Algorithm(e).into_py(py))?)
            }
            other => return Err(raise(py, "InvalidInputError", format!("algorithm '{other}': expected 'rpg', 'ipo' or 'gauss-newton'"))),
        };
        let settings = Settings { max_iterations: iterations, target_error: tolerance, grad_tolerance: None, max_seconds: None, record_gradients: false };
        let r = compute(py, move || {
            let opt = solve_optimal(&p).map_err(Failure::Optimal)?;
            run(&p, update.as_mut(), init, opt.cost, &settings, &mut lqc::run::Silent).map_err(Failure::Algorithm)
        })?;
        run_dict(py, &r)
    }

    /// Transfer: IPO on `target` from this problem's optimum.
    #[pyo3(signature = (target, iterations=10))]
    fn transfer<'py>(&self, target: &Problem, iterations: usize, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (s, t) = (self.inner.clone(), target.inner.clone());
        if (s.n(), s.k()) != (t.n(), t.k()) {
            return Err(raise(py, "InvalidInputError", format!("target has n = {}, k = {}; source has n = {}, k = {}", t.n(), t.k(), s.n(), s.k())));
        }
        let settings = Settings { max_iterations: iterations, target_error: None, grad_tolerance: None, max_seconds: None, record_gradients: false };
        let out = compute(py, move || lqc::transfer(&s, &t, &settings, &mut lqc::run::Silent, RhoChoice::Best).map_err(Failure::Algorithm))?;
        let d = run_dict(py, &out.run)?;
        d.set_item("threshold", out.bound.threshold)?;
        d.set_item("distance", out.bound.distance)?;
        d.set_item("satisfied", out.bound.satisfied)?;
        Ok(d)
    }

    /// Constants of Theorems 4.1, 5.1, 5.3 and Lemma 4.3 at the paper's initial policy.
    fn bounds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.clone();
        let (t41, l43, zeta, rate, t53, gap0) = compute(py, move || {
            let init = GaussianPolicy::paper_initial(&p);
            let ev = evaluate_value(&p, &init).map_err(Failure::Eval)?;
            let s = optimum_summary(&p).map_err(Failure::Algorithm)?;
            let l43 = lemma_4_3_steps(&p, &init, &ev);
            let zeta = l43.zeta(&p, s.S_norm);
            Ok((theorem_4_1_constants(&p, &init, ev.cost), l43, zeta, theorem_5_1(&p, &s).rate, theorem_5_3(&p, &s, RhoChoice::Best), ev.cost - s.optimum.cost))
        })?;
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

    /// Learn from the simulator only ("rpg" | "ipo"); the exact evaluator reports errors.
    #[pyo3(signature = (algorithm, iterations=None, rollouts=None, horizon=None, seed=0))]
    fn model_free<'py>(&self, algorithm: &str, iterations: Option<usize>, rollouts: Option<usize>, horizon: Option<usize>, seed: u64, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.inner.clone();
        let horizon = horizon.unwrap_or_else(|| (((1e-3f64).ln() / p.gamma().ln()).ceil() as usize).clamp(1, 200));
        let (mut learner, iterations): (Box<dyn ModelFreeLearner + Send>, usize) = match algorithm {
            "ipo" => (Box::new(ModelFreeIpo { rollouts: rollouts.unwrap_or(1000), horizon }), iterations.unwrap_or(8)),
            "rpg" => (
                Box::new(ModelFreeRpg {
                    rollouts: rollouts.unwrap_or(200), horizon, radius: 0.05, eta1: None, eta2: None, smoothing: Smoothing::Antithetic,
                    entropy: EntropyMode::Exact, decay_after: Some(200), step_scale: 1.0, t: 0,
                }),
                iterations.unwrap_or(500),
            ),
            other => return Err(raise(py, "InvalidInputError", format!("algorithm '{other}': expected 'rpg' or 'ipo'"))),
        };
        let r = compute(py, move || {
            let opt = solve_optimal(&p).map_err(Failure::Optimal)?;
            let mut env = Simulator::new(p.clone());
            let obj = Objective { gamma: p.gamma(), tau: p.tau() };
            let mut rep = |pol: &GaussianPolicy| evaluate_value(&p, pol).map(|v| (v.cost, lqc::run::normalized_error(v.cost, opt.cost))).map_err(Into::into);
            learn(&mut env, obj, learner.as_mut(), GaussianPolicy::paper_initial(&p), &LearnSettings { iterations, seed }, &mut rep, &mut |_| true)
                .map_err(Failure::Algorithm)
        })?;
        let d = PyDict::new(py);
        d.set_item("costs", PyArray1::from_vec(py, r.history.iter().map(|h| h.cost).collect()))?;
        d.set_item("normalized_errors", PyArray1::from_vec(py, r.history.iter().map(|h| h.normalized_error).collect()))?;
        d.set_item("samples", PyArray1::from_vec(py, r.history.iter().map(|h| h.samples as f64).collect()))?;
        d.set_item("K", to_np(py, r.policy.K())?)?;
        d.set_item("Sigma", to_np(py, r.policy.Sigma())?)?;
        d.set_item("stop", stop_name(&r.stop))?;
        Ok(d)
    }
}

fn stop_name(s: &Stop) -> String {
    match s {
        Stop::Failed { iteration, cause } => format!("failed at iteration {iteration}: {cause}"),
        other => other.name().to_string(),
    }
}

fn run_dict<'py>(py: Python<'py>, r: &lqc::Run) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("costs", PyArray1::from_vec(py, r.history.iter().map(|h| h.cost).collect()))?;
    d.set_item("normalized_errors", PyArray1::from_vec(py, r.history.iter().map(|h| h.normalized_error).collect()))?;
    d.set_item("K", to_np(py, r.policy.K())?)?;
    d.set_item("Sigma", to_np(py, r.policy.Sigma())?)?;
    d.set_item("optimal_cost", r.optimal_cost)?;
    d.set_item("stop", stop_name(&r.stop))?;
    Ok(d)
}

/// A random problem in the paper's setup (Section 7), seeded.
#[pyfunction]
#[pyo3(signature = (n, k, seed=0, gamma=0.9, tau=None))]
fn generate(n: usize, k: usize, seed: u64, gamma: f64, tau: Option<f64>, py: Python<'_>) -> PyResult<Problem> {
    let inner = compute(py, move || random_problem(&RandomSpec { gamma, tau, ..RandomSpec::new(n, k, seed) }).map_err(Failure::Problem))?;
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
    Ok(())
}
