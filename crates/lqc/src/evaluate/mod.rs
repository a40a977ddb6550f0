//! Exact evaluation of a Gaussian policy `N(-K x, Sigma)` (Section 3 of the paper).
//!
//! With `L = A - B K` and `H_K = R + gamma B^T P_K B`:
//! * `P_K = Q + K^T R K + gamma L^T P_K L` (eq. (P_K), a Stein equation);
//! * `q = [Tr(Sigma H_K) - tau/2 (k + k log 2 pi + log det Sigma) + gamma Tr(W P_K)] / (1 - gamma)`;
//! * `J(x) = x^T P_K x + q`, `C(K, Sigma) = Tr(P_K D0) + q`;
//! * `S = D0 + gamma L S L^T + gamma/(1-gamma) (B Sigma B^T + W)` (discounted state correlation
//!   `S = sum_t gamma^t E[x_t x_t^T]`);
//! * `E_K = H_K K - gamma B^T P_K A`;
//! * `grad_K C = 2 E_K S`, `grad_Sigma C = (H_K - tau/2 Sigma^{-1}) / (1 - gamma)` (Lemma 3.1).

use faer::{Accum, Mat, MatRef};

mod work;

pub use work::KEPT_WORK_MAX_N;
use work::{fit, with_value_work, ValueWork};

use crate::equations::stein::{
    solve_scaled_in, solve_stein_pair_in, solve_stein_transposed, KeptPower,
};
use crate::equations::Verification;
use crate::error::EvalError;
use crate::linalg::{
    gemm, gemm_sym_add, inverse_spd, logdet_spd, mul, mul_sym, spectral_radius, symmetrize, tiny,
    trace_of_product, Kernels,
};
use crate::matrix::{spectral_radius_from_power, KRYLOV_RADIUS_MIN_N};
use crate::policy::GaussianPolicy;
use crate::problem::Problem;
use lqc_sim::kernels::{column, column_mut};

/// The value part of an evaluation: everything that needs only `P_K` (one Stein solve).
#[allow(non_snake_case)]
#[derive(Clone, Debug)]
pub struct ValueEvaluation {
    /// `P_K`, solution of `P = Q + K^T R K + gamma (A-BK)^T P (A-BK)`.
    pub P: Mat<f64>,
    /// `H_K = R + gamma B^T P_K B`.
    pub H: Mat<f64>,
    /// `E_K = H_K K - gamma B^T P_K A`.
    pub E: Mat<f64>,
    /// The constant `q_{K,Sigma}` of the value function `J(x) = x^T P_K x + q`.
    pub q: f64,
    /// `C(K, Sigma) = Tr(P_K D0) + q`.
    pub cost: f64,
    /// Relative residual of the Stein solve for `P_K`: exact from [`evaluate`], a probe
    /// estimate from [`evaluate_value`] (see [`crate::equations::stein_residual`]).
    pub stein_residual: f64,
}

impl ValueEvaluation {
    /// `J_{K,Sigma}(x) = x^T P_K x + q` for a state `x` of length n.
    pub fn value_at(&self, x: &[f64]) -> f64 {
        let n = self.P.nrows();
        assert_eq!(x.len(), n, "x must have length n = {n}");
        let mut s = 0.0;
        for j in 0..n {
            for i in 0..n {
                s += x[i] * self.P[(i, j)] * x[j];
            }
        }
        s + self.q
    }
}

/// A full evaluation: value, discounted state correlation, gradients, stability margin.
#[allow(non_snake_case)]
#[derive(Clone, Debug)]
pub struct Evaluation {
    /// The value part (`P_K`, `H_K`, `E_K`, `q`, `C`).
    pub value: ValueEvaluation,
    /// `S_{K,Sigma} = sum_t gamma^t E[x_t x_t^T]`.
    pub S: Mat<f64>,
    /// `grad_K C = 2 E_K S_{K,Sigma}` (k×n).
    pub grad_K: Mat<f64>,
    /// `grad_Sigma C = (H_K - tau/2 Sigma^{-1}) / (1 - gamma)` (k×k).
    pub grad_Sigma: Mat<f64>,
    /// `rho(sqrt(gamma) (A - B K))`, below 1 for a stabilizing `K`.
    pub spectral_radius: f64,
    /// Relative residual of the Stein solve for `S`.
    pub stein_residual_S: f64,
}

