//! Matrix functions on faer matrices, as `lqc` computes them: traces, norms, eigenvalues
//! of symmetric matrices, the spectral radius, the inverse, log-determinant and Cholesky
//! factor of an SPD matrix. Public because a user checking a policy (`rho(A - B K)`) or a
//! result needs the same definitions the library uses.

use faer::{Mat, MatRef, Par};

use crate::linalg::{diagonal, symmetrize, TILE};

/// `Tr(A B) = sum_ij A_ij B_ji` without forming the product (walked in square tiles so
/// the transposed reads of `B` stay in cache).
pub fn trace_of_product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> f64 {
    assert_eq!(a.ncols(), b.nrows());
    assert_eq!(a.nrows(), b.ncols());
    let (rows, cols) = (a.nrows(), a.ncols());
    if rows <= TILE && cols <= TILE && a.row_stride() == 1 {
        // One tile: the same walk on raw columns.
        return lqc_sim::one_tile::trace_of_product(a, b);
    }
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
    match singular_values(a) {
        Some(s) => s.first().copied().unwrap_or(0.0),
        None => f64::NAN,
    }
}

/// Smallest singular value `sigma_min(A)` of a square matrix.
pub fn sigma_min(a: MatRef<'_, f64>) -> f64 {
    match singular_values(a) {
        Some(s) => s.last().copied().unwrap_or(0.0),
        None => f64::NAN,
    }
}

/// Singular values, descending: faer's `singular_values` with the parallelism of the
/// current call (`lqc_sim::kernels::par`) instead of faer's global one.
fn singular_values(a: MatRef<'_, f64>) -> Option<Vec<f64>> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::svd;
    let (m, n) = a.shape();
    let par = lqc_sim::kernels::par();
    let mut s = faer::diag::Diag::<f64>::zeros(m.min(n));
    let mut buf = MemBuffer::new(svd::svd_scratch::<f64>(
        m,
        n,
        svd::ComputeSvdVectors::No,
        svd::ComputeSvdVectors::No,
        par,
        Default::default(),
    ));
    svd::svd(
        a,
        s.as_mut(),
        None,
        None,
        par,
        MemStack::new(&mut buf),
        Default::default(),
    )
    .ok()?;
    Some((0..m.min(n)).map(|i| s[i]).collect())
}

/// Eigenvalues of a symmetric matrix (from its lower triangle), ascending.
pub fn eigenvalues_sym(a: MatRef<'_, f64>) -> Option<Vec<f64>> {
    self_adjoint_evd(a, false).map(|(s, _)| s)
}

/// Eigenvalues (ascending) and eigenvectors (the columns of `U`, `A = U diag(s) U^T`) of
/// a symmetric matrix, from its lower triangle.
pub fn eigen_sym(a: MatRef<'_, f64>) -> Option<(Vec<f64>, Mat<f64>)> {
    self_adjoint_evd(a, true).map(|(s, u)| (s, u.expect("eigenvectors were asked for")))
}

/// faer's self-adjoint eigendecomposition with the parallelism of the current call
/// (`lqc_sim::kernels::par`) instead of faer's global one.
fn self_adjoint_evd(a: MatRef<'_, f64>, vectors: bool) -> Option<(Vec<f64>, Option<Mat<f64>>)> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd;
    let n = a.nrows();
    let par = lqc_sim::kernels::par();
    let mut s = faer::diag::Diag::<f64>::zeros(n);
    let mut u = vectors.then(|| Mat::<f64>::zeros(n, n));
    let compute = if vectors {
        evd::ComputeEigenvectors::Yes
    } else {
        evd::ComputeEigenvectors::No
    };
    let mut buf = MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(
        n,
        compute,
        par,
        Default::default(),
    ));
    evd::self_adjoint_evd(
        a,
        s.as_mut(),
        u.as_mut().map(|u| u.as_mut()),
        par,
        MemStack::new(&mut buf),
        Default::default(),
    )
    .ok()?;
    Some(((0..n).map(|i| s[i]).collect(), u))
}

