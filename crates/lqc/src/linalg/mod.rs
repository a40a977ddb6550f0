//! The crate's dense kernels on top of faer: the parallelism of a call, products (full,
//! lower triangle, symmetric), symmetrization; validation of user matrices
//! ([`checks`]). Everything works on `faer::Mat<f64>` / `MatRef<f64>`; nothing allocates
//! more than its result. The matrix functions users may want too (norms, eigenvalues,
//! the spectral radius, SPD inverse, log-determinant, Cholesky) are [`crate::matrix`].

mod checks;
mod lu;
pub(crate) mod tiny;

pub(crate) use crate::matrix::*;
pub(crate) use checks::*;
pub(crate) use lu::Lu;

use std::sync::atomic::{AtomicBool, Ordering};

use faer::{Accum, Mat, MatRef, Par};
use lqc_sim::kernels::{column, column_mut};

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
            threads: lqc_sim::kernels::threads(),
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
    let threads = lqc_sim::kernels::threads();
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
pub(crate) const TILE: usize = 32;
const _: () = assert!(TILE == lqc_sim::one_tile::ONE_TILE);

/// Visit every strictly-lower index `(i, j)`, `i > j`, of an n×n matrix tile by tile.
pub(crate) fn for_each_lower(n: usize, mut f: impl FnMut(usize, usize)) {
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
    if m.nrows() <= TILE && m.nrows() == m.ncols() {
        return lqc_sim::one_tile::symmetrize(m.as_mut());
    }
    for_each_pair(m, |lo, up| {
        let v = 0.5 * (*lo + *up);
        *lo = v;
        *up = v;
    });
}

/// Copy the lower triangle onto the upper triangle, in place.
pub(crate) fn mirror_lower(m: &mut Mat<f64>) {
    if m.nrows() <= TILE && m.nrows() == m.ncols() {
        return lqc_sim::one_tile::mirror_lower(m.as_mut());
    }
    for_each_pair(m, |lo, up| *up = *lo);
}

