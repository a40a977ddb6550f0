//! Regularized policy gradient, eq. (RPG):
//! `K' = K - 2 eta1 E_K`, `Sigma' = Sigma - eta2/(1-gamma) Sigma (H_K - tau/2 Sigma^{-1}) Sigma`.
//! It is `K - eta1 grad_K C S^{-1}`, `Sigma - eta2 Sigma grad_Sigma C Sigma`, so no `S` solve
//! is needed.

use super::{Step, Update};
use crate::error::AlgorithmError;
use crate::evaluate::{evaluate_value, ValueEvaluation};
use crate::linalg::{eigenvalues_sym, mul, norm_2, symmetrize};
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;
use crate::theory;

/// How RPG chooses `(eta1, eta2)`.
#[derive(Clone, Debug, PartialEq)]
pub enum StepRule {
    /// Fixed step sizes.
    Constant {
        /// K step size.
        eta1: f64,
        /// Sigma step size.
        eta2: f64,
    },
    /// Theorem 4.1: `eta1 = 1/(2 r0)`, `eta2 = tau (1-gamma)/(2 r0^2)` from the initial
    /// policy; requires `tau <= 2 sigma_min(R)` and `Sigma0 <= I` (checked).
    Theorem,
    /// Lemma 4.3, recomputed every iteration: `eta1 = 1/(2 ||H_K||)`,
    /// `a = 0.99 min{tau/(2 ||H_K||), sigma_min(Sigma)}`, `eta2 = 2 (1-gamma) a^2 / tau`.
    Lemma,
    /// Beyond the paper: `eta1 = t_K/(2||H_K||)`,
    /// `eta2 = min(t_S (1-gamma) tau/(2 ||H_K||^2), 2(1-gamma)/tau)`; both scales double
    /// after an accepted step; `t_S` halves while Sigma' is not PD, `t_K` while K' is not
    /// stabilizing, both while the exact cost increases.
    Backtracking,
}

/// The RPG update with a step-size rule.
#[derive(Clone, Debug)]
pub struct Rpg {
    rule: StepRule,
    theorem_steps: Option<(f64, f64)>,
    scale: f64,
    scale_sigma: f64,
}

/// Largest number of halvings in a backtracking step.
pub const MAX_HALVINGS: usize = 50;

impl Rpg {
    /// RPG with the given rule; constant step sizes must be positive.
    pub fn new(rule: StepRule) -> Result<Self, AlgorithmError> {
        if let StepRule::Constant { eta1, eta2 } = rule {
            if !(eta1 > 0.0 && eta1.is_finite() && eta2 > 0.0 && eta2.is_finite()) {
                return Err(AlgorithmError::InvalidSetting {
                    what: format!("eta1 = {eta1}, eta2 = {eta2} must be positive numbers"),
                });
            }
        }
        Ok(Self {
            rule,
            theorem_steps: None,
            scale: 1.0,
            scale_sigma: 1.0,
        })
    }

    /// The step rule.
    pub fn rule(&self) -> &StepRule {
        &self.rule
    }
}

/// `(K', Sigma')` of eq. (RPG) for given step sizes; Sigma' is checked to be PD.
#[allow(non_snake_case)]
pub fn rpg_step(
    problem: &Lqc,
    policy: &GaussianPolicy,
    eval: &ValueEvaluation,
    eta1: f64,
    eta2: f64,
) -> Result<GaussianPolicy, AlgorithmError> {
    let K = policy.K().to_owned() - eval.E.as_ref() * faer::Scale(2.0 * eta1);
    let S = policy.Sigma();
    // Sigma H Sigma - tau/2 Sigma
    let mut D = mul(mul(S, eval.H.as_ref()).as_ref(), S);
    D -= S.to_owned() * faer::Scale(0.5 * problem.tau());
    let mut Sigma = S.to_owned() - D * faer::Scale(eta2 / (1.0 - problem.gamma()));
    symmetrize(&mut Sigma);
    if Sigma.llt(faer::Side::Lower).is_err() || !Sigma.is_all_finite() {
        let min = eigenvalues_sym(Sigma.as_ref())
            .and_then(|e| e.first().copied())
            .unwrap_or(f64::NAN);
        return Err(AlgorithmError::SigmaNotPositiveDefinite {
            eta2,
            min_eigenvalue: min,
        });
    }
    Ok(GaussianPolicy::from_parts_unchecked(K, Sigma))
}

impl Update for Rpg {
    fn name(&self) -> &'static str {
        "rpg"
    }

    fn step(
        &mut self,
        problem: &Lqc,
        policy: &GaussianPolicy,
        eval: &ValueEvaluation,
    ) -> Result<Step, AlgorithmError> {
        let (eta1, eta2) = match self.rule {
            StepRule::Constant { eta1, eta2 } => (eta1, eta2),
            StepRule::Theorem => {
                if self.theorem_steps.is_none() {
                    let t = theory::theorem_4_1(problem, policy, eval.cost)?;
                    self.theorem_steps = Some((t.eta1, t.eta2));
                }
                self.theorem_steps.expect("set above")
            }
            StepRule::Lemma => {
                let l = theory::lemma_4_3_steps(problem, policy, eval);
                (l.eta1, l.eta2)
            }
            StepRule::Backtracking => return self.backtrack(problem, policy, eval),
        };
        let next = rpg_step(problem, policy, eval, eta1, eta2)?;
        Ok(Step {
            policy: next,
            eta1: Some(eta1),
            eta2: Some(eta2),
            evaluation: None,
        })
    }
}

impl Rpg {
    fn backtrack(
        &mut self,
        problem: &Lqc,
        policy: &GaussianPolicy,
        eval: &ValueEvaluation,
    ) -> Result<Step, AlgorithmError> {
        let h = norm_2(eval.H.as_ref());
        let (g, tau) = (problem.gamma(), problem.tau());
        // Separate scales: a Sigma step that leaves the PD cone shrinks only t_S, a K step
        // that destabilizes only t_K; a cost increase shrinks both.
        let (mut t_K, mut t_S) = (
            (2.0 * self.scale).min(1e12),
            (2.0 * self.scale_sigma).min(1e12),
        );
        for _ in 0..MAX_HALVINGS {
            let eta1 = t_K / (2.0 * h);
            let eta2 = (t_S * (1.0 - g) * tau / (2.0 * h * h)).min(2.0 * (1.0 - g) / tau);
            match rpg_step(problem, policy, eval, eta1, eta2) {
                Err(AlgorithmError::SigmaNotPositiveDefinite { .. }) => t_S *= 0.5,
                Err(e) => return Err(e),
                Ok(next) => match evaluate_value(problem, &next) {
                    Err(_) => t_K *= 0.5,
                    Ok(ev) if ev.cost <= eval.cost + 1e-14 * eval.cost.abs() => {
                        self.scale = t_K;
                        self.scale_sigma = t_S;
                        return Ok(Step {
                            policy: next,
                            eta1: Some(eta1),
                            eta2: Some(eta2),
                            evaluation: Some(ev),
                        });
                    }
                    Ok(_) => {
                        t_K *= 0.5;
                        t_S *= 0.5;
                    }
                },
            }
        }
        Err(AlgorithmError::NoDecrease {
            halvings: MAX_HALVINGS,
        })
    }
}
