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
//!
//! The eigenvalues of a random matrix fill a disc, so those of largest modulus crowd at
//! its edge, and the iteration needs many restarts to tell them apart. On a power `A^m`
//! their moduli are `|lambda|^m`, whose relative gaps are `m` times larger:
//! [`krylov_radius_of_power`] iterates on a power a Smith doubling has computed anyway
//! (the evaluation's pair of Stein equations) and certifies the answer on `A` itself, by
//! the Rayleigh quotient `lambda = v^H A v / v^H v` of the top Ritz vector `v` and the
//! same residual bound. At n = 500 with `A^16` it takes a seventh of the time on `A`
//! (BENCHMARKS.md, "The exact core against SciPy and SLICOT").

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

/// On a power `A^m`, `|lambda|` of the Rayleigh quotient must agree with `|mu|^(1/m)` of
/// the top Ritz value `mu` of `A^m` to this relative difference (both measure the same
/// eigenvalue, to about `1e-14` on the test problems).
pub const POWER_CONSISTENCY: f64 = 1e-8;

/// What the iteration found: the radius with its certificate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KrylovRadius {
    /// `max |lambda|` over the converged Ritz values.
    pub radius: f64,
    /// `||A v - lambda v|| / (||v|| ||A||_F)` of the top Ritz pair.
    pub relative_residual: f64,
    /// Ritz values converged.
    pub converged: usize,
    /// The power `m` of `A` the iteration ran on (1: `A` itself).
    pub power: u32,
}

/// The spectral radius of `a` (square, finite, at least [`MAX_DIM`] + 1 rows) with its
/// certificate, or `None` when the iteration does not give one (module docs): first on
/// the power `a^(2^j)`, `j =` [`radius_squarings`]`(n)` (squared here, sequentially), then
/// on `a` itself.
pub fn krylov_radius(a: MatRef<'_, f64>) -> Option<KrylovRadius> {
    krylov_radius_with(a, MAX_RESTARTS)
}

/// [`krylov_radius`] with `max_restarts` restarts (on the power, then on `a`).
pub fn krylov_radius_with(a: MatRef<'_, f64>, max_restarts: usize) -> Option<KrylovRadius> {
    if !usable(a) {
        return None;
    }
    let plain = || {
        let (vals, vecs) = top_ritz(a, max_restarts)?;
        let top = top_index(&vals)?;
        certified(a, vecs.col(top), vals[top], vals.len(), 1)
    };
    let j = radius_squarings(a.nrows());
    if j == 0 {
        return plain();
    }
    let mut power = a.to_owned();
    let mut square = Mat::<f64>::zeros(a.nrows(), a.ncols());
    for _ in 0..j {
        matmul(
            square.as_mut(),
            Accum::Replace,
            power.as_ref(),
            power.as_ref(),
            1.0,
            Par::Seq,
        );
        std::mem::swap(&mut power, &mut square);
    }
    on_power(a, power.as_ref(), 1 << j, max_restarts).or_else(plain)
}

/// The squarings [`krylov_radius`] does before its iteration: 2 below 1000 rows, 1 below
/// 2000, none from there (a squaring of 2 n^3 on one core then costs about what it saves).
/// Measured on `sqrt(gamma)(A - B K)` of `lqc generate --seed 2` with `K = 0.01` (the
/// squarings, 4 ms at n = 500, 37 ms at 1000, 225 ms at 2000 on one core, plus the
/// iteration): n = 500: 36 ms on `A`, 26 ms on `A^2`, 21 ms on `A^4`, 21 ms on `A^8`;
/// n = 1000: 153, 104, 119 and 134 ms; n = 2000: 564, 535 and 791 ms (`A`, `A^2`, `A^4`).
pub fn radius_squarings(n: usize) -> u32 {
    match n {
        0..1000 => 2,
        1000..2000 => 1,
        _ => 0,
    }
}

/// The spectral radius of `a` from the Krylov–Schur iteration on `power` `= a^m`, certified
/// on `a` (module docs): `None` when the iteration on the power does not converge, its top
/// Ritz value is a near-multiple one (an eigenvalue of `a` and its mirror `-lambda`, or a
/// complex pair with `lambda^m` real, are one on the power), the top Ritz vector's residual
/// on `a` misses [`RESIDUAL_BOUND`], or its Rayleigh quotient's modulus and `|mu|^(1/m)`
/// differ by more than [`POWER_CONSISTENCY`]. `power` must be `a^m` to rounding (a
/// doubling's `F^(2^j)`); only the certificate on `a` is trusted.
pub fn krylov_radius_of_power(
    a: MatRef<'_, f64>,
    power: MatRef<'_, f64>,
    m: u32,
) -> Option<KrylovRadius> {
    on_power(a, power, m, MAX_RESTARTS)
}

