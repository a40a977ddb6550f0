//! LSTD-Q: least-squares temporal differences for the quadratic Q-function of a
//! Gaussian policy (beyond the paper; NOTES.md, "model-free IPO").
//!
//! For `pi = N(-K x, Sigma)` the soft Q-function is exactly quadratic:
//! `Q_K(x, u) = z^T Theta z + c`, `z = [x; u]`,
//! `Theta = [[Q + gamma A^T P_K A, gamma A^T P_K B], [gamma B^T P_K A, R + gamma B^T P_K B]]`.
//! Features: the `d(d+1)/2` products `z_i z_j` (`i <= j`, `d = n + k`) and a constant.
//! The TD equation uses the *expected* next features under `u' ~ pi(.|x')`
//! (`E[z'z'^T] = [[x'x'^T, -x'x'^T K^T], [-K x'x'^T, K x'x'^T K^T + Sigma]]`) and the exact
//! entropy mean `l = E log pi = -1/2 (k + log((2 pi)^k det Sigma))`:
//! `theta^T phi(z_t) = c_t + gamma (theta^T phibar(x_{t+1}) + tau l)`.
//! Normal equations `sum_t phi_t (phi_t - gamma phibar_{t+1})^T theta = sum_t phi_t (c_t + gamma tau l)`,
//! solved by LU. With `N` transitions the error is `O(1/sqrt(N))`; noise-free dynamics
//! (`W = 0`) recover `Theta` exactly once the features are excited.
//!
//! Cost: `D = (n+k)(n+k+1)/2 + 1` features; accumulating the normal equations is `N D^2`
//! multiply-adds (done as products, blocks of 256 transitions), the solve `2/3 D^3`; at
//! n + k = 150 (D = 11326) the D×D system alone is 1 GB (timings: BENCHMARKS.md).

use faer::{Accum, Mat, MatRef};

use lqc_sim::kernels::{column, column_mut};

use super::{CancelToken, Objective, Transition};
use crate::error::AlgorithmError;
use crate::linalg::{gemm, logdet_spd};

/// An estimated quadratic Q-function `z^T Theta z + c`.
#[allow(non_snake_case)]
#[derive(Clone, Debug)]
pub struct QFunction {
    /// `Theta` ((n+k)×(n+k), symmetric).
    pub Theta: Mat<f64>,
    /// The constant `c`.
    pub c: f64,
    /// State dimension n.
    pub n: usize,
}

#[allow(non_snake_case)]
impl QFunction {
    /// The Q-function of the solution `theta` of the normal equations: the `d(d+1)/2`
    /// coefficients of `z_a z_b` (`a <= b`, `d = n + k`) fill `Theta` symmetrically (the
    /// features double the off-diagonal products), the last one is `c`.
    pub(crate) fn from_solution(theta: &Mat<f64>, d: usize, n: usize) -> Self {
        let mut Theta = Mat::<f64>::zeros(d, d);
        let mut p = 0;
        for a in 0..d {
            for bb in a..d {
                Theta[(a, bb)] = theta[(p, 0)];
                Theta[(bb, a)] = theta[(p, 0)];
                p += 1;
            }
        }
        Self {
            Theta,
            c: theta[(p, 0)],
            n,
        }
    }

    /// `H_uu` (k×k): the estimate of `R + gamma B^T P_K B`.
    pub fn H_uu(&self) -> Mat<f64> {
        let d = self.Theta.nrows();
        self.Theta
            .as_ref()
            .submatrix(self.n, self.n, d - self.n, d - self.n)
            .to_owned()
    }
    /// `H_ux` (k×n): the estimate of `gamma B^T P_K A`.
    pub fn H_ux(&self) -> Mat<f64> {
        let d = self.Theta.nrows();
        self.Theta
            .as_ref()
            .submatrix(self.n, 0, d - self.n, self.n)
            .to_owned()
    }
}

fn features_of(Zc: &Mat<f64>, out: &mut [f64]) {
    let d = Zc.nrows();
    let mut p = 0;
    for i in 0..d {
        for j in i..d {
            out[p] = if i == j { Zc[(i, i)] } else { 2.0 * Zc[(i, j)] };
            p += 1;
        }
    }
    out[p] = 1.0;
}

/// `A += Phi Delta^T`, `b += Phi y` over the first `filled` transitions of a block (their
/// features `Phi`, `Delta = Phi - gamma Phibar` as columns, targets `y`).
#[allow(non_snake_case)]
fn accumulate(
    A: &mut Mat<f64>,
    b: &mut Mat<f64>,
    Phi: &Mat<f64>,
    Delta: &Mat<f64>,
    y: &Mat<f64>,
    filled: usize,
) {
    let P = Phi.as_ref().subcols(0, filled);
    let D = Delta.as_ref().subcols(0, filled);
    gemm(A.as_mut(), Accum::Add, P, D.transpose(), 1.0);
    gemm(
        b.as_mut(),
        Accum::Add,
        P,
        y.as_ref().subrows(0, filled),
        1.0,
    );
}

