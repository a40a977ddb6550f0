//! Structure-preserving doubling (SDA, Chu–Fan–Lin 2005) for the discounted Riccati
//! equation, the first step of [`super::riccati::solve_riccati`].
//!
//! With `A_0 = Ã`, `G_0 = B̃ R^{-1} B̃^T`, `H_0 = Q` and `W_j = I + G_j H_j`:
//! `A_{j+1} = A_j W_j^{-1} A_j`, `G_{j+1} = G_j + A_j W_j^{-1} G_j A_j^T`,
//! `H_{j+1} = H_j + A_j^T H_j W_j^{-1} A_j`; `H_j -> P` quadratically.
//!
//! **Low-rank steps.** `G_0` has rank `k`, and `G_j = U_j S_j U_j^T` with `U_0 = B̃`,
//! `S_0^{-1} = R`, `U_{j+1} = [U_j, A_j U_j]` and `S_{j+1}^{-1} = diag(S_j^{-1}, M_j)`,
//! `M_j = S_j^{-1} + U_j^T H_j U_j` (symmetric positive definite). While `U_j` has at
//! most `n/2` columns (`r`), the Sherman–Morrison–Woodbury identity replaces the LU of
//! `W_j` and its two solves:
//! `W_j^{-1} A_j = A_j - U_j M_j^{-1} (H_j U_j)^T A_j`,
//! `A_j W_j^{-1} G_j A_j^T = (A_j U_j) M_j^{-1} (A_j U_j)^T = C_j C_j^T`, `C_j = A_j U_j L_j^{-T}`
//! (`M_j = L_j L_j^T`). A step then costs `5 n^3 + 7 n^2 r + 4 n r^2` flops instead of
//! `14.7 n^3`: `8.6 n^3` at `r = n/4`, `9.5 n^3` at `r = n/2`. The same iterates in exact
//! arithmetic, different rounding (the Newton polish that follows squares SDA's error
//! away either way).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::{Accum, Mat, MatRef};

use crate::linalg::{cholesky_lower, fro, gemm, gemm_lower, gemm_sym, mirror_lower, mul};

/// Problems with at least this many states take SDA's first steps in low-rank form
/// (module docs) while `G_j`'s factor has at most `n/2` columns. Below, the solve's time
/// is not its flops, and its bits stay those of the dense steps (BENCHMARKS.md, "Large
/// problems").
pub const LOW_RANK_SDA_MIN_N: usize = 200;

/// Why SDA stopped without a solution.
pub(super) enum SdaFailure {
    /// Iterates blew up or `W_j` was singular, at this step: no stabilizing solution.
    Diverged(usize),
    /// Not converged within the step bound; carries the last relative increment.
    MaxSteps(f64),
}

/// `G_j = U S U^T` with the factor `U` (n×r) and `S^{-1}` (r×r, block diagonal).
#[allow(non_snake_case)]
pub(super) struct LowRank {
    /// `U_j`.
    pub(super) U: Mat<f64>,
    /// `S_j^{-1}`.
    pub(super) Sinv: Mat<f64>,
}

/// What a low-rank step keeps between `W^{-1} A` and the update of `G`: the factor and
/// `M = S^{-1} + U^T H U` with its Cholesky factor.
#[allow(non_snake_case)]
struct Woodbury {
    low_rank: LowRank,
    M: Mat<f64>,
    L: Mat<f64>,
}

/// How a step solved with `W_j`.
enum Solved {
    Dense(crate::linalg::Lu),
    LowRank(Woodbury),
}

/// SDA from `A0`, `G0`, `H0` (taken over as the iterates' storage), in low-rank steps
/// from `low_rank` (the factor of `G0`) while they pay (module docs).
///
/// Seven n×n buffers in all, reused from step to step (the iterates `A_j, G_j, H_j`, `W_j`
/// factored in place, `W_j^{-1} A_j`, a product and an increment) where a step that
/// allocated its temporaries would hold up to 11 (BENCHMARKS.md "Large problems"). A low-rank
/// step needs no `W_j` and four n×r blocks.
#[allow(non_snake_case)]
pub(super) fn sda(
    A0: Mat<f64>,
    G0: Mat<f64>,
    H0: Mat<f64>,
    low_rank: Option<LowRank>,
    max_steps: usize,
) -> Result<(Mat<f64>, usize), SdaFailure> {
    sda_from_size(A0, G0, H0, low_rank, max_steps, LOW_RANK_SDA_MIN_N)
        .map(|(P, steps, _)| (P, steps))
}

