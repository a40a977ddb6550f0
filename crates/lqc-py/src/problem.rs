//! `lqc._lqc.Problem`: a validated problem and what can be computed from it exactly
//! (Theorem 2.1, evaluation, training, transfer, the theory's constants).

use lqc::theory::{bounds, RhoChoice};
use lqc::{evaluate, Algorithm, GaussianPolicy, Init, Job, SettingsError, Source};
use numpy::PyReadonlyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::compute::{compute, compute_raw};
use crate::convert::{to_mat, to_np};
use crate::errors::{raise, Failure};
use crate::results::{run_dict, run_or_partial};

/// A validated entropy-regularized LQC problem (see `lqc.Problem`).
#[pyclass(module = "lqc._lqc", frozen)]
pub(crate) struct Problem {
    pub(crate) inner: lqc::Problem,
}

fn policy_from(
    p: &lqc::Problem,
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
            let mut p = lqc::Problem::new(A, B, Q, R, gamma, tau).map_err(Failure::Problem)?;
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

    /// Theorem 2.1 as a dict, in the arithmetic `precision` allows (`"auto"`, `"single"`
    /// or `"double"`).
    fn solve<'py>(&self, py: Python<'py>, precision: &str) -> PyResult<Bound<'py, PyDict>> {
        let precision = match precision {
            "auto" => lqc::equations::Precision::Auto,
            "single" => lqc::equations::Precision::Single,
            "double" => lqc::equations::Precision::Double,
            other => {
                return Err(raise(
                    py,
                    "InvalidInputError",
                    format!("precision is {other:?}; expected \"auto\", \"single\" or \"double\""),
                ))
            }
        };
        let p = self.inner.clone();
        let params = lqc::optimal::OptimalParams {
            precision,
            ..Default::default()
        };
        let o = compute(py, move || {
            lqc::optimal::solve_optimal_with(&p, params).map_err(Failure::Optimal)
        })?;
        let d = PyDict::new(py);
        d.set_item("K", to_np(py, o.policy.K())?)?;
        d.set_item("Sigma", to_np(py, o.policy.Sigma())?)?;
        d.set_item("P", to_np(py, o.P.as_ref())?)?;
        d.set_item("q", o.q)?;
        d.set_item("cost", o.cost)?;
        d.set_item("riccati_residual", o.riccati_residual)?;
        d.set_item("spectral_radius", o.spectral_radius)?;
        d.set_item("sda_precision", o.precision.name())?;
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
        // The keyword settings by their names, through the library's one rule (an
        // unknown algorithm or a setting another learner takes is an error naming it).
        let mut given = serde_json::Map::new();
        for (key, value) in [("eta1", eta1), ("eta2", eta2), ("sigma", sigma)] {
            if let Some(v) = value {
                given.insert(key.into(), v.into());
            }
        }
        if let Some(step) = step {
            given.insert("step".into(), step.into());
        }
        if algorithm == "transfer" {
            return Err(raise(
                py,
                "InvalidInputError",
                "algorithm 'transfer': use Problem.transfer(target)".to_string(),
            ));
        }
        let algorithm = Algorithm::from_settings(algorithm, Some(lqc::Kind::Exact), &given, &[])
            .map_err(|e| raise(py, "InvalidInputError", e.to_string()))?;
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
            ..Job::new(Algorithm::default_for("transfer").expect("a learner of the registry"))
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
