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

use faer::{Mat, MatRef};

use super::env::Objective;
use super::rollout::Transition;
use crate::error::AlgorithmError;
use crate::linalg::logdet_spd;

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

/// Estimate the Q-function of `(K, Sigma)` from transitions `(X_t, U_t, c_t, X_{t+1})`.
#[allow(non_snake_case)]
pub fn lstdq(
    transitions: &[Transition],
    K: MatRef<'_, f64>,
    Sigma: MatRef<'_, f64>,
    objective: Objective,
) -> Result<QFunction, AlgorithmError> {
    use faer::linalg::solvers::Solve;
    let (k, n) = (K.nrows(), K.ncols());
    let d = n + k;
    let D = d * (d + 1) / 2 + 1;
    let g = objective.gamma;
    let logdet = logdet_spd(Sigma).ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
    let ell = -0.5 * (k as f64 * (1.0 + (2.0 * std::f64::consts::PI).ln()) + logdet);
    let mut A = Mat::<f64>::zeros(D, D);
    let mut b = Mat::<f64>::zeros(D, 1);
    let mut phi = vec![0.0; D];
    let mut phibar = vec![0.0; D];
    let mut zz = Mat::<f64>::zeros(d, d);
    let mut nz = Mat::<f64>::zeros(d, d);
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
            features_of(&zz, &mut phi);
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
            let y = c[j] + g * objective.tau * ell;
            for r in 0..D {
                let pr = phi[r];
                if pr == 0.0 {
                    continue;
                }
                b[(r, 0)] += pr * y;
                for s in 0..D {
                    A[(r, s)] += pr * (phi[s] - g * phibar[s]);
                }
            }
        }
    }
    let theta = A.partial_piv_lu().solve(&b);
    if !theta.is_all_finite() {
        return Err(AlgorithmError::InvalidSetting {
            what: "LSTD-Q system is singular: more rollouts or a longer horizon are needed".into(),
        });
    }
    let mut Theta = Mat::<f64>::zeros(d, d);
    let mut p = 0;
    for a in 0..d {
        for bb in a..d {
            Theta[(a, bb)] = theta[(p, 0)];
            Theta[(bb, a)] = theta[(p, 0)];
            p += 1;
        }
    }
    Ok(QFunction {
        Theta,
        c: theta[(p, 0)],
        n,
    })
}
