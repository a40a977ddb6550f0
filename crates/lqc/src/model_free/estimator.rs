//! Algorithm 1 (zeroth-order estimates of `grad_K C`, `grad_Sigma C` and `S`), with the
//! corrections of NOTES.md:
//!
//! * `grad_K C ≈ (1/m) sum_i (D_K / r^2) Ĉ'_i V_i`, `D_K = k n`, `V_i` uniform on the sphere
//!   `||V||_F = r`, `Ĉ'_i` the discounted cost of a rollout of `(K + V_i, Sigma)`;
//! * `Ŝ = (1/m) sum_i sum_t gamma^t x'_t x'_t^T` over those rollouts;
//! * Sigma is perturbed through its Cholesky factor: `L̂_i = L + U_i` (lower-triangular,
//!   `D_Sigma = k(k+1)/2` entries, `||U_i|| = r`), `grad_L C ≈ (1/m) sum_i (D_Sigma/r^2) Ĉ_i U_i`,
//!   mapped back to `grad_Sigma C` by the chain rule `grad_L C = tril(2 G L)`
//!   ([`cholesky_chain_rule`]);
//! * costs sum from `t = 0`; truncation at `l` steps biases by `O(gamma^l)`.
//!
//! [`Smoothing::Antithetic`] (beyond the paper) uses `(Ĉ(+) - Ĉ(-))/2` for the pair
//! `±V_i` with common random numbers: the same expectation to first order, far less
//! variance.

use faer::{Mat, MatRef};
use rand::Rng;
use rand_distr::StandardNormal;

use serde::{Deserialize, Serialize};

use super::seeds;
use super::{
    CancelToken, EntropyMode, Environment, Factors, Objective, PolicyBatch, RolloutRequest,
};
use crate::error::{AlgorithmError, SettingsError};
use crate::linalg::{cholesky_lower, mul};

/// One-point (the paper), antithetic two-point smoothing, or regression.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Smoothing {
    /// `(D/r^2) Ĉ(θ + U) U`.
    OnePoint,
    /// `(D/r^2) (Ĉ(θ + U) - Ĉ(θ - U))/2 U`, common random numbers for the pair.
    Antithetic,
    /// Antithetic differences `y_i = (Ĉ(θ + U_i) - Ĉ(θ - U_i))/2 ≈ <g, U_i>`, with `g` fitted
    /// by least squares over the `m` directions instead of averaged: the average uses
    /// `E[U U^T] = (r^2/D) I` in place of the sample `sum U_i U_i^T`, whose error
    /// `~ sqrt(D/m)` dominates the estimate's error. Needs `m >= D`.
    Regression,
}

/// Least-squares `g` with `<g, U_i> ≈ y_i` over directions given as matrices (entries
/// selected by `mask`), returned in the directions' shape.
fn regress(dirs: &[Mat<f64>], y: &[f64], mask: impl Fn(usize, usize) -> bool) -> Mat<f64> {
    let (r, c) = (dirs[0].nrows(), dirs[0].ncols());
    let idx: Vec<(usize, usize)> = (0..c)
        .flat_map(|j| (0..r).map(move |i| (i, j)))
        .filter(|&(i, j)| mask(i, j))
        .collect();
    let d = idx.len();
    let X = Mat::from_fn(dirs.len(), d, |i, p| dirs[i][idx[p]]);
    let yv = Mat::from_fn(dirs.len(), 1, |i, _| y[i]);
    let XtX = mul(X.transpose(), X.as_ref());
    let Xty = mul(X.transpose(), yv.as_ref());
    let g = crate::linalg::Lu::new(XtX.as_ref()).solve(Xty.as_ref());
    let mut out = Mat::<f64>::zeros(r, c);
    for (p, &(i, j)) in idx.iter().enumerate() {
        out[(i, j)] = g[(p, 0)];
    }
    out
}

