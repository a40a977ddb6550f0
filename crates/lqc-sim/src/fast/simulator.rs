//! The simulator: the linear system `x' = A x + B u + w`, `w ~ N(0, W)`, `x_0 ~ N(0, D0)`,
//! with stage cost `x^T Q x + u^T R u`, advancing m rollouts as one n×m state matrix.
//!
//! Per step (n states, k actions, m rollouts) it does `A X + B U` (`(n^2 + nk) m`
//! multiply-adds), the quadratic costs with ~3/4 of the flops of `Q X` and `R U` (see
//! [`QuadraticForm`]), and the noise: none for `W = 0`, a scale for `W = w I`, one product
//! with `W^{1/2}` otherwise. Its buffers are kept between steps.

use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Mat, MatMut, MatRef, Par};

use std::sync::atomic::{AtomicU64, Ordering};

use super::aligned::{AlignedProduct, StackedEdges, KERNEL_ROWS};
use super::lower::QuadraticForm;
use super::streams::{
    fill_normals, fill_normals_block, fill_scaled_normals_block, stream_rng, StreamRng, CHUNK,
};
use super::{split_columns, Part};
use crate::environment::{EnvError, Environment, RolloutRequest, RolloutStats};
use crate::kernels::{gemm_with, par};
use crate::system::{LinearSystem, SystemError};

/// The noise `w ~ N(0, W)` as it is applied.
enum Noise {
    /// `W = 0`.
    None,
    /// `W = w I`: `w = sqrt(w) z`.
    Scalar(f64),
    /// `w = W^{1/2} z` with the symmetric PSD square root (W may be singular).
    Root(AlignedProduct),
}

/// What a step needs to read: the model and its prepared forms.
struct Dynamics {
    n: usize,
    k: usize,
    A: AlignedProduct,
    B: AlignedProduct,
    noise: Noise,
    cost_Q: QuadraticForm,
    cost_R: QuadraticForm,
    /// The edge rows (see [`super::aligned`]) of `A X` with those of `T_Q X`, and of
    /// `B U` with those of `T_R U`: one 8-row product each at n = 100, k = 50.
    edges_X: Option<StackedEdges>,
    edges_U: Option<StackedEdges>,
}

/// The linear system `x' = A x + B u + w`, `w ~ N(0, W)`, `x_0 ~ N(0, D0)`, with stage
/// cost `x^T Q x + u^T R u`. The problem is private: a learner holding a `Simulator`
/// through `&mut dyn Environment` cannot read it.
///
/// A step runs on column blocks of the rollouts, one block a thread with sequential
/// kernels (one fork-join a step instead of one a kernel); blocks start on chunk
/// boundaries so each chunk keeps its random stream whatever the number of threads.
pub struct Simulator {
    dynamics: Dynamics,
    d0_chol: Mat<f64>,
    rngs: Vec<StreamRng>,
    /// The number of rollouts the last reset started (`None` before any).
    batch: Option<usize>,
    samples: AtomicU64,
    scratch: Scratch,
}

/// Buffers of a step, kept between steps: `T_Q X` (n×m), `T_R U` (k×m), the noise draws
/// for `W^{1/2} z` (n×m; 0×m for `W = 0` and `W = w I`, whose draws go straight into the
/// next states), the edge rows of the products (8×m, see
/// [`super::aligned`]).
struct Scratch {
    x: Mat<f64>,
    u: Mat<f64>,
    draws: Mat<f64>,
    edge: Mat<f64>,
}

impl Scratch {
    /// No buffers yet: the first step sizes them.
    fn empty() -> Self {
        Self {
            x: Mat::zeros(0, 0),
            u: Mat::zeros(0, 0),
            draws: Mat::zeros(0, 0),
            edge: Mat::zeros(0, 0),
        }
    }
}

/// The mutable parts of one column block of a step.
#[allow(non_snake_case)]
struct StepBlock<'a> {
    X: MatRef<'a, f64>,
    U: MatRef<'a, f64>,
    X_next: MatMut<'a, f64>,
    costs: &'a mut [f64],
    scratch_x: MatMut<'a, f64>,
    scratch_u: MatMut<'a, f64>,
    draws: MatMut<'a, f64>,
    edge: MatMut<'a, f64>,
    rngs: &'a mut [StreamRng],
}