/// Estimate the Q-function of `(K, Sigma)` from transitions `(X_t, U_t, c_t, X_{t+1})`.
#[allow(non_snake_case)]
pub fn lstdq(
    transitions: &[Transition],
    K: MatRef<'_, f64>,
    Sigma: MatRef<'_, f64>,
    objective: Objective,
    cancel: &CancelToken,
) -> Result<QFunction, AlgorithmError> {
    let (k, n) = (K.nrows(), K.ncols());
    let d = n + k;
    let D = d * (d + 1) / 2 + 1;
    let g = objective.gamma;
    let logdet = logdet_spd(Sigma).ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
    let ell = -0.5 * (k as f64 * (1.0 + (2.0 * std::f64::consts::PI).ln()) + logdet);
    // The normal equations accumulate a block of transitions at a time as products:
    // `A += Phi (Phi - gamma Phibar)^T`, `b += Phi y` with the features of the block's
    // transitions as columns (D×BLOCK), instead of D^2 scalar updates a transition.
    const BLOCK: usize = 256;
    let mut A = Mat::<f64>::zeros(D, D);
    let mut b = Mat::<f64>::zeros(D, 1);
    let mut Phi = Mat::<f64>::zeros(D, BLOCK);
    let mut Delta = Mat::<f64>::zeros(D, BLOCK);
    let mut y = Mat::<f64>::zeros(BLOCK, 1);
    let mut phibar = vec![0.0; D];
    let mut zz = Mat::<f64>::zeros(d, d);
    let mut nz = Mat::<f64>::zeros(d, d);
    let mut filled = 0;
    for (X, U, c, Xn) in transitions {
        for j in 0..X.ncols() {
            // phi(z_t) with z = [x; u]
            for a in 0..d {
                let za = if a < n { X[(a, j)] } else { U[(a - n, j)] };
                for bb in a..d {
                    let zb = if bb < n { X[(bb, j)] } else { U[(bb - n, j)] };
                    zz[(a, bb)] = za * zb;
                }
            }
            let phi = column_mut(Phi.as_mut(), filled);
            features_of(&zz, phi);
            // E[z' z'^T] under u' ~ N(-K x', Sigma)
            let x: Vec<f64> = (0..n).map(|i| Xn[(i, j)]).collect();
            let kx: Vec<f64> = (0..k)
                .map(|i| -(0..n).map(|c| K[(i, c)] * x[c]).sum::<f64>())
                .collect();
            for a in 0..d {
                for bb in a..d {
                    nz[(a, bb)] = match (a < n, bb < n) {
                        (true, true) => x[a] * x[bb],
                        (true, false) => x[a] * kx[bb - n],
                        (false, false) => kx[a - n] * kx[bb - n] + Sigma[(a - n, bb - n)],
                        (false, true) => unreachable!("a <= bb"),
                    };
                }
            }
            features_of(&nz, &mut phibar);
            let phi = column(Phi.as_ref(), filled);
            let delta = column_mut(Delta.as_mut(), filled);
            for ((dl, p), pb) in delta.iter_mut().zip(phi).zip(&phibar) {
                *dl = p - g * pb;
            }
            y[(filled, 0)] = c[j] + g * objective.tau * ell;
            filled += 1;
            if filled == BLOCK {
                accumulate(&mut A, &mut b, &Phi, &Delta, &y, filled);
                filled = 0;
                if cancel.is_cancelled() {
                    return Err(AlgorithmError::Interrupted);
                }
            }
        }
    }
    if filled > 0 {
        accumulate(&mut A, &mut b, &Phi, &Delta, &y, filled);
    }
    let lu = crate::linalg::Lu::new(A.as_ref());
    let theta = lu.solve(b.as_ref());
    if !theta.is_all_finite() {
        // |u_11| / |u_DD| of the LU factor: a lower bound of the condition number.
        let diag = lu.u_diagonal_abs();
        let (max, min) = diag
            .iter()
            .fold((0.0f64, f64::INFINITY), |(a, b), &v| (a.max(v), b.min(v)));
        return Err(AlgorithmError::SingularLstdq {
            features: D,
            condition: if min > 0.0 { max / min } else { f64::INFINITY },
        });
    }
    Ok(QFunction::from_solution(&theta, d, n))
}
