//! The exact optimum of Theorem 2.1.
//!
//! `P` is the stabilizing solution of the discounted Riccati equation
//! `P = Q + gamma A^T P A - gamma^2 A^T P B (R + gamma B^T P B)^{-1} B^T P A`;
//! `K* = gamma (R + gamma B^T P B)^{-1} B^T P A`, `Sigma* = tau/2 (R + gamma B^T P B)^{-1}`,
//! `C* = Tr(P D0) + q*` with `q*` from (eqn:q). `K*` is the unregularized discounted LQR
//! gain: entropy only adds the covariance `Sigma*`.

use faer::Mat;

use crate::equations::riccati::{solve_riccati_with, Precision, SdaPrecision};
use crate::error::{OptimalError, RiccatiError};
use crate::evaluate::{discounted_spectral_radius, q_constant};
use crate::linalg::{inverse_spd, logdet_spd, trace_of_product};
use crate::policy::GaussianPolicy;
use crate::problem::Problem;

/// The optimal policy and value (Theorem 2.1).
#[allow(non_snake_case)]
#[derive(Clone, Debug)]
pub struct Optimum {
    /// The optimal policy `N(-K* x, Sigma*)`.
    pub policy: GaussianPolicy,
    /// The Riccati solution `P` (= `P_{K*}`).
    pub P: Mat<f64>,
    /// `H* = R + gamma B^T P B`.
    pub H: Mat<f64>,
    /// `q*`, the constant of the optimal value function.
    pub q: f64,
    /// `C* = Tr(P D0) + q*` (may be negative when the entropy bonus dominates).
    pub cost: f64,
    /// Relative residual of the Riccati equation.
    pub riccati_residual: f64,
    /// `rho(sqrt(gamma)(A - B K*))` (< 1).
    pub spectral_radius: f64,
    /// SDA steps used.
    pub sda_steps: usize,
    /// Newton refinement steps used.
    pub newton_steps: usize,
    /// The arithmetic the Riccati solve's SDA ran in.
    pub precision: SdaPrecision,
}

/// The Riccati solution of `problem`, with `Q` and `R` scaled by a power of two `c` when
/// their level `sqrt(max|Q| max|R|)` is outside `[1e-50, 1e50]`: the equation is
/// homogeneous in `(Q, R, P)`, so `P(cQ, cR) = c P(Q, R)` and `K` is unchanged, exactly in
/// floating point (powers of two); the solver then works with numbers of moderate size
/// (`Q = 1e200 I` would otherwise overflow its intermediate products).
fn solve_riccati_balanced(
    problem: &Problem,
    precision: Precision,
) -> Result<crate::equations::riccati::RiccatiSolution, OptimalError> {
    let solve_riccati = |A, B, Q, R, gamma| solve_riccati_with(A, B, Q, R, gamma, precision);
    let (Q, R) = (problem.Q(), problem.R());
    // "Not stabilizable" and "badly scaled" are the solver's verdicts (the Hautus test of
    // `equations::stabilizability`); a Stein failure inside it is a matter of precision.
    let verdict = |e: RiccatiError| match e {
        RiccatiError::Stein(e) => RiccatiError::IllConditioned {
            norm_A: problem.A().norm_max(),
            scale_ratio: Q.norm_max() / R.norm_max(),
            detail: format!("its refinement met an ill-conditioned equation ({e})"),
        },
        other => other,
    };
    // The scale of the problem's costs: sqrt(max|Q| max|R|), or max|R| for Q = 0 (allowed:
    // Q is only positive semidefinite; 2^(-log2 0) would make every entry NaN).
    let level = if Q.norm_max() > 0.0 {
        (Q.norm_max() * R.norm_max()).sqrt()
    } else {
        R.norm_max()
    };
    if (1e-50..=1e50).contains(&level) || !level.is_finite() {
        return solve_riccati(problem.A(), problem.B(), Q, R, problem.gamma())
            .map_err(|e| OptimalError::Riccati(verdict(e)));
    }
    let c = 2f64.powi(-(level.log2().round() as i32));
    let (Qc, Rc) = (Q * faer::Scale(c), R * faer::Scale(c));
    let mut sol = solve_riccati(
        problem.A(),
        problem.B(),
        Qc.as_ref(),
        Rc.as_ref(),
        problem.gamma(),
    )
    .map_err(|e| OptimalError::Riccati(verdict(e)))?;
    sol.P *= faer::Scale(1.0 / c);
    sol.H *= faer::Scale(1.0 / c);
    Ok(sol)
}