/// `D^{-1} A D` with `D` diagonal, its entries powers of 2 (so the similarity is exact in
/// floating point), chosen so that each row and column have comparable norms: the
/// balancing of Parlett & Reinsch (1969), LAPACK's `dgebal` without permutations. The
/// eigenvalues are `A`'s; an eigenvalue algorithm's backward error `eps ||A||` becomes
/// `eps ||D^{-1} A D||`, which for a badly scaled matrix (a closed loop `A - B K` with
/// `B_11 = 1e-12`) is many orders of magnitude smaller. `None` when `A` is already balanced
/// (no row or column was scaled).
pub fn balanced(a: MatRef<'_, f64>) -> Option<Mat<f64>> {
    let n = a.nrows();
    let mut m = a.to_owned();
    let mut changed = false;
    // LAPACK's rule: scale row/column i by f = 2^j when it shrinks c + r by 5% or more.
    for _sweep in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0f64, 0.0f64);
            for j in (0..n).filter(|&j| j != i) {
                c += m[(j, i)] * m[(j, i)];
                r += m[(i, j)] * m[(i, j)];
            }
            let (c, r) = (c.sqrt(), r.sqrt());
            if c == 0.0 || r == 0.0 || !c.is_finite() || !r.is_finite() {
                continue;
            }
            let (mut f, mut cc, mut rr) = (1.0f64, c, r);
            let s = c + r;
            while cc < rr / 2.0 && f < 2f64.powi(500) {
                cc *= 2.0;
                rr /= 2.0;
                f *= 2.0;
            }
            while cc >= rr * 2.0 && f > 2f64.powi(-500) {
                cc /= 2.0;
                rr *= 2.0;
                f /= 2.0;
            }
            if cc + rr < 0.95 * s {
                converged = false;
                changed = true;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    changed.then_some(m)
}

/// Spectral radius `rho(A) = max |lambda_i(A)|` of a square matrix.
///
/// From [`KRYLOV_RADIUS_MIN_N`] rows on, the eigenvalues of largest modulus alone, by a
/// Krylov–Schur iteration whose answer carries a residual certificate
/// ([`crate::krylov_radius`]); where it gives none, and below that size, every eigenvalue
/// (Hessenberg + multishift QR) of the balanced matrix ([`balanced`]: a
/// badly scaled `A`, e.g. a closed loop `A - B K` with a tiny entry of `B`, would
/// otherwise give an eigenvalue error of `eps ||A||`, a radius of 79159 for a true 0.878).
/// Below [`crate::tuning::PARALLEL_EIGENVALUES_MIN_N`] they run sequentially (faster there than
/// faer's parallel path), which leaves the other cores to work done beside it (see
/// `evaluate`); from it on, faer's kernels split in [`crate::tuning::EIGENVALUE_SPLIT`] parts,
/// whatever the thread count (the same bits with one thread or many).
/// Returns `f64::INFINITY` if the eigenvalue iteration fails (only on non-finite input).
pub fn spectral_radius(a: MatRef<'_, f64>) -> f64 {
    let b = (a.nrows() > 1 && a.is_all_finite())
        .then(|| balanced(a))
        .flatten();
    let m = b.as_ref().map_or(a, |b| b.as_ref());
    if m.nrows() >= KRYLOV_RADIUS_MIN_N {
        if let Some(k) = crate::krylov_radius::krylov_radius(m) {
            return k.radius;
        }
    }
    spectral_radius_unbalanced(m)
}

/// [`spectral_radius`] of `a` when its power `power = a^m` is at hand (a doubling's
/// `F^(2^j)`): from [`KRYLOV_RADIUS_MIN_N`] rows on, for an already balanced `a`, the
/// Krylov–Schur iteration on the power, certified on `a`
/// ([`crate::krylov_radius::krylov_radius_of_power`]); otherwise, and where that gives no
/// certificate, [`spectral_radius`] of `a`.
pub fn spectral_radius_from_power(a: MatRef<'_, f64>, power: MatRef<'_, f64>, m: u32) -> f64 {
    let on_power = a.nrows() >= KRYLOV_RADIUS_MIN_N && a.is_all_finite() && balanced(a).is_none();
    on_power
        .then(|| crate::krylov_radius::krylov_radius_of_power(a, power, m))
        .flatten()
        .map_or_else(|| spectral_radius(a), |k| k.radius)
}

/// Matrices with at least this many rows get their spectral radius from the Krylov–Schur
/// iteration of [`crate::krylov_radius`] (with its certificate, else the full
/// decomposition); below it every eigenvalue is cheaper (BENCHMARKS.md, "The exact core
/// against SciPy and SLICOT").
pub const KRYLOV_RADIUS_MIN_N: usize = 300;

/// The parallelism of an `n`×`n` eigenvalue computation, and whether it needs a pool of its
/// own: `Par::Seq` below [`crate::tuning::PARALLEL_EIGENVALUES_MIN_N`], else a split of
/// [`crate::tuning::EIGENVALUE_SPLIT`] parts. A split in a call with one thread
/// ([`lqc_sim::kernels::threads`]: `--threads 1`, or `lqc_sim::kernels::sequential`, as
/// for a sweep's job beside others) gets a one-thread pool of its own, where rayon runs
/// the parts in turn: rayon would otherwise hand them to the other threads of the pool the
/// call is in, or to its global pool outside any.
fn eigenvalue_par(n: usize) -> (Par, bool) {
    if n < crate::tuning::PARALLEL_EIGENVALUES_MIN_N {
        return (Par::Seq, false);
    }
    let own_pool = lqc_sim::kernels::threads() == 1;
    (Par::rayon(crate::tuning::EIGENVALUE_SPLIT), own_pool)
}

