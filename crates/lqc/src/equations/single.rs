//! The solver's single-precision kernels: SDA's doublings ([`super::sda`]'s recurrences,
//! low-rank while `G_j`'s factor has at most `n/2` columns, then dense) and the Smith
//! doubling of a Newton correction, in `f32`, whose products run at twice the `f64` rate
//! on this hardware (AVX-512: 16 lanes instead of 8).
//!
//! Neither result is returned to a user as it is. SDA's `H_j` reaches `1e-7` to `1e-6` of
//! `P` in single precision; [`super::riccati`] then takes Newton (Hewer) steps whose
//! residual `Res(P)` is formed in double precision and whose correction
//! `D = Res + gamma L^T D L` is solved here to a relative `1e-5`. This is mixed-precision
//! iterative refinement (Higham, *Accuracy and Stability of Numerical Algorithms*, ch. 12;
//! LAPACK's `dsgesv`): each step multiplies the error by about `1e-5` (the solve) plus the
//! square of the error (Newton). One step takes that to ~`1e-14`,
//! below the polish's stopping residual (a tenth of the tolerance), and the returned `P`
//! meets the same double-precision residual check as the double-only path.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::lu::partial_pivoting::{factor, solve};
use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{self, BlockStructure};
use faer::{Accum, Conj, Mat, MatMut, MatRef, Par};

/// SDA in single precision stops when the relative increment of `H_j` is at most this:
/// about where single precision's rounding (`6e-8`, amplified by `W_j`'s conditioning)
/// takes over.
pub const SINGLE_SDA_INCREMENT: f64 = 1e-5;

/// The Newton correction's Smith doubling in single precision stops when its neglected
/// tail is at most this times `||D||_F`.
pub const SINGLE_CORRECTION_TOLERANCE: f64 = 1e-5;

fn par() -> Par {
    lqc_sim::kernels::par()
}

fn to_single(a: MatRef<'_, f64>) -> Mat<f32> {
    let mut s = Mat::<f32>::zeros(a.nrows(), a.ncols());
    for j in 0..a.ncols() {
        for (d, &v) in s.col_as_slice_mut(j).iter_mut().zip(a.col(j).iter()) {
            *d = v as f32;
        }
    }
    s
}

fn to_double(a: MatRef<'_, f32>) -> Mat<f64> {
    let mut d = Mat::<f64>::zeros(a.nrows(), a.ncols());
    for j in 0..a.ncols() {
        for (d, &v) in d.col_as_slice_mut(j).iter_mut().zip(a.col(j).iter()) {
            *d = v as f64;
        }
    }
    d
}

/// `||a||_F`, accumulated in double precision.
fn fro(a: MatRef<'_, f32>) -> f64 {
    (0..a.ncols())
        .map(|j| {
            a.col(j)
                .iter()
                .map(|&v| (v as f64) * (v as f64))
                .sum::<f64>()
        })
        .sum::<f64>()
        .sqrt()
}

fn gemm(dst: MatMut<'_, f32>, accum: Accum, a: MatRef<'_, f32>, b: MatRef<'_, f32>) {
    matmul(dst, accum, a, b, 1.0f32, par());
    lqc_sim::kernels::clear_simd_upper();
}

/// `dst = a b` into the lower triangle of `dst`, for a product known to be symmetric
/// (half the flops; the upper triangle is left as it was).
fn gemm_lower(dst: &mut Mat<f32>, a: MatRef<'_, f32>, b: MatRef<'_, f32>) {
    triangular::matmul(
        dst.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Replace,
        a,
        BlockStructure::Rectangular,
        b,
        BlockStructure::Rectangular,
        1.0f32,
        par(),
    );
    lqc_sim::kernels::clear_simd_upper();
}

/// `X += D` for symmetric `X` and an increment of which only the lower triangle is
/// read, in one tiled pass that writes both triangles of `X`; returns `(||D||_F,
/// ||X + D||_F)` accumulated in double precision (`linalg::add_symmetric_lower`'s walk).
#[allow(non_snake_case)]
fn add_symmetric_lower(X: &mut Mat<f32>, D: &Mat<f32>) -> (f64, f64) {
    let n = X.nrows();
    let (mut d2, mut x2) = (0.0f64, 0.0f64);
    for i in 0..n {
        let v = X[(i, i)] + D[(i, i)];
        X[(i, i)] = v;
        d2 += (D[(i, i)] as f64).powi(2);
        x2 += (v as f64).powi(2);
    }
    crate::linalg::for_each_lower(n, |i, j| {
        let d = D[(i, j)];
        let v = X[(i, j)] + d;
        X[(i, j)] = v;
        X[(j, i)] = v;
        d2 += 2.0 * (d as f64).powi(2);
        x2 += 2.0 * (v as f64).powi(2);
    });
    (d2.sqrt(), x2.sqrt())
}