/// `L = A - B K`.
#[allow(non_snake_case)]
pub fn closed_loop(problem: &Problem, K: MatRef<'_, f64>) -> Mat<f64> {
    let mut L = problem.A().to_owned();
    gemm(L.as_mut(), Accum::Add, problem.B(), K, -1.0);
    L
}

/// `rho(sqrt(gamma) (A - B K))`, the discounted closed loop's spectral radius.
#[allow(non_snake_case)]
pub fn discounted_spectral_radius(problem: &Problem, K: MatRef<'_, f64>) -> f64 {
    problem.gamma().sqrt() * spectral_radius(closed_loop(problem, K).as_ref())
}

/// `q_{K,Sigma} = [Tr(Sigma H) - tau/2 (k + k log 2 pi + log det Sigma) + gamma Tr(W P)] / (1 - gamma)`.
#[allow(non_snake_case)]
pub fn q_constant(
    problem: &Problem,
    Sigma: MatRef<'_, f64>,
    logdet_Sigma: f64,
    H: MatRef<'_, f64>,
    P: MatRef<'_, f64>,
) -> f64 {
    let k = problem.k() as f64;
    let g = problem.gamma();
    let tau = problem.tau();
    let entropy_term = 0.5 * tau * (k + k * (2.0 * std::f64::consts::PI).ln() + logdet_Sigma);
    (trace_of_product(Sigma, H) - entropy_term + g * trace_of_product(problem.W(), P)) / (1.0 - g)
}

/// States from which [`evaluate_value`] checks its Stein solution by probes; below, the
/// exact residual (1.5 products of n×n matrices) costs less than drawing and applying the
/// probes (callgrind, 200 RPG iterations: n = 10 -3.6%, n = 16 -1.5%, n = 20 -0.7%,
/// n = 24 +0.1%, n = 30 +2%).
pub const PROBED_CHECK_MIN_N: usize = 24;

/// Evaluate `P_K`, `H_K`, `E_K`, `q` and `C(K, Sigma)` (one Stein solve).
///
/// This is the evaluation of every iteration of the learning algorithms, so from
/// [`PROBED_CHECK_MIN_N`] states on the Stein solution is verified by the `O(n^2)` probe
/// check ([`Verification::Probed`], the same `1e-12` tolerance with probability
/// `1 - 1e-8`) rather than the exact residual, which would cost a tenth of the solve
/// (below, the exact residual is the cheaper).
///
/// Errors: [`EvalError::NotStabilizing`] with `rho(sqrt(gamma)(A - BK))` when the cost is
/// infinite; [`EvalError::Policy`] for a policy of the wrong shape. On one thread below
/// [`crate::tuning::PARALLEL_MIN_N`] states.
pub fn evaluate_value(
    problem: &Problem,
    policy: &GaussianPolicy,
) -> Result<ValueEvaluation, EvalError> {
    crate::parallel::for_size(problem.n(), || evaluate_value_sized(problem, policy))
}