impl<'a> StepBlock<'a> {
    /// Split at column `at` (a multiple of [`CHUNK`]).
    fn split(self, at: usize) -> (Self, Self) {
        let (X0, X1) = self.X.split_at_col(at);
        let (U0, U1) = self.U.split_at_col(at);
        let (N0, N1) = self.X_next.split_at_col_mut(at);
        let (c0, c1) = self.costs.split_at_mut(at);
        let (sx0, sx1) = self.scratch_x.split_at_col_mut(at);
        let (su0, su1) = self.scratch_u.split_at_col_mut(at);
        let (d0, d1) = self.draws.split_at_col_mut(at);
        let (e0, e1) = self.edge.split_at_col_mut(at);
        let (r0, r1) = self.rngs.split_at_mut(at / CHUNK);
        (
            StepBlock {
                X: X0,
                U: U0,
                X_next: N0,
                costs: c0,
                scratch_x: sx0,
                scratch_u: su0,
                draws: d0,
                edge: e0,
                rngs: r0,
            },
            StepBlock {
                X: X1,
                U: U1,
                X_next: N1,
                costs: c1,
                scratch_x: sx1,
                scratch_u: su1,
                draws: d1,
                edge: e1,
                rngs: r1,
            },
        )
    }
}

impl Dynamics {
    /// Costs and next states of the rollouts `X` (n×m) with `rngs` their chunks' streams,
    /// in `scratch` (resized to m columns if needed), split across `threads`.
    #[allow(non_snake_case, clippy::too_many_arguments)]
    fn step(
        &self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
        X_next: MatMut<'_, f64>,
        costs: &mut [f64],
        scratch: &mut Scratch,
        rngs: &mut [StreamRng],
        threads: usize,
    ) {
        let (n, k, m) = (self.n, self.k, X.ncols());
        let noise_rows = if matches!(self.noise, Noise::Root(_)) {
            n
        } else {
            0
        };
        ensure_shape(&mut scratch.x, n, m);
        ensure_shape(&mut scratch.u, k, m);
        ensure_shape(&mut scratch.draws, noise_rows, m);
        ensure_shape(&mut scratch.edge, self.edge_rows(), m);
        let block = StepBlock {
            X,
            U,
            X_next,
            costs,
            scratch_x: scratch.x.as_mut(),
            scratch_u: scratch.u.as_mut(),
            draws: scratch.draws.as_mut(),
            edge: scratch.edge.as_mut(),
            rngs,
        };
        self.step_block(block, m, threads);
    }

    /// Costs and next states of a block: split across threads, then sequential kernels.
    #[allow(non_snake_case)]
    fn step_block(&self, mut b: StepBlock<'_>, m_total: usize, threads: usize) {
        if let Some(at) = split_columns(b.X.ncols(), m_total, threads, b.X.nrows()) {
            let (l, r) = b.split(at);
            rayon::join(
                || self.step_block(l, m_total, threads),
                || self.step_block(r, m_total, threads),
            );
            return;
        }
        let seq = Par::Seq;
        b.costs.iter_mut().for_each(|c| *c = 0.0);
        let (edge, next) = (&mut b.edge, &mut b.X_next);
        let (TQX, TRU) = (&mut b.scratch_x, &mut b.scratch_u);
        // The noise first, written into the next states (w = sqrt(w) z as it is drawn, or
        // W^{1/2} z), so that A X and B U add onto it (no pass of its own).
        let accum_A = match &self.noise {
            Noise::None => Accum::Replace,
            Noise::Scalar(s) => {
                fill_scaled_normals_block(next.rb_mut(), *s, b.rngs);
                Accum::Add
            }
            Noise::Root(Wh) => {
                fill_normals_block(b.draws.rb_mut(), b.rngs);
                Wh.mul_into(
                    next.rb_mut(),
                    Accum::Replace,
                    b.draws.rb(),
                    1.0,
                    seq,
                    edge.rb_mut(),
                );
                Accum::Add
            }
        };
        // The products with X: A X into the next states, T_Q X for x^T Q x.
        self.A
            .mul_aligned_into(next.rb_mut(), accum_A, b.X, 1.0, seq);
        self.cost_Q
            .factor()
            .mul_aligned_into(TQX.rb_mut(), b.X, seq);
        if let Some(stack) = &self.edges_X {
            let dsts = [(next.rb_mut(), accum_A), (TQX.rb_mut(), Accum::Replace)];
            stack.mul_into(dsts, b.X, seq, edge.rb_mut());
        }
        self.cost_Q.add_from_product(b.X, TQX.as_ref(), b.costs);
        // The products with U: B U added to the next states, T_R U for u^T R u.
        self.B
            .mul_aligned_into(next.rb_mut(), Accum::Add, b.U, 1.0, seq);
        self.cost_R
            .factor()
            .mul_aligned_into(TRU.rb_mut(), b.U, seq);
        if let Some(stack) = &self.edges_U {
            let dsts = [(next.rb_mut(), Accum::Add), (TRU.rb_mut(), Accum::Replace)];
            stack.mul_into(dsts, b.U, seq, edge.rb_mut());
        }
        self.cost_R.add_from_product(b.U, TRU.as_ref(), b.costs);
    }
}