/// `rhs <- W^{-1} rhs` with `W`'s LU factors (`P W = L U`).
fn lu_solve(lu: MatRef<'_, f32>, perm: faer::perm::PermRef<'_, usize>, rhs: MatMut<'_, f32>) {
    let n = lu.nrows();
    let mut buf = MemBuffer::new(solve::solve_in_place_scratch::<usize, f32>(
        n,
        rhs.ncols(),
        par(),
    ));
    solve::solve_in_place_with_conj(lu, lu, perm, Conj::No, rhs, par(), MemStack::new(&mut buf));
}

/// `G_j = U S U^T` in single precision: the factor `U` (n×r) and `S^{-1}` (r×r), as in
/// [`super::sda::LowRank`].
#[allow(non_snake_case)]
struct LowRank {
    U: Mat<f32>,
    Sinv: Mat<f32>,
}

/// A low-rank step's factor with `M = S^{-1} + U^T H U` and its Cholesky factor `L`.
#[allow(non_snake_case)]
struct Woodbury {
    low_rank: LowRank,
    M: Mat<f32>,
    L: Mat<f32>,
}

/// Whether a factor with `r` columns makes a step of n states low-rank (as in double
/// precision: from [`super::sda::LOW_RANK_SDA_MIN_N`] states, `r <= n/2`).
fn low_rank_pays(n: usize, r: usize) -> bool {
    n >= super::sda::LOW_RANK_SDA_MIN_N && 2 * r <= n
}

/// `WA = W^{-1} A = A - U M^{-1} (H U)^T A` with `M = S^{-1} + U^T H U` (the
/// Sherman–Morrison–Woodbury form of [`super::sda`]); `None` if `M` is not numerically
/// positive definite (the step is then dense).
#[allow(non_snake_case)]
fn woodbury_solve(
    A: MatRef<'_, f32>,
    H: MatRef<'_, f32>,
    low_rank: LowRank,
    WA: &mut Mat<f32>,
) -> Option<Woodbury> {
    use faer::linalg::cholesky::llt::solve;
    let (n, r) = low_rank.U.shape();
    let mut HU = Mat::<f32>::zeros(n, r);
    gemm(HU.as_mut(), Accum::Replace, H, low_rank.U.as_ref());
    let mut M = low_rank.Sinv.clone();
    gemm(M.as_mut(), Accum::Add, low_rank.U.transpose(), HU.as_ref());
    let L = crate::matrix::llt_lower(M.as_ref())?;
    // Y = M^{-1} (H U)^T A.
    let mut Y = Mat::<f32>::zeros(r, n);
    gemm(Y.as_mut(), Accum::Replace, HU.transpose(), A);
    drop(HU);
    let mut buf = MemBuffer::new(solve::solve_in_place_scratch::<f32>(r, n, par()));
    solve::solve_in_place(L.as_ref(), Y.as_mut(), par(), MemStack::new(&mut buf));
    WA.copy_from(A);
    matmul(
        WA.as_mut(),
        Accum::Add,
        low_rank.U.as_ref(),
        Y.as_ref(),
        -1.0f32,
        par(),
    );
    lqc_sim::kernels::clear_simd_upper();
    Some(Woodbury { low_rank, M, L })
}