/// The estimates of one call of Algorithm 1.
#[allow(non_snake_case)]
#[derive(Clone, Debug)]
pub struct GradientEstimate {
    /// Estimate of `grad_K C` (k×n).
    pub grad_K: Mat<f64>,
    /// Estimate of `grad_Sigma C` (k×k, symmetric).
    pub grad_Sigma: Mat<f64>,
    /// Estimate of `S_{K,Sigma}` (n×n).
    pub S: Mat<f64>,
    /// Mean sampled cost of the K-perturbed rollouts (≈ `C(K, Sigma)` for small `r`).
    pub cost: f64,
    /// State-steps simulated for this estimate.
    pub samples: u64,
}

/// A matrix with i.i.d. entries uniform on the sphere `||U||_F = r` (normalized Gaussian).
fn sphere(rng: &mut impl Rng, rows: usize, cols: usize, r: f64, lower_only: bool) -> Mat<f64> {
    let mut m = Mat::<f64>::zeros(rows, cols);
    for j in 0..cols {
        for i in 0..rows {
            if !lower_only || i >= j {
                m[(i, j)] = rng.sample(StandardNormal);
            }
        }
    }
    let norm = m.norm_l2().max(f64::MIN_POSITIVE);
    m * faer::Scale(r / norm)
}

/// The symmetric `G` with `tril(2 G L) = g_L` (the chain rule of `Sigma = L L^T`,
/// `grad_L C = tril(2 grad_Sigma C L)`), for lower-triangular `L` with nonzero diagonal.
#[allow(non_snake_case)]
pub fn cholesky_chain_rule(L: MatRef<'_, f64>, g_L: MatRef<'_, f64>) -> Mat<f64> {
    let k = L.nrows();
    let idx: Vec<(usize, usize)> = (0..k).flat_map(|j| (j..k).map(move |i| (i, j))).collect();
    let d = idx.len();
    // Column c of J: tril(2 E L) for the symmetric basis matrix E of idx[c].
    let mut J = Mat::<f64>::zeros(d, d);
    for (c, &(a, b)) in idx.iter().enumerate() {
        // (E L)[i, j] = [i == a] L[b, j] + [i == b && a != b] L[a, j]
        for (r, &(i, j)) in idx.iter().enumerate() {
            let mut v = 0.0;
            if i == a {
                v += L[(b, j)];
            }
            if i == b && a != b {
                v += L[(a, j)];
            }
            J[(r, c)] = 2.0 * v;
        }
    }
    let rhs = Mat::from_fn(d, 1, |r, _| g_L[idx[r]]);
    let x = crate::linalg::Lu::new(J.as_ref()).solve(rhs.as_ref());
    let mut G = Mat::<f64>::zeros(k, k);
    for (c, &(a, b)) in idx.iter().enumerate() {
        G[(a, b)] = x[(c, 0)];
        G[(b, a)] = x[(c, 0)];
    }
    G
}

