//! Small dense-matrix helpers on top of faer used across the crate.
//!
//! Everything here works on `faer::Mat<f64>` / `MatRef<f64>`; nothing allocates
//! more than its result.

use std::sync::atomic::{AtomicBool, Ordering};

use faer::{Accum, Mat, MatRef, Par, Side};

use crate::error::ProblemError;

pub(crate) use lqc_sim::kernels::gemm_with;

/// The parallelism of dense kernels: the threads of the rayon pool the call runs in
/// (set from one place: `--threads`, `LQC_THREADS`, Python's `threads=`).
pub(crate) fn par() -> Par {
    lqc_sim::kernels::par()
}

/// The parallelism of kernels, passed explicitly: all the pool's threads, or one fewer
/// while a sequential companion task (the eigenvalues of a spectral radius, see
/// [`beside`]) holds a core, and all again from the first kernel after it is done (a
/// parallel product that counted on the busy core would wait for it at its barriers).
#[derive(Clone, Copy)]
pub(crate) struct Kernels<'a> {
    threads: usize,
    companion_busy: Option<&'a AtomicBool>,
}

impl Kernels<'_> {
    /// Every thread of the current pool.
    pub(crate) fn all() -> Kernels<'static> {
        Kernels {
            threads: rayon::current_num_threads(),
            companion_busy: None,
        }
    }

    /// The parallelism for the next kernel.
    pub(crate) fn par(&self) -> Par {
        let busy = self
            .companion_busy
            .is_some_and(|b| b.load(Ordering::Acquire));
        Par::rayon((self.threads - usize::from(busy)).max(1))
    }
}