/// `G += C C^T` with `C = A U L^{-T}`; with `next`, the factor of the next `G`:
/// `U' = [U, A U]`, `S'^{-1} = diag(S^{-1}, M)`.
#[allow(non_snake_case)]
fn woodbury_update_G(
    A: MatRef<'_, f32>,
    G: &mut Mat<f32>,
    inc: &mut Mat<f32>,
    w: Woodbury,
    next: bool,
) -> (f64, Option<LowRank>) {
    use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
    let Woodbury { low_rank, M, L } = w;
    let (n, r) = low_rank.U.shape();
    let mut AU = Mat::<f32>::zeros(n, r);
    gemm(AU.as_mut(), Accum::Replace, A, low_rank.U.as_ref());
    // C^T = L^{-1} (A U)^T.
    let mut Ct = AU.transpose().to_owned();
    solve_lower_triangular_in_place(L.as_ref(), Ct.as_mut(), par());
    gemm_lower(inc, Ct.transpose(), Ct.as_ref());
    let (_, gn) = add_symmetric_lower(G, inc);
    drop(Ct);
    if !next {
        return (gn, None);
    }
    let (U, Sinv) = super::sda::next_factor(
        low_rank.U.as_ref(),
        AU.as_ref(),
        low_rank.Sinv.as_ref(),
        M.as_ref(),
    );
    (gn, Some(LowRank { U, Sinv }))
}

/// `x` scaled by `s`, in single precision.
fn scaled_single(x: MatRef<'_, f64>, s: f64) -> Mat<f32> {
    let mut d = Mat::<f32>::zeros(x.nrows(), x.ncols());
    for j in 0..x.ncols() {
        for (d, &v) in d.col_as_slice_mut(j).iter_mut().zip(x.col(j).iter()) {
            *d = (s * v) as f32;
        }
    }
    d
}

