//! Policy-learning updates. Each algorithm is one small [`Update`]: from the current
//! policy and its exact value evaluation to the next policy. The driver
//! ([`crate::run`]) owns stopping rules, timing, history and observers.
//!
//! * [`Rpg`]: regularized policy gradient, eq. (RPG), with step-size rules [`StepRule`];
//! * [`Ipo`]: iterative policy optimization, eq. (IPO);
//! * [`GaussNewton`]: IPO's K-step with a fixed covariance `sigma I`, eq. (7.1).

mod gauss_newton;
mod ipo;
mod rpg;

pub use gauss_newton::GaussNewton;
pub use ipo::Ipo;
pub use rpg::{Rpg, StepRule};

use crate::error::AlgorithmError;
use crate::evaluate::ValueEvaluation;
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;

/// The result of one update.
#[derive(Clone, Debug)]
pub struct Step {
    /// The next policy.
    pub policy: GaussianPolicy,
    /// The K step size used (RPG), if any.
    pub eta1: Option<f64>,
    /// The Sigma step size used (RPG), if any.
    pub eta2: Option<f64>,
    /// The next policy's value evaluation, when the update already computed it
    /// (backtracking does); saves the driver one Stein solve.
    pub evaluation: Option<ValueEvaluation>,
}

/// One iteration of a policy-learning algorithm.
pub trait Update {
    /// Short name, as in the CLI (`"rpg"`, `"ipo"`, `"gauss-newton"`).
    fn name(&self) -> &'static str;
    /// The next policy from `policy`, whose exact value evaluation is `eval`.
    fn step(
        &mut self,
        problem: &Lqc,
        policy: &GaussianPolicy,
        eval: &ValueEvaluation,
    ) -> Result<Step, AlgorithmError>;
}

/// The Gauss–Newton / policy-iteration gain `K - H_K^{-1} E_K = gamma H_K^{-1} B^T P_K A`,
/// shared by IPO and Gauss–Newton (their K-steps are the same, eq. (IPO) and (7.1)).
pub(crate) fn newton_gain(
    policy: &GaussianPolicy,
    eval: &ValueEvaluation,
) -> Result<faer::Mat<f64>, AlgorithmError> {
    Ok(policy.K().to_owned() - solve_H(eval.H.as_ref(), eval.E.as_ref())?)
}

/// `H^{-1} X` for the symmetric positive definite `H_K = R + gamma B^T P_K B`.
pub(crate) fn solve_H(
    H: faer::MatRef<'_, f64>,
    X: faer::MatRef<'_, f64>,
) -> Result<faer::Mat<f64>, AlgorithmError> {
    use faer::linalg::solvers::Solve;
    let llt = H
        .llt(faer::Side::Lower)
        .map_err(|_| AlgorithmError::NotPositiveDefinite {
            what: "H_K = R + gamma B^T P_K B",
        })?;
    Ok(llt.solve(X))
}
