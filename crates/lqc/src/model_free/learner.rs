//! Model-free learners and their driver.
//!
//! * [`ModelFreeRpg`]: eq. (RPG) with Algorithm 1's estimates:
//!   `K <- K - eta1 grad_K_hat S_hat^{-1}`, `Sigma <- Sigma - eta2 Sigma grad_Sigma_hat Sigma`;
//!   a noisy Sigma step that would leave the PD cone is halved until it stays inside
//!   (reported per iteration as `sigma_shortened`).
//! * [`ModelFreeIpo`]: eq. (IPO) with the LSTD-Q estimate of the Q-function:
//!   `K' = H_uu^{-1} H_ux`, `Sigma' = tau/2 H_uu^{-1}`.
//!
//! The learners see `&mut dyn Environment` and the [`Objective`] only. The driver
//! [`learn`] reports each iterate through a caller-supplied `report` closure (the CLI
//! passes the exact evaluator, for reporting only).

use std::time::Instant;

use super::env::{Environment, Objective};
use super::estimator::{estimate_gradients, EntropyMode, Smoothing};
use super::lstdq::lstdq;
use super::rollout::{rollout, PolicyBatch};
use crate::error::AlgorithmError;
use crate::linalg::{cholesky_lower, inverse_spd, mul, symmetrize};
use crate::policy::GaussianPolicy;
use crate::run::Stop;

/// One model-free update.
pub trait ModelFreeLearner {
    /// `"rpg"` or `"ipo"`.
    fn name(&self) -> &'static str;
    /// The next policy, and how many times the Sigma step was halved.
    fn step(
        &mut self,
        env: &mut dyn Environment,
        objective: Objective,
        policy: &GaussianPolicy,
        seed: u64,
    ) -> Result<(GaussianPolicy, usize), AlgorithmError>;
}

/// Model-free RPG (Algorithm 1 estimates in eq. (RPG)).
#[derive(Clone, Debug)]
pub struct ModelFreeRpg {
    /// Perturbations per estimate (`m`).
    pub rollouts: usize,
    /// Rollout length (`l`).
    pub horizon: usize,
    /// Smoothing radius (`r`).
    pub radius: f64,
    /// K step size; `None`: Lemma 4.3's `1/(2||H_K||)` with the estimate
    /// `Ĥ_K = (1-gamma) grad_Sigma_hat + tau/2 Sigma^{-1}` (from `grad_Sigma C = (H_K - tau/2 Sigma^{-1})/(1-gamma)`).
    pub eta1: Option<f64>,
    /// Sigma step size; `None`: Lemma 4.3's `2(1-gamma) a^2/tau`, `a = 0.99 min{tau/(2||Ĥ_K||), sigma_min(Sigma)}`.
    pub eta2: Option<f64>,
    /// One-point (paper) or antithetic estimates.
    pub smoothing: Smoothing,
    /// Sampled or exact entropy term.
    pub entropy: EntropyMode,
    /// Step sizes decay as `min(1, T/t)` after `T` updates (`None`: constant). Noisy
    /// gradients make a constant step stall at a noise floor; the `1/t` tail averages it out.
    pub decay_after: Option<usize>,
    /// Multiplier of the automatic (Lemma 4.3) step sizes; the lemma's steps are safe but
    /// conservative, and up to ~1.9 keeps the K step stable for a good estimate of `H_K`.
    pub step_scale: f64,
    /// Updates made so far.
    pub t: usize,
}

