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

use faer::{Accum, Mat, MatRef};

use super::schur::real_schur;
pub use super::stein_residual::stein_residual;
use super::stein_residual::{verify, Verification};
use crate::error::SteinError;
use crate::linalg::{
    add_symmetric_lower, fro, gemm, gemm_in, gemm_lower, gemm_lower_in, mul, spectral_radius,
    symmetrize, Kernels,
};

/// Relative residual every returned Stein solution meets.
pub const STEIN_TOLERANCE: f64 = 1e-12;

/// Relative size of the neglected tail at which doubling stops (below rounding in `X`).
const DOUBLING_TOL: f64 = 1e-17;

/// Doubling steps tried before switching to Bartels–Stewart (covers `rho(F)` up to `1 - 2e-6`).
pub const MAX_DOUBLING_STEPS: usize = 24;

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
    solve_stein_with(L, M, gamma, Verification::Exact)
}

/// [`solve_stein`] with a chosen verification of the doubling solution: `Exact` (the
/// residual, 1.5 matrix products) or `Probed` (an `O(n^2)` estimate with a
/// high-probability bound; see [`super::stein_residual`]). A probed check that fails is
/// redone exactly before falling back to Bartels–Stewart, whose residual is always exact.
#[allow(non_snake_case)]
pub fn solve_stein_with(
    L: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    gamma: f64,
    verification: Verification,
) -> Result<SteinSolution, SteinError> {
    let (F, Ms) = scaled(L, M, gamma)?;
    solve_scaled(F.as_ref(), Ms.as_ref(), verification)
}

/// Solve `X = M + gamma L^T X L` by Bartels–Stewart on the real Schur form of
/// `sqrt(gamma) L`, skipping doubling (the robust method alone; `O(n^3)` whatever `rho`).
#[allow(non_snake_case)]
pub fn solve_stein_schur(
    L: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    gamma: f64,
) -> Result<SteinSolution, SteinError> {
    let (F, Ms) = scaled(L, M, gamma)?;
    bartels_stewart_checked(F.as_ref(), Ms.as_ref(), 0)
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
    solve_stein_pair_in(Kernels::all(), L, M, N, gamma)
}