#[allow(non_snake_case)]
fn evaluate_value_sized(
    problem: &Problem,
    policy: &GaussianPolicy,
) -> Result<ValueEvaluation, EvalError> {
    policy.check_for(problem).map_err(EvalError::Policy)?;
    with_value_work(problem.n(), |work| {
        let ValueWork {
            F,
            M,
            RK,
            PB,
            stein,
        } = work;
        // F = sqrt(gamma) (A - B K) in one pass, handed to the solver already scaled.
        let (n, s) = (problem.n(), problem.gamma().sqrt());
        fit(F, n, n);
        let A = problem.A();
        for j in 0..n {
            for (f, a) in column_mut(F.as_mut(), j).iter_mut().zip(column(A, j)) {
                *f = a * s;
            }
        }
        gemm(F.as_mut(), Accum::Add, problem.B(), policy.K(), -s);
        value_rhs_in(problem, policy, M, RK);
        let how = if n < PROBED_CHECK_MIN_N {
            Verification::Exact
        } else {
            Verification::Probed
        };
        let sol = solve_scaled_in(F.as_ref(), M.as_ref(), how, stein)?;
        // gamma L = sqrt(gamma) F.
        value_from_P(
            problem,
            policy,
            sol.X,
            sol.residual,
            RK,
            (F.as_ref(), s),
            PB,
        )
    })
}

/// `Q + K^T R K`, the right-hand side of the equation of `P_K`, and `R K` (reused by `E_K`).
fn value_rhs(problem: &Problem, policy: &GaussianPolicy) -> (Mat<f64>, Mat<f64>) {
    let (mut M, mut RK) = (Mat::zeros(0, 0), Mat::zeros(0, 0));
    value_rhs_in(problem, policy, &mut M, &mut RK);
    (M, RK)
}

/// [`value_rhs`] into `M` and `RK`.
#[allow(non_snake_case)]
fn value_rhs_in(problem: &Problem, policy: &GaussianPolicy, M: &mut Mat<f64>, RK: &mut Mat<f64>) {
    let K = policy.K();
    fit(RK, problem.k(), problem.n());
    gemm(RK.as_mut(), Accum::Replace, problem.R(), K, 1.0);
    fit(M, problem.n(), problem.n());
    M.copy_from(problem.Q());
    gemm_sym_add(M, K.transpose(), RK.as_ref(), 1.0);
}

/// `D0 + gamma/(1-gamma) (B Sigma B^T + W)`, the right-hand side of the equation of `S`.
fn correlation_rhs(problem: &Problem, policy: &GaussianPolicy) -> Mat<f64> {
    let g = problem.gamma();
    let B = problem.B();
    let mut M = problem.W().to_owned();
    gemm_sym_add(&mut M, mul(B, policy.Sigma()).as_ref(), B.transpose(), 1.0);
    M *= faer::Scale(g / (1.0 - g));
    M += problem.D0();
    M
}