/// Run a sequential `companion` task beside `main`, whose kernels get the
/// [`Kernels`] that leave the companion its core while it runs. With one thread, one
/// after the other.
pub(crate) fn beside<A: Send, B: Send>(
    companion: impl FnOnce() -> A + Send,
    main: impl FnOnce(Kernels<'_>) -> B + Send,
) -> (A, B) {
    let threads = rayon::current_num_threads();
    if threads < 2 {
        return (companion(), main(Kernels::all()));
    }
    let busy = AtomicBool::new(true);
    let kernels = Kernels {
        threads,
        companion_busy: Some(&busy),
    };
    rayon::join(
        || {
            let a = companion();
            busy.store(false, Ordering::Release);
            a
        },
        || main(kernels),
    )
}

/// `dst = alpha * a * b` (or `dst += alpha * a * b` with `Accum::Add`).
pub(crate) fn gemm(
    dst: faer::MatMut<'_, f64>,
    accum: Accum,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    alpha: f64,
) {
    gemm_with(dst, accum, a, b, alpha, par());
}

/// [`gemm`] with the parallelism of `kernels`.
pub(crate) fn gemm_in(
    kernels: Kernels<'_>,
    dst: faer::MatMut<'_, f64>,
    accum: Accum,
    a: MatRef<'_, f64>,
    b: MatRef<'_, f64>,
    alpha: f64,
) {
    gemm_with(dst, accum, a, b, alpha, kernels.par());
}

/// `a * b` as a new matrix.
pub(crate) fn mul(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut c = Mat::zeros(a.nrows(), b.ncols());
    gemm(c.as_mut(), Accum::Replace, a, b, 1.0);
    c
}

/// Side of the square tiles in which [`symmetrize`] and [`mirror_lower`] walk a matrix,
/// so that both the column-major reads and the transposed writes stay in cache.
const TILE: usize = 32;

/// Visit every strictly-lower index `(i, j)`, `i > j`, of an n×n matrix tile by tile.
fn for_each_lower(n: usize, mut f: impl FnMut(usize, usize)) {
    for jb in (0..n).step_by(TILE) {
        for ib in (jb..n).step_by(TILE) {
            for j in jb..(jb + TILE).min(n) {
                for i in ib.max(j + 1)..(ib + TILE).min(n) {
                    f(i, j);
                }
            }
        }
    }
}

/// Apply `f(lower, upper)` to every pair `(m[i,j], m[j,i])` with `i > j`, tile by tile.
fn for_each_pair(m: &mut Mat<f64>, f: impl Fn(&mut f64, &mut f64)) {
    for_each_lower(m.nrows(), |i, j| {
        let (mut lo, mut up) = (m[(i, j)], m[(j, i)]);
        f(&mut lo, &mut up);
        m[(i, j)] = lo;
        m[(j, i)] = up;
    });
}

/// `(M + M^T) / 2`, in place.
pub(crate) fn symmetrize(m: &mut Mat<f64>) {
    for_each_pair(m, |lo, up| {
        let v = 0.5 * (*lo + *up);
        *lo = v;
        *up = v;
    });
}

/// Copy the lower triangle onto the upper triangle, in place.
pub(crate) fn mirror_lower(m: &mut Mat<f64>) {
    for_each_pair(m, |lo, up| *up = *lo);
}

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

/// Check every entry is finite; the error names the matrix and the first bad index.
pub(crate) fn check_finite(name: &'static str, a: MatRef<'_, f64>) -> Result<(), ProblemError> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            let v = a[(i, j)];
            if !v.is_finite() {
                return Err(ProblemError::NonFinite {
                    matrix: name,
                    row: i,
                    col: j,
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Check the shape; the error names the matrix and both shapes.
pub(crate) fn check_shape(
    name: &'static str,
    a: MatRef<'_, f64>,
    rows: usize,
    cols: usize,
) -> Result<(), ProblemError> {
    if a.nrows() != rows || a.ncols() != cols {
        return Err(ProblemError::Shape {
            matrix: name,
            rows: a.nrows(),
            cols: a.ncols(),
            expected_rows: rows,
            expected_cols: cols,
        });
    }
    Ok(())
}

/// Check symmetry up to `1e-10 * max(1, max|a_ij|)`; the error carries the largest asymmetry.
pub(crate) fn check_symmetric(name: &'static str, a: MatRef<'_, f64>) -> Result<(), ProblemError> {
    let n = a.nrows();
    let scale = a.norm_max().max(1.0);
    let (mut worst, mut wi, mut wj) = (0.0_f64, 0, 0);
    for j in 0..n {
        for i in (j + 1)..n {
            let d = (a[(i, j)] - a[(j, i)]).abs();
            if d > worst {
                worst = d;
                wi = i;
                wj = j;
            }
        }
    }
    if worst > 1e-10 * scale {
        return Err(ProblemError::NotSymmetric {
            matrix: name,
            row: wi,
            col: wj,
            asymmetry: worst,
        });
    }
    Ok(())
}

/// Smallest eigenvalue of the symmetric part of `a`.
pub(crate) fn min_eigenvalue(name: &'static str, a: MatRef<'_, f64>) -> Result<f64, ProblemError> {
    let mut s = a.to_owned();
    symmetrize(&mut s);
    let ev = eigenvalues_sym(s.as_ref()).ok_or(ProblemError::Eigen(name))?;
    Ok(ev.first().copied().unwrap_or(0.0))
}

/// Rounding tolerance for definiteness tests: `100 n eps max|a_ij|`.
fn definiteness_tol(a: MatRef<'_, f64>) -> f64 {
    1e2 * f64::EPSILON * (a.nrows() as f64) * a.norm_max()
}

/// The diagonal of `a` if every off-diagonal entry is exactly zero (`W = w I`, `D0 = I`
/// and other diagonal inputs are common; their definiteness is read off the diagonal).
fn diagonal(a: MatRef<'_, f64>) -> Option<Vec<f64>> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            if i != j && a[(i, j)] != 0.0 {
                return None;
            }
        }
    }
    Some((0..a.nrows()).map(|i| a[(i, i)]).collect())
}

/// Check positive semidefiniteness up to rounding (`lambda_min >= -100 n eps max|a_ij|`).
///
/// Fast paths: a diagonal matrix is read off its diagonal; otherwise a Cholesky
/// factorization of `A + tol I` succeeds (`n^3/3` flops). Only when it fails is the
/// smallest eigenvalue computed, to decide and to report it.
pub(crate) fn check_psd(name: &'static str, a: MatRef<'_, f64>) -> Result<(), ProblemError> {
    let tol = definiteness_tol(a).max(f64::MIN_POSITIVE);
    if let Some(d) = diagonal(a) {
        let min = d.iter().copied().fold(f64::INFINITY, f64::min);
        if min < -tol {
            return Err(ProblemError::NotPositiveSemidefinite {
                matrix: name,
                min_eigenvalue: min,
            });
        }
        return Ok(());
    }
    let shifted = Mat::from_fn(a.nrows(), a.ncols(), |i, j| {
        a[(i, j)] + if i == j { tol } else { 0.0 }
    });
    if shifted.llt(Side::Lower).is_ok() {
        return Ok(());
    }
    let min = min_eigenvalue(name, a)?;
    if min < -tol {
        return Err(ProblemError::NotPositiveSemidefinite {
            matrix: name,
            min_eigenvalue: min,
        });
    }
    Ok(())
}

/// Check positive definiteness: a Cholesky factorization must succeed with pivots that
/// are not negligible (`l_ii^2 > 100 n eps max|a_ij|`). On failure the smallest eigenvalue
/// is computed for the message.
pub(crate) fn check_pd(name: &'static str, a: MatRef<'_, f64>) -> Result<(), ProblemError> {
    let tol = definiteness_tol(a);
    if let Some(d) = diagonal(a) {
        // The same test as the Cholesky pivots below: l_ii^2 = a_ii > tol.
        let min = d.iter().copied().fold(f64::INFINITY, f64::min);
        if d.iter().all(|&v| v > tol) {
            return Ok(());
        }
        return Err(ProblemError::NotPositiveDefinite {
            matrix: name,
            min_eigenvalue: min,
            tolerance: tol,
        });
    }
    if let Ok(llt) = a.llt(Side::Lower) {
        let l = llt.L();
        if (0..a.nrows()).all(|i| l[(i, i)] * l[(i, i)] > tol) {
            return Ok(());
        }
    }
    let min = min_eigenvalue(name, a)?;
    Err(ProblemError::NotPositiveDefinite {
        matrix: name,
        min_eigenvalue: min,
        tolerance: tol,
    })
}
/// Fast Frobenius norm (plain sum of squares, vectorizable). faer's `norm_l2` guards
/// against overflow with scaling and is ~5x slower; our matrices are far from
/// overflow, and a non-finite result is handled by the callers.
pub(crate) fn fro(a: MatRef<'_, f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        let c = a.col(j);
        if let Some(c) = c.try_as_col_major() {
            let sl = c.as_slice();
            let mut acc = [0.0f64; 4];
            let chunks = sl.chunks_exact(4);
            let rem = chunks.remainder();
            for ch in chunks {
                for t in 0..4 {
                    acc[t] += ch[t] * ch[t];
                }
            }
            s += acc.iter().sum::<f64>() + rem.iter().map(|v| v * v).sum::<f64>();
        } else {
            for i in 0..a.nrows() {
                s += c[i] * c[i];
            }
        }
    }
    if s.is_finite() && s > 1e-280 {
        return s.sqrt();
    }
    // The squares overflowed (entries beyond ~1e154) or underflowed: faer's scaled norm.
    a.norm_l2()
}