/// What [`solve_optimal_with`] computes besides `K*, Sigma*, C*` (faer's `*Params` style).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OptimalParams {
    /// Compute `rho(sqrt(gamma)(A - B K*))` (an eigenvalue problem; default on). Off:
    /// [`Optimum::spectral_radius`] is NaN, for loops that only need the optimum.
    pub spectral_radius: bool,
    /// The arithmetic the Riccati solve may use (default: single precision first from
    /// [`crate::equations::SINGLE_PRECISION_SDA_MIN_N`] states on).
    pub precision: Precision,
}

impl Default for OptimalParams {
    fn default() -> Self {
        Self {
            spectral_radius: true,
            precision: Precision::Auto,
        }
    }
}

/// Compute the optimum of Theorem 2.1, including the closed-loop spectral radius.
#[allow(non_snake_case)]
pub fn solve_optimal(problem: &Problem) -> Result<Optimum, OptimalError> {
    solve_optimal_with(problem, OptimalParams::default())
}

/// Theorem 2.1 without the closed loop's spectral radius ([`Optimum::spectral_radius`] is
/// NaN), for the callers that use only `C*` or the policy: a run's normalized errors, an
/// annealing stage's, a transfer's source, certainty equivalence's next policy. The
/// eigenvalues it skips are sequential and were most of the one-thread part of an exact
/// run at large n (0.3 s at n = 800, 2.7 s at n = 2000); the rest is the same bits.
pub(crate) fn solve_optimal_without_radius(problem: &Problem) -> Result<Optimum, OptimalError> {
    solve_optimal_with(
        problem,
        OptimalParams {
            spectral_radius: false,
            ..OptimalParams::default()
        },
    )
}

/// Theorem 2.1 with `params`: `K* = gamma H^{-1} B^T P A`, `Sigma* = tau/2 H^{-1}`,
/// `H = R + gamma B^T P B`, `P` the stabilizing solution of the discounted Riccati equation.
#[allow(non_snake_case)]
/// (On one thread below [`crate::tuning::PARALLEL_SOLVE_MIN_N`] states.)
pub fn solve_optimal_with(
    problem: &Problem,
    params: OptimalParams,
) -> Result<Optimum, OptimalError> {
    crate::parallel::for_solve_size(problem.n(), || {
        let mut opt = optimum(problem, params.precision)?;
        if params.spectral_radius {
            opt.spectral_radius = discounted_spectral_radius(problem, opt.policy.K());
        }
        Ok(opt)
    })
}

/// Theorem 2.1 without the spectral radius (NaN).
#[allow(non_snake_case)]
fn optimum(problem: &Problem, precision: Precision) -> Result<Optimum, OptimalError> {
    let sol = solve_riccati_balanced(problem, precision)?;
    let k = problem.k() as f64;
    let tau = problem.tau();
    // H = R + gamma B^T P B is PD in exact arithmetic; a solution so inaccurate that it is
    // not is an error, not a panic.
    let not_pd = || {
        OptimalError::Riccati(RiccatiError::IllConditioned {
            norm_A: problem.A().norm_max(),
            scale_ratio: problem.Q().norm_max() / problem.R().norm_max(),
            detail: "H = R + gamma B^T P B is not positive definite at the computed P".into(),
        })
    };
    let Hinv = inverse_spd(sol.H.as_ref()).ok_or_else(not_pd)?;
    let Sigma = Hinv * faer::Scale(0.5 * tau);
    // log det Sigma* = k log(tau/2) - log det H (more accurate than via Sigma*).
    let logdet_Sigma = k * (0.5 * tau).ln() - logdet_spd(sol.H.as_ref()).ok_or_else(not_pd)?;
    let q = q_constant(
        problem,
        Sigma.as_ref(),
        logdet_Sigma,
        sol.H.as_ref(),
        sol.P.as_ref(),
    );
    let cost = trace_of_product(sol.P.as_ref(), problem.D0()) + q;
    if !cost.is_finite() {
        return Err(OptimalError::Overflow {
            quantity: if q.is_finite() { "Tr(P D0)" } else { "q" },
        });
    }
    Ok(Optimum {
        policy: GaussianPolicy::from_parts_unchecked(sol.K, Sigma),
        P: sol.P,
        H: sol.H,
        q,
        cost,
        riccati_residual: sol.residual,
        spectral_radius: f64::NAN,
        sda_steps: sol.sda_steps,
        precision: sol.precision,
        newton_steps: sol.newton_steps,
    })
}
