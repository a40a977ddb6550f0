//! Iterative policy optimization, eq. (IPO):
//! `K' = K - H_K^{-1} E_K = gamma H_K^{-1} B^T P_K A`, `Sigma' = tau/2 H_K^{-1}`,
//! with `H_K = R + gamma B^T P_K B`. The K-step is Hewer's policy iteration (Gauss–Newton
//! with step 1). Global contraction `1 - mu/||S*||` (Lemma 5.2), local order 1.5
//! (Theorem 5.3). Needs a stabilizing `K0`.

use super::{newton_gain, Step, Update};
use crate::error::AlgorithmError;
use crate::evaluate::ValueEvaluation;
use crate::linalg::symmetrize;
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;

/// The IPO update.
#[derive(Clone, Debug, Default)]
pub struct Ipo;

impl Update for Ipo {
    fn name(&self) -> &'static str {
        "ipo"
    }

    #[allow(non_snake_case)]
    fn step(
        &mut self,
        problem: &Lqc,
        policy: &GaussianPolicy,
        eval: &ValueEvaluation,
    ) -> Result<Step, AlgorithmError> {
        let (K, Hinv) = newton_gain(policy, eval)?;
        let mut Sigma = Hinv * faer::Scale(0.5 * problem.tau());
        symmetrize(&mut Sigma);
        Ok(Step {
            policy: GaussianPolicy::from_parts_unchecked(K, Sigma),
            eta1: None,
            eta2: None,
            evaluation: None,
        })
    }
}