/// `H_K = R + gamma B^T P_K B`, `E_K`, `q` and `C` from `P_K`.
///
/// `E_K = H_K K - gamma B^T P_K A = R K - gamma (P_K B)^T L` (expand `H_K`; `L = A - B K`),
/// one product fewer than the first form. `closed = (G, c)` with `c G = gamma L` (`G = L`,
/// `c = gamma`; or `G = F = sqrt(gamma) L`, `c = sqrt(gamma)`).
#[allow(non_snake_case)]
fn value_from_P(
    problem: &Problem,
    policy: &GaussianPolicy,
    P: Mat<f64>,
    stein_residual: f64,
    RK: &Mat<f64>,
    closed: (MatRef<'_, f64>, f64),
    PB: &mut Mat<f64>,
) -> Result<ValueEvaluation, EvalError> {
    let (B, R, g) = (problem.B(), problem.R(), problem.gamma());
    fit(PB, problem.n(), problem.k());
    gemm(PB.as_mut(), Accum::Replace, P.as_ref(), B, 1.0);
    let mut H = mul_sym(B.transpose(), PB.as_ref(), g);
    H += R;
    symmetrize(&mut H);
    let mut E = RK.clone();
    gemm(E.as_mut(), Accum::Add, PB.transpose(), closed.0, -closed.1);
    let logdet = logdet_spd(policy.Sigma()).ok_or(EvalError::Policy(
        crate::ProblemError::NotPositiveDefinite {
            matrix: "Sigma",
            min_eigenvalue: f64::NAN,
            tolerance: 0.0,
        },
    ))?;
    let q = q_constant(problem, policy.Sigma(), logdet, H.as_ref(), P.as_ref());
    let cost = trace_of_product(P.as_ref(), problem.D0()) + q;
    if !cost.is_finite() {
        return Err(EvalError::Overflow {
            quantity: if q.is_finite() { "Tr(P_K D0)" } else { "q" },
        });
    }
    Ok(ValueEvaluation {
        P,
        H,
        E,
        q,
        cost,
        stein_residual,
    })
}

/// Full exact evaluation: value, `S_{K,Sigma}`, both gradients (Lemma 3.1) and the
/// discounted spectral radius (a pair of Stein solves and the radius of the closed loop:
/// from [`KRYLOV_RADIUS_MIN_N`] states, from the power `F^16` of `F = sqrt(gamma) L` the
/// pair's doubling computed, else every eigenvalue beside the pair).
/// On one thread below [`crate::tuning::PARALLEL_MIN_N`] states.
pub fn evaluate(problem: &Problem, policy: &GaussianPolicy) -> Result<Evaluation, EvalError> {
    crate::parallel::for_size(problem.n(), || {
        let (mut e, radius) = evaluate_without_radius(problem, policy)?;
        e.spectral_radius = radius.compute();
        Ok(e)
    })
}

/// [`evaluate`], running `beside(&evaluation)` (its spectral radius still NaN) on this
/// thread while the radius is computed on another: `lqc evaluate` writes every other
/// output meanwhile. With one thread, `beside` runs first. The evaluation comes back
/// with its radius, bit for bit [`evaluate`]'s.
pub fn evaluate_beside<T: Send>(
    problem: &Problem,
    policy: &GaussianPolicy,
    beside: impl FnOnce(&Evaluation) -> T + Send,
) -> Result<(Evaluation, T), EvalError> {
    crate::parallel::for_size(problem.n(), || {
        let (mut e, radius) = evaluate_without_radius(problem, policy)?;
        let (r, t) = if lqc_sim::kernels::threads() < 2 {
            let t = beside(&e);
            (radius.compute(), t)
        } else {
            rayon::join(|| radius.compute(), || beside(&e))
        };
        e.spectral_radius = r;
        Ok((e, t))
    })
}

/// Where an evaluation's spectral radius comes from.
#[allow(non_snake_case)]
enum Radius {
    /// Already computed (beside the Stein pair).
    Known(f64),
    /// From the power of `F` the doubling kept.
    Power(KeptPower),
    /// From `L` itself: `sqrt(gamma) rho(L)`.
    ClosedLoop(Mat<f64>, f64),
}

impl Radius {
    fn compute(self) -> f64 {
        match self {
            Radius::Known(r) => r,
            Radius::Power(k) => spectral_radius_from_power(k.F.as_ref(), k.power.as_ref(), k.m),
            Radius::ClosedLoop(L, s) => s * spectral_radius(L.as_ref()),
        }
    }
}

/// The evaluation with a NaN radius, and where its radius comes from. A policy that does
/// not stabilize is [`EvalError::NotStabilizing`] with its radius.
#[allow(non_snake_case)]
fn evaluate_without_radius(
    problem: &Problem,
    policy: &GaussianPolicy,
) -> Result<(Evaluation, Radius), EvalError> {
    policy.check_for(problem).map_err(EvalError::Policy)?;
    let L = closed_loop(problem, policy.K());
    let s = problem.gamma().sqrt();
    let (ev, radius) = if problem.n() >= KRYLOV_RADIUS_MIN_N {
        // The Stein pair on every core; the radius after it (BENCHMARKS.md, "The exact
        // core against SciPy and SLICOT").
        match evaluate_at(Kernels::all(), problem, policy, L.as_ref()) {
            Ok((e, Some(k))) => (Ok(e), Radius::Power(k)),
            ev => (ev.map(|(e, _)| e), Radius::ClosedLoop(L, s)),
        }
    } else {
        // Every eigenvalue, sequentially: one core while the Stein pair runs on the
        // others, which get that core back once it is done (BENCHMARKS.md, "Threads by
        // size"). Both read the one closed loop L.
        let (r, ev) = crate::linalg::beside(
            || s * spectral_radius(L.as_ref()),
            |kernels| evaluate_at(kernels, problem, policy, L.as_ref()),
        );
        (ev.map(|(e, _)| e), Radius::Known(r))
    };
    match ev {
        Ok(e) => Ok((e, radius)),
        Err(EvalError::NotStabilizing { .. }) => Err(EvalError::NotStabilizing {
            spectral_radius: radius.compute(),
        }),
        Err(e) => Err(e),
    }
}

/// The evaluation of a checked policy whose closed loop `L = A - B K` is given, without
/// the spectral radius (NaN), and the power of `sqrt(gamma) L` its doubling kept.
#[allow(non_snake_case)]
fn evaluate_at(
    kernels: Kernels<'_>,
    problem: &Problem,
    policy: &GaussianPolicy,
    L: MatRef<'_, f64>,
) -> Result<(Evaluation, Option<KeptPower>), EvalError> {
    let (M, RK) = value_rhs(problem, policy);
    let (P_sol, S_sol, kept) = solve_stein_pair_in(
        kernels,
        L,
        M,
        correlation_rhs(problem, policy),
        problem.gamma(),
    )?;
    let g = problem.gamma();
    let value = value_from_P(
        problem,
        policy,
        P_sol.X,
        P_sol.residual,
        &RK,
        (L, g),
        &mut Mat::zeros(0, 0),
    )?;
    let mut grad_K = Mat::<f64>::zeros(problem.k(), problem.n());
    gemm(
        grad_K.as_mut(),
        Accum::Replace,
        value.E.as_ref(),
        S_sol.X.as_ref(),
        2.0,
    );
    let grad_Sigma = covariance_gradient(problem, policy, value.H.as_ref());
    let evaluation = Evaluation {
        value,
        S: S_sol.X,
        grad_K,
        grad_Sigma,
        spectral_radius: f64::NAN,
        stein_residual_S: S_sol.residual,
    };
    Ok((evaluation, kept))
}

/// `S_{K,Sigma}` solving `S = D0 + gamma L S L^T + gamma/(1-gamma) (B Sigma B^T + W)`,
/// with the relative residual of its Stein solve.
#[allow(non_snake_case)]
pub fn state_correlation(
    problem: &Problem,
    policy: &GaussianPolicy,
) -> Result<(Mat<f64>, f64), EvalError> {
    let L = closed_loop(problem, policy.K());
    let sol = solve_stein_transposed(
        L.as_ref(),
        correlation_rhs(problem, policy).as_ref(),
        problem.gamma(),
    )?;
    Ok((sol.X, sol.residual))
}

/// `grad_Sigma C = (H_K - tau/2 Sigma^{-1}) / (1 - gamma)` (Lemma 3.1).
#[allow(non_snake_case)]
pub fn covariance_gradient(
    problem: &Problem,
    policy: &GaussianPolicy,
    H: MatRef<'_, f64>,
) -> Mat<f64> {
    let Sigma = policy.Sigma();
    let Sinv = if problem.k() <= tiny::TINY_MAX_N {
        tiny::inverse_spd(Sigma)
    } else {
        inverse_spd(Sigma)
    }
    .expect("Sigma is PD by construction");
    // (H - Sinv (tau/2)) (1/(1-gamma)) entry by entry, in one pass.
    let (c, d) = (0.5 * problem.tau(), 1.0 / (1.0 - problem.gamma()));
    let mut G = Mat::from_fn(H.nrows(), H.ncols(), |i, j| {
        (H[(i, j)] - Sinv[(i, j)] * c) * d
    });
    symmetrize(&mut G);
    G
}