/// [`sda`] taking low-rank steps from `low_rank_min_n` states; also returns how many it
/// took.
#[allow(non_snake_case)]
fn sda_from_size(
    A0: Mat<f64>,
    G0: Mat<f64>,
    H0: Mat<f64>,
    low_rank: Option<LowRank>,
    max_steps: usize,
    low_rank_min_n: usize,
) -> Result<(Mat<f64>, usize, usize), SdaFailure> {
    let n = A0.nrows();
    let scale = fro(H0.as_ref()).max(fro(G0.as_ref())).max(1.0);
    let (mut Ak, mut Gk, mut Hk) = (A0, G0, H0);
    let pays = |f: &LowRank| n >= low_rank_min_n && 2 * f.U.ncols() <= n;
    let mut low_rank_steps = 0;
    let mut low_rank = low_rank.filter(pays);
    // Allocated at the first dense step.
    let mut W = Mat::<f64>::zeros(0, 0);
    let mut WA = Mat::<f64>::zeros(n, n);
    // `T` holds one product at a time, `inc` an increment (then W^{-1} G_j's product).
    let mut T = Mat::<f64>::zeros(n, n);
    let mut inc = Mat::<f64>::zeros(n, n);
    let mut last = f64::INFINITY;
    for step in 0..max_steps {
        let woodbury = low_rank
            .take()
            .and_then(|f| woodbury_solve(Ak.as_ref(), Hk.as_ref(), f, &mut WA));
        let solved = match woodbury {
            Some(w) => {
                low_rank_steps += 1;
                Solved::LowRank(w)
            }
            None => {
                if W.nrows() != n {
                    W = Mat::zeros(n, n);
                }
                gemm(W.as_mut(), Accum::Replace, Gk.as_ref(), Hk.as_ref(), 1.0);
                for i in 0..n {
                    W[(i, i)] += 1.0;
                }
                let lu = crate::linalg::Lu::in_place(std::mem::replace(&mut W, Mat::zeros(0, 0)));
                // H first: if it has converged, the updates of A and G are not needed.
                WA.copy_from(&Ak);
                lu.solve_in_place(WA.as_mut());
                Solved::Dense(lu)
            }
        };
        if !WA.is_all_finite() {
            return Err(SdaFailure::Diverged(step));
        }
        // H_{j+1} = H_j + A_j^T (H_j W^{-1} A_j).
        gemm(T.as_mut(), Accum::Replace, Hk.as_ref(), WA.as_ref(), 1.0);
        gemm_sym(&mut inc, Ak.transpose(), T.as_ref(), 1.0);
        let inc_norm = fro(inc.as_ref());
        Hk += &inc;
        let hn = fro(Hk.as_ref());
        if !hn.is_finite() || hn > 1e100 * scale {
            return Err(SdaFailure::Diverged(step + 1));
        }
        let prev = last;
        last = if hn > 0.0 { inc_norm / hn } else { 0.0 };
        // Converged, or in the quadratic regime: the increment fell by 100x to below
        // 1e-5, so the next one (the remaining error) is about its square, ~1e-10
        // relative, which the Newton step that follows squares away (a Newton step costs
        // about what an SDA step does, and one is taken anyway to certify the gain).
        // Measured at n = 400 and 500: 4 SDA steps instead of 5, errors 2.5e-13 before
        // the Newton step and residual ~1e-16 after it.
        if inc_norm <= 1e-15 * hn
            || (hn == 0.0 && inc_norm == 0.0)
            || (last <= 1e-5 && last <= 1e-2 * prev)
        {
            return Ok((Hk, step + 1, low_rank_steps));
        }
        // G_{j+1} = G_j + A_j (W^{-1} G_j) A_j^T.
        match solved {
            Solved::Dense(lu) => {
                T.copy_from(&Gk);
                lu.solve_in_place(T.as_mut());
                gemm(inc.as_mut(), Accum::Replace, Ak.as_ref(), T.as_ref(), 1.0);
                gemm_sym(&mut T, inc.as_ref(), Ak.transpose(), 1.0);
                Gk += &T;
                W = lu.into_storage();
            }
            Solved::LowRank(w) => {
                // The next factor has twice the columns: built only if it will be used.
                let next_pays = n >= low_rank_min_n && 4 * w.low_rank.U.ncols() <= n;
                low_rank = woodbury_update_G(Ak.as_ref(), &mut Gk, w, next_pays);
            }
        }
        // A_{j+1} = A_j W^{-1} A_j.
        gemm(T.as_mut(), Accum::Replace, Ak.as_ref(), WA.as_ref(), 1.0);
        std::mem::swap(&mut Ak, &mut T);
        if !fro(Ak.as_ref()).is_finite() || !fro(Gk.as_ref()).is_finite() {
            return Err(SdaFailure::Diverged(step + 1));
        }
    }
    Err(SdaFailure::MaxSteps(last))
}

