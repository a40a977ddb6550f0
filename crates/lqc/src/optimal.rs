//! The exact optimum of Theorem 2.1.
//!
//! `P` is the stabilizing solution of the discounted Riccati equation
//! `P = Q + gamma A^T P A - gamma^2 A^T P B (R + gamma B^T P B)^{-1} B^T P A`;
//! `K* = gamma (R + gamma B^T P B)^{-1} B^T P A`, `Sigma* = tau/2 (R + gamma B^T P B)^{-1}`,
//! `C* = Tr(P D0) + q*` with `q*` from (eqn:q). `K*` is the unregularized discounted LQR
//! gain: entropy only adds the covariance `Sigma*`.

use faer::Mat;

use crate::equations::riccati::solve_riccati;
use crate::error::OptimalError;
use crate::evaluate::{discounted_spectral_radius, q_constant};
use crate::linalg::{inverse_spd, logdet_spd, trace_of_product};
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;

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
}

/// Compute the optimum of Theorem 2.1, including the closed-loop spectral radius.
#[allow(non_snake_case)]
pub fn solve_optimal(problem: &Lqc) -> Result<Optimum, OptimalError> {
    let mut opt = solve_optimal_no_radius(problem)?;
    opt.spectral_radius = discounted_spectral_radius(problem, opt.policy.K());
    Ok(opt)
}

/// Theorem 2.1 without the eigenvalue computation for the spectral radius
/// (`spectral_radius` is NaN); for hot loops that only need `K*, Sigma*, C*`.
#[allow(non_snake_case)]
pub fn solve_optimal_no_radius(problem: &Lqc) -> Result<Optimum, OptimalError> {
    let sol = solve_riccati(
        problem.A(),
        problem.B(),
        problem.Q(),
        problem.R(),
        problem.gamma(),
    )?;
    let k = problem.k() as f64;
    let tau = problem.tau();
    let Hinv = inverse_spd(sol.H.as_ref()).expect("H = R + gamma B^T P B is PD");
    let Sigma = Hinv * faer::Scale(0.5 * tau);
    // log det Sigma* = k log(tau/2) - log det H (more accurate than via Sigma*).
    let logdet_Sigma = k * (0.5 * tau).ln() - logdet_spd(sol.H.as_ref()).expect("H is PD");
    let q = q_constant(
        problem,
        Sigma.as_ref(),
        logdet_Sigma,
        sol.H.as_ref(),
        sol.P.as_ref(),
    );
    let cost = trace_of_product(sol.P.as_ref(), problem.D0()) + q;
    Ok(Optimum {
        policy: GaussianPolicy::from_parts_unchecked(sol.K, Sigma),
        P: sol.P,
        H: sol.H,
        q,
        cost,
        riccati_residual: sol.residual,
        spectral_radius: f64::NAN,
        sda_steps: sol.sda_steps,
        newton_steps: sol.newton_steps,
    })
}
