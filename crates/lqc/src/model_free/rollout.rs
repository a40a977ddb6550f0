//! Batched rollouts of Gaussian policies `u = -K x + L z`, `z ~ N(0, I)`, `Sigma = L L^T`.
//!
//! Reproducibility: rollouts are split in chunks of [`CHUNK`] columns; chunk `c` draws
//! its action noise from ChaCha8 stream `2c` and the environment its noise from stream
//! `2c + 1` of the same seed, so results do not depend on the number of threads.

use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Mat, MatMut, MatRef, Par};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::env::{fill_normals, fill_normals_block, split_columns, Environment, Objective};
use super::estimator::EntropyMode;
use faer::linalg::matmul::triangular::{self, BlockStructure};

use crate::linalg::gemm;

/// Rollouts per random stream.
pub const CHUNK: usize = 32;

/// The ChaCha8 generator of `seed` on `stream`.
pub fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// The policies of a batch: one for all rollouts, or one per rollout.
pub enum PolicyBatch<'a> {
    /// All rollouts use `(K, L)`.
    Shared {
        /// Gain (k×n).
        K: MatRef<'a, f64>,
        /// Lower Cholesky factor of Sigma (k×k).
        L: MatRef<'a, f64>,
    },
    /// Rollout `j` uses `(Ks[j], Ls[j])`.
    PerRollout {
        /// Gains.
        Ks: &'a [Mat<f64>],
        /// Cholesky factors.
        Ls: &'a [Mat<f64>],
    },
}

/// One step of a batch: states `X_t` (n×m), actions `U_t` (k×m), stage costs `c_t`, next states `X_{t+1}`.
pub type Transition = (Mat<f64>, Mat<f64>, Vec<f64>, Mat<f64>);

/// All rollouts with the same `(K, L)`.
#[allow(non_snake_case)]
pub fn rollout_shared<'a>(K: MatRef<'a, f64>, L: MatRef<'a, f64>) -> PolicyBatch<'a> {
    PolicyBatch::Shared { K, L }
}

/// What a batch of rollouts measured.
pub struct RolloutStats {
    /// `sum_{t<l} gamma^t (c_t + tau log pi(u_t|x_t))` per rollout (or with the exact
    /// entropy mean, see [`EntropyMode`]).
    pub costs: Vec<f64>,
    /// `(1/m) sum_i sum_t gamma^t x_t x_t^T`, if requested.
    pub S: Option<Mat<f64>>,
    /// `(X_t, U_t, c_t, X_{t+1})` for every step, if requested (for LSTD-Q).
    pub transitions: Vec<Transition>,
}

fn log_det_chol(L: MatRef<'_, f64>) -> f64 {
    (0..L.nrows()).map(|i| 2.0 * L[(i, i)].abs().ln()).sum()
}

/// Actions `U = L Z - K X` of a column block, with fresh draws `Z` from the block's
/// chunk streams: split across threads on chunk boundaries, then sequential kernels
/// (`L` lower triangular: half the flops of a full product).
#[allow(non_snake_case, clippy::too_many_arguments)]
fn actions_block(
    K: MatRef<'_, f64>,
    L: MatRef<'_, f64>,
    X: MatRef<'_, f64>,
    mut Z: MatMut<'_, f64>,
    mut U: MatMut<'_, f64>,
    rngs: &mut [ChaCha8Rng],
    m_total: usize,
    threads: usize,
) {
    if let Some(at) = split_columns(X.ncols(), m_total, threads, X.nrows() + U.nrows()) {
        let (X0, X1) = X.split_at_col(at);
        let (Z0, Z1) = Z.split_at_col_mut(at);
        let (U0, U1) = U.split_at_col_mut(at);
        let (r0, r1) = rngs.split_at_mut(at / CHUNK);
        rayon::join(
            || actions_block(K, L, X0, Z0, U0, r0, m_total, threads),
            || actions_block(K, L, X1, Z1, U1, r1, m_total, threads),
        );
        return;
    }
    fill_normals_block(Z.rb_mut(), rngs);
    triangular::matmul(
        U.rb_mut(),
        BlockStructure::Rectangular,
        faer::Accum::Replace,
        L,
        BlockStructure::TriangularLower,
        Z.rb(),
        BlockStructure::Rectangular,
        1.0,
        Par::Seq,
    );
    faer::linalg::matmul::matmul(U.rb_mut(), faer::Accum::Add, K, X, -1.0, Par::Seq);
}

