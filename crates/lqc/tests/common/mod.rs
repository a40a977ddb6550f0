//! Helpers shared by the integration tests.
#![allow(dead_code, non_snake_case)]

use faer::Mat;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Relative Frobenius distance `||a - b||_F / max(||b||_F, tiny)`.
pub fn rel(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
    assert_eq!(
        (a.nrows(), a.ncols()),
        (b.nrows(), b.ncols()),
        "shape mismatch"
    );
    (a - b).norm_l2() / b.norm_l2().max(1e-300)
}

/// A seeded standard-normal matrix.
pub fn gaussian(rng: &mut ChaCha8Rng, r: usize, c: usize) -> Mat<f64> {
    Mat::from_fn(r, c, |_, _| rng.sample::<f64, _>(StandardNormal))
}

/// A seeded RNG.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A random symmetric positive definite matrix `G G^T / n + shift I`.
pub fn spd(rng: &mut ChaCha8Rng, n: usize, shift: f64) -> Mat<f64> {
    let G = gaussian(rng, n, n);
    let mut S = &G * G.transpose() * faer::Scale(1.0 / n as f64);
    for i in 0..n {
        S[(i, i)] += shift;
    }
    S
}

/// A JSON list of rows as a matrix.
pub fn mat_json(v: &serde_json::Value) -> Mat<f64> {
    let rows = v.as_array().expect("list of rows");
    let r = rows.len();
    let c = rows[0].as_array().expect("row").len();
    Mat::from_fn(r, c, |i, j| rows[i][j].as_f64().expect("number"))
}

/// `rho(M)` computed independently of the library (via faer's eigenvalues).
pub fn rho(M: &Mat<f64>) -> f64 {
    M.eigenvalues()
        .unwrap()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// Dense Kronecker solve of `X = M + gamma L^T X L` (independent reference, small n only):
/// `(I - gamma L^T ⊗ L^T) vec(X) = vec(M)` with column-major vec.
/// Also returns the 2-norm condition number of the Kronecker matrix, which bounds the
/// forward error of any backward-stable solver: `||dX||/||X|| <~ cond * residual`.
pub fn stein_kronecker(L: &Mat<f64>, M: &Mat<f64>, gamma: f64) -> (Mat<f64>, f64) {
    use faer::linalg::solvers::Solve;
    let n = L.nrows();
    let N = n * n;
    // vec(L^T X L) = (L^T ⊗ L^T) vec(X): entry ((j*n+i), (l*n+k)) = L[k,i] * L[l,j].
    let Kr = Mat::from_fn(N, N, |r, c| {
        let (i, j) = (r % n, r / n);
        let (k, l) = (c % n, c / n);
        let d = if r == c { 1.0 } else { 0.0 };
        d - gamma * L[(k, i)] * L[(l, j)]
    });
    let b = Mat::from_fn(N, 1, |r, _| M[(r % n, r / n)]);
    let x = Kr.partial_piv_lu().solve(&b);
    let sv = Kr.singular_values().unwrap();
    let cond = sv[0] / sv[sv.len() - 1];
    (Mat::from_fn(n, n, |i, j| x[(j * n + i, 0)]), cond)
}