impl Dynamics {
    /// Rows of the edge scratch: the tallest stacked edge product, and 8 for `W^{1/2}`.
    fn edge_rows(&self) -> usize {
        [&self.edges_X, &self.edges_U]
            .iter()
            .filter_map(|e| e.as_ref().map(StackedEdges::height))
            .fold(KERNEL_ROWS, usize::max)
    }
}

/// Resize `m` to `rows × cols` if it is not already (contents unspecified after).
fn ensure_shape(m: &mut Mat<f64>, rows: usize, cols: usize) {
    if m.nrows() != rows || m.ncols() != cols {
        *m = Mat::zeros(rows, cols);
    }
}

impl Simulator {
    /// The fast simulator of `system`.
    pub fn new(system: LinearSystem) -> Result<Self, SystemError> {
        let n = system.n();
        let W = system.W.as_ref();
        let is_zero = (0..n).all(|j| (0..n).all(|i| W[(i, j)] == 0.0));
        let w0 = W[(0, 0)];
        let is_scalar = (0..n).all(|j| (0..n).all(|i| W[(i, j)] == if i == j { w0 } else { 0.0 }));
        let noise = if is_zero {
            Noise::None
        } else if is_scalar {
            Noise::Scalar(w0.sqrt())
        } else {
            Noise::Root(AlignedProduct::new(system.W_sqrt()?.as_ref()))
        };
        let (cost_Q, cost_R) = (
            QuadraticForm::new(system.Q.as_ref()),
            QuadraticForm::new(system.R.as_ref()),
        );
        let (A, B) = (
            AlignedProduct::new(system.A.as_ref()),
            AlignedProduct::new(system.B.as_ref()),
        );
        let edges_X = StackedEdges::new([A.edge(), cost_Q.factor().edge()]);
        let edges_U = StackedEdges::new([B.edge(), cost_R.factor().edge()]);
        Ok(Self {
            dynamics: Dynamics {
                cost_Q,
                cost_R,
                A,
                B,
                edges_X,
                edges_U,
                n,
                k: system.k(),
                noise,
            },
            d0_chol: system.D0_chol,
            rngs: Vec::new(),
            batch: None,
            samples: AtomicU64::new(0),
            scratch: Scratch::empty(),
        })
    }

    /// Split the rollouts started by the last reset into independent parts, consecutive
    /// column blocks of the given `widths` (each a multiple of [`CHUNK`] but the last;
    /// they sum to the batch size). Each part steps only its own rollouts, with their own
    /// random streams, exactly as stepping the whole batch would. `None` when the widths
    /// do not fit the batch.
    pub(crate) fn split(&mut self, widths: &[usize]) -> Option<Vec<SimulatorPart<'_>>> {
        let chunks_whole = widths.iter().rev().skip(1).all(|w| w % CHUNK == 0);
        let m: usize = widths.iter().sum();
        if !chunks_whole || m.div_ceil(CHUNK) != self.rngs.len() {
            return None;
        }
        let (dynamics, samples) = (&self.dynamics, &self.samples);
        let mut rngs = self.rngs.as_mut_slice();
        let mut parts = Vec::with_capacity(widths.len());
        for &w in widths {
            let (mine, rest) = std::mem::take(&mut rngs).split_at_mut(w.div_ceil(CHUNK));
            rngs = rest;
            parts.push(SimulatorPart {
                dynamics,
                samples,
                rngs: mine,
                scratch: Scratch::empty(),
            });
        }
        Some(parts)
    }
}

