//! REINFORCE (Williams 1992): the likelihood-ratio policy gradient with a baseline, in
//! eq. (RPG).
//!
//! For the Gaussian policy `pi(u|x) = N(-K x, Sigma)` and `d = u + K x` the scores are
//! `grad_K log pi = -Sigma^{-1} d x^T` and
//! `grad_Sigma log pi = 1/2 (Sigma^{-1} d d^T Sigma^{-1} - Sigma^{-1})`. With `m` rollouts of
//! `l` steps, stage costs `c_t = x_t^T Q x_t + u_t^T R u_t` and the cost-to-go
//! `G_t = sum_{s=t}^{l-1} gamma^{s-t} c'_s`, the estimate of `grad_theta C` is
//!
//! `g = 1/m sum_i sum_t gamma^t (G_t^i - b_t^i) grad_theta log pi(u_t^i | x_t^i) + e`,
//!
//! with the leave-one-out baseline `b_t^i = 1/(m-1) sum_{j != i} G_t^j` (it does not depend
//! on rollout `i`, so `g` stays unbiased). The entropy term: with `entropy = "exact"` (the
//! default) `c'_t = c_t` and `e` is the exact gradient of the entropy mean,
//! `e_Sigma = -tau/2 Sigma^{-1} sum_{t<l} gamma^t`; with `"sampled"`,
//! `c'_t = c_t + tau log pi(u_t|x_t)` and `e = 0` (the direct term
//! `E[tau grad log pi] = 0`). `g` is unbiased for the cost truncated at `l` steps.
//!
//! The update is the one of Algorithm 1's estimates ([`super::ModelFreeRpg`]): eq. (RPG)
//! with `G_K = g_K S_hat^{-1}` (`grad_K C = 2 E_K S`), `D_Sigma = Sigma g_Sigma Sigma`, and
//! Lemma 4.3's steps from `H_hat = (1-gamma) g_Sigma + tau/2 Sigma^{-1}`.

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::{CancelToken, EntropyMode, Environment, Objective, PolicyBatch, RolloutRequest};
use crate::algorithms::{Iterate, Step, Update};
use crate::diagnostics::Kv;
use crate::error::{AlgorithmError, SettingsError};
use crate::learner::{Kind, Learner, ModelFreeUpdate};
use crate::linalg::{cholesky_lower, inverse_spd, mul};
use crate::settings::{at_least_one, positive, resolve_horizon};

/// Settings of REINFORCE.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ReinforceSettings {
    /// Rollouts an update `m` (default 200; at least 2 with the baseline).
    pub rollouts: usize,
    /// Rollout length `l`; `None`: the default horizon of the discount.
    pub horizon: Option<usize>,
    /// Subtract the leave-one-out mean cost-to-go of the other rollouts (default true).
    pub baseline: bool,
    /// The entropy term: its exact gradient (default) or sampled in the costs.
    #[schemars(with = "String")]
    pub entropy: EntropyMode,
    /// K step size; `None`: Lemma 4.3's `1/(2||H_hat||)`.
    pub eta1: Option<f64>,
    /// Sigma step size; `None`: Lemma 4.3's rule with `H_hat`.
    pub eta2: Option<f64>,
    /// Multiplier of Lemma 4.3's step sizes (default 1).
    pub step_scale: f64,
    /// Step sizes decay as `min(1, T/t)` after `T` updates (default 100; `None`: constant).
    pub decay_after: Option<usize>,
    /// Halvings of `eta2` allowed when a noisy Sigma step leaves the PD cone (default 40).
    pub sigma_halvings: usize,
}

impl Default for ReinforceSettings {
    fn default() -> Self {
        Self {
            rollouts: 200,
            horizon: None,
            baseline: true,
            entropy: EntropyMode::Exact,
            eta1: None,
            eta2: None,
            step_scale: 1.0,
            decay_after: Some(100),
            sigma_halvings: 40,
        }
    }
}

/// REINFORCE's default number of updates.
pub const REINFORCE_ITERATIONS: usize = 400;

impl Learner for ReinforceSettings {
    const NAME: &'static str = "model-free-reinforce";
    const KIND: Kind = Kind::ModelFree;
    const SUMMARY: &'static str = "REINFORCE (Williams 1992): likelihood-ratio gradients of the Gaussian policy's score, with a leave-one-out baseline, in eq. (RPG).";