/// Run `m` rollouts of `horizon` steps from the environment's initial distribution.
#[allow(non_snake_case, clippy::too_many_arguments)]
pub fn rollout(
    env: &mut dyn Environment,
    objective: Objective,
    policies: &PolicyBatch<'_>,
    m: usize,
    horizon: usize,
    seed: u64,
    entropy: EntropyMode,
    want_S: bool,
    want_transitions: bool,
) -> RolloutStats {
    let (n, k) = (env.state_dim(), env.action_dim());
    let mut X = env.reset(m, seed);
    let chunks = m.div_ceil(CHUNK);
    let mut rngs: Vec<ChaCha8Rng> = (0..chunks)
        .map(|c| stream_rng(seed, 2 * c as u64))
        .collect();
    let log2pi = (2.0 * std::f64::consts::PI).ln();
    let logdets: Vec<f64> = match policies {
        PolicyBatch::Shared { L, .. } => vec![log_det_chol(*L)],
        PolicyBatch::PerRollout { Ls, .. } => Ls.iter().map(|L| log_det_chol(L.as_ref())).collect(),
    };
    let logdet = |j: usize| {
        if logdets.len() == 1 {
            logdets[0]
        } else {
            logdets[j]
        }
    };
    let mut costs = vec![0.0; m];
    let mut S = want_S.then(|| Mat::<f64>::zeros(n, n));
    let mut transitions = Vec::new();
    let mut Z = Mat::<f64>::zeros(k, m);
    let mut U = Mat::<f64>::zeros(k, m);
    let mut Xn = Mat::<f64>::zeros(n, m);
    let mut c = vec![0.0; m];
    let mut disc = 1.0;
    let threads = rayon::current_num_threads();
    for _ in 0..horizon {
        match policies {
            PolicyBatch::Shared { K, L } => actions_block(
                *K,
                *L,
                X.as_ref(),
                Z.as_mut(),
                U.as_mut(),
                &mut rngs,
                m,
                threads,
            ),
            PolicyBatch::PerRollout { Ks, Ls } => {
                fill_normals(&mut Z, &mut rngs);
                for j in 0..m {
                    let (Kj, Lj) = (&Ks[j], &Ls[j]);
                    for i in 0..k {
                        let mut v = 0.0;
                        for c in 0..n {
                            v -= Kj[(i, c)] * X[(c, j)];
                        }
                        for c in 0..=i {
                            v += Lj[(i, c)] * Z[(c, j)];
                        }
                        U[(i, j)] = v;
                    }
                }
            }
        }
        if let Some(S) = S.as_mut() {
            gemm(
                S.as_mut(),
                faer::Accum::Add,
                X.as_ref(),
                X.transpose(),
                disc / m as f64,
            );
        }
        env.step_into(X.as_ref(), U.as_ref(), Xn.as_mut(), &mut c);
        for j in 0..m {
            let log_pi = match entropy {
                EntropyMode::Sampled => {
                    let z = Z.col(j);
                    let zz: f64 = (0..k).map(|i| z[i] * z[i]).sum();
                    -0.5 * (k as f64 * log2pi + logdet(j) + zz)
                }
                EntropyMode::Exact => -0.5 * (k as f64 * (1.0 + log2pi) + logdet(j)),
            };
            costs[j] += disc * (c[j] + objective.tau * log_pi);
        }
        if want_transitions {
            transitions.push((X.clone(), U.clone(), c.clone(), Xn.clone()));
        }
        std::mem::swap(&mut X, &mut Xn);
        disc *= objective.gamma;
    }
    RolloutStats {
        costs,
        S,
        transitions,
    }
}