/// `WA = W^{-1} A = A - U M^{-1} (H U)^T A` with `M = S^{-1} + U^T H U`; `None` if `M` is
/// not numerically positive definite (the dense step then solves with `W` itself).
#[allow(non_snake_case)]
fn woodbury_solve(
    A: MatRef<'_, f64>,
    H: MatRef<'_, f64>,
    low_rank: LowRank,
    WA: &mut Mat<f64>,
) -> Option<Woodbury> {
    use faer::linalg::cholesky::llt::solve;
    let par = lqc_sim::kernels::par();
    let HU = mul(H, low_rank.U.as_ref());
    let mut M = low_rank.Sinv.clone();
    gemm_lower(&mut M, Accum::Add, low_rank.U.transpose(), HU.as_ref(), 1.0);
    mirror_lower(&mut M);
    let L = cholesky_lower(M.as_ref())?;
    // Y = M^{-1} (H U)^T A.
    let mut Y = mul(HU.transpose(), A);
    drop(HU);
    let r = M.nrows();
    let mut buf = MemBuffer::new(solve::solve_in_place_scratch::<f64>(r, Y.ncols(), par));
    solve::solve_in_place(L.as_ref(), Y.as_mut(), par, MemStack::new(&mut buf));
    WA.copy_from(A);
    gemm(
        WA.as_mut(),
        Accum::Add,
        low_rank.U.as_ref(),
        Y.as_ref(),
        -1.0,
    );
    Some(Woodbury { low_rank, M, L })
}

/// `G += C C^T` with `C = A U L^{-T}`, and with `next`, the factor of the next `G`:
/// `U' = [U, A U]`, `S'^{-1} = diag(S^{-1}, M)`.
#[allow(non_snake_case)]
fn woodbury_update_G(
    A: MatRef<'_, f64>,
    G: &mut Mat<f64>,
    w: Woodbury,
    next: bool,
) -> Option<LowRank> {
    use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
    let par = lqc_sim::kernels::par();
    let Woodbury { low_rank, M, L } = w;
    let AU = mul(A, low_rank.U.as_ref());
    // C^T = L^{-1} (A U)^T.
    let mut Ct = AU.transpose().to_owned();
    solve_lower_triangular_in_place(L.as_ref(), Ct.as_mut(), par);
    gemm_lower(G, Accum::Add, Ct.transpose(), Ct.as_ref(), 1.0);
    mirror_lower(G);
    drop(Ct);
    if !next {
        return None;
    }
    let (U, Sinv) = next_factor(
        low_rank.U.as_ref(),
        AU.as_ref(),
        low_rank.Sinv.as_ref(),
        M.as_ref(),
    );
    Some(LowRank { U, Sinv })
}

/// The factor of the next step's `G` from this step's `U` (n×r), `A U`, `S^{-1}` and
/// `M = S^{-1} + U^T H U`: `U' = [U, A U]` (n×2r) and `S'^{-1} = diag(S^{-1}, M)`.
#[allow(non_snake_case)]
pub(super) fn next_factor<T: faer::traits::ComplexField>(
    U: MatRef<'_, T>,
    AU: MatRef<'_, T>,
    Sinv: MatRef<'_, T>,
    M: MatRef<'_, T>,
) -> (Mat<T>, Mat<T>) {
    let (n, r) = U.shape();
    let mut next_U = Mat::<T>::zeros(n, 2 * r);
    next_U.as_mut().subcols_mut(0, r).copy_from(U);
    next_U.as_mut().subcols_mut(r, r).copy_from(AU);
    let mut next_Sinv = Mat::<T>::zeros(2 * r, 2 * r);
    next_Sinv.as_mut().submatrix_mut(0, 0, r, r).copy_from(Sinv);
    next_Sinv.as_mut().submatrix_mut(r, r, r, r).copy_from(M);
    (next_U, next_Sinv)
}