/// Fast Frobenius norm (plain sum of squares, vectorizable). faer's `norm_l2` guards
/// against overflow with scaling and is ~5x slower; our matrices are far from
/// overflow, and a non-finite result is handled by the callers.
pub(crate) fn fro(a: MatRef<'_, f64>) -> f64 {
    // Each column's squares in four running sums, then the remainder.
    let column_sum = |sl: &[f64]| {
        let mut acc = [0.0f64; 4];
        let chunks = sl.chunks_exact(4);
        let rem = chunks.remainder();
        for ch in chunks {
            for t in 0..4 {
                acc[t] += ch[t] * ch[t];
            }
        }
        acc.iter().sum::<f64>() + rem.iter().map(|v| v * v).sum::<f64>()
    };
    let mut s = 0.0;
    if a.row_stride() == 1 {
        lqc_sim::kernels::for_each_column(a, |c| s += column_sum(c));
    } else {
        for j in 0..a.ncols() {
            let c = a.col(j);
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

/// Rows from which [`gemm_lower`] uses faer's triangular product; below, the whole small
/// product is cheaper than the triangular recursion's bookkeeping (callgrind, 200 RPG
/// iterations: n = 10 -4%, n = 16 -3.5%, n = 20 +0.4%, n = 30 +3%). The lower triangle is
/// the same bits either way (the same dot products; compared on RPG runs at n = 10, 30, 60).
pub(crate) const TRIANGULAR_MIN_N: usize = 20;

/// `dst = alpha * lhs * rhs` (or `dst += ...` with `Accum::Add`) into the lower triangle of
/// `dst`: half the flops of the product, for a product known to be symmetric. Callers read
/// only the lower triangle afterwards (or mirror it): the upper one is left as it was, or,
/// below [`TRIANGULAR_MIN_N`] rows, holds the product's upper part.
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
    if dst.nrows() < TRIANGULAR_MIN_N {
        gemm_with(dst.as_mut(), accum, lhs, rhs, alpha, kernels.par());
        return;
    }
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

/// `X_ii += D_ii` for every `i`, returning the sums of `D_ii^2` and of the new `X_ii^2`
/// (the start of [`add_symmetric_lower`]'s norms).
#[allow(non_snake_case)]
fn add_diagonal(X: &mut Mat<f64>, D: &Mat<f64>) -> (f64, f64) {
    let (mut d2, mut x2) = (0.0, 0.0);
    for i in 0..X.nrows() {
        let v = X[(i, i)] + D[(i, i)];
        X[(i, i)] = v;
        d2 += D[(i, i)] * D[(i, i)];
        x2 += v * v;
    }
    (d2, x2)
}

/// `X += D` for a symmetric `X` and a symmetric increment `D` of which only the lower
/// triangle is read, in one tiled pass that also writes `X`'s upper triangle; returns
/// `(||D||_F, ||X + D||_F)`. (Fuses the mirror, the addition and both norms of a
/// doubling step.)
pub(crate) fn add_symmetric_lower(X: &mut Mat<f64>, D: &Mat<f64>) -> (f64, f64) {
    let n = X.nrows();
    if n <= TILE {
        // One tile: the same walk on raw columns.
        return lqc_sim::one_tile::add_symmetric_lower(X.as_mut(), D.as_ref());
    }
    let (mut d2, mut x2) = add_diagonal(X, D);
    // The strictly lower part tile by tile in `for_each_lower`'s order (the same sums, bit
    // for bit), on column slices; each tile's sums are then mirrored from a buffer, one
    // contiguous piece of a column at a time.
    let mut tile = [0.0f64; TILE * TILE];
    for jb in (0..n).step_by(TILE) {
        let je = (jb + TILE).min(n);
        for ib in (jb..n).step_by(TILE) {
            let ie = (ib + TILE).min(n);
            for j in jb..je {
                let lo = ib.max(j + 1);
                if lo >= ie {
                    continue;
                }
                let d = &column(D.as_ref(), j)[lo..ie];
                let x = &mut column_mut(X.as_mut(), j)[lo..ie];
                let t = &mut tile[(j - jb) * TILE..][lo - ib..ie - ib];
                for ((x, &d), t) in x.iter_mut().zip(d).zip(t) {
                    let v = *x + d;
                    *x = v;
                    *t = v;
                    d2 += 2.0 * d * d;
                    x2 += 2.0 * v * v;
                }
            }
            for i in ib..ie {
                let hi = je.min(i);
                if hi <= jb {
                    continue;
                }
                let x = &mut column_mut(X.as_mut(), i)[jb..hi];
                for (j, x) in (jb..hi).zip(x) {
                    *x = tile[(j - jb) * TILE + (i - ib)];
                }
            }
        }
    }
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
    use crate::matrix::logdet_spd;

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

    /// The slice walk of `add_symmetric_lower` gives the bits of the plain walk over
    /// `for_each_lower`: the same sum, the mirrored upper triangle and the same norms.
    #[test]
    #[allow(non_snake_case)]
    fn add_symmetric_lower_is_the_plain_walk_bit_for_bit() {
        for n in [33usize, 64, 75, 130] {
            let X0 = Mat::from_fn(n, n, |i, j| {
                ((i * 7 + j * 3) % 11) as f64 / 7.0 + (i + j) as f64
            });
            let X0 = &X0 + X0.transpose();
            let D = Mat::from_fn(n, n, |i, j| ((i * 13 + j * 5) % 17) as f64 / 3.0 - 2.5);
            let mut plain = X0.clone();
            let (mut d2, mut x2) = add_diagonal(&mut plain, &D);
            for_each_lower(n, |i, j| {
                let d = D[(i, j)];
                let v = plain[(i, j)] + d;
                plain[(i, j)] = v;
                plain[(j, i)] = v;
                d2 += 2.0 * d * d;
                x2 += 2.0 * v * v;
            });
            let mut X = X0.clone();
            let (dn, xn) = add_symmetric_lower(&mut X, &D);
            assert_eq!(X, plain, "n = {n}");
            assert_eq!(dn.to_bits(), d2.sqrt().to_bits(), "n = {n}");
            assert_eq!(xn.to_bits(), x2.sqrt().to_bits(), "n = {n}");
        }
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
