//! Stein (discrete Lyapunov) equations
//!
//! * [`solve_stein`]: `X = M + gamma L^T X L` (the equation of `P_K`, eq. (P_K)),
//! * [`solve_stein_transposed`]: `X = M + gamma L X L^T` (the equation of `S_{K,Sigma}`).
//!
//! With `F = sqrt(gamma) L` the solution is the series `X = sum_t (F^T)^t M F^t`,
//! which converges iff `rho(F) < 1`.
//!
//! Two methods, chosen automatically:
//! 1. **Smith doubling** (fast path, matrix products only):
//!    `X_{j+1} = X_j + F_j^T X_j F_j`, `F_{j+1} = F_j^2`, so `X_j` sums the first
//!    `2^j` terms. It needs about `log2(log(eps)/log(rho)) - 1` steps (more for non-normal `F`): 5 for
//!    `rho = 0.5`, 15 for `rho = 0.999`. Each step costs 2.5 matrix products (the symmetric product
//!    `F_j^T (X_j F_j)` computes one triangle).
//! 2. **Bartels–Stewart** on the real Schur form `F = Z T Z^T` (robust path, for
//!    nearly unstable or strongly non-normal `F`, where doubling does not converge
//!    within [`MAX_DOUBLING_STEPS`] or misses the residual): solve
//!    `Y = Z^T M Z + T^T Y T` block column by block column, then `X = Z Y Z^T`.
//!
//! Every solution is checked: the relative residual
//! `||X - M - F^T X F||_F / (||X||_F + ||M||_F + ||F^T X F||_F)` must be at most
//! [`STEIN_TOLERANCE`], otherwise the other method is tried and then a typed error
//! is returned. `rho(F) >= 1` is [`SteinError::NotStable`] with the spectral radius.

mod bartels_stewart;
mod doubling;
mod work;

use faer::{Accum, Mat, MatRef};

pub use super::stein_residual::stein_residual;
use super::stein_residual::{stein_residual_in, verify_in, Verification};
use crate::error::SteinError;
use crate::linalg::{add_symmetric_lower, fro, gemm_in, gemm_lower_in, symmetrize, Kernels};
use bartels_stewart::bartels_stewart_checked;
pub(crate) use doubling::tail_bound;
pub(crate) use doubling::{doubling_from, doubling_in};
pub(crate) use work::SteinWork;

/// Relative residual every returned Stein solution meets.
pub const STEIN_TOLERANCE: f64 = 1e-12;

/// Relative size of the neglected tail at which doubling stops (below rounding in `X`).
const DOUBLING_TOL: f64 = 1e-17;

/// Doubling steps tried before switching to Bartels–Stewart (covers `rho(F)` up to `1 - 2e-6`).
pub const MAX_DOUBLING_STEPS: usize = 24;

/// Which solver to use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SteinSolver {
    /// Smith doubling, then Bartels–Stewart if doubling does not converge or misses the
    /// residual (the default).
    #[default]
    Auto,
    /// Bartels–Stewart on the real Schur form alone (`O(n^3)` whatever `rho`).
    BartelsStewart,
}

/// Options of [`solve_stein_with`] (faer's `*Params` style).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SteinParams {
    /// How a doubling solution's residual is verified: `Exact` (1.5 matrix products, the
    /// default) or `Probed` (an `O(n^2)` estimate with a high-probability bound; see
    /// [`super::stein_residual`]). A probed check that fails is redone exactly before
    /// falling back to Bartels–Stewart, whose residual is always exact.
    pub verification: Verification,
    /// The solver.
    pub solver: SteinSolver,
}

/// Which method produced a Stein solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SteinMethod {
    /// Smith doubling.
    Doubling,
    /// Bartels–Stewart on a real Schur form.
    BartelsStewart,
}

/// A solution of a Stein equation with its verification.
#[allow(non_snake_case)]
#[derive(Clone, Debug)]
pub struct SteinSolution {
    /// The symmetric solution `X`.
    pub X: Mat<f64>,
    /// Relative residual `||X - M - F^T X F||_F / (||X||_F + ||M||_F + ||F^T X F||_F)`:
    /// exact, or its probe estimate when `verification` is [`Verification::Probed`].
    pub residual: f64,
    /// How the residual was verified (see [`super::stein_residual`]).
    pub verification: Verification,
    /// The method that produced `X`.
    pub method: SteinMethod,
    /// Doubling steps taken (0 for Bartels–Stewart alone).
    pub doubling_steps: usize,
}

/// `L` and `M` must both be n×n.
#[allow(non_snake_case)]
fn check_shapes(L: MatRef<'_, f64>, M: MatRef<'_, f64>) -> Result<(), SteinError> {
    let n = L.nrows();
    if L.ncols() != n || M.nrows() != n || M.ncols() != n {
        return Err(SteinError::Shape {
            l_rows: L.nrows(),
            l_cols: L.ncols(),
            m_rows: M.nrows(),
            m_cols: M.ncols(),
        });
    }
    Ok(())
}