/// SDA ([`super::sda`]'s recurrences) in single precision from its start
/// `A_0 = sqrt(gamma) A`, `G_0 = B̃ R^{-1} B̃^T` (`B̃ = sqrt(gamma) B`, `Rinv = R^{-1}`),
/// `H_0 = Q`, built in single precision from the problem's matrices; its first steps
/// low-rank from `G_0`'s factor `(B̃, R)` while that pays (with `low_rank`), as in double
/// precision; until the relative increment of `H_j` is at most [`SINGLE_SDA_INCREMENT`].
/// Returns `H_j` in double precision, the steps taken and how many of them were low-rank;
/// `None` when an iterate leaves
/// single precision's range, `W_j` is singular, or the increments stop falling before
/// that (the double-precision path then solves).
#[allow(non_snake_case, clippy::too_many_arguments)]
pub(super) fn sda_single(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    Rinv: MatRef<'_, f64>,
    gamma: f64,
    low_rank: bool,
    max_steps: usize,
) -> Option<(Mat<f64>, usize, usize)> {
    let (n, k) = B.shape();
    let s = gamma.sqrt();
    // Entries beyond 1e30 would overflow single precision in the first products.
    let big = |m: MatRef<'_, f64>, scale: f64| m.norm_max() * scale > 1e30;
    if big(A, s) || big(B, s) || big(Q, 1.0) || big(R, 1.0) || big(Rinv, 1.0) {
        return None;
    }
    let Bt = scaled_single(B, s);
    // G_0 = (B̃ R^{-1}) B̃^T, its lower triangle mirrored.
    let mut Gk = Mat::<f32>::zeros(n, n);
    {
        let mut BtRinv = Mat::<f32>::zeros(n, k);
        gemm(
            BtRinv.as_mut(),
            Accum::Replace,
            Bt.as_ref(),
            to_single(Rinv).as_ref(),
        );
        gemm_lower(&mut Gk, BtRinv.as_ref(), Bt.transpose());
    }
    crate::linalg::for_each_lower(n, |i, j| Gk[(j, i)] = Gk[(i, j)]);
    if !(Gk.is_all_finite() && fro(Gk.as_ref()) <= 1e30) {
        return None;
    }
    let mut low_rank = (low_rank && low_rank_pays(n, k)).then(|| LowRank {
        U: Bt,
        Sinv: to_single(R),
    });
    let (mut Ak, mut Hk) = (scaled_single(A, s), to_single(Q));
    // W and W^{-1} G are allocated at the first dense step.
    let mut W = Mat::<f32>::zeros(0, 0);
    let mut WG = Mat::<f32>::zeros(0, 0);
    let mut WA = Mat::<f32>::zeros(n, n);
    let mut T = Mat::<f32>::zeros(n, n);
    let mut inc = Mat::<f32>::zeros(n, n);
    let mut fwd = vec![0usize; n];
    let mut bwd = vec![0usize; n];
    let mut buf = MemBuffer::new(factor::lu_in_place_scratch::<usize, f32>(
        n,
        n,
        par(),
        Default::default(),
    ));
    let mut last = f64::INFINITY;
    let mut low_rank_steps = 0;
    for step in 0..max_steps {
        let woodbury = low_rank
            .take()
            .and_then(|f| woodbury_solve(Ak.as_ref(), Hk.as_ref(), f, &mut WA));
        if woodbury.is_some() {
            low_rank_steps += 1;
        } else {
            // W = I + G H, factored in place.
            if W.nrows() != n {
                W = Mat::zeros(n, n);
                WG = Mat::zeros(n, n);
            }
            gemm(W.as_mut(), Accum::Replace, Gk.as_ref(), Hk.as_ref());
            for i in 0..n {
                W[(i, i)] += 1.0;
            }
            factor::lu_in_place(
                W.as_mut(),
                &mut fwd,
                &mut bwd,
                par(),
                MemStack::new(&mut buf),
                Default::default(),
            );
            let perm = faer::perm::PermRef::new_checked(&fwd, &bwd, n);
            WA.copy_from(&Ak);
            lu_solve(W.as_ref(), perm, WA.as_mut());
        }
        if !WA.is_all_finite() {
            return None;
        }
        // H_{j+1} = H_j + A_j^T (H_j W^{-1} A_j).
        gemm(T.as_mut(), Accum::Replace, Hk.as_ref(), WA.as_ref());
        gemm_lower(&mut inc, Ak.transpose(), T.as_ref());
        let (inc_norm, hn) = add_symmetric_lower(&mut Hk, &inc);
        if !hn.is_finite() || hn > 1e30 {
            return None;
        }
        let rel = if hn > 0.0 { inc_norm / hn } else { 0.0 };
        // Converged, or in the quadratic regime (`e_{j+1} ~ c e_j^2` with `c` measured
        // from the last two increments) with the next increment predicted below
        // 1e-3 SINGLE_SDA_INCREMENT, under single precision's own rounding.
        let predicted = rel * rel * rel / (last * last);
        if rel <= SINGLE_SDA_INCREMENT
            || (last.is_finite() && rel <= 0.1 * last && predicted <= 1e-3 * SINGLE_SDA_INCREMENT)
        {
            return Some((to_double(Hk.as_ref()), step + 1, low_rank_steps));
        }
        // Past the quadratic phase the increments must keep falling; rounding that
        // stops them above the target leaves this to double precision.
        if step >= 3 && rel > 0.5 * last {
            return None;
        }
        last = rel;
        // G_{j+1} = G_j + A_j (W^{-1} G_j) A_j^T.
        let gn = match woodbury {
            Some(w) => {
                // The next factor has twice the columns: built only if it will be used.
                let next = low_rank_pays(n, 2 * w.low_rank.U.ncols());
                let (gn, next) = woodbury_update_G(Ak.as_ref(), &mut Gk, &mut inc, w, next);
                low_rank = next;
                gn
            }
            None => {
                let perm = faer::perm::PermRef::new_checked(&fwd, &bwd, n);
                WG.copy_from(&Gk);
                lu_solve(W.as_ref(), perm, WG.as_mut());
                gemm(T.as_mut(), Accum::Replace, Ak.as_ref(), WG.as_ref());
                gemm_lower(&mut inc, T.as_ref(), Ak.transpose());
                add_symmetric_lower(&mut Gk, &inc).1
            }
        };
        // A_{j+1} = A_j W^{-1} A_j.
        gemm(T.as_mut(), Accum::Replace, Ak.as_ref(), WA.as_ref());
        std::mem::swap(&mut Ak, &mut T);
        if !(gn <= 1e30 && fro(Ak.as_ref()) <= 1e30) {
            return None;
        }
    }
    None
}