/// [`spectral_radius`] without balancing.
fn spectral_radius_unbalanced(a: MatRef<'_, f64>) -> f64 {
    let (par, own_pool) = eigenvalue_par(a.nrows());
    match own_pool
        .then(|| rayon::ThreadPoolBuilder::new().num_threads(1).build().ok())
        .flatten()
    {
        Some(pool) => pool.install(|| spectral_radius_with(a, par)),
        None => spectral_radius_with(a, par),
    }
}

/// `rho(A) = max |lambda_i(A)|` from faer's eigenvalues alone (Hessenberg + multishift QR)
/// of `A` as given (not balanced), with the parallelism `par` (the bits depend on its
/// degree, not on the pool's threads). The kernel of [`spectral_radius`], public for the
/// `eigenvalue_split` measurement. `f64::INFINITY` if the iteration fails or `A` is not
/// finite; 0 for an empty `A`.
pub fn spectral_radius_with(a: MatRef<'_, f64>, par: Par) -> f64 {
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
        par,
        params.into(),
    );
    let mut buf = MemBuffer::new(req);
    match evd::evd_real(
        a,
        re.as_mut(),
        im.as_mut(),
        None,
        None,
        par,
        MemStack::new(&mut buf),
        params.into(),
    ) {
        Ok(()) => (0..n).map(|i| re[i].hypot(im[i])).fold(0.0, f64::max),
        Err(_) => f64::INFINITY,
    }
}

/// The lower Cholesky factor of `a` (its lower triangle read; strict upper zero), with
/// the parallelism of the current call (`lqc_sim::kernels::par`: one thread inside a
/// small problem's computation, see [`crate::tuning::for_size`]). faer's `Llt::new` with that
/// parallelism instead of faer's global one; `None` if not positive definite.
pub(crate) fn llt_lower<T: faer::traits::RealField>(a: MatRef<'_, T>) -> Option<Mat<T>> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt::factor;
    let n = a.nrows();
    let par = lqc_sim::kernels::par();
    let mut l = Mat::zeros(n, n);
    l.copy_from_triangular_lower(a);
    let mut buf = MemBuffer::new(factor::cholesky_in_place_scratch::<T>(
        n,
        par,
        Default::default(),
    ));
    factor::cholesky_in_place(
        l.as_mut(),
        Default::default(),
        par,
        MemStack::new(&mut buf),
        Default::default(),
    )
    .ok()?;
    for j in 1..n {
        for i in 0..j {
            l[(i, j)] = faer::traits::math_utils::zero();
        }
    }
    Some(l)
}

/// Inverse of a symmetric positive definite matrix via Cholesky; `None` if not PD.
pub fn inverse_spd(a: MatRef<'_, f64>) -> Option<Mat<f64>> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt::inverse;
    let l = llt_lower(a)?;
    let n = a.nrows();
    let par = lqc_sim::kernels::par();
    let mut inv = Mat::zeros(n, n);
    let mut buf = MemBuffer::new(inverse::inverse_scratch::<f64>(n, par));
    inverse::inverse(inv.as_mut(), l.as_ref(), par, MemStack::new(&mut buf));
    crate::linalg::mirror_lower(&mut inv);
    symmetrize(&mut inv);
    Some(inv)
}

/// `X = A^{-1} B` for a symmetric positive definite `A` (Cholesky); `None` if not PD.
pub fn solve_spd(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Option<Mat<f64>> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::cholesky::llt::solve;
    let l = llt_lower(a)?;
    let par = lqc_sim::kernels::par();
    let mut x = b.to_owned();
    let mut buf = MemBuffer::new(solve::solve_in_place_scratch::<f64>(
        a.nrows(),
        b.ncols(),
        par,
    ));
    solve::solve_in_place(l.as_ref(), x.as_mut(), par, MemStack::new(&mut buf));
    Some(x)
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
    if a.nrows() <= crate::linalg::tiny::TINY_MAX_N {
        return crate::linalg::tiny::logdet_spd(a);
    }
    let l = llt_lower(a)?;
    Some((0..a.nrows()).map(|i| 2.0 * l[(i, i)].ln()).sum())
}

/// Lower Cholesky factor `L` with `A = L L^T`; `None` if not PD.
pub fn cholesky_lower(a: MatRef<'_, f64>) -> Option<Mat<f64>> {
    llt_lower(a)
}