/// The scaled inputs of every method: `F = sqrt(gamma) L` and the symmetric part of `M`.
#[allow(non_snake_case)]
fn scaled(
    L: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    gamma: f64,
) -> Result<(Mat<f64>, Mat<f64>), SteinError> {
    check_shapes(L, M)?;
    let s = gamma.sqrt();
    let F = Mat::from_fn(L.nrows(), L.ncols(), |i, j| s * L[(i, j)]);
    let mut Ms = M.to_owned();
    symmetrize(&mut Ms);
    Ok((F, Ms))
}

/// Solve `X = M + gamma L^T X L` for symmetric `M` (n×n), `L` (n×n), `0 < gamma`.
///
/// Preconditions: `M` symmetric (only its symmetric part is used). Returns
/// [`SteinError::NotStable`] when `rho(sqrt(gamma) L) >= 1`.
#[allow(non_snake_case)]
pub fn solve_stein(
    L: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    gamma: f64,
) -> Result<SteinSolution, SteinError> {
    solve_stein_with(L, M, gamma, SteinParams::default())
}

/// Solve `X = M + gamma L^T X L` with `params` (the verification and the solver).
#[allow(non_snake_case)]
pub fn solve_stein_with(
    L: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    gamma: f64,
    params: SteinParams,
) -> Result<SteinSolution, SteinError> {
    let (F, Ms) = scaled(L, M, gamma)?;
    match params.solver {
        SteinSolver::Auto => solve_scaled(F.as_ref(), Ms.as_ref(), params.verification),
        SteinSolver::BartelsStewart => bartels_stewart_checked(F.as_ref(), Ms.as_ref(), 0),
    }
}

/// Solve `X = M + gamma L X L^T` (the transposed form, used for `S_{K,Sigma}`).
///
/// Identical to [`solve_stein`] applied to `L^T`.
#[allow(non_snake_case)]
pub fn solve_stein_transposed(
    L: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    gamma: f64,
) -> Result<SteinSolution, SteinError> {
    solve_stein(L.transpose(), M, gamma)
}

/// Solve both `X = M + gamma L^T X L` and `Y = N + gamma L Y L^T` (the equations of
/// `P_K` and `S_{K,Sigma}`, which share `L`). The doubling iterations share the powers
/// `F^(2^j)`, 4 matrix products per step instead of 5; each solution is residual-checked
/// and falls back to [`solve_stein`] / [`solve_stein_transposed`] on its own.
#[allow(non_snake_case)]
pub fn solve_stein_pair(
    L: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    N: MatRef<'_, f64>,
    gamma: f64,
) -> Result<(SteinSolution, SteinSolution), SteinError> {
    solve_stein_pair_in(Kernels::all(), L, M.to_owned(), N.to_owned(), gamma)
        .map(|(x, y, _)| (x, y))
}

/// Squarings after which the paired doubling keeps its power `F^(2^j)` for the spectral
/// radius: at n = 500 the Krylov–Schur iteration takes 5–9 ms on `F^16`, 9–12 ms on `F^8`
/// and 35–55 ms on `F`, and `F^32` gains nothing more (likewise at n = 1000 and 2000: 23,
/// 23 and 21 ms on `F^8`, `F^16`, `F^32`; 126, 113 and 118 ms).
pub const KEPT_POWER_SQUARINGS: u32 = 4;

/// What the paired doubling leaves for the spectral radius: `F = sqrt(gamma) L` and its
/// power `F^m`, `m = 2^j` with `1 <= j <=` [`KEPT_POWER_SQUARINGS`] (for
/// [`crate::krylov_radius::krylov_radius_of_power`]).
#[allow(non_snake_case)]
pub(crate) struct KeptPower {
    /// `F = sqrt(gamma) L`.
    pub F: Mat<f64>,
    /// `F^m`, as the doubling computed it.
    pub power: Mat<f64>,
    /// `m = 2^j`.
    pub m: u32,
}