impl ModelFreeLearner for ModelFreeRpg {
    fn name(&self) -> &'static str {
        "rpg"
    }

    #[allow(non_snake_case)]
    fn step(
        &mut self,
        env: &mut dyn Environment,
        objective: Objective,
        policy: &GaussianPolicy,
        seed: u64,
    ) -> Result<(GaussianPolicy, usize), AlgorithmError> {
        let est = estimate_gradients(
            env,
            objective,
            policy.K(),
            policy.Sigma(),
            self.rollouts,
            self.horizon,
            self.radius,
            self.smoothing,
            self.entropy,
            seed,
        )?;
        self.t += 1;
        let scale = self
            .decay_after
            .map_or(1.0, |T| (T as f64 / self.t as f64).min(1.0));
        // Lemma 4.3's steps from the estimate of H_K.
        let (g, tau) = (objective.gamma, objective.tau);
        let Sig_inv = inverse_spd(policy.Sigma())
            .ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
        let H_hat =
            est.grad_Sigma.as_ref() * faer::Scale(1.0 - g) + Sig_inv * faer::Scale(0.5 * tau);
        let h = crate::linalg::norm_2(H_hat.as_ref()).max(f64::MIN_POSITIVE);
        let smin = crate::linalg::eigenvalues_sym(policy.Sigma())
            .and_then(|e| e.first().copied())
            .unwrap_or(0.0);
        let a = 0.99 * (tau / (2.0 * h)).min(smin);
        let eta1 = self.eta1.unwrap_or(self.step_scale / (2.0 * h));
        let eta2_base = self
            .eta2
            .unwrap_or(self.step_scale * 2.0 * (1.0 - g) * a * a / tau);
        let Sinv = inverse_spd(est.S.as_ref()).ok_or(AlgorithmError::NotPositiveDefinite {
            what: "the estimate of S",
        })?;
        let K = policy.K().to_owned()
            - mul(est.grad_K.as_ref(), Sinv.as_ref()) * faer::Scale(eta1 * scale);
        let S = policy.Sigma();
        let D = mul(mul(S, est.grad_Sigma.as_ref()).as_ref(), S);
        let mut eta2 = eta2_base * scale;
        for halvings in 0..40 {
            let mut Sigma = S.to_owned() - &D * faer::Scale(eta2);
            symmetrize(&mut Sigma);
            if cholesky_lower(Sigma.as_ref())
                .is_some_and(|L| (0..L.nrows()).all(|i| L[(i, i)] > 1e-8))
            {
                return Ok((GaussianPolicy::from_parts_unchecked(K, Sigma), halvings));
            }
            eta2 *= 0.5;
        }
        Ok((GaussianPolicy::from_parts_unchecked(K, S.to_owned()), 40))
    }
}

/// Model-free IPO: LSTD-Q on on-policy transitions, then eq. (IPO).
#[derive(Clone, Debug)]
pub struct ModelFreeIpo {
    /// Rollouts per iteration.
    pub rollouts: usize,
    /// Rollout length.
    pub horizon: usize,
}

impl ModelFreeLearner for ModelFreeIpo {
    fn name(&self) -> &'static str {
        "ipo"
    }

    #[allow(non_snake_case)]
    fn step(
        &mut self,
        env: &mut dyn Environment,
        objective: Objective,
        policy: &GaussianPolicy,
        seed: u64,
    ) -> Result<(GaussianPolicy, usize), AlgorithmError> {
        let L = cholesky_lower(policy.Sigma())
            .ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
        let stats = rollout(
            env,
            objective,
            &PolicyBatch::Shared {
                K: policy.K(),
                L: L.as_ref(),
            },
            self.rollouts,
            self.horizon,
            seed,
            EntropyMode::Exact,
            false,
            true,
        );
        let q = lstdq(&stats.transitions, policy.K(), policy.Sigma(), objective)?;
        let Huu = q.H_uu();
        let Hinv = inverse_spd(Huu.as_ref()).ok_or(AlgorithmError::NotPositiveDefinite {
            what: "the LSTD-Q estimate of H_uu = R + gamma B^T P_K B (more rollouts needed)",
        })?;
        let K = mul(Hinv.as_ref(), q.H_ux().as_ref());
        let mut Sigma = Hinv * faer::Scale(0.5 * objective.tau);
        symmetrize(&mut Sigma);
        Ok((GaussianPolicy::from_parts_unchecked(K, Sigma), 0))
    }
}

