//! Verification of a Stein solution `X = M + F^T X F` by its relative residual
//!
//! `r(X) = ||X - M - F^T X F||_F / (||X||_F + ||M||_F + ||F^T X F||_F)`.
//!
//! * [`stein_residual`] computes it exactly: 1.5 matrix products (`X F`, and one triangle
//!   of `F^T (X F)`), about a tenth of a doubling solve.
//! * [`probe_residual`] estimates it from [`PROBES`] Gaussian probe vectors `Omega`
//!   (`n x PROBES`), at `O(n^2)` cost: `Y = R Omega` with `R = X - M - F^T X F` needs
//!   five products with the thin `Omega`. `||Y||_F^2 / PROBES` is an unbiased estimate of
//!   `||R||_F^2`, and by Halko, Martinsson & Tropp (SIAM Review 2011, Lemma 4.1)
//!   `||R||_2 <= 10 sqrt(2/pi) max_i ||R omega_i||` with probability at least
//!   `1 - 10^(-PROBES)`; with `||R||_F <= sqrt(n) ||R||_2` this gives the bound that the
//!   acceptance test uses. The probes come from a fixed seed, so results are reproducible.
//!
//! The probed check is what the iterative algorithms use (one Stein solve per iteration,
//! where the exact check would cost ~10% of the iteration); every user-facing solve
//! (`solve_stein`, the evaluation pair of `lqc evaluate`) reports the exact residual.

use faer::{Accum, Mat, MatRef};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use crate::linalg::{fro, gemm, gemm_sym, mul};

/// Number of Gaussian probe vectors of [`probe_residual`] (failure probability `1e-8`).
pub const PROBES: usize = 8;

/// How a Stein solution was verified.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Verification {
    /// The exact relative residual ([`stein_residual`]).
    #[default]
    Exact,
    /// The probe estimate and its high-probability bound ([`probe_residual`]).
    Probed,
}

/// A verified residual: the value reported and the value compared with the tolerance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Residual {
    /// The relative residual (exact, or the probe estimate).
    pub value: f64,
    /// What the tolerance is checked against: `value` itself when exact, the
    /// high-probability upper bound when probed.
    pub bound: f64,
}

/// Exact relative residual `||X - M - F^T X F||_F / (||X||_F + ||M||_F + ||F^T X F||_F)`
/// for symmetric `X` and `M` (0 when the denominator is 0; `inf` when not finite).
#[allow(non_snake_case)]
pub fn stein_residual(F: MatRef<'_, f64>, M: MatRef<'_, f64>, X: MatRef<'_, f64>) -> f64 {
    stein_residual_in(F, None, M, X, &mut Mat::zeros(0, 0), &mut Mat::zeros(0, 0))
}

/// [`stein_residual`] with `X F` in `XF` and `F^T X F`, then the residual matrix, in `FtXF`
/// (made n×n if they are not; what they held is overwritten); `Ft`, when given, is `F^T`
/// stored column-major (the same bits as `F.transpose()`, without packing it).
#[allow(non_snake_case)]
pub(crate) fn stein_residual_in(
    F: MatRef<'_, f64>,
    Ft: Option<MatRef<'_, f64>>,
    M: MatRef<'_, f64>,
    X: MatRef<'_, f64>,
    XF: &mut Mat<f64>,
    FtXF: &mut Mat<f64>,
) -> f64 {
    let n = F.nrows();
    for m in [&mut *XF, &mut *FtXF] {
        if m.nrows() != n || m.ncols() != n {
            *m = Mat::zeros(n, n);
        }
    }
    gemm(XF.as_mut(), Accum::Replace, X, F, 1.0);
    gemm_sym(FtXF, Ft.unwrap_or(F.transpose()), XF.as_ref(), 1.0);
    let f_norm = fro(FtXF.as_ref());
    // R = (X - M) - F^T X F, in place of F^T X F.
    for j in 0..n {
        for i in 0..n {
            FtXF[(i, j)] = (X[(i, j)] - M[(i, j)]) - FtXF[(i, j)];
        }
    }
    relative(fro(FtXF.as_ref()), fro(X) + fro(M) + f_norm)
}

/// Probe estimate of the relative residual and its bound, holding with probability at
/// least `1 - 10^(-PROBES)`: `10 sqrt(2/pi) sqrt(n) max_i ||R omega_i|| / (||X||_F + ||M||_F)`.
#[allow(non_snake_case)]
pub fn probe_residual(F: MatRef<'_, f64>, M: MatRef<'_, f64>, X: MatRef<'_, f64>) -> Residual {
    let n = F.nrows();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5731_6e72_6573_6964);
    let Omega = Mat::<f64>::from_fn(n, PROBES, |_, _| StandardNormal.sample(&mut rng));
    // Z = F^T X F Omega, Y = X Omega - M Omega - Z.
    let XFO = mul(X, mul(F, Omega.as_ref()).as_ref());
    let Z = mul(F.transpose(), XFO.as_ref());
    let mut Y = mul(X, Omega.as_ref());
    gemm(Y.as_mut(), Accum::Add, M, Omega.as_ref(), -1.0);
    Y -= &Z;
    let p = PROBES as f64;
    let (x_norm, m_norm) = (fro(X), fro(M));
    let value = relative(
        fro(Y.as_ref()) / p.sqrt(),
        x_norm + m_norm + fro(Z.as_ref()) / p.sqrt(),
    );
    let worst = (0..PROBES).map(|i| Y.col(i).norm_l2()).fold(0.0, f64::max);
    let c = 10.0 * (2.0 / std::f64::consts::PI).sqrt() * (n as f64).sqrt();
    let bound = relative(c * worst, x_norm + m_norm);
    Residual {
        value,
        bound: bound.max(value),
    }
}

/// Verify by the chosen method.
#[allow(non_snake_case)]
pub fn verify(
    F: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    X: MatRef<'_, f64>,
    how: Verification,
) -> Residual {
    verify_in(
        F,
        None,
        M,
        X,
        how,
        &mut Mat::zeros(0, 0),
        &mut Mat::zeros(0, 0),
    )
}

/// [`verify`], the exact residual on the work matrices of [`stein_residual_in`] (with `F^T`
/// from `Ft` when given).
#[allow(non_snake_case)]
pub(crate) fn verify_in(
    F: MatRef<'_, f64>,
    Ft: Option<MatRef<'_, f64>>,
    M: MatRef<'_, f64>,
    X: MatRef<'_, f64>,
    how: Verification,
    XF: &mut Mat<f64>,
    FtXF: &mut Mat<f64>,
) -> Residual {
    match how {
        Verification::Exact => {
            let r = stein_residual_in(F, Ft, M, X, XF, FtXF);
            Residual { value: r, bound: r }
        }
        Verification::Probed => probe_residual(F, M, X),
    }
}

/// `num / denom`, 0 for a zero denominator, `inf` when not finite.
fn relative(num: f64, denom: f64) -> f64 {
    if denom == 0.0 {
        return 0.0;
    }
    let r = num / denom;
    if r.is_finite() {
        r
    } else {
        f64::INFINITY
    }
}