impl Simulator {
    /// Initial states of `m` rollouts (`chol(D0) z`), and the noise streams of the chunks
    /// of this batch (odd streams of `seed`: environment; even ones are the learner's).
    pub(crate) fn initial_states(&mut self, m: usize, seed: u64) -> Mat<f64> {
        self.batch = Some(m);
        let chunks = m.div_ceil(CHUNK);
        self.rngs = (0..chunks)
            .map(|c| stream_rng(seed, 2 * c as u64 + 1))
            .collect();
        let mut Z = Mat::<f64>::zeros(self.dynamics.n, m);
        fill_normals(&mut Z, &mut self.rngs);
        let mut X = Mat::<f64>::zeros(self.dynamics.n, m);
        gemm_with(
            X.as_mut(),
            Accum::Replace,
            self.d0_chol.as_ref(),
            Z.as_ref(),
            1.0,
            par(),
        );
        X
    }

    /// One step of the whole batch into `X_next` and `costs`, on every thread of the pool.
    #[allow(non_snake_case)]
    pub(crate) fn advance(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
        X_next: MatMut<'_, f64>,
        costs: &mut [f64],
    ) {
        let m = X.ncols();
        self.dynamics.step(
            X,
            U,
            X_next,
            costs,
            &mut self.scratch,
            &mut self.rngs,
            crate::kernels::threads(),
        );
        self.samples.fetch_add(m as u64, Ordering::Relaxed);
    }
}

impl Simulator {
    /// A step's batch must be the one the last reset started: its random streams are that
    /// batch's. A step before any reset, or of another number of rollouts, or with `X`
    /// or `U` of the wrong shape, is an error that says what to do (not a panic).
    #[allow(non_snake_case)]
    fn check_step(&self, X: MatRef<'_, f64>, U: MatRef<'_, f64>) -> Result<(), EnvError> {
        let (n, k, m) = (self.dynamics.n, self.dynamics.k, X.ncols());
        let fail = |message: String| {
            Err(EnvError::Failed {
                method: "step",
                message,
            })
        };
        if X.nrows() != n || U.nrows() != k || U.ncols() != m {
            return fail(format!(
                "X is {}×{} and U {}×{}; expected n×m = {n}×{m} and k×m = {k}×{m}",
                X.nrows(),
                X.ncols(),
                U.nrows(),
                U.ncols()
            ));
        }
        let started = self.batch;
        match started {
            None => fail("step before reset: call reset(m, seed) first".into()),
            Some(b) if b != m => fail(format!(
                "stepping {m} rollouts, but the last reset started {b}: reset(m, seed) with the batch you step"
            )),
            Some(_) => Ok(()),
        }
    }
}

/// The built-in linear system never fails on a batch it started: a step before `reset`,
/// or of another batch, is an [`EnvError`].
impl Environment for Simulator {
    fn state_dim(&self) -> usize {
        self.dynamics.n
    }

    fn action_dim(&self) -> usize {
        self.dynamics.k
    }

    fn reset(&mut self, m: usize, seed: u64) -> Result<Mat<f64>, EnvError> {
        Ok(self.initial_states(m, seed))
    }

    #[allow(non_snake_case)]
    fn step(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
    ) -> Result<(Mat<f64>, Vec<f64>), EnvError> {
        self.check_step(X, U)?;
        let mut Xn = Mat::<f64>::zeros(X.nrows(), X.ncols());
        let mut costs = vec![0.0; X.ncols()];
        self.advance(X, U, Xn.as_mut(), &mut costs);
        Ok((Xn, costs))
    }

    #[allow(non_snake_case)]
    fn step_into(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
        X_next: MatMut<'_, f64>,
        costs: &mut [f64],
    ) -> Result<(), EnvError> {
        self.check_step(X, U)?;
        self.advance(X, U, X_next, costs);
        Ok(())
    }

    fn samples(&self) -> u64 {
        self.samples.load(Ordering::Relaxed)
    }

    fn rollout(&mut self, request: &RolloutRequest<'_>) -> Result<RolloutStats, EnvError> {
        Ok(super::rollout::rollout(self, request))
    }
}

/// A block of a [`Simulator`]'s rollouts with their random streams (see
/// [`Simulator::split`]); its steps run sequentially on the calling thread.
pub(crate) struct SimulatorPart<'a> {
    dynamics: &'a Dynamics,
    samples: &'a AtomicU64,
    rngs: &'a mut [StreamRng],
    scratch: Scratch,
}

