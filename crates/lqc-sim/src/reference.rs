//! The reference engine: the rollout loop and the linear system in plain code (faer
//! products, `rand_distr` normals from ChaCha8 streams). It defines what the fast engine
//! computes; `tests/contract.rs` checks that the two agree.

use faer::{Accum, Mat, MatRef};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::actions::{action_sums, Packed};
use crate::environment::{
    EntropyMode, EnvError, Environment, PolicyBatch, RolloutRequest, RolloutStats,
};
use crate::kernels::{gemm_with, par};
use crate::system::{LinearSystem, SystemError};

/// An n×m matrix of standard normals from `rng`, column after column.
fn normals(rng: &mut ChaCha8Rng, n: usize, m: usize) -> Mat<f64> {
    let mut Z = Mat::<f64>::zeros(n, m);
    for j in 0..m {
        for i in 0..n {
            Z[(i, j)] = StandardNormal.sample(rng);
        }
    }
    Z
}

/// The seed of batch `b` of a request run in several batches (an environment with a
/// fixed [`Environment::batch_size`]); one batch keeps the request's seed.
fn batch_seed(seed: u64, b: usize, batches: usize) -> u64 {
    if batches == 1 {
        seed
    } else {
        seed ^ (b as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
    }
}

/// `a b` with the current call's parallelism ([`par`]; faer's `*` would take its global
/// one, every core, whatever the call's thread count). The same bits as `a * b`.
fn product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut c = Mat::<f64>::zeros(a.nrows(), b.ncols());
    gemm_with(c.as_mut(), Accum::Replace, a, b, 1.0, par());
    c
}

/// The first non-finite entry of the columns `..kept` of `X` that `alive` marks.
fn non_finite_state(X: MatRef<'_, f64>, alive: &[bool]) -> Option<(usize, f64)> {
    (0..alive.len()).filter(|&j| alive[j]).find_map(|j| {
        (0..X.nrows())
            .map(|i| X[(i, j)])
            .find(|v| !v.is_finite())
            .map(|v| (j, v))
    })
}

/// The columns of `M` that `keep` marks.
fn columns(M: MatRef<'_, f64>, keep: &[bool]) -> Mat<f64> {
    let idx: Vec<usize> = (0..keep.len()).filter(|&j| keep[j]).collect();
    Mat::from_fn(M.nrows(), idx.len(), |i, c| M[(i, idx[c])])
}

/// The rollout loop over any [`Environment`]: at every step the actions
/// `u_j = -K_j x_j + L_j z_j` (`z` from ChaCha8 stream 0 of the seed), the
/// environment's step, the discounted soft costs
/// `sum_t gamma^t (c_t + tau log pi(u_t|x_t))`, `S = (1/m) sum_j sum_t gamma^t x_t x_t^T`
/// and the transitions, as requested.
///
/// An environment with a fixed [`Environment::batch_size`] `b` runs the request in
/// `ceil(m/b)` consecutive batches of `b` rollouts (batch `i` seeded from the request's
/// seed and `i`); the extra rollouts of the last batch are simulated and discarded. A
/// rollout that [`Environment::terminated`] stops accruing cost after its terminal step;
/// its transitions end before that step (a quadratic Q-function has no terminal state).
/// States and costs are checked: a non-finite one is [`EnvError::NonFinite`], naming the
/// rollout and the step.
pub fn rollout<E: Environment + ?Sized>(
    env: &mut E,
    req: &RolloutRequest<'_>,
) -> Result<RolloutStats, EnvError> {
    let m = req.rollouts;
    let width = env.batch_size().filter(|&b| b > 0).unwrap_or(m.max(1));
    let batches = m.div_ceil(width);
    let mut out = RolloutStats {
        costs: Vec::with_capacity(m),
        S: req
            .want_S
            .then(|| Mat::<f64>::zeros(env.state_dim(), env.state_dim())),
        transitions: Vec::new(),
    };
    for b in 0..batches {
        let first = b * width;
        let kept = width.min(m - first);
        let seed = batch_seed(req.seed, b, batches);
        rollout_batch(env, req, first, kept, width, seed, &mut out)?;
        if req.cancel.is_cancelled() {
            break;
        }
    }
    Ok(out)
}

