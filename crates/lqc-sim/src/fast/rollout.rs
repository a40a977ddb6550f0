//! Batched rollouts of Gaussian policies `u = -K x + L z`, `z ~ N(0, I)`, `Sigma = L L^T`.
//!
//! Reproducibility: rollouts are split in chunks of [`CHUNK`] columns; chunk `c` draws
//! its action noise from stream `2c` and the environment its noise from stream `2c + 1`
//! of the same seed (see [`super::streams`]), so results do not depend on the number of
//! threads.

use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Mat, MatMut, MatRef, Par};

use super::aligned::{AlignedProduct, KERNEL_ROWS};
use super::columns::add_column_dots;
use super::lower::LowerFactor;
use super::streams::{fill_normals, fill_normals_block, stream_rng, StreamRng, CHUNK};
use super::{split_columns, Part, Simulator};
use crate::environment::{
    EntropyMode, Objective, PolicyBatch, RolloutRequest, RolloutStats, Transition,
};
use crate::kernels::{column, column_mut, gemm_with};

use rayon::prelude::*;

fn log_det_chol(L: MatRef<'_, f64>) -> f64 {
    (0..L.nrows()).map(|i| 2.0 * L[(i, i)].abs().ln()).sum()
}

/// A shared policy prepared for batched actions: `K` and `L` as products with wide
/// batches (see [`AlignedProduct`], [`LowerFactor`]).
#[allow(non_snake_case)]
struct SharedPolicy {
    K: AlignedProduct,
    L: LowerFactor,
}

/// Actions `U = L Z - K X` of a column block, with fresh draws `Z` from the block's
/// chunk streams: split across threads on chunk boundaries, then sequential kernels;
/// `edge` (8 rows, as wide as `X`) is the products' scratch.
#[allow(non_snake_case, clippy::too_many_arguments)]
fn actions_block(
    policy: &SharedPolicy,
    X: MatRef<'_, f64>,
    mut Z: MatMut<'_, f64>,
    mut U: MatMut<'_, f64>,
    mut edge: MatMut<'_, f64>,
    rngs: &mut [StreamRng],
    m_total: usize,
    threads: usize,
) {
    if let Some(at) = split_columns(X.ncols(), m_total, threads, X.nrows() + U.nrows()) {
        let (X0, X1) = X.split_at_col(at);
        let (Z0, Z1) = Z.split_at_col_mut(at);
        let (U0, U1) = U.split_at_col_mut(at);
        let (e0, e1) = edge.split_at_col_mut(at);
        let (r0, r1) = rngs.split_at_mut(at / CHUNK);
        rayon::join(
            || actions_block(policy, X0, Z0, U0, e0, r0, m_total, threads),
            || actions_block(policy, X1, Z1, U1, e1, r1, m_total, threads),
        );
        return;
    }
    fill_normals_block(Z.rb_mut(), rngs);
    policy
        .L
        .mul_into(U.rb_mut(), Z.rb(), Par::Seq, edge.rb_mut());
    policy
        .K
        .mul_into(U, faer::Accum::Add, X, -1.0, Par::Seq, edge);
}

/// `u = L z - K x` for one rollout's own policy, column by column of `K` and `L` (each
/// entry `u_i` sums `-K_ic x_c` over `c`, then `L_ic z_c` over `c <= i`, in that order).
/// Up to [`SMALL_ACTIONS`] actions, the sums are kept in a fixed-size array (registers)
/// instead of going through `u` in memory at every `c`.
#[allow(non_snake_case)]
fn per_rollout_action(K: MatRef<'_, f64>, L: MatRef<'_, f64>, x: &[f64], z: &[f64], u: &mut [f64]) {
    let k = u.len();
    if k <= SMALL_ACTIONS {
        let mut acc = [0.0f64; SMALL_ACTIONS];
        for (c, &xc) in x.iter().enumerate() {
            let kc = column(K, c);
            for i in 0..SMALL_ACTIONS {
                if i < k {
                    acc[i] -= kc[i] * xc;
                }
            }
        }
        for (c, &zc) in z.iter().enumerate() {
            let lc = column(L, c);
            for i in 0..SMALL_ACTIONS {
                if c <= i && i < k {
                    acc[i] += lc[i] * zc;
                }
            }
        }
        // A fixed-length loop, not `copy_from_slice` (a call to memmove for 2–8 numbers).
        for (i, &a) in acc.iter().enumerate() {
            if i < k {
                u[i] = a;
            }
        }
        return;
    }
    u.iter_mut().for_each(|v| *v = 0.0);
    for (c, &xc) in x.iter().enumerate() {
        for (v, &kc) in u.iter_mut().zip(column(K, c)) {
            *v -= kc * xc;
        }
    }
    for (c, &zc) in z.iter().enumerate() {
        for (v, &lc) in u[c..].iter_mut().zip(&column(L, c)[c..]) {
            *v += lc * zc;
        }
    }
}

