//! Gauss–Newton with a fixed covariance, eq. (7.1): IPO's K-step
//! `K' = K - H_K^{-1} E_K` and `Sigma' = sigma I`. Its K-iterates equal IPO's, so its
//! normalized error plateaus at `(C(K*, sigma I) - C*)/|C*|`.

use faer::Mat;

use super::{newton_gain, Step, Update};
use crate::error::AlgorithmError;
use crate::evaluate::ValueEvaluation;
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;

/// The Gauss–Newton update with `Sigma = sigma I` held fixed.
#[derive(Clone, Debug)]
pub struct GaussNewton {
    /// The fixed covariance scale `sigma > 0`.
    pub sigma: f64,
}

impl GaussNewton {
    /// Gauss–Newton with `Sigma = sigma I`; `sigma` must be positive and finite.
    pub fn new(sigma: f64) -> Result<Self, AlgorithmError> {
        if !(sigma > 0.0 && sigma.is_finite()) {
            return Err(AlgorithmError::InvalidSetting {
                what: format!("sigma = {sigma} must be a positive number"),
            });
        }
        Ok(Self { sigma })
    }
}

impl Update for GaussNewton {
    fn name(&self) -> &'static str {
        "gauss-newton"
    }

    #[allow(non_snake_case)]
    fn step(
        &mut self,
        problem: &Lqc,
        policy: &GaussianPolicy,
        eval: &ValueEvaluation,
    ) -> Result<Step, AlgorithmError> {
        let (K, _) = newton_gain(policy, eval)?;
        let k = problem.k();
        let Sigma = Mat::<f64>::identity(k, k) * faer::Scale(self.sigma);
        Ok(Step {
            policy: GaussianPolicy::from_parts_unchecked(K, Sigma),
            eta1: None,
            eta2: None,
            evaluation: None,
        })
    }
}