/// `dst = alpha * lhs * rhs` (or `dst += ...` with `Accum::Add`) into the lower triangle of
/// `dst` only (the upper triangle is left as it was): half the flops of the product, for a
/// product known to be symmetric.
pub(crate) fn gemm_lower(
    dst: &mut Mat<f64>,
    accum: Accum,
    lhs: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    alpha: f64,
) {
    gemm_lower_in(Kernels::all(), dst, accum, lhs, rhs, alpha)
}

/// [`gemm_lower`] with the parallelism of `kernels`.
pub(crate) fn gemm_lower_in(
    kernels: Kernels<'_>,
    dst: &mut Mat<f64>,
    accum: Accum,
    lhs: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    alpha: f64,
) {
    use faer::linalg::matmul::triangular::{self, BlockStructure};
    triangular::matmul(
        dst.as_mut(),
        BlockStructure::TriangularLower,
        accum,
        lhs,
        BlockStructure::Rectangular,
        rhs,
        BlockStructure::Rectangular,
        alpha,
        kernels.par(),
    );
    lqc_sim::kernels::clear_simd_upper();
}

/// `dst = alpha * lhs * rhs` where the product is known to be symmetric: only the
/// lower triangle is computed (half the flops), then mirrored.
pub(crate) fn gemm_sym(dst: &mut Mat<f64>, lhs: MatRef<'_, f64>, rhs: MatRef<'_, f64>, alpha: f64) {
    gemm_lower(dst, Accum::Replace, lhs, rhs, alpha);
    mirror_lower(dst);
}