/// The solution `D` of `D = M + F^T D F` by Smith doubling in single precision (with
/// [`super::stein`]'s rigorous tail bound), to a relative [`SINGLE_CORRECTION_TOLERANCE`],
/// returned in double precision; `None` if that does not happen within `max_steps` steps
/// (then `rho(F) < 1` is not certified) or an iterate leaves single precision's range.
#[allow(non_snake_case)]
pub(super) fn stein_single(
    F: MatRef<'_, f64>,
    M: MatRef<'_, f64>,
    max_steps: usize,
) -> Option<Mat<f64>> {
    let n = F.nrows();
    if F.norm_max() > 1e30 || M.norm_max() > 1e30 {
        return None;
    }
    let mut Fk = to_single(F);
    let mut X = to_single(M);
    if fro(X.as_ref()) == 0.0 {
        return None;
    }
    let mut XF = Mat::<f32>::zeros(n, n);
    let mut inc = Mat::<f32>::zeros(n, n);
    let mut spare = Mat::<f32>::zeros(n, n);
    for _ in 0..max_steps {
        gemm(XF.as_mut(), Accum::Replace, X.as_ref(), Fk.as_ref());
        gemm_lower(&mut inc, Fk.transpose(), XF.as_ref());
        let (inc_norm, x_norm) = add_symmetric_lower(&mut X, &inc);
        let f_norm = fro(Fk.as_ref());
        if !(x_norm.is_finite() && f_norm.is_finite()) || x_norm > 1e30 || f_norm > 1e15 {
            return None;
        }
        let tail = super::stein::tail_bound(f_norm, inc_norm);
        if tail <= SINGLE_CORRECTION_TOLERANCE * x_norm {
            return Some(to_double(X.as_ref()));
        }
        gemm(spare.as_mut(), Accum::Replace, Fk.as_ref(), Fk.as_ref());
        std::mem::swap(&mut Fk, &mut spare);
    }
    None
}

#[cfg(test)]
#[allow(non_snake_case)]
mod tests {
    use super::super::riccati::{
        riccati_residual, solve_riccati_with, Precision, SdaPrecision, RICCATI_TOLERANCE,
    };
    use super::*;
    use crate::linalg::inverse_spd;

    fn problem(n: usize, k: usize, seed: u64) -> crate::Problem {
        crate::random_problem(&crate::RandomSpec::new(n, k, seed)).unwrap()
    }

    /// Single-precision SDA on `p`, low-rank first with `low_rank`: `(P, steps, low-rank steps)`.
    fn sda_on(p: &crate::Problem, low_rank: bool) -> Option<(Mat<f64>, usize, usize)> {
        let Rinv = inverse_spd(p.R()).unwrap();
        let (A, B, Q, R) = (p.A(), p.B(), p.Q(), p.R());
        sda_single(A, B, Q, R, Rinv.as_ref(), p.gamma(), low_rank, 64)
    }

    fn relative(a: &Mat<f64>, b: &Mat<f64>) -> f64 {
        (a - b).norm_l2() / b.norm_l2()
    }

    /// Single precision alone stops about 1e-6 from `P`, far above the tolerance; the
    /// Newton steps with double-precision residuals bring it within it, and to the
    /// double-only solution within the problem's conditioning.
    #[test]
    fn single_precision_alone_misses_the_tolerance_and_the_refinement_meets_it() {
        for &(n, k, seed) in &[(40usize, 10usize, 1u64), (60, 30, 2), (80, 5, 3)] {
            let p = problem(n, k, seed);
            let (P0, steps, _) = sda_on(&p, false).unwrap();
            assert!(steps >= 2, "n={n}: {steps} steps");
            let r0 = riccati_residual(p.A(), p.B(), p.Q(), p.R(), p.gamma(), P0.as_ref());
            assert!(
                r0 > 1e3 * RICCATI_TOLERANCE,
                "n={n}: single alone reached {r0:.1e}"
            );
            let (A, B, Q, R, g) = (p.A(), p.B(), p.Q(), p.R(), p.gamma());
            let mixed = solve_riccati_with(A, B, Q, R, g, Precision::Single).unwrap();
            let double = solve_riccati_with(A, B, Q, R, g, Precision::Double).unwrap();
            assert_eq!(mixed.precision, SdaPrecision::SingleThenDouble, "n={n}");
            assert_eq!(double.precision, SdaPrecision::Double, "n={n}");
            assert!(
                mixed.residual <= RICCATI_TOLERANCE,
                "n={n}: {:.1e}",
                mixed.residual
            );
            let again = riccati_residual(A, B, Q, R, g, mixed.P.as_ref());
            assert!(again <= RICCATI_TOLERANCE);
            let d = relative(&mixed.P, &double.P);
            assert!(d <= 1e-11, "n={n}: P differs by {d:.1e}");
            assert!(relative(&mixed.K, &double.K) <= 1e-10, "n={n}: K");
        }
    }