    fn validated(mut self, gamma: f64) -> Result<Self, SettingsError> {
        self.horizon = Some(resolve_horizon(self.horizon, gamma)?);
        at_least_one("rollouts", self.rollouts)?;
        if self.baseline && self.rollouts < 2 {
            return Err(SettingsError::Malformed(
                "rollouts must be at least 2 with the leave-one-out baseline (or set baseline = false)".into(),
            ));
        }
        positive("step_scale", self.step_scale)?;
        for (setting, v) in [("eta1", self.eta1), ("eta2", self.eta2)] {
            if let Some(value) = v {
                positive(setting, value)?;
            }
        }
        if let Some(t) = self.decay_after {
            at_least_one("decay_after", t)?;
        }
        Ok(self)
    }

    fn default_iterations(&self) -> usize {
        REINFORCE_ITERATIONS
    }

    fn rollouts(&self) -> usize {
        self.rollouts
    }

    fn horizon(&self) -> Option<usize> {
        self.horizon
    }

    fn state_steps_per_iteration(&self, horizon: usize) -> f64 {
        self.rollouts as f64 * horizon as f64
    }

    /// The batch's transitions (states, actions, costs, next states).
    fn memory_bytes(&self, n: usize, k: usize, horizon: usize) -> f64 {
        let (n, k) = (n as f64, k as f64);
        8.0 * self.rollouts as f64 * horizon as f64 * (2.0 * n + k + 2.0)
    }

    fn model_free_update(
        &self,
        objective: Objective,
    ) -> Option<Result<(ModelFreeUpdate, Self), AlgorithmError>> {
        crate::learner::built(Reinforce::new(self.clone(), objective), |l| {
            l.settings.clone()
        })
    }
}