#[cfg(test)]
#[allow(non_snake_case)]
mod tests {
    use super::*;
    use crate::linalg::{inverse_spd, mul_sym};

    /// SDA's start for a seeded random problem: `(A_0, G_0, H_0, (B̃, R))`.
    fn start(n: usize, k: usize, seed: u64) -> (Mat<f64>, Mat<f64>, Mat<f64>, LowRank) {
        let p = crate::random_problem(&crate::RandomSpec::new(n, k, seed)).unwrap();
        let s = p.gamma().sqrt();
        let At = Mat::from_fn(n, n, |i, j| s * p.A()[(i, j)]);
        let Bt = Mat::from_fn(n, k, |i, j| s * p.B()[(i, j)]);
        let G0 = mul_sym(
            mul(Bt.as_ref(), inverse_spd(p.R()).unwrap().as_ref()).as_ref(),
            Bt.transpose(),
            1.0,
        );
        let f = LowRank {
            U: Bt,
            Sinv: p.R().to_owned(),
        };
        (At, G0, p.Q().to_owned(), f)
    }

    #[test]
    fn low_rank_steps_give_the_dense_steps_solution() {
        for &(n, k) in &[
            (8usize, 1usize),
            (12, 3),
            (30, 5),
            (40, 10),
            (40, 20),
            (41, 20),
        ] {
            let (A0, G0, H0, f) = start(n, k, 11 + n as u64 + k as u64);
            let (Pd, sd, ld) = sda_from_size(A0.clone(), G0.clone(), H0.clone(), None, 64, 0)
                .ok()
                .unwrap();
            let (Pl, sl, ll) = sda_from_size(A0, G0, H0, Some(f), 64, 0).ok().unwrap();
            assert_eq!(ld, 0);
            // The rank doubles each step: low-rank while 2 * k * 2^j <= n.
            let expected = (0..).take_while(|&j| 2 * (k << j) <= n).count().min(sl);
            assert_eq!(ll, expected, "n={n}, k={k}");
            assert!(ll >= 1 || 2 * k > n);
            assert_eq!(sd, sl, "n={n}, k={k}: steps");
            let diff = fro((&Pd - &Pl).as_ref()) / fro(Pd.as_ref());
            assert!(
                diff <= 1e-12,
                "n={n}, k={k}: relative difference {diff:.2e}"
            );
        }
    }

    /// At [`LOW_RANK_SDA_MIN_N`] states and `k = n/4`, the solver's own path takes two
    /// low-rank steps (rank n/4, then n/2) and agrees with the dense steps.
    #[test]
    fn at_the_threshold_two_steps_are_low_rank() {
        let n = LOW_RANK_SDA_MIN_N;
        let (A0, G0, H0, f) = start(n, n / 4, 3);
        let (Pd, sd, _) = sda_from_size(A0.clone(), G0.clone(), H0.clone(), None, 64, 0)
            .ok()
            .unwrap();
        let (Pl, sl, ll) = sda_from_size(A0, G0, H0, Some(f), 64, LOW_RANK_SDA_MIN_N)
            .ok()
            .unwrap();
        assert_eq!((ll, sl), (2, sd));
        let diff = fro((&Pd - &Pl).as_ref()) / fro(Pd.as_ref());
        assert!(diff <= 1e-12, "relative difference {diff:.2e}");
    }

    #[test]
    fn below_the_threshold_the_steps_are_dense() {
        let (A0, G0, H0, f) = start(12, 3, 5);
        let (P, _, l) = sda_from_size(A0.clone(), G0.clone(), H0.clone(), Some(f), 64, 13)
            .ok()
            .unwrap();
        let (Pd, _, _) = sda_from_size(A0, G0, H0, None, 64, 0).ok().unwrap();
        assert_eq!(l, 0);
        assert!(P == Pd, "the same bits as the dense steps");
    }
}