    /// From [`super::super::sda::LOW_RANK_SDA_MIN_N`] states the single-precision SDA takes
    /// its first steps in low-rank form (rank n/4, then n/2), as double precision does: it
    /// reaches the dense steps' `P` to single precision's accuracy in as many steps, and
    /// the refined solution meets the tolerance and matches the double-only one.
    #[test]
    fn single_precision_low_rank_steps_give_the_dense_steps_solution() {
        let n = super::super::sda::LOW_RANK_SDA_MIN_N;
        let p = problem(n, n / 4, 7);
        let (Pd, sd, ld) = sda_on(&p, false).unwrap();
        let (Pl, sl, ll) = sda_on(&p, true).unwrap();
        assert_eq!((ld, ll), (0, 2));
        assert_eq!(sd, sl, "steps");
        let d = relative(&Pl, &Pd);
        assert!(
            d <= 1e-4,
            "low-rank and dense single-precision SDA differ by {d:.1e}"
        );
        let (A, B, Q, R, g) = (p.A(), p.B(), p.Q(), p.R(), p.gamma());
        let mixed = solve_riccati_with(A, B, Q, R, g, Precision::Single).unwrap();
        let double = solve_riccati_with(A, B, Q, R, g, Precision::Double).unwrap();
        assert_eq!(mixed.precision, SdaPrecision::SingleThenDouble);
        assert!(
            mixed.residual <= RICCATI_TOLERANCE,
            "{:.1e}",
            mixed.residual
        );
        assert!(relative(&mixed.P, &double.P) <= 1e-11);
        assert!(relative(&mixed.K, &double.K) <= 1e-10);
    }

    /// Below the threshold (`Precision::Auto` at 50 states), and with `Precision::Double`,
    /// the double path runs: the same bits either way.
    #[test]
    fn double_only_gives_the_double_paths_bits() {
        let p = problem(50, 12, 4);
        let (A, B, Q, R, g) = (p.A(), p.B(), p.Q(), p.R(), p.gamma());
        let forced = solve_riccati_with(A, B, Q, R, g, Precision::Double).unwrap();
        let below = solve_riccati_with(A, B, Q, R, g, Precision::Auto).unwrap();
        assert_eq!(below.precision, SdaPrecision::Double);
        assert!(forced.P == below.P && forced.K == below.K);
    }

    /// A problem whose iterates leave single precision's range (`Q ~ 1e35`, `R ~ 1e35`:
    /// their products overflow `f32`) is solved by the double path.
    #[test]
    fn out_of_single_precisions_range_the_double_path_solves() {
        let p = problem(30, 6, 5);
        let c = 1e35;
        let (Q, R) = (p.Q() * faer::Scale(c), p.R() * faer::Scale(c));
        let (A, B, g) = (p.A(), p.B(), p.gamma());
        let Rinv = inverse_spd(R.as_ref()).unwrap();
        assert!(sda_single(A, B, Q.as_ref(), R.as_ref(), Rinv.as_ref(), g, true, 64).is_none());
        let sol = solve_riccati_with(A, B, Q.as_ref(), R.as_ref(), g, Precision::Single).unwrap();
        assert_eq!(sol.precision, SdaPrecision::Double);
        assert!(sol.residual <= RICCATI_TOLERANCE);
    }

    /// The single-precision correction solves `D = M + F^T D F` to its tolerance.
    #[test]
    fn the_single_precision_correction_meets_its_tolerance() {
        let p = problem(40, 10, 6);
        let F = (p.A() * faer::Scale(0.6 / crate::spectral_radius(p.A()))).to_owned();
        let M = p.Q().to_owned();
        let D = stein_single(F.as_ref(), M.as_ref(), 24).unwrap();
        let exact = crate::equations::solve_stein(F.as_ref(), M.as_ref(), 1.0)
            .unwrap()
            .X;
        let d = relative(&D, &exact);
        assert!(d <= 1e-5, "relative error {d:.1e}");
        assert!(d > 1e-12, "single precision cannot be this close: {d:.1e}");
        // rho(F) >= 1: no certificate, no answer.
        let unstable = (p.A() * faer::Scale(1.01 / crate::spectral_radius(p.A()))).to_owned();
        assert!(stein_single(unstable.as_ref(), M.as_ref(), 24).is_none());
    }
}