impl Part for SimulatorPart<'_> {
    #[allow(non_snake_case)]
    fn step_into(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
        X_next: MatMut<'_, f64>,
        costs: &mut [f64],
    ) {
        let m = X.ncols();
        let (scratch, rngs) = (&mut self.scratch, &mut *self.rngs);
        self.dynamics.step(X, U, X_next, costs, scratch, rngs, 1);
        self.samples.fetch_add(m as u64, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::test_matrix as matrix;

    /// Without noise, a step is `A X + B U` with costs `diag(X^T Q X + U^T R U)`, on
    /// sizes with and without edge rows (n, k not multiples of 8), a diagonal `Q`, and on
    /// the whole batch split across threads.
    #[test]
    #[allow(non_snake_case)]
    fn a_noiseless_step_is_the_linear_system_and_its_quadratic_cost() {
        for (n, k, m, diagonal_Q) in [
            (100, 50, 400, false),
            (13, 3, 9, true),
            (16, 8, 40, false),
            (3, 2, 5, false),
        ] {
            let A = matrix(n, n, 1) * faer::Scale(0.3);
            let B = matrix(n, k, 2);
            let G = matrix(n, n, 3);
            let Q = if diagonal_Q {
                Mat::from_fn(n, n, |i, j| if i == j { 1.0 + i as f64 } else { 0.0 })
            } else {
                G.transpose() * &G
            };
            let H = matrix(k, k, 4);
            let R = H.transpose() * &H + Mat::<f64>::identity(k, k);
            let (W, D0) = (Mat::zeros(n, n), Mat::identity(n, n));
            let p = LinearSystem::new(
                A.as_ref(),
                B.as_ref(),
                Q.as_ref(),
                R.as_ref(),
                W.as_ref(),
                D0.as_ref(),
            )
            .unwrap();
            let mut env = Simulator::new(p).unwrap();
            let X = env.reset(m, 1).unwrap();
            let U = matrix(k, m, 5);
            let (Xn, costs) = env.step(X.as_ref(), U.as_ref()).unwrap();
            let want = &A * &X + &B * &U;
            assert!(
                (&Xn - &want).norm_max() <= 1e-12 * want.norm_max(),
                "n {n} k {k}: next states"
            );
            let (xQx, uRu) = (X.transpose() * &Q * &X, U.transpose() * &R * &U);
            for j in 0..m {
                let c = xQx[(j, j)] + uRu[(j, j)];
                assert!(
                    (costs[j] - c).abs() <= 1e-12 * c.abs(),
                    "n {n} k {k}: cost {j}"
                );
            }
        }
    }

    /// With a general `W` (applied through `W^{1/2}`), `x' - A x - B u` is `N(0, W)`:
    /// its sample mean and covariance over 20000 rollouts within 5 standard errors
    /// (n = 10 has edge rows).
    #[test]
    #[allow(non_snake_case)]
    fn a_general_noise_covariance_is_applied_through_its_square_root() {
        let (n, k, m) = (10, 3, 20_000);
        let A = matrix(n, n, 1) * faer::Scale(0.3);
        let B = matrix(n, k, 2);
        let G = matrix(n, n, 3);
        let W = G.transpose() * &G * faer::Scale(0.1);
        let (Q, R, D0) = (
            Mat::identity(n, n),
            Mat::identity(k, k),
            Mat::identity(n, n),
        );
        let p = LinearSystem::new(
            A.as_ref(),
            B.as_ref(),
            Q.as_ref(),
            R.as_ref(),
            W.as_ref(),
            D0.as_ref(),
        )
        .unwrap();
        let mut env = Simulator::new(p).unwrap();
        let X = env.reset(m, 2).unwrap();
        let U = matrix(k, m, 5);
        let (Xn, _) = env.step(X.as_ref(), U.as_ref()).unwrap();
        let noise = &Xn - (&A * &X + &B * &U);
        let cov = &noise * noise.transpose() * faer::Scale(1.0 / m as f64);
        for i in 0..n {
            let mean = (0..m).map(|j| noise[(i, j)]).sum::<f64>() / m as f64;
            assert!(
                mean.abs() < 5.0 * (W[(i, i)] / m as f64).sqrt(),
                "mean {i}: {mean}"
            );
            for j in 0..n {
                let se = ((W[(i, i)] * W[(j, j)] + W[(i, j)].powi(2)) / m as f64).sqrt();
                let err = (cov[(i, j)] - W[(i, j)]).abs();
                assert!(
                    err < 5.0 * se,
                    "cov ({i}, {j}): {} against {}",
                    cov[(i, j)],
                    W[(i, j)]
                );
            }
        }
    }
}