/// One batch of [`rollout`]: `width` rollouts from a reset with `seed`, of which the first
/// `kept` (rollouts `first..first + kept` of the request) are recorded into `out`.
fn rollout_batch<E: Environment + ?Sized>(
    env: &mut E,
    req: &RolloutRequest<'_>,
    first: usize,
    kept: usize,
    width: usize,
    seed: u64,
    out: &mut RolloutStats,
) -> Result<(), EnvError> {
    let (n, k) = (env.state_dim(), req.policies.action_dim());
    let mut X = env.reset(width, seed)?;
    if (X.nrows(), X.ncols()) != (n, width) {
        return Err(EnvError::Failed {
            method: "reset",
            message: format!(
                "returned {}×{} initial states, expected {n}×{width} (n×m)",
                X.nrows(),
                X.ncols()
            ),
        });
    }
    let mut alive = vec![true; kept];
    if let Some((j, value)) = non_finite_state(X.as_ref(), &alive) {
        return Err(EnvError::NonFinite {
            what: "state",
            method: "reset",
            rollout: first + j,
            step: 0,
            value,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(0);
    let policies = req.policies.block(first, kept);
    let packed = match policies {
        PolicyBatch::PerRollout { Ks, Ls } => Some((Packed::of(Ks), Packed::of(Ls))),
        PolicyBatch::Shared { .. } => None,
    };
    let log_dets = policies.log_dets();
    let log_det = |j: usize| {
        log_dets[if log_dets.len() == 1 {
            0
        } else {
            j.min(kept - 1)
        }]
    };
    let log2pi = (2.0 * std::f64::consts::PI).ln();
    let mut costs = vec![0.0; kept];
    let (mut Xn, mut c, mut disc) = (Mat::<f64>::zeros(n, width), vec![0.0; width], 1.0);
    let m_total = req.rollouts as f64;
    // The draws of step t + 1, their part of the actions and the statistics of step t's
    // states are made while the environment computes step t (`step_into_while`): the same
    // draws in the same order, and the same sums.
    let draws_part = |Z: &Mat<f64>| -> Mat<f64> {
        match policies {
            PolicyBatch::Shared { L, .. } => product(L, Z.as_ref()),
            PolicyBatch::PerRollout { .. } => {
                let (_, Ls) = packed.as_ref().expect("packed for per-rollout policies");
                let mut U = Mat::<f64>::zeros(k, width);
                action_sums(Ls, Z.as_ref(), 1.0, U.as_mut(), false);
                U
            }
        }
    };
    let mut Z = normals(&mut rng, k, width);
    let mut U_draws = Some(draws_part(&Z));
    for t in 0..req.horizon {
        if req.cancel.is_cancelled() || !alive.iter().any(|&a| a) {
            break;
        }
        let mut U = U_draws.take().expect("the draws' part of this step");
        match policies {
            PolicyBatch::Shared { K, .. } => U = &U - &product(K, X.as_ref()),
            PolicyBatch::PerRollout { .. } => {
                let (Ks, _) = packed.as_ref().expect("packed for per-rollout policies");
                action_sums(Ks, X.as_ref(), -1.0, U.as_mut(), true);
            }
        }
        let everyone = kept == width && alive.iter().all(|&a| a);
        let mut Z_next = None;
        let mut meanwhile = || {
            if let Some(S) = out.S.as_mut() {
                let scale = faer::Scale(disc / m_total);
                if everyone {
                    *S += product(X.as_ref(), X.transpose()) * scale;
                } else {
                    let Xa = columns(X.as_ref(), &alive);
                    *S += product(Xa.as_ref(), Xa.transpose()) * scale;
                }
            }
            if t + 1 < req.horizon {
                let Z = normals(&mut rng, k, width);
                Z_next = Some((draws_part(&Z), Z));
            }
        };
        env.step_into_while(X.as_ref(), U.as_ref(), Xn.as_mut(), &mut c, &mut meanwhile)?;
        let ended: Vec<bool> = match env.terminated() {
            None => vec![false; kept],
            Some(flags) if flags.len() == width => flags[..kept].to_vec(),
            Some(flags) => {
                return Err(EnvError::Failed {
                    method: "step",
                    message: format!(
                        "returned {} terminated flags, expected {width}",
                        flags.len()
                    ),
                })
            }
        };
        for j in (0..kept).filter(|&j| alive[j]) {
            if !c[j].is_finite() {
                return Err(EnvError::NonFinite {
                    what: "cost",
                    method: "step",
                    rollout: first + j,
                    step: t,
                    value: c[j],
                });
            }
            let log_pi = match req.entropy {
                EntropyMode::Sampled => {
                    let zz: f64 = (0..k).map(|i| Z[(i, j)] * Z[(i, j)]).sum();
                    -0.5 * (k as f64 * log2pi + log_det(j) + zz)
                }
                EntropyMode::Exact => -0.5 * (k as f64 * (1.0 + log2pi) + log_det(j)),
            };
            costs[j] += disc * (c[j] + req.objective.tau * log_pi);
        }
        let going: Vec<bool> = (0..kept).map(|j| alive[j] && !ended[j]).collect();
        if let Some((j, value)) = non_finite_state(Xn.as_ref(), &going) {
            return Err(EnvError::NonFinite {
                what: "state",
                method: "step",
                rollout: first + j,
                step: t,
                value,
            });
        }
        if req.want_transitions {
            if everyone && !ended.iter().any(|&e| e) {
                out.transitions.push((X.clone(), U, c.clone(), Xn.clone()));
            } else if going.iter().any(|&g| g) {
                let cs = (0..kept).filter(|&j| going[j]).map(|j| c[j]).collect();
                out.transitions.push((
                    columns(X.as_ref(), &going),
                    columns(U.as_ref(), &going),
                    cs,
                    columns(Xn.as_ref(), &going),
                ));
            }
        }
        alive = going;
        std::mem::swap(&mut X, &mut Xn);
        disc *= req.objective.gamma;
        if let Some((U_next, Z_next)) = Z_next {
            (U_draws, Z) = (Some(U_next), Z_next);
        }
    }
    out.costs.extend_from_slice(&costs);
    Ok(())
}

/// The linear system of a [`LinearSystem`] stepped in plain code: `x_0 = chol(D0) z`,
/// `x' = A x + B u + W^{1/2} z'`, costs `x^T Q x + u^T R u`, with `z, z'` from ChaCha8
/// stream 1 of the reset's seed.
pub struct ReferenceSimulator {
    system: LinearSystem,
    W_sqrt: Mat<f64>,
    rng: ChaCha8Rng,
    samples: u64,
}

impl ReferenceSimulator {
    /// The reference simulator of `system`.
    pub fn new(system: LinearSystem) -> Result<Self, SystemError> {
        let W_sqrt = system.W_sqrt()?;
        Ok(Self {
            system,
            W_sqrt,
            rng: ChaCha8Rng::seed_from_u64(0),
            samples: 0,
        })
    }
}

/// `diag(X^T M X)`.
fn quadratic_forms(M: MatRef<'_, f64>, X: MatRef<'_, f64>) -> Vec<f64> {
    let MX = M * X;
    (0..X.ncols())
        .map(|j| (0..X.nrows()).map(|i| X[(i, j)] * MX[(i, j)]).sum())
        .collect()
}

impl Environment for ReferenceSimulator {
    fn state_dim(&self) -> usize {
        self.system.n()
    }

    fn action_dim(&self) -> usize {
        self.system.k()
    }

    fn reset(&mut self, m: usize, seed: u64) -> Result<Mat<f64>, EnvError> {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.rng.set_stream(1);
        let Z = normals(&mut self.rng, self.system.n(), m);
        Ok(&self.system.D0_chol * Z)
    }

    fn step(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
    ) -> Result<(Mat<f64>, Vec<f64>), EnvError> {
        let s = &self.system;
        let noise = normals(&mut self.rng, s.n(), X.ncols());
        let mut Xn = &self.W_sqrt * noise;
        faer::linalg::matmul::matmul(
            Xn.as_mut(),
            Accum::Add,
            s.A.as_ref(),
            X,
            1.0,
            faer::Par::Seq,
        );
        faer::linalg::matmul::matmul(
            Xn.as_mut(),
            Accum::Add,
            s.B.as_ref(),
            U,
            1.0,
            faer::Par::Seq,
        );
        let (xQx, uRu) = (
            quadratic_forms(s.Q.as_ref(), X),
            quadratic_forms(s.R.as_ref(), U),
        );
        self.samples += X.ncols() as u64;
        Ok((Xn, xQx.iter().zip(&uRu).map(|(a, b)| a + b).collect()))
    }

    fn samples(&self) -> u64 {
        self.samples
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::Factors;
    use crate::kernels::column;
    use faer::reborrow::ReborrowMut;
    use faer::MatMut;

    /// `u_j = L_p z_j - K_p x_j` with `p = min(j, rollouts - 1)` (columns past the last policy,
    /// the padding of a fixed batch, reuse it). Each entry is the sum, from `0` and in this
    /// order, of `z_l L_p[i, l]` over the columns `l` of `L_p` and then of `(-x_c) K_p[i, c]`
    /// over the columns `c` of `K_p`, one product and one addition at a time (no fused
    /// multiply–add): the draws' part ([`action_sums`] from zero), then the states' part
    /// added to it (the draws' part can be summed before the states are known, while the
    /// environment computes them).
    fn per_rollout_actions(
        Ks: &Packed,
        Ls: &Packed,
        X: MatRef<'_, f64>,
        Z: MatRef<'_, f64>,
        mut U: MatMut<'_, f64>,
    ) {
        action_sums(Ls, Z, 1.0, U.rb_mut(), false);
        action_sums(Ks, X, -1.0, U, true);
    }

    /// The actions as the plain loop writes them: each entry from 0, `z_l L[i, l]` over `l`,
    /// then `(-x_c) K[i, c]` over `c`, a product and an addition at a time.
    fn plain(K: MatRef<'_, f64>, L: MatRef<'_, f64>, x: &[f64], z: &[f64]) -> Vec<f64> {
        let mut u = vec![0.0; K.nrows()];
        for (M, v, sign) in [(L, z, 1.0), (K, x, -1.0)] {
            for (l, &vl) in v.iter().enumerate() {
                let a = sign * vl;
                for (i, ui) in u.iter_mut().enumerate() {
                    *ui += a * M[(i, l)];
                }
            }
        }
        u
    }

    /// The grouped, blocked kernel gives the plain loop's bits for every shape of block
    /// and group (rows below, at and past a block; rollouts below and past a group; a
    /// shared factor and one each), and reuses the last policy for padding columns.
    #[test]
    fn per_rollout_actions_are_the_plain_loops_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for (n, k) in [(1, 1), (3, 2), (5, 8), (20, 10), (4, 17)] {
            for (m, policies) in [(1, 1), (5, 5), (9, 9), (7, 3)] {
                let Ks: Vec<Mat<f64>> = (0..policies).map(|_| normals(&mut rng, k, n)).collect();
                let Ls: Vec<Mat<f64>> = (0..policies)
                    .map(|_| {
                        let M = normals(&mut rng, k, k);
                        Mat::from_fn(k, k, |i, j| if j <= i { M[(i, j)] } else { 0.0 })
                    })
                    .collect();
                let (X, Z) = (normals(&mut rng, n, m), normals(&mut rng, k, m));
                for (shared_K, shared_L) in [(false, false), (true, false), (false, true)] {
                    let Kf = if shared_K {
                        Factors::Same(Ks[0].as_ref())
                    } else {
                        Factors::Each(&Ks)
                    };
                    let Lf = if shared_L {
                        Factors::Same(Ls[0].as_ref())
                    } else {
                        Factors::Each(&Ls)
                    };
                    let mut U = Mat::<f64>::zeros(k, m);
                    let (Kp, Lp) = (Packed::of(Kf), Packed::of(Lf));
                    per_rollout_actions(&Kp, &Lp, X.as_ref(), Z.as_ref(), U.as_mut());
                    for j in 0..m {
                        let p = j.min(policies - 1);
                        let K = Ks[if shared_K { 0 } else { p }].as_ref();
                        let L = Ls[if shared_L { 0 } else { p }].as_ref();
                        let want = plain(K, L, column(X.as_ref(), j), column(Z.as_ref(), j));
                        for i in 0..k {
                            assert_eq!(
                                U[(i, j)].to_bits(),
                                want[i].to_bits(),
                                "n {n} k {k} m {m} entry ({i}, {j})"
                            );
                        }
                    }
                }
            }
        }
    }
}