/// `X += D` for a symmetric `X` and a symmetric increment `D` of which only the lower
/// triangle is read, in one tiled pass that also writes `X`'s upper triangle; returns
/// `(||D||_F, ||X + D||_F)`. (Fuses the mirror, the addition and both norms of a
/// doubling step.)
pub(crate) fn add_symmetric_lower(X: &mut Mat<f64>, D: &Mat<f64>) -> (f64, f64) {
    let n = X.nrows();
    let (mut d2, mut x2) = (0.0, 0.0);
    for i in 0..n {
        let v = X[(i, i)] + D[(i, i)];
        X[(i, i)] = v;
        d2 += D[(i, i)] * D[(i, i)];
        x2 += v * v;
    }
    for_each_lower(n, |i, j| {
        let d = D[(i, j)];
        let v = X[(i, j)] + d;
        X[(i, j)] = v;
        X[(j, i)] = v;
        d2 += 2.0 * d * d;
        x2 += 2.0 * v * v;
    });
    (d2.sqrt(), x2.sqrt())
}

/// `dst += alpha * lhs * rhs` for symmetric `dst` and a product known to be symmetric:
/// only the lower triangle is updated (half the flops), then mirrored.
pub(crate) fn gemm_sym_add(
    dst: &mut Mat<f64>,
    lhs: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    alpha: f64,
) {
    gemm_lower(dst, Accum::Add, lhs, rhs, alpha);
    mirror_lower(dst);
}

/// `alpha * lhs * rhs` for a product known to be symmetric, as a new matrix.
pub(crate) fn mul_sym(lhs: MatRef<'_, f64>, rhs: MatRef<'_, f64>, alpha: f64) -> Mat<f64> {
    let mut d = Mat::zeros(lhs.nrows(), rhs.ncols());
    gemm_sym(&mut d, lhs, rhs, alpha);
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The diagonal fast path of `logdet_spd` agrees with the Cholesky path.
    #[test]
    fn logdet_of_diagonal_and_full_matrices() {
        let d = faer::mat![[2.0, 0.0], [0.0, 3.0]];
        assert!((logdet_spd(d.as_ref()).unwrap() - 6f64.ln()).abs() < 1e-15);
        assert_eq!(
            logdet_spd(faer::mat![[1.0, 0.0], [0.0, -1.0]].as_ref()),
            None
        );
        assert_eq!(
            logdet_spd(faer::mat![[1.0, 0.0], [0.0, 0.0]].as_ref()),
            None
        );
        let a = faer::mat![[2.0, 0.5], [0.5, 3.0]];
        assert!((logdet_spd(a.as_ref()).unwrap() - 5.75f64.ln()).abs() < 1e-15);
    }

    /// `main`'s kernels leave the companion its core exactly while it runs, and get every
    /// thread again after.
    #[test]
    fn beside_leaves_the_companion_its_core_while_it_runs() {
        use std::sync::mpsc;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        pool.install(|| {
            let (go, wait) = mpsc::channel::<()>();
            let (done, finished) = mpsc::channel::<()>();
            let (_, seen) = beside(
                move || {
                    wait.recv().unwrap();
                    done.send(()).unwrap();
                },
                move |kernels| {
                    let during = kernels.par();
                    go.send(()).unwrap();
                    finished.recv().unwrap();
                    let mut after = kernels.par();
                    for _ in 0..1000 {
                        if after == Par::rayon(3) {
                            break;
                        }
                        std::thread::sleep(std::time::Duration::from_millis(1));
                        after = kernels.par();
                    }
                    (during, after)
                },
            );
            assert_eq!(seen.0, Par::rayon(2));
            assert_eq!(seen.1, Par::rayon(3));
        });
    }
}