/// [`solve_stein_pair`] with its doubling products on `kernels`.
#[allow(non_snake_case)]
pub(crate) fn solve_stein_pair_in(
    kernels: Kernels<'_>,
    L: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    N: MatRef<'_, f64>,
    gamma: f64,
) -> Result<(SteinSolution, SteinSolution), SteinError> {
    let n = L.nrows();
    let (F, Ms) = scaled(L, M, gamma)?;
    check_shapes(L, N)?;
    let mut Ns = N.to_owned();
    symmetrize(&mut Ns);
    if fro(Ms.as_ref()) > 0.0 && fro(Ns.as_ref()) > 0.0 {
        let mut X = Ms.clone();
        let mut Y = Ns.clone();
        let mut Fk = F.clone();
        let mut T1 = Mat::<f64>::zeros(n, n);
        let mut inc = Mat::<f64>::zeros(n, n);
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
                let rx = stein_residual(F.as_ref(), Ms.as_ref(), X.as_ref());
                let ry = stein_residual(F.transpose(), Ns.as_ref(), Y.as_ref());
                if rx <= STEIN_TOLERANCE && ry <= STEIN_TOLERANCE {
                    let mk = |X, residual| SteinSolution {
                        X,
                        residual,
                        verification: Verification::Exact,
                        method: SteinMethod::Doubling,
                        doubling_steps: step + 1,
                    };
                    return Ok((mk(X, rx), mk(Y, ry)));
                }
                break;
            }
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
    Ok((
        solve_stein(L, M, gamma)?,
        solve_stein_transposed(L, N, gamma)?,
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
    let mut steps = 0;
    if let Some((X, s)) = doubling(F, M, MAX_DOUBLING_STEPS, DOUBLING_TOL) {
        steps = s;
        let mut how = verification;
        let mut r = verify(F, M, X.as_ref(), how);
        if r.bound > STEIN_TOLERANCE && how == Verification::Probed {
            how = Verification::Exact;
            r = verify(F, M, X.as_ref(), how);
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

/// The robust path: certify `rho(F) < 1` (else [`SteinError::NotStable`] with it), solve by
/// Bartels–Stewart and check the exact residual (else [`SteinError::Inaccurate`]).
/// `doubling_steps` records the doubling tried before, if any.
#[allow(non_snake_case)]
fn bartels_stewart_checked(
    F: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    doubling_steps: usize,
) -> Result<SteinSolution, SteinError> {
    let rho = spectral_radius(F);
    if rho >= 1.0 || !rho.is_finite() {
        return Err(SteinError::NotStable {
            spectral_radius: rho,
        });
    }
    let X = bartels_stewart(F, M)?;
    let residual = stein_residual(F, M, X.as_ref());
    if residual <= STEIN_TOLERANCE {
        return Ok(SteinSolution {
            X,
            residual,
            verification: Verification::Exact,
            method: SteinMethod::BartelsStewart,
            doubling_steps,
        });
    }
    Err(SteinError::Inaccurate {
        residual,
        tolerance: STEIN_TOLERANCE,
        spectral_radius: rho,
    })
}

/// A rigorous bound on the Frobenius norm of the tail neglected after a doubling step.
///
/// After step `j` (`X_{j+1} = X_j + D_j` with the increment `D_j = F_j^T X_j F_j` and
/// `F_j = F^(2^j)`), the neglected tail `T_{j+1} = X_inf - X_{j+1}` satisfies
/// `T_{j+1} = F_j^T T_j F_j` and `T_j = D_j + T_{j+1}`, so with `f = ||F_j||_F >= ||F_j||_2`:
/// `||T_{j+1}||_F <= f^2 (||D_j||_F + ||T_{j+1}||_F)`, i.e.
/// `||T_{j+1}||_F <= f^2 ||D_j||_F / (1 - f^2)` when `f < 1` (infinite otherwise).
/// It is never weaker than `f^4 ||X|| / (1 - f^2)` (as `||D_j||_F <= f^2 ||X_j||_F`) and
/// typically smaller by `||F_j||_F^2 / ||F_j||_2^2`, which saves a doubling step.
fn tail_bound(f_norm: f64, inc_norm: f64) -> f64 {
    let f2 = f_norm * f_norm;
    if f2 < 1.0 {
        f2 * inc_norm / (1.0 - f2)
    } else {
        f64::INFINITY
    }
}

/// Smith doubling for `X = M + F^T X F`, stopping when the neglected tail is at most
/// `rel_tol * ||X||_F` by the rigorous bound [`tail_bound`], or when the last increment
/// is below `rel_tol * ||X||_F` with `||F^(2^j)||_F <= 1/2`; either certifies
/// `rho(F) < 1`. `None` if that does not happen within `max_steps` steps or the iterates
/// blow up.
#[allow(non_snake_case)]
pub(crate) fn doubling(
    F: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    max_steps: usize,
    rel_tol: f64,
) -> Option<(Mat<f64>, usize)> {
    let n = F.nrows();
    let mut X = M.to_owned();
    if fro(M) == 0.0 {
        // X = 0, but only if rho(F) < 1: certify by squaring until ||F^(2^j)||_F <= 1/2.
        let mut Fk = F.to_owned();
        for step in 0..max_steps {
            let f_norm = fro(Fk.as_ref());
            if f_norm <= 0.5 {
                return Some((X, step));
            }
            if !f_norm.is_finite() || f_norm > 1e150 {
                return None;
            }
            Fk = mul(Fk.as_ref(), Fk.as_ref());
        }
        return None;
    }
    let mut XF = Mat::<f64>::zeros(n, n);
    let mut inc = Mat::<f64>::zeros(n, n);
    // F^(2^j) lives in `power` from the first squaring on (step 0 reads F itself), the
    // next square goes to `spare`.
    let (mut power, mut spare) = (Mat::<f64>::zeros(0, 0), Mat::<f64>::zeros(0, 0));
    for step in 0..max_steps {
        let Fk = if step == 0 { F } else { power.as_ref() };
        gemm(XF.as_mut(), Accum::Replace, X.as_ref(), Fk, 1.0);
        gemm_lower(&mut inc, Accum::Replace, Fk.transpose(), XF.as_ref(), 1.0);
        let (inc_norm, x_norm) = add_symmetric_lower(&mut X, &inc);
        if !x_norm.is_finite() {
            return None;
        }
        let f_norm = fro(Fk);
        if tail_bound(f_norm, inc_norm) <= rel_tol * x_norm
            || (inc_norm <= rel_tol * x_norm && f_norm <= 0.5)
        {
            return Some((X, step + 1));
        }
        if !f_norm.is_finite() || f_norm > 1e150 {
            return None;
        }
        if spare.nrows() != n {
            spare = Mat::zeros(n, n);
        }
        gemm(spare.as_mut(), Accum::Replace, Fk, Fk, 1.0);
        std::mem::swap(&mut power, &mut spare);
    }
    None
}

/// Bartels–Stewart for `X = M + F^T X F` on the real Schur form of `F`.
#[allow(non_snake_case, clippy::needless_range_loop)]
fn bartels_stewart(F: MatRef<'_, f64>, M: MatRef<'_, f64>) -> Result<Mat<f64>, SteinError> {
    let n = F.nrows();
    let schur = real_schur(F).ok_or(SteinError::Schur)?;
    if schur.dropped > 1e-10 {
        return Err(SteinError::Schur);
    }
    let Z = schur.Z.as_ref();
    let T = schur.T.as_ref();
    let TT = T.transpose().to_owned();
    let Mt = mul(Z.transpose(), mul(M, Z).as_ref());
    let blocks = &schur.blocks;
    let mut Y = Mat::<f64>::zeros(n, n);
    for (jb, &(cj, bj)) in blocks.iter().enumerate() {
        // W = Y[0:cj, 0:cj] T[0:cj, J]: the terms sum_{l<J} Y[k,l] T[l,J] for rows k < J.
        let W = if cj > 0 {
            mul(
                Y.as_ref().submatrix(0, 0, cj, cj),
                T.submatrix(0, cj, cj, bj),
            )
        } else {
            Mat::zeros(0, bj)
        };
        // G[i] = sum_{k<i} T[k,i]^T V_k, accumulated by rank updates.
        let mut G = Mat::<f64>::zeros(cj + bj, bj);
        for &(ci, bi) in &blocks[..=jb] {
            let mut WI = [[0.0f64; 2]; 2];
            if ci == cj {
                for p in 0..bi {
                    for q in 0..bj {
                        let mut s = 0.0;
                        for l in 0..cj {
                            s += Y[(l, cj + p)] * T[(l, cj + q)];
                        }
                        WI[p][q] = s;
                    }
                }
            } else {
                for p in 0..bi {
                    for q in 0..bj {
                        WI[p][q] = W[(ci + p, q)];
                    }
                }
            }
            let mut rhs = [[0.0f64; 2]; 2];
            for p in 0..bi {
                for q in 0..bj {
                    let mut s = Mt[(ci + p, cj + q)] + G[(ci + p, q)];
                    for r in 0..bi {
                        s += T[(ci + r, ci + p)] * WI[r][q];
                    }
                    rhs[p][q] = s;
                }
            }
            let YIJ = solve_small_stein(T, ci, bi, cj, bj, &rhs)?;
            let mut V = [[0.0f64; 2]; 2];
            for p in 0..bi {
                for q in 0..bj {
                    let mut s = WI[p][q];
                    for r in 0..bj {
                        s += YIJ[p][r] * T[(cj + r, cj + q)];
                    }
                    V[p][q] = s;
                    Y[(ci + p, cj + q)] = YIJ[p][q];
                    Y[(cj + q, ci + p)] = YIJ[p][q];
                }
            }
            let lo = ci + bi;
            let hi = cj + bj;
            for q in 0..bj {
                for p in 0..bi {
                    let v = V[p][q];
                    if v == 0.0 {
                        continue;
                    }
                    let col = TT.as_ref().col(ci + p);
                    for r in lo..hi {
                        G[(r, q)] += col[r] * v;
                    }
                }
            }
        }
    }
    let mut X = mul(Z, mul(Y.as_ref(), Z.transpose()).as_ref());
    symmetrize(&mut X);
    Ok(X)
}

/// Solve the `bi×bj` system `Y - T_II^T Y T_JJ = rhs` (at most 4 unknowns) by
/// Gaussian elimination with partial pivoting.
#[allow(non_snake_case, clippy::needless_range_loop)]
fn solve_small_stein(
    T: MatRef<'_, f64>,
    ci: usize,
    bi: usize,
    cj: usize,
    bj: usize,
    rhs: &[[f64; 2]; 2],
) -> Result<[[f64; 2]; 2], SteinError> {
    let m = bi * bj;
    let mut a = [[0.0f64; 5]; 4];
    for q in 0..bj {
        for p in 0..bi {
            let row = p + bi * q;
            for s in 0..bj {
                for r in 0..bi {
                    let col = r + bi * s;
                    let delta = if row == col { 1.0 } else { 0.0 };
                    a[row][col] = delta - T[(ci + r, ci + p)] * T[(cj + s, cj + q)];
                }
            }
            a[row][4] = rhs[p][q];
        }
    }
    let scale = a
        .iter()
        .take(m)
        .flat_map(|r| r[..m].iter())
        .fold(0.0f64, |s, v| s.max(v.abs()));
    for c in 0..m {
        let piv = (c..m)
            .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
            .unwrap_or(c);
        if a[piv][c].abs() <= 1e-14 * scale {
            return Err(SteinError::Singular);
        }
        a.swap(c, piv);
        for r in (c + 1)..m {
            let f = a[r][c] / a[c][c];
            for cc in c..m {
                a[r][cc] -= f * a[c][cc];
            }
            a[r][4] -= f * a[c][4];
        }
    }
    let mut x = [0.0f64; 4];
    for r in (0..m).rev() {
        let mut s = a[r][4];
        for cc in (r + 1)..m {
            s -= a[r][cc] * x[cc];
        }
        x[r] = s / a[r][r];
    }
    let mut out = [[0.0f64; 2]; 2];
    for q in 0..bj {
        for p in 0..bi {
            out[p][q] = x[p + bi * q];
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bartels_stewart_matches_doubling_small() {
        let L = faer::mat![[0.5, 0.3, 0.0], [-0.4, 0.5, 0.1], [0.0, 0.2, 0.3]];
        let M = faer::mat![[1.0, 0.1, 0.0], [0.1, 2.0, 0.3], [0.0, 0.3, 1.5]];
        let F = L.clone() * faer::Scale(0.9f64.sqrt());
        let (Xd, _) = doubling(F.as_ref(), M.as_ref(), 40, 1e-17).unwrap();
        let Xb = bartels_stewart(F.as_ref(), M.as_ref()).unwrap();
        let diff = (&Xd - &Xb).norm_l2() / Xd.norm_l2();
        assert!(diff < 1e-13, "diff {diff}");
        assert!(stein_residual(F.as_ref(), M.as_ref(), Xb.as_ref()) < 1e-14);
    }
}