/// Settings of a model-free run.
#[derive(Clone, Debug)]
pub struct LearnSettings {
    /// Number of updates.
    pub iterations: usize,
    /// Master seed; iteration `t` uses a seed derived from it.
    pub seed: u64,
}

/// One row of a model-free history.
#[derive(Clone, Debug, PartialEq)]
pub struct MfRecord {
    /// Iteration (0 = initial policy).
    pub iter: usize,
    /// Exact cost (reporting only).
    pub cost: f64,
    /// Exact normalized error (reporting only).
    pub normalized_error: f64,
    /// State-steps simulated so far.
    pub samples: u64,
    /// Seconds since the start.
    pub seconds: f64,
    /// Halvings of the Sigma step in the update that produced this iterate.
    pub sigma_shortened: usize,
}

/// A model-free run.
#[derive(Clone, Debug)]
pub struct ModelFreeRun {
    /// `"rpg"` or `"ipo"`.
    pub algorithm: &'static str,
    /// History; `[0]` is the initial policy.
    pub history: Vec<MfRecord>,
    /// The last policy (that the report accepted).
    pub policy: GaussianPolicy,
    /// Why it stopped.
    pub stop: Stop,
}

/// Reports an iterate: `(cost, normalized error)`, or why it cannot be evaluated.
pub type Reporter<'a> = dyn FnMut(&GaussianPolicy) -> Result<(f64, f64), AlgorithmError> + 'a;

/// The seed of iteration `t` (SplitMix64 of the master seed and `t`).
pub fn iteration_seed(seed: u64, t: usize) -> u64 {
    let mut z = seed.wrapping_add(0x9E37_79B9_7F4A_7C15u64.wrapping_mul(t as u64 + 1));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Iterate `learner` from `init`. `report(policy)` returns `(cost, normalized_error)` or an
/// error (e.g. a non-stabilizing policy), which stops the run with [`Stop::Failed`];
/// `observe` returning `false` stops it with [`Stop::Interrupted`].
pub fn learn(
    env: &mut dyn Environment,
    objective: Objective,
    learner: &mut dyn ModelFreeLearner,
    init: GaussianPolicy,
    settings: &LearnSettings,
    report: &mut Reporter<'_>,
    observe: &mut dyn FnMut(&MfRecord) -> bool,
) -> Result<ModelFreeRun, AlgorithmError> {
    let start = Instant::now();
    let (c0, e0) = report(&init)?;
    let mut history = vec![MfRecord {
        iter: 0,
        cost: c0,
        normalized_error: e0,
        samples: env.samples(),
        seconds: 0.0,
        sigma_shortened: 0,
    }];
    let mut policy = init;
    let mut stop = Stop::MaxIterations;
    if !observe(&history[0]) {
        stop = Stop::Interrupted;
    } else {
        for t in 1..=settings.iterations {
            let (next, shortened) =
                match learner.step(env, objective, &policy, iteration_seed(settings.seed, t)) {
                    Ok(s) => s,
                    Err(cause) => {
                        stop = Stop::Failed {
                            iteration: t,
                            cause,
                        };
                        break;
                    }
                };
            let (cost, err) = match report(&next) {
                Ok(v) => v,
                Err(cause) => {
                    stop = Stop::Failed {
                        iteration: t,
                        cause,
                    };
                    break;
                }
            };
            policy = next;
            history.push(MfRecord {
                iter: t,
                cost,
                normalized_error: err,
                samples: env.samples(),
                seconds: start.elapsed().as_secs_f64(),
                sigma_shortened: shortened,
            });
            if !observe(history.last().expect("pushed")) {
                stop = Stop::Interrupted;
                break;
            }
        }
    }
    Ok(ModelFreeRun {
        algorithm: learner.name(),
        history,
        policy,
        stop,
    })
}
