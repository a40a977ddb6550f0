//! The environment interface and the simulator that implements it.

use faer::{Mat, MatRef};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::linalg::{cholesky_lower, eigenvalues_sym, mul};
use crate::problem::Lqc;

/// What is being minimized: `E sum_t gamma^t (c(x_t, u_t) + tau log pi(u_t|x_t))`.
/// The learner knows these (they define its objective), not the dynamics or `Q, R`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Objective {
    /// Discount factor.
    pub gamma: f64,
    /// Entropy weight.
    pub tau: f64,
}

/// An environment with state dimension n and action dimension k, advancing m
/// rollouts at once (states are the columns of an n×m matrix).
pub trait Environment: Send {
    /// State dimension n.
    fn state_dim(&self) -> usize;
    /// Action dimension k.
    fn action_dim(&self) -> usize;
    /// Start `m` rollouts: initial states (n×m) drawn from the initial distribution; the
    /// environment's noise for these rollouts comes from streams seeded by `seed`.
    fn reset(&mut self, m: usize, seed: u64) -> Mat<f64>;
    /// Apply actions `U` (k×m) in states `X` (n×m): next states and each rollout's
    /// stage cost `x^T Q x + u^T R u` (the entropy term is the learner's own).
    fn step(&mut self, X: MatRef<'_, f64>, U: MatRef<'_, f64>) -> (Mat<f64>, Vec<f64>);
    /// State-steps simulated so far (rollouts × steps).
    fn samples(&self) -> u64;
}

/// The linear system `x' = A x + B u + w`, `w ~ N(0, W)`, `x_0 ~ N(0, D0)`, with stage
/// cost `x^T Q x + u^T R u`. The problem is private: a learner holding a `Simulator`
/// through `&mut dyn Environment` cannot read it.
pub struct Simulator {
    problem: Lqc,
    /// `W^{1/2}` (symmetric square root; W may be singular), or `None` when `W = 0`.
    w_half: Option<Mat<f64>>,
    /// `W = w I` exactly: scale instead of multiply.
    w_scalar: Option<f64>,
    d0_chol: Mat<f64>,
    rngs: Vec<ChaCha8Rng>,
    samples: u64,
}

/// Symmetric PSD square root via the eigendecomposition.
#[allow(non_snake_case)]
fn psd_sqrt(W: MatRef<'_, f64>) -> Mat<f64> {
    let eig = W
        .self_adjoint_eigen(faer::Side::Lower)
        .expect("W is symmetric");
    let (U, s) = (eig.U(), eig.S().column_vector());
    let n = W.nrows();
    let US = Mat::from_fn(n, n, |i, j| U[(i, j)] * s[j].max(0.0).sqrt());
    mul(US.as_ref(), U.transpose())
}

impl Simulator {
    /// A simulator of `problem`.
    #[allow(non_snake_case)]
    pub fn new(problem: Lqc) -> Self {
        let n = problem.n();
        let W = problem.W();
        let is_zero = (0..n).all(|j| (0..n).all(|i| W[(i, j)] == 0.0));
        let w0 = W[(0, 0)];
        let is_scalar = (0..n).all(|j| (0..n).all(|i| W[(i, j)] == if i == j { w0 } else { 0.0 }));
        let d0_chol = cholesky_lower(problem.D0()).expect("D0 is PD by construction");
        let (w_half, w_scalar) = if is_zero {
            (None, None)
        } else if is_scalar {
            (None, Some(w0.sqrt()))
        } else {
            let _ = eigenvalues_sym(W);
            (Some(psd_sqrt(W)), None)
        };
        Self {
            problem,
            w_half,
            w_scalar,
            d0_chol,
            rngs: Vec::new(),
            samples: 0,
        }
    }
}

/// Fill `Z` (r×m) with standard normals, column chunk `c` from `rngs[c]`, in parallel.
pub(crate) fn fill_normals(Z: &mut Mat<f64>, rngs: &mut [ChaCha8Rng]) {
    use rand::Rng;
    use rand_distr::StandardNormal;
    let r = Z.nrows();
    let m = Z.ncols();
    let chunk = super::rollout::CHUNK;
    // Columns are contiguous in faer's column-major storage; hand out column chunks.
    let mut cols: Vec<faer::MatMut<'_, f64>> = Vec::new();
    let mut rest = Z.as_mut();
    let mut start = 0;
    while start < m {
        let w = chunk.min(m - start);
        let (left, right) = rest.split_at_col_mut(w);
        cols.push(left);
        rest = right;
        start += w;
    }
    let fill = |(mut block, rng): (faer::MatMut<'_, f64>, &mut ChaCha8Rng)| {
        for j in 0..block.ncols() {
            for i in 0..r {
                block[(i, j)] = rng.sample(StandardNormal);
            }
        }
    };
    // Same streams either way: parallel only when the batch is large enough to pay for it.
    if r * m >= 1 << 14 {
        cols.into_par_iter().zip(rngs.par_iter_mut()).for_each(fill);
    } else {
        cols.into_iter().zip(rngs.iter_mut()).for_each(fill);
    }
}

impl Environment for Simulator {
    fn state_dim(&self) -> usize {
        self.problem.n()
    }

    fn action_dim(&self) -> usize {
        self.problem.k()
    }

    fn reset(&mut self, m: usize, seed: u64) -> Mat<f64> {
        let chunks = m.div_ceil(super::rollout::CHUNK);
        self.rngs = (0..chunks)
            .map(|c| {
                let mut r = ChaCha8Rng::seed_from_u64(seed);
                r.set_stream(2 * c as u64 + 1); // odd streams: environment; even: learner
                r
            })
            .collect();
        let mut Z = Mat::<f64>::zeros(self.problem.n(), m);
        fill_normals(&mut Z, &mut self.rngs);
        mul(self.d0_chol.as_ref(), Z.as_ref())
    }

    #[allow(non_snake_case)]
    fn step(&mut self, X: MatRef<'_, f64>, U: MatRef<'_, f64>) -> (Mat<f64>, Vec<f64>) {
        let p = &self.problem;
        let (n, m) = (p.n(), X.ncols());
        // Stage costs x^T Q x + u^T R u, column by column.
        let QX = mul(p.Q(), X);
        let RU = mul(p.R(), U);
        let costs: Vec<f64> = (0..m)
            .map(|j| {
                let (x, qx, u, ru) = (X.col(j), QX.col(j), U.col(j), RU.col(j));
                let a: f64 = (0..n).map(|i| x[i] * qx[i]).sum();
                let b: f64 = (0..U.nrows()).map(|i| u[i] * ru[i]).sum();
                a + b
            })
            .collect();
        let mut Xn = mul(p.A(), X);
        crate::linalg::gemm(Xn.as_mut(), faer::Accum::Add, p.B(), U, 1.0);
        if self.w_half.is_some() || self.w_scalar.is_some() {
            let mut Z = Mat::<f64>::zeros(n, m);
            fill_normals(&mut Z, &mut self.rngs);
            match (&self.w_half, self.w_scalar) {
                (_, Some(s)) => Xn += Z * faer::Scale(s),
                (Some(Wh), None) => {
                    crate::linalg::gemm(Xn.as_mut(), faer::Accum::Add, Wh.as_ref(), Z.as_ref(), 1.0)
                }
                (None, None) => {}
            }
        }
        self.samples += m as u64;
        (Xn, costs)
    }

    fn samples(&self) -> u64 {
        self.samples
    }
}
