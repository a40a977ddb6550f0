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
use crate::linalg::{gemm, inverse_spd};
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
/// shared by IPO and Gauss–Newton (their K-steps are the same, eq. (IPO) and (7.1)),
/// returned with `H_K^{-1}` (IPO's next covariance is `tau/2 H_K^{-1}`). One Cholesky
/// factorization and inverse of the k×k matrix `H_K`, then one product: at k = 200,
/// n = 400 this measured 1.3 ms against 2.1 ms for a Cholesky solve plus a separate inverse.
pub(crate) fn newton_gain(
    policy: &GaussianPolicy,
    eval: &ValueEvaluation,
) -> Result<(faer::Mat<f64>, faer::Mat<f64>), AlgorithmError> {
    let Hinv = inverse_spd(eval.H.as_ref()).ok_or(AlgorithmError::NotPositiveDefinite {
        what: "H_K = R + gamma B^T P_K B",
    })?;
    let mut K = policy.K().to_owned();
    gemm(
        K.as_mut(),
        faer::Accum::Add,
        Hinv.as_ref(),
        eval.E.as_ref(),
        -1.0,
    );
    Ok((K, Hinv))
}
