//! Matrix functions on faer matrices, as `lqc` computes them: traces, norms, eigenvalues
//! of symmetric matrices, the spectral radius, the inverse, log-determinant and Cholesky
//! factor of an SPD matrix. Public because a user checking a policy (`rho(A - B K)`) or a
//! result needs the same definitions the library uses.

use faer::{Mat, MatRef, Par, Side};

use crate::linalg::{diagonal, symmetrize, TILE};

/// `Tr(A B) = sum_ij A_ij B_ji` without forming the product (walked in square tiles so
/// the transposed reads of `B` stay in cache).
pub fn trace_of_product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> f64 {
    assert_eq!(a.ncols(), b.nrows());
    assert_eq!(a.nrows(), b.ncols());
    let (rows, cols) = (a.nrows(), a.ncols());
    let mut s = 0.0;
    for jb in (0..cols).step_by(TILE) {
        for ib in (0..rows).step_by(TILE) {
            for j in jb..(jb + TILE).min(cols) {
                for i in ib..(ib + TILE).min(rows) {
                    s += a[(i, j)] * b[(j, i)];
                }
            }
        }
    }
    s
}

/// Trace of a square matrix.
pub fn trace(a: MatRef<'_, f64>) -> f64 {
    (0..a.nrows()).map(|i| a[(i, i)]).sum()
}

/// Frobenius norm `||A||_F`.
pub fn norm_fro(a: MatRef<'_, f64>) -> f64 {
    a.norm_l2()
}

/// Spectral norm `||A||_2 = sigma_max(A)` (0 for an empty matrix).
pub fn norm_2(a: MatRef<'_, f64>) -> f64 {
    if a.nrows() == 0 || a.ncols() == 0 {
        return 0.0;
    }
    match a.singular_values() {
        Ok(s) => s.first().copied().unwrap_or(0.0),
        Err(_) => f64::NAN,
    }
}

/// Smallest singular value `sigma_min(A)` of a square matrix.
pub fn sigma_min(a: MatRef<'_, f64>) -> f64 {
    match a.singular_values() {
        Ok(s) => s.last().copied().unwrap_or(0.0),
        Err(_) => f64::NAN,
    }
}

/// Eigenvalues of a symmetric matrix (from its lower triangle), ascending.
pub fn eigenvalues_sym(a: MatRef<'_, f64>) -> Option<Vec<f64>> {
    a.self_adjoint_eigenvalues(Side::Lower).ok()
}

/// Spectral radius `rho(A) = max |lambda_i(A)|` of a square matrix.
///
/// Eigenvalues only (Hessenberg + multishift QR), run sequentially (faster than faer's
/// parallel path, BENCHMARKS.md "Parallelism"), which leaves the other cores to work done
/// beside it (see `evaluate`).
/// Returns `f64::INFINITY` if the eigenvalue iteration fails (only on non-finite input).
pub fn spectral_radius(a: MatRef<'_, f64>) -> f64 {
    use faer::diag::Diag;
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{self, ComputeEigenvectors, EvdParams};
    let n = a.nrows();
    if n == 0 {
        return 0.0;
    }
    if !a.is_all_finite() {
        return f64::INFINITY;
    }
    let params: EvdParams = faer::auto!(f64);
    let (mut re, mut im) = (Diag::<f64>::zeros(n), Diag::<f64>::zeros(n));
    let req = evd::evd_scratch::<f64>(
        n,
        ComputeEigenvectors::No,
        ComputeEigenvectors::No,
        Par::Seq,
        params.into(),
    );
    let mut buf = MemBuffer::new(req);
    match evd::evd_real(
        a,
        re.as_mut(),
        im.as_mut(),
        None,
        None,
        Par::Seq,
        MemStack::new(&mut buf),
        params.into(),
    ) {
        Ok(()) => (0..n).map(|i| re[i].hypot(im[i])).fold(0.0, f64::max),
        Err(_) => f64::INFINITY,
    }
}

/// Inverse of a symmetric positive definite matrix via Cholesky; `None` if not PD.
pub fn inverse_spd(a: MatRef<'_, f64>) -> Option<Mat<f64>> {
    use faer::linalg::solvers::DenseSolveCore;
    let llt = a.llt(Side::Lower).ok()?;
    let mut inv = llt.inverse();
    symmetrize(&mut inv);
    Some(inv)
}

/// `log det A` of a symmetric positive definite matrix via Cholesky (a diagonal `A` read off
/// its diagonal); `None` if not PD.
pub fn logdet_spd(a: MatRef<'_, f64>) -> Option<f64> {
    // A diagonal matrix (the paper's Sigma0 = I, a diagonal policy) needs no factorization.
    if let Some(d) = diagonal(a) {
        return d
            .iter()
            .all(|&v| v > 0.0)
            .then(|| d.iter().map(|v| v.ln()).sum());
    }
    let llt = a.llt(Side::Lower).ok()?;
    let l = llt.L();
    Some((0..a.nrows()).map(|i| 2.0 * l[(i, i)].ln()).sum())
}

/// Lower Cholesky factor `L` with `A = L L^T`; `None` if not PD.
pub fn cholesky_lower(a: MatRef<'_, f64>) -> Option<Mat<f64>> {
    let llt = a.llt(Side::Lower).ok()?;
    Some(llt.L().to_owned())
}