/// [`krylov_radius_of_power`] with `max_restarts` restarts.
fn on_power(
    a: MatRef<'_, f64>,
    power: MatRef<'_, f64>,
    m: u32,
    max_restarts: usize,
) -> Option<KrylovRadius> {
    if m == 0 || !usable(a) || power.shape() != a.shape() || !usable(power) {
        return None;
    }
    let (vals, vecs) = top_ritz(power, max_restarts)?;
    let top = top_index(&vals)?;
    let v = vecs.col(top);
    let lambda = rayleigh_quotient(a, v);
    let root = vals[top].norm().powf(1.0 / f64::from(m));
    if (lambda.norm() - root).abs() > POWER_CONSISTENCY * root {
        return None;
    }
    certified(a, v, lambda, vals.len(), m)
}

/// Square, finite, at least [`MAX_DIM`] + 1 rows and not zero.
fn usable(a: MatRef<'_, f64>) -> bool {
    a.nrows() > MAX_DIM && a.ncols() == a.nrows() && a.is_all_finite() && a.norm_l2() > 0.0
}

/// The [`EIGENVALUES`] converged Ritz values of largest modulus of `a` and their vectors,
/// or `None` when fewer converge within `max_restarts` restarts.
fn top_ritz(a: MatRef<'_, f64>, max_restarts: usize) -> Option<(Vec<c64>, Mat<c64>)> {
    let n = a.nrows();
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
        TOLERANCE * a.norm_l2(),
        Par::Seq,
        MemStack::new(&mut buf),
        params,
    );
    (info.n_converged_eigen >= EIGENVALUES).then_some((vals, vecs))
}

/// The index of the Ritz value of largest modulus, `None` when another one lies within
/// [`NEAR_MULTIPLE`] of it. A conjugate pair this close to the real axis is a split
/// multiple real eigenvalue (what rounding makes of a Jordan block), so the conjugate
/// counts too.
fn top_index(vals: &[c64]) -> Option<usize> {
    let top = (0..vals.len()).max_by(|&i, &j| vals[i].norm().total_cmp(&vals[j].norm()))?;
    let lambda = vals[top];
    let near = vals
        .iter()
        .enumerate()
        .any(|(j, &mu)| j != top && (mu - lambda).norm() <= NEAR_MULTIPLE * lambda.norm());
    (!near).then_some(top)
}

/// The radius `|lambda|` when the pair `(lambda, v)` has a residual on `a` within
/// [`RESIDUAL_BOUND`].
fn certified(
    a: MatRef<'_, f64>,
    v: faer::ColRef<'_, c64>,
    lambda: c64,
    converged: usize,
    power: u32,
) -> Option<KrylovRadius> {
    let relative_residual = residual(a, v, lambda) / a.norm_l2();
    (relative_residual <= RESIDUAL_BOUND).then_some(KrylovRadius {
        radius: lambda.norm(),
        relative_residual,
        converged,
        power,
    })
}

/// `v^H A v / v^H v` for a complex `v = x + i y` (`A x`, `A y` real products).
fn rayleigh_quotient(a: MatRef<'_, f64>, v: faer::ColRef<'_, c64>) -> c64 {
    let (x, y, ax, ay) = real_products(a, v);
    let (mut re, mut im, mut vv) = (0.0, 0.0, 0.0);
    for i in 0..x.nrows() {
        // conj(x_i + i y_i) ((A x)_i + i (A y)_i)
        re += x[i] * ax[i] + y[i] * ay[i];
        im += x[i] * ay[i] - y[i] * ax[i];
        vv += x[i] * x[i] + y[i] * y[i];
    }
    c64::new(re / vv, im / vv)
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
    let (x, y, ax, ay) = real_products(a, v);
    let n = x.nrows();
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

/// `x`, `y`, `A x`, `A y` for `v = x + i y`.
fn real_products(
    a: MatRef<'_, f64>,
    v: faer::ColRef<'_, c64>,
) -> (Col<f64>, Col<f64>, Col<f64>, Col<f64>) {
    let n = a.nrows();
    let x = Col::<f64>::from_fn(n, |i| v[i].re);
    let y = Col::<f64>::from_fn(n, |i| v[i].im);
    let mut ax = Col::<f64>::zeros(n);
    let mut ay = Col::<f64>::zeros(n);
    for (out, col) in [(&mut ax, &x), (&mut ay, &y)] {
        matmul(
            out.as_mat_mut(),
            Accum::Replace,
            a,
            col.as_mat(),
            1.0,
            Par::Seq,
        );
    }
    (x, y, ax, ay)
}
