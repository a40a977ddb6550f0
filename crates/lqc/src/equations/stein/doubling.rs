//! Smith doubling, `X_{j+1} = X_j + F_j^T X_j F_j`, `F_{j+1} = F_j^2`, with a rigorous
//! bound on the neglected tail; and the paired doubling of `P_K` and `S_{K,Sigma}`, which
//! share the powers of `F`.

use faer::{Accum, Mat, MatRef};

use super::work::{fit, SteinWork};
use crate::linalg::{add_symmetric_lower, fro, gemm, gemm_lower, mul};

/// A rigorous bound on the Frobenius norm of the tail neglected after a doubling step.
///
/// After step `j` (`X_{j+1} = X_j + D_j` with the increment `D_j = F_j^T X_j F_j` and
/// `F_j = F^(2^j)`), the neglected tail `T_{j+1} = X_inf - X_{j+1}` satisfies
/// `T_{j+1} = F_j^T T_j F_j` and `T_j = D_j + T_{j+1}`, so with `f = ||F_j||_F >= ||F_j||_2`:
/// `||T_{j+1}||_F <= f^2 (||D_j||_F + ||T_{j+1}||_F)`, i.e.
/// `||T_{j+1}||_F <= f^2 ||D_j||_F / (1 - f^2)` when `f < 1` (infinite otherwise).
/// It is never weaker than `f^4 ||X|| / (1 - f^2)` (as `||D_j||_F <= f^2 ||X_j||_F`) and
/// typically smaller by `||F_j||_F^2 / ||F_j||_2^2`, which saves a doubling step.
pub(crate) fn tail_bound(f_norm: f64, inc_norm: f64) -> f64 {
    let f2 = f_norm * f_norm;
    if f2 < 1.0 {
        f2 * inc_norm / (1.0 - f2)
    } else {
        f64::INFINITY
    }
}

/// Whether a doubling on n×n matrices carries `G_j = (F^(2^j))^T` instead of `F^(2^j)`:
/// when its products go to nano-gemm (`n^3 <= lqc_sim::SMALL_PRODUCT_MAX_MNK`, n <= 16).
/// `G_{j+1} = G_j G_j` is `(F_j F_j)^T` bit for bit (the same multiply–adds in the same
/// order, with commuted factors), and then no product has a transposed left factor to
/// pack: `X_j F_j = X_j G_j^T` reads `G_j` with swapped strides, the increment is
/// `G_j (X_j F_j)`, and the residual check's `F^T (X F)` reads `F^T` from the work. One
/// transpose of `F` replaces a packing every step (callgrind, BENCHMARKS.md
/// "Design choices and what they buy").
pub(crate) fn carries_transpose(n: usize) -> bool {
    n * n * n <= lqc_sim::SMALL_PRODUCT_MAX_MNK
}

/// Smith doubling for `X = M + F^T X F` from `X_0 = M` (taken over as the storage of the
/// iterates), stopping when the neglected tail is at most
/// `rel_tol * ||X||_F` by the rigorous bound [`tail_bound`], or when the last increment
/// is below `rel_tol * ||X||_F` with `||F^(2^j)||_F <= 1/2`; either certifies
/// `rho(F) < 1`. `None` if that does not happen within `max_steps` steps or the iterates
/// blow up.
#[allow(non_snake_case)]
pub(crate) fn doubling_from(
    F: MatRef<'_, f64>,
    M: Mat<f64>,
    max_steps: usize,
    rel_tol: f64,
) -> Option<(Mat<f64>, usize)> {
    doubling_in(F, M, max_steps, rel_tol, &mut SteinWork::new())
}

/// [`doubling_from`] on the work matrices `work` (the same bits: every product into them
/// replaces what they held).
#[allow(non_snake_case)]
pub(crate) fn doubling_in(
    F: MatRef<'_, f64>,
    M: Mat<f64>,
    max_steps: usize,
    rel_tol: f64,
    work: &mut SteinWork,
) -> Option<(Mat<f64>, usize)> {
    let n = F.nrows();
    let carry_transpose = carries_transpose(n);
    if carry_transpose {
        fit(&mut work.Ft, n);
        lqc_sim::one_tile::transpose_into(work.Ft.as_mut(), F);
    }
    let mut X = M;
    if fro(X.as_ref()) == 0.0 {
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
    let SteinWork {
        XF,
        inc,
        power,
        spare,
        Ft,
    } = work;
    fit(XF, n);
    fit(inc, n);
    // F^(2^j) (or its transpose, [`carries_transpose`]) lives in `power` from the first
    // squaring on (step 0 reads F, or F^T from `Ft`), the next square goes to `spare`.
    for step in 0..max_steps {
        // F_j, and F_j^T (column-major when carried).
        let (Fk, Fkt) = match (step, carry_transpose) {
            (0, false) => (F, F.transpose()),
            (0, true) => (F, Ft.as_ref()),
            (_, false) => (power.as_ref(), power.as_ref().transpose()),
            (_, true) => (power.as_ref().transpose(), power.as_ref()),
        };
        gemm(XF.as_mut(), Accum::Replace, X.as_ref(), Fk, 1.0);
        gemm_lower(inc, Accum::Replace, Fkt, XF.as_ref(), 1.0);
        let (inc_norm, x_norm) = add_symmetric_lower(&mut X, inc);
        if !x_norm.is_finite() {
            return None;
        }
        // ||F_j||_F = ||F_j^T||_F, summed over the columns of whichever is stored (only
        // compared, never reported).
        let f_norm = fro(if carry_transpose { Fkt } else { Fk });
        if tail_bound(f_norm, inc_norm) <= rel_tol * x_norm
            || (inc_norm <= rel_tol * x_norm && f_norm <= 0.5)
        {
            return Some((X, step + 1));
        }
        if !f_norm.is_finite() || f_norm > 1e150 {
            return None;
        }
        fit(spare, n);
        if carry_transpose {
            gemm(spare.as_mut(), Accum::Replace, Fkt, Fkt, 1.0);
        } else {
            gemm(spare.as_mut(), Accum::Replace, Fk, Fk, 1.0);
        }
        std::mem::swap(power, spare);
    }
    None
}
