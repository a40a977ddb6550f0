//! The reference engine: the rollout loop and the linear system in plain code (faer
//! products, `rand_distr` normals from ChaCha8 streams). It defines what the fast engine
//! computes; `tests/contract.rs` checks that the two agree.

use faer::{Accum, Mat, MatRef};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::environment::{EntropyMode, Environment, PolicyBatch, RolloutRequest, RolloutStats};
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

/// The rollout loop over any [`Environment`]: at every step the actions
/// `u_j = -K_j x_j + L_j z_j` (`z` from ChaCha8 stream 0 of the seed), the
/// environment's step, the discounted soft costs
/// `sum_t gamma^t (c_t + tau log pi(u_t|x_t))`, `S = (1/m) sum_j sum_t gamma^t x_t x_t^T`
/// and the transitions, as requested.
pub fn rollout<E: Environment + ?Sized>(env: &mut E, req: &RolloutRequest<'_>) -> RolloutStats {
    let m = req.rollouts;
    let mut X = env.reset(m, req.seed);
    let (n, k) = (X.nrows(), req.policies.action_dim());
    let mut rng = ChaCha8Rng::seed_from_u64(req.seed);
    rng.set_stream(0);
    let log_dets = req.policies.log_dets();
    let log2pi = (2.0 * std::f64::consts::PI).ln();
    let (mut costs, mut transitions) = (vec![0.0; m], Vec::new());
    let mut S = req.want_S.then(|| Mat::<f64>::zeros(n, n));
    let (mut Xn, mut c, mut disc) = (Mat::<f64>::zeros(n, m), vec![0.0; m], 1.0);
    for _ in 0..req.horizon {
        if crate::interrupt::requested() {
            break;
        }
        let Z = normals(&mut rng, k, m);
        let U = match req.policies {
            PolicyBatch::Shared { K, L } => L * &Z - K * &X,
            PolicyBatch::PerRollout { Ks, Ls } => Mat::from_fn(k, m, |i, j| {
                let u = &Ls[j] * Z.col(j) - &Ks[j] * X.col(j);
                u[i]
            }),
        };
        if let Some(S) = S.as_mut() {
            *S += &X * X.transpose() * faer::Scale(disc / m as f64);
        }
        env.step_into(X.as_ref(), U.as_ref(), Xn.as_mut(), &mut c);
        for j in 0..m {
            let log_det = log_dets[if log_dets.len() == 1 { 0 } else { j }];
            let log_pi = match req.entropy {
                EntropyMode::Sampled => {
                    let zz: f64 = (0..k).map(|i| Z[(i, j)] * Z[(i, j)]).sum();
                    -0.5 * (k as f64 * log2pi + log_det + zz)
                }
                EntropyMode::Exact => -0.5 * (k as f64 * (1.0 + log2pi) + log_det),
            };
            costs[j] += disc * (c[j] + req.objective.tau * log_pi);
        }
        if req.want_transitions {
            transitions.push((X.clone(), U, c.clone(), Xn.clone()));
        }
        std::mem::swap(&mut X, &mut Xn);
        disc *= req.objective.gamma;
    }
    RolloutStats {
        costs,
        S,
        transitions,
    }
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

    fn reset(&mut self, m: usize, seed: u64) -> Mat<f64> {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.rng.set_stream(1);
        let Z = normals(&mut self.rng, self.system.n(), m);
        &self.system.D0_chol * Z
    }

    fn step(&mut self, X: MatRef<'_, f64>, U: MatRef<'_, f64>) -> (Mat<f64>, Vec<f64>) {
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
        (Xn, xQx.iter().zip(&uRu).map(|(a, b)| a + b).collect())
    }

    fn samples(&self) -> u64 {
        self.samples
    }
}