/// Algorithm 1 at `(K, Sigma)`: `m` perturbations, rollouts of `horizon` steps, radius `r`;
/// stops with [`AlgorithmError::Interrupted`] once `cancel` is cancelled.
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn estimate_gradients(
    env: &mut dyn Environment,
    objective: Objective,
    K: MatRef<'_, f64>,
    Sigma: MatRef<'_, f64>,
    m: usize,
    horizon: usize,
    radius: f64,
    smoothing: Smoothing,
    entropy: EntropyMode,
    seed: u64,
    cancel: &CancelToken,
) -> Result<GradientEstimate, AlgorithmError> {
    let (n, k) = (env.state_dim(), env.action_dim());
    if smoothing == Smoothing::Regression && m < k * n {
        return Err(SettingsError::TooFewRollouts {
            needed: k * n,
            got: m,
        }
        .into());
    }
    crate::settings::at_least_one("rollouts", m)?;
    crate::settings::at_least_one("horizon", horizon)?;
    crate::settings::positive("radius", radius)?;
    let L = cholesky_lower(Sigma).ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
    let min_diagonal = (0..k).map(|i| L[(i, i)]).fold(f64::INFINITY, f64::min);
    if radius >= min_diagonal {
        return Err(SettingsError::RadiusTooLarge {
            radius,
            min_diagonal,
        }
        .into());
    }
    let before = env.samples();
    let mut rng = lqc_sim::stream_rng(seed, seeds::DIRECTIONS);
    let V: Vec<Mat<f64>> = (0..m)
        .map(|_| sphere(&mut rng, k, n, radius, false))
        .collect();
    let U: Vec<Mat<f64>> = (0..m)
        .map(|_| sphere(&mut rng, k, k, radius, true))
        .collect();
    let (dK, dS) = ((k * n) as f64, (k * (k + 1) / 2) as f64);
    let (seed_k, seed_s) = (seeds::k_rollouts(seed), seeds::sigma_rollouts(seed));
    let shift = |base: MatRef<'_, f64>, d: &[Mat<f64>], sign: f64| -> Vec<Mat<f64>> {
        d.iter()
            .map(|x| base.to_owned() + x * faer::Scale(sign))
            .collect()
    };
    let run =
        |env: &mut dyn Environment, Ks: Factors<'_>, Ls: Factors<'_>, seed: u64, want_S: bool| {
            env.rollout(&RolloutRequest {
                policies: PolicyBatch::PerRollout { Ks, Ls },
                rollouts: m,
                horizon,
                seed,
                objective,
                entropy,
                want_S,
                want_transitions: false,
                cancel,
            })
        };
    let stopped = || {
        cancel
            .is_cancelled()
            .then_some(AlgorithmError::Interrupted)
            .map_or(Ok(()), Err)
    };
    let plus_K = run(
        env,
        Factors::Each(&shift(K, &V, 1.0)),
        Factors::Same(L.as_ref()),
        seed_k,
        true,
    )?;
    stopped()?;
    let plus_S = run(
        env,
        Factors::Same(K),
        Factors::Each(&shift(L.as_ref(), &U, 1.0)),
        seed_s,
        false,
    )?;
    stopped()?;
    let (wK, wS, S, cost): (Vec<f64>, Vec<f64>, Mat<f64>, f64) = match smoothing {
        Smoothing::OnePoint => {
            let cost = plus_K.costs.iter().sum::<f64>() / m as f64;
            (
                plus_K.costs.clone(),
                plus_S.costs.clone(),
                plus_K.S.expect("requested"),
                cost,
            )
        }
        Smoothing::Antithetic | Smoothing::Regression => {
            let minus_K = run(
                env,
                Factors::Each(&shift(K, &V, -1.0)),
                Factors::Same(L.as_ref()),
                seed_k,
                true,
            )?;
            stopped()?;
            let minus_S = run(
                env,
                Factors::Same(K),
                Factors::Each(&shift(L.as_ref(), &U, -1.0)),
                seed_s,
                false,
            )?;
            stopped()?;
            let wK = plus_K
                .costs
                .iter()
                .zip(&minus_K.costs)
                .map(|(a, b)| 0.5 * (a - b))
                .collect();
            let wS = plus_S
                .costs
                .iter()
                .zip(&minus_S.costs)
                .map(|(a, b)| 0.5 * (a - b))
                .collect();
            let S =
                (plus_K.S.expect("requested") + minus_K.S.expect("requested")) * faer::Scale(0.5);
            let cost = plus_K.costs.iter().chain(&minus_K.costs).sum::<f64>() / (2 * m) as f64;
            (wK, wS, S, cost)
        }
    };
    let (grad_K, g_L) = if smoothing == Smoothing::Regression {
        (
            regress(&V, &wK, |_, _| true),
            regress(&U, &wS, |i, j| i >= j),
        )
    } else {
        let mut grad_K = Mat::<f64>::zeros(k, n);
        for (w, v) in wK.iter().zip(&V) {
            grad_K += v * faer::Scale(dK / (radius * radius) * w / m as f64);
        }
        let mut g_L = Mat::<f64>::zeros(k, k);
        for (w, u) in wS.iter().zip(&U) {
            g_L += u * faer::Scale(dS / (radius * radius) * w / m as f64);
        }
        (grad_K, g_L)
    };
    let grad_Sigma = cholesky_chain_rule(L.as_ref(), g_L.as_ref());
    Ok(GradientEstimate {
        grad_K,
        grad_Sigma,
        S,
        cost,
        samples: env.samples() - before,
    })
}
