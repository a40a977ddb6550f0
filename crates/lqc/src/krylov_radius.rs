//! The spectral radius from a Krylov–Schur iteration for the eigenvalues of largest
//! modulus (faer's `partial_eigen`: Stewart's restarted Arnoldi on a real partial Schur
//! form), without the Hessenberg reduction and QR sweeps of every eigenvalue.
//!
//! Each step costs one matrix–vector product (`2 n^2` flops) and the orthogonalization
//! against the basis (`4 n m`, `m <=` [`MAX_DIM`]); the full decomposition costs about
//! `10 n^3`. The iteration runs sequentially, so its bits do not depend on the thread
//! count.
//!
//! An answer is accepted only with a certificate, else the caller falls back to the full
//! decomposition ([`crate::matrix::spectral_radius`]):
//! - the [`EIGENVALUES`] Ritz values of largest modulus converged within
//!   [`MAX_RESTARTS`] restarts, each to a Schur residual at most [`TOLERANCE`]` ||A||_F`;
//! - the top Ritz pair `(lambda, v)` has the residual `||A v - lambda v|| / ||v||` at most
//!   [`RESIDUAL_BOUND`]` ||A||_F`, computed here from `A` itself: `lambda` is then an exact
//!   eigenvalue of `A + E` with `||E||_2` at most that residual;
//! - no other converged Ritz value (`lambda`'s conjugate among them) lies within
//!   [`NEAR_MULTIPLE`]` |lambda|` of `lambda`. A multiple or defective eigenvalue is where
//!   a small backward error gives a large forward one (a Jordan block of size `j` moves by
//!   `||E||^(1/j)`), so near-multiple top eigenvalues go to the full decomposition.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::matmul::matmul;
use faer::matrix_free::eigen::{partial_eigen, partial_eigen_scratch, PartialEigenParams};
use faer::{c64, Accum, Col, Mat, MatRef, Par};

/// Ritz values of largest modulus the iteration converges (a cluster at the top, a
/// complex pair, and room to see that the top is not a near-multiple eigenvalue).
pub const EIGENVALUES: usize = 6;

/// Largest dimension of the Krylov basis (faer restarts down to half of it).
pub const MAX_DIM: usize = 40;

/// Restarts allowed before the full decomposition takes over.
pub const MAX_RESTARTS: usize = 100;

/// A Ritz value is converged when its Schur residual is at most this times `||A||_F`.
pub const TOLERANCE: f64 = 1e-13;

/// The top Ritz pair's residual `||A v - lambda v|| / ||v||` must be at most this times
/// `||A||_F`.
pub const RESIDUAL_BOUND: f64 = 1e-12;

/// Another Ritz value within this times `|lambda|` of the top `lambda` makes it a
/// near-multiple eigenvalue: the full decomposition answers.
pub const NEAR_MULTIPLE: f64 = 1e-6;

/// What the iteration found: the radius with its certificate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KrylovRadius {
    /// `max |lambda|` over the converged Ritz values.
    pub radius: f64,
    /// `||A v - lambda v|| / (||v|| ||A||_F)` of the top Ritz pair.
    pub relative_residual: f64,
    /// Ritz values converged.
    pub converged: usize,
}

/// The spectral radius of `a` (square, finite, at least [`MAX_DIM`] + 1 rows) with its
/// certificate, or `None` when the iteration does not give one (module docs).
pub fn krylov_radius(a: MatRef<'_, f64>) -> Option<KrylovRadius> {
    krylov_radius_with(a, MAX_RESTARTS)
}

/// [`krylov_radius`] with `max_restarts` restarts.
pub fn krylov_radius_with(a: MatRef<'_, f64>, max_restarts: usize) -> Option<KrylovRadius> {
    let n = a.nrows();
    if n <= MAX_DIM || a.ncols() != n || !a.is_all_finite() {
        return None;
    }
    let scale = a.norm_l2();
    if scale == 0.0 {
        return None;
    }
    let params = PartialEigenParams {
        min_dim: MAX_DIM / 2,
        max_dim: MAX_DIM,
        max_restarts,
        ..Default::default()
    };
    let mut buf = MemBuffer::new(partial_eigen_scratch(&a, EIGENVALUES, Par::Seq, params));
    let mut vecs = Mat::<c64>::zeros(n, EIGENVALUES);
    let mut vals = vec![c64::new(0.0, 0.0); EIGENVALUES];
    let info = partial_eigen(
        vecs.as_mut(),
        &mut vals,
        &a,
        start(n).as_ref(),
        TOLERANCE * scale,
        Par::Seq,
        MemStack::new(&mut buf),
        params,
    );
    let converged = info.n_converged_eigen;
    if converged < EIGENVALUES {
        return None;
    }
    let vals = &vals[..converged];
    let top = (0..converged).max_by(|&i, &j| vals[i].norm().total_cmp(&vals[j].norm()))?;
    let lambda = vals[top];
    // A conjugate pair this close to the real axis is a split multiple real eigenvalue
    // (what rounding makes of a Jordan block), so the conjugate counts too.
    let near = vals
        .iter()
        .enumerate()
        .any(|(j, &mu)| j != top && (mu - lambda).norm() <= NEAR_MULTIPLE * lambda.norm());
    if near {
        return None;
    }
    let relative_residual = residual(a, vecs.col(top), lambda) / scale;
    (relative_residual <= RESIDUAL_BOUND).then_some(KrylovRadius {
        radius: lambda.norm(),
        relative_residual,
        converged,
    })
}

/// The start vector: fixed, with no structure a test matrix is likely to share (entries
/// in `[0.5, 1.5)` from a multiplicative hash of the index).
fn start(n: usize) -> Col<f64> {
    Col::from_fn(n, |i| {
        let h = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11;
        0.5 + h as f64 / (1u64 << 53) as f64
    })
}

/// `||A v - lambda v|| / ||v||` for a complex `v = x + i y`: `A x` and `A y` are real
/// products.
fn residual(a: MatRef<'_, f64>, v: faer::ColRef<'_, c64>, lambda: c64) -> f64 {
    let n = a.nrows();
    let x = Col::<f64>::from_fn(n, |i| v[i].re);
    let y = Col::<f64>::from_fn(n, |i| v[i].im);
    let mut ax = Col::<f64>::zeros(n);
    let mut ay = Col::<f64>::zeros(n);
    matmul(
        ax.as_mat_mut(),
        Accum::Replace,
        a,
        x.as_mat(),
        1.0,
        Par::Seq,
    );
    matmul(
        ay.as_mat_mut(),
        Accum::Replace,
        a,
        y.as_mat(),
        1.0,
        Par::Seq,
    );
    let (mut r2, mut v2) = (0.0, 0.0);
    for i in 0..n {
        // (A v - lambda v)_i = (A x)_i - (l_re x_i - l_im y_i) + i ((A y)_i - (l_re y_i + l_im x_i))
        let re = ax[i] - (lambda.re * x[i] - lambda.im * y[i]);
        let im = ay[i] - (lambda.re * y[i] + lambda.im * x[i]);
        r2 += re * re + im * im;
        v2 += x[i] * x[i] + y[i] * y[i];
    }
    if v2 == 0.0 {
        return f64::INFINITY;
    }
    (r2 / v2).sqrt()
}