/// [`solve_stein_pair`] with its doubling products on `kernels`, and the power of `F` it
/// kept when the doubling answered after at least one squaring. `M` and `N` are taken
/// over (symmetrized in place), and the residual checks reuse the doubling's work
/// matrices: every n×n matrix first written costs its page faults (1 ms at n = 500).
#[allow(non_snake_case)]
pub(crate) fn solve_stein_pair_in(
    kernels: Kernels<'_>,
    L: MatRef<'_, f64>,
    M: Mat<f64>,
    N: Mat<f64>,
    gamma: f64,
) -> Result<(SteinSolution, SteinSolution, Option<KeptPower>), SteinError> {
    let n = L.nrows();
    check_shapes(L, M.as_ref())?;
    check_shapes(L, N.as_ref())?;
    let s = gamma.sqrt();
    let F = Mat::from_fn(n, n, |i, j| s * L[(i, j)]);
    let (mut Ms, mut Ns) = (M, N);
    symmetrize(&mut Ms);
    symmetrize(&mut Ns);
    if fro(Ms.as_ref()) > 0.0 && fro(Ns.as_ref()) > 0.0 {
        let mut X = Ms.clone();
        let mut Y = Ns.clone();
        let mut Fk = F.clone();
        let mut T1 = Mat::<f64>::zeros(n, n);
        let mut inc = Mat::<f64>::zeros(n, n);
        let mut kept = None;
        for step in 0..MAX_DOUBLING_STEPS {
            gemm_in(
                kernels,
                T1.as_mut(),
                Accum::Replace,
                X.as_ref(),
                Fk.as_ref(),
                1.0,
            );
            gemm_lower_in(
                kernels,
                &mut inc,
                Accum::Replace,
                Fk.transpose(),
                T1.as_ref(),
                1.0,
            );
            let (ix, xn) = add_symmetric_lower(&mut X, &inc);
            gemm_in(
                kernels,
                T1.as_mut(),
                Accum::Replace,
                Y.as_ref(),
                Fk.transpose(),
                1.0,
            );
            gemm_lower_in(
                kernels,
                &mut inc,
                Accum::Replace,
                Fk.as_ref(),
                T1.as_ref(),
                1.0,
            );
            let (iy, yn) = add_symmetric_lower(&mut Y, &inc);
            let f_norm = fro(Fk.as_ref());
            if !(xn.is_finite() && yn.is_finite() && f_norm.is_finite()) || f_norm > 1e150 {
                break;
            }
            // `doubling`'s test, for both equations by the same one of its two criteria.
            let tol = DOUBLING_TOL;
            if (tail_bound(f_norm, ix) <= tol * xn && tail_bound(f_norm, iy) <= tol * yn)
                || (ix <= tol * xn && iy <= tol * yn && f_norm <= 0.5)
            {
                let (T, I) = (&mut T1, &mut inc);
                let rx = stein_residual_in(F.as_ref(), None, Ms.as_ref(), X.as_ref(), T, I);
                let ry = stein_residual_in(F.transpose(), None, Ns.as_ref(), Y.as_ref(), T, I);
                if rx <= STEIN_TOLERANCE && ry <= STEIN_TOLERANCE {
                    let mk = |X, residual| SteinSolution {
                        X,
                        residual,
                        verification: Verification::Exact,
                        method: SteinMethod::Doubling,
                        doubling_steps: step + 1,
                    };
                    // Fk = F^(2^step).
                    let kept = kept.or((step > 0).then(|| (Fk, 1u32 << step)));
                    let kept = kept.map(|(power, m)| KeptPower { F, power, m });
                    return Ok((mk(X, rx), mk(Y, ry), kept));
                }
                break;
            }
            // F^(2^(step+1)). The kept power F^16 moves aside (into `kept`) only when the
            // doubling goes on past it, so a doubling that stops with it needs no copy
            // (200 MB at n = 5000).
            if step == KEPT_POWER_SQUARINGS as usize {
                let mut next = Mat::<f64>::zeros(n, n);
                gemm_in(
                    kernels,
                    next.as_mut(),
                    Accum::Replace,
                    Fk.as_ref(),
                    Fk.as_ref(),
                    1.0,
                );
                kept = Some((std::mem::replace(&mut Fk, next), 1u32 << step));
            } else {
                gemm_in(
                    kernels,
                    T1.as_mut(),
                    Accum::Replace,
                    Fk.as_ref(),
                    Fk.as_ref(),
                    1.0,
                );
                std::mem::swap(&mut Fk, &mut T1);
            }
        }
    }
    Ok((
        solve_stein(L, Ms.as_ref(), gamma)?,
        solve_stein_transposed(L, Ns.as_ref(), gamma)?,
        None,
    ))
}

/// Solve `X = M + F^T X F` for an already scaled `F = sqrt(gamma) L` and a symmetric `M`
/// (both n×n, unchecked: the public solvers and the evaluation, which builds `F` directly,
/// come here): doubling, then Bartels–Stewart.
#[allow(non_snake_case)]
pub(crate) fn solve_scaled(
    F: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    verification: Verification,
) -> Result<SteinSolution, SteinError> {
    solve_scaled_in(F, M, verification, &mut SteinWork::new())
}

/// [`solve_scaled`] with the doubling and the exact residual check on `work` (the same
/// bits; only the solution is a new matrix).
#[allow(non_snake_case)]
pub(crate) fn solve_scaled_in(
    F: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    verification: Verification,
    work: &mut SteinWork,
) -> Result<SteinSolution, SteinError> {
    let mut steps = 0;
    if let Some((X, s)) = doubling_in(F, M.to_owned(), MAX_DOUBLING_STEPS, DOUBLING_TOL, work) {
        steps = s;
        let mut how = verification;
        // F^T as the doubling left it, for small problems.
        let Ft = doubling::carries_transpose(F.nrows()).then_some(work.Ft.as_ref());
        let mut check = |how| verify_in(F, Ft, M, X.as_ref(), how, &mut work.XF, &mut work.inc);
        let mut r = check(how);
        if r.bound > STEIN_TOLERANCE && how == Verification::Probed {
            how = Verification::Exact;
            r = check(how);
        }
        if r.bound <= STEIN_TOLERANCE {
            return Ok(SteinSolution {
                X,
                residual: r.value,
                verification: how,
                method: SteinMethod::Doubling,
                doubling_steps: s,
            });
        }
    }
    bartels_stewart_checked(F, M, steps)
}