/// The REINFORCE estimate of `grad_K C`, `grad_Sigma C` (and `S`, the mean discounted
/// state correlation of the rollouts) at `N(-K x, Sigma)` from `m` rollouts of `l` steps
/// (see the module's docs), with the rollouts' mean discounted cost.
#[allow(clippy::too_many_arguments)]
pub fn reinforce_gradients(
    env: &mut (dyn Environment + '_),
    objective: Objective,
    K: faer::MatRef<'_, f64>,
    Sigma: faer::MatRef<'_, f64>,
    m: usize,
    l: usize,
    baseline: bool,
    entropy: EntropyMode,
    seed: u64,
    cancel: &CancelToken,
) -> Result<super::GradientEstimate, AlgorithmError> {
    let (k, n) = (K.nrows(), K.ncols());
    let L = cholesky_lower(Sigma).ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
    let Sinv = inverse_spd(Sigma).ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
    let stats = env.rollout(&RolloutRequest {
        policies: PolicyBatch::Shared { K, L: L.as_ref() },
        rollouts: m,
        horizon: l,
        seed,
        objective,
        entropy,
        want_S: true,
        want_transitions: true,
        cancel,
    })?;
    if cancel.is_cancelled() {
        return Err(AlgorithmError::Interrupted);
    }
    let steps = &stats.transitions;
    if steps.len() != l || steps.iter().any(|(X, _, _, _)| X.ncols() != m) {
        return Err(AlgorithmError::Settings(SettingsError::Malformed(format!(
            "REINFORCE needs every rollout to run all {l} steps (the environment ended some early)"
        ))));
    }
    let (gamma, tau) = (objective.gamma, objective.tau);
    let log_det: f64 = (0..k).map(|i| 2.0 * L[(i, i)].ln()).sum();
    let log2pi = (2.0 * std::f64::consts::PI).ln();
    // d_t = u_t + K x_t (k×m) and the costs c'_t of each step.
    let deltas: Vec<Mat<f64>> = steps
        .iter()
        .map(|(X, U, _, _)| U + mul(K, X.as_ref()))
        .collect();
    let Sinv_d: Vec<Mat<f64>> = deltas
        .iter()
        .map(|d| mul(Sinv.as_ref(), d.as_ref()))
        .collect();
    let costs: Vec<Vec<f64>> = steps
        .iter()
        .zip(&Sinv_d)
        .zip(&deltas)
        .map(|(((_, _, c, _), sd), d)| match entropy {
            EntropyMode::Exact => c.clone(),
            EntropyMode::Sampled => (0..m)
                .map(|j| {
                    let zz: f64 = (0..k).map(|i| d[(i, j)] * sd[(i, j)]).sum();
                    c[j] - 0.5 * tau * (k as f64 * log2pi + log_det + zz)
                })
                .collect(),
        })
        .collect();
    // Cost-to-go G_t^i backwards, then the weights gamma^t (G_t^i - b_t^i).
    let mut go = vec![0.0; m];
    let mut weights = vec![vec![0.0; m]; l];
    for t in (0..l).rev() {
        for j in 0..m {
            go[j] = costs[t][j] + gamma * go[j];
        }
        let total: f64 = go.iter().sum();
        let disc = gamma.powi(t as i32);
        for j in 0..m {
            let b = if baseline {
                (total - go[j]) / (m - 1) as f64
            } else {
                0.0
            };
            weights[t][j] = disc * (go[j] - b);
        }
    }
    // sum_t sum_i w (-Sinv d x^T) and sum w 1/2 (Sinv d d^T Sinv - Sinv).
    let mut grad_K = Mat::<f64>::zeros(k, n);
    let mut outer = Mat::<f64>::zeros(k, k);
    let mut weight_sum = 0.0;
    for (t, (X, _, _, _)) in steps.iter().enumerate() {
        let w = &weights[t];
        let Wsd = Mat::from_fn(k, m, |i, j| w[j] * Sinv_d[t][(i, j)]);
        grad_K -= mul(Wsd.as_ref(), X.transpose());
        outer += mul(Wsd.as_ref(), Sinv_d[t].transpose());
        weight_sum += w.iter().sum::<f64>();
    }
    let scale = 1.0 / m as f64;
    grad_K *= faer::Scale(scale);
    let mut grad_Sigma =
        (outer - Sinv.as_ref() * faer::Scale(weight_sum)) * faer::Scale(0.5 * scale);
    if entropy == EntropyMode::Exact {
        let discounted: f64 = (1.0 - gamma.powi(l as i32)) / (1.0 - gamma);
        grad_Sigma -= Sinv.as_ref() * faer::Scale(0.5 * tau * discounted);
    }
    let sym = Mat::from_fn(k, k, |i, j| 0.5 * (grad_Sigma[(i, j)] + grad_Sigma[(j, i)]));
    let S = stats.S.unwrap_or_else(|| Mat::zeros(n, n));
    let cost = stats.costs.iter().sum::<f64>() / stats.costs.len().max(1) as f64;
    Ok(super::GradientEstimate {
        grad_K,
        grad_Sigma: sym,
        S,
        cost,
        samples: (m * l) as u64,
    })
}

/// REINFORCE's update (see the module's docs).
#[derive(Clone, Debug)]
pub struct Reinforce {
    settings: ReinforceSettings,
    horizon: usize,
    objective: Objective,
    /// Updates made so far.
    t: usize,
}

impl Reinforce {
    /// The learner for `objective` with validated `settings`.
    pub fn new(settings: ReinforceSettings, objective: Objective) -> Result<Self, AlgorithmError> {
        let settings = settings.validated(objective.gamma)?;
        Ok(Self {
            horizon: settings.horizon.expect("resolved by validated"),
            settings,
            objective,
            t: 0,
        })
    }
}

impl Update<dyn Environment + '_> for Reinforce {
    fn name(&self) -> &'static str {
        "reinforce"
    }

    fn step(
        &mut self,
        env: &mut (dyn Environment + '_),
        at: &Iterate<'_>,
    ) -> Result<Step, AlgorithmError> {
        let (s, policy) = (&self.settings, at.policy);
        let est = reinforce_gradients(
            env,
            self.objective,
            policy.K(),
            policy.Sigma(),
            s.rollouts,
            self.horizon,
            s.baseline,
            s.entropy,
            at.seed,
            at.cancel,
        )?;
        self.t += 1;
        let decay = s
            .decay_after
            .map_or(1.0, |T| (T as f64 / self.t as f64).min(1.0));
        let steps = super::learner::Steps {
            eta1: s.eta1,
            eta2: s.eta2,
            scale: s.step_scale,
        };
        let step = super::learner::rpg_on_estimate(
            policy,
            &est,
            self.objective,
            steps,
            decay,
            s.sigma_halvings,
        )?;
        Ok(Step {
            diagnostics: Kv::new()
                .with("grad_norm_K_estimate", est.grad_K.norm_l2())
                .with("grad_norm_Sigma_estimate", est.grad_Sigma.norm_l2()),
            ..step
        })
    }
}

impl super::EnvLearner for Reinforce {}