/// Action dimensions whose per-rollout sums are kept in registers (see
/// [`per_rollout_action`]).
const SMALL_ACTIONS: usize = 8;

/// Rollouts are advanced in groups of consecutive columns, one loop over the horizon a
/// group (see [`Simulator::split`]): at most this many groups.
const GROUPS: usize = 8;

/// The widths of the column groups of `m` rollouts: at most [`GROUPS`], whole chunks but
/// the last. They depend on `m` alone, not on the number of threads, so every sum over
/// groups (the estimate of `S`) is the same whatever the number of threads.
fn group_widths(m: usize) -> Vec<usize> {
    let width = m.div_ceil(GROUPS).div_ceil(CHUNK).max(1) * CHUNK;
    let mut widths = vec![width; m / width];
    if !m.is_multiple_of(width) {
        widths.push(m % width);
    }
    widths
}

/// An unsplit simulator seen as its one part.
struct Whole<'a>(&'a mut Simulator);

impl Part for Whole<'_> {
    fn step_into(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
        X_next: MatMut<'_, f64>,
        costs: &mut [f64],
    ) {
        self.0.advance(X, U, X_next, costs);
    }
}

/// What a rollout loop needs besides its own part, rollouts and streams.
struct LoopSpec<'a> {
    objective: Objective,
    horizon: usize,
    entropy: EntropyMode,
    want_S: bool,
    want_transitions: bool,
    /// The batch size (the `1/m` of `S`).
    m_total: usize,
    /// The run's cancellation token.
    cancel: &'a crate::CancelToken,
}

/// The loop over the horizon for one group of rollouts (columns of `X`, the initial
/// states): actions, the environment's step, the discounted costs with the entropy
/// term, the group's part of `S` and its transitions. `threads` splits the actions
/// (1 inside a parallel group), `par` the product of `S`.
#[allow(clippy::too_many_arguments)]
fn rollout_loop(
    spec: &LoopSpec<'_>,
    part: &mut dyn Part,
    policies: &PolicyBatch<'_>,
    mut X: Mat<f64>,
    rngs: &mut [StreamRng],
    threads: usize,
    par: Par,
) -> RolloutStats {
    let (n, m) = (X.nrows(), X.ncols());
    let k = match policies {
        PolicyBatch::Shared { K, .. } => K.nrows(),
        PolicyBatch::PerRollout { Ks, .. } => Ks.nrows(),
    };
    let log2pi = (2.0 * std::f64::consts::PI).ln();
    let logdets: Vec<f64> = match policies {
        PolicyBatch::Shared { L, .. } => vec![log_det_chol(*L)],
        PolicyBatch::PerRollout { Ls, .. } => Ls.each().map(log_det_chol).collect(),
    };
    let logdet = |j: usize| {
        if logdets.len() == 1 {
            logdets[0]
        } else {
            logdets[j]
        }
    };
    let mut costs = vec![0.0; m];
    let mut S = spec.want_S.then(|| Mat::<f64>::zeros(n, n));
    let mut transitions = Vec::new();
    let mut Z = Mat::<f64>::zeros(k, m);
    let mut U = Mat::<f64>::zeros(k, m);
    let mut Xn = Mat::<f64>::zeros(n, m);
    let mut edge = Mat::<f64>::zeros(KERNEL_ROWS, m);
    let mut c = vec![0.0; m];
    let mut zz = vec![0.0; m];
    let mut disc = 1.0;
    let shared = match policies {
        PolicyBatch::Shared { K, L } => Some(SharedPolicy {
            K: AlignedProduct::new(*K),
            L: LowerFactor::new(*L),
        }),
        PolicyBatch::PerRollout { .. } => None,
    };
    for _ in 0..spec.horizon {
        if spec.cancel.is_cancelled() {
            break;
        }
        match policies {
            PolicyBatch::Shared { .. } => {
                let policy = shared.as_ref().expect("built for a shared policy");
                let (X, Z, U) = (X.as_ref(), Z.as_mut(), U.as_mut());
                actions_block(policy, X, Z, U, edge.as_mut(), rngs, m, threads)
            }
            PolicyBatch::PerRollout { Ks, Ls } => {
                if threads > 1 {
                    fill_normals(&mut Z, rngs);
                } else {
                    fill_normals_block(Z.as_mut(), rngs);
                }
                for j in 0..m {
                    per_rollout_action(
                        Ks.get(j.min(Ks.len() - 1)),
                        Ls.get(j.min(Ls.len() - 1)),
                        column(X.as_ref(), j),
                        column(Z.as_ref(), j),
                        column_mut(U.as_mut(), j),
                    );
                }
            }
        }
        if let Some(S) = S.as_mut() {
            gemm_with(
                S.as_mut(),
                faer::Accum::Add,
                X.as_ref(),
                X.transpose(),
                disc / spec.m_total as f64,
                par,
            );
        }
        part.step_into(X.as_ref(), U.as_ref(), Xn.as_mut(), &mut c);
        if spec.entropy == EntropyMode::Sampled {
            zz.iter_mut().for_each(|v| *v = 0.0);
            add_column_dots(Z.as_ref(), Z.as_ref(), &mut zz);
        }
        for j in 0..m {
            let log_pi = match spec.entropy {
                EntropyMode::Sampled => -0.5 * (k as f64 * log2pi + logdet(j) + zz[j]),
                EntropyMode::Exact => -0.5 * (k as f64 * (1.0 + log2pi) + logdet(j)),
            };
            costs[j] += disc * (c[j] + spec.objective.tau * log_pi);
        }
        if spec.want_transitions {
            transitions.push((X.clone(), U.clone(), c.clone(), Xn.clone()));
        }
        std::mem::swap(&mut X, &mut Xn);
        disc *= spec.objective.gamma;
    }
    RolloutStats {
        costs,
        S,
        transitions,
    }
}

/// The statistics of the whole batch from those of its groups, in column order (`S`
/// summed in group order).
fn merge(groups: Vec<RolloutStats>) -> RolloutStats {
    let mut costs = Vec::new();
    let mut S: Option<Mat<f64>> = None;
    for g in &groups {
        costs.extend_from_slice(&g.costs);
        if let Some(Sg) = &g.S {
            match S.as_mut() {
                Some(S) => *S += Sg,
                None => S = Some(Sg.clone()),
            }
        }
    }
    // Interrupted groups may stop at different steps: keep the steps all of them made.
    let steps = groups
        .iter()
        .map(|g| g.transitions.len())
        .min()
        .unwrap_or(0);
    let hcat = |part: &dyn Fn(&Transition) -> &Mat<f64>, t: usize| {
        let blocks: Vec<&Mat<f64>> = groups.iter().map(|g| part(&g.transitions[t])).collect();
        let m = blocks.iter().map(|b| b.ncols()).sum();
        let mut out = Mat::<f64>::zeros(blocks[0].nrows(), m);
        let mut first = 0;
        for b in blocks {
            out.as_mut().subcols_mut(first, b.ncols()).copy_from(b);
            first += b.ncols();
        }
        out
    };
    let transitions = (0..steps)
        .map(|t| {
            let c = groups
                .iter()
                .flat_map(|g| g.transitions[t].2.iter().copied())
                .collect();
            (
                hcat(&|x| &x.0, t),
                hcat(&|x| &x.1, t),
                c,
                hcat(&|x| &x.3, t),
            )
        })
        .collect();
    RolloutStats {
        costs,
        S,
        transitions,
    }
}

/// Run the batch of `req` on the fast simulator.
///
/// The rollouts advance in column groups ([`group_widths`]), each with its own loop over
/// the horizon, in parallel: one fork-join for the whole run instead of two a step, and
/// each group's matrices stay in cache. Chunk `c` of [`CHUNK`] rollouts draws its actions
/// from stream `2c` and the simulator its noise from stream `2c + 1` of the seed, so the
/// results do not depend on the number of threads.
pub(crate) fn rollout(sim: &mut Simulator, req: &RolloutRequest<'_>) -> RolloutStats {
    let (m, seed, policies) = (req.rollouts, req.seed, &req.policies);
    let X = sim.initial_states(m, seed);
    let chunks = m.div_ceil(CHUNK);
    let mut rngs: Vec<StreamRng> = (0..chunks)
        .map(|c| stream_rng(seed, 2 * c as u64))
        .collect();
    let spec = LoopSpec {
        objective: req.objective,
        horizon: req.horizon,
        entropy: req.entropy,
        want_S: req.want_S,
        want_transitions: req.want_transitions,
        m_total: m,
        cancel: req.cancel,
    };
    let widths = group_widths(m);
    if widths.len() > 1 {
        if let Some(parts) = sim.split(&widths) {
            let mut groups = Vec::with_capacity(widths.len());
            let (mut first, mut streams) = (0, rngs.as_mut_slice());
            for (part, &w) in parts.into_iter().zip(&widths) {
                let (mine, rest) = std::mem::take(&mut streams).split_at_mut(w.div_ceil(CHUNK));
                streams = rest;
                groups.push((part, X.subcols(first, w).to_owned(), mine, first, w));
                first += w;
            }
            let run = |(mut part, X0, streams, first, w): (_, Mat<f64>, _, usize, usize)| {
                let policies = policies.block(first, w);
                rollout_loop(&spec, &mut part, &policies, X0, streams, 1, Par::Seq)
            };
            // The same groups and merge on one thread (inside `kernels::sequential`).
            let stats: Vec<RolloutStats> = if crate::kernels::threads() > 1 {
                groups.into_par_iter().map(run).collect()
            } else {
                groups.into_iter().map(run).collect()
            };
            return merge(stats);
        }
    }
    let threads = crate::kernels::threads();
    rollout_loop(
        &spec,
        &mut Whole(sim),
        policies,
        X,
        &mut rngs,
        threads,
        crate::kernels::par(),
    )
}
