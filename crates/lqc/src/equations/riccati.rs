//! The discounted algebraic Riccati equation of Theorem 2.1:
//!
//! `P = Q + gamma A^T P A - gamma^2 A^T P B (R + gamma B^T P B)^{-1} B^T P A`,
//!
//! i.e. the standard DARE with `Ã = sqrt(gamma) A`, `B̃ = sqrt(gamma) B`:
//! `P = Q + Ã^T P Ã - Ã^T P B̃ (R + B̃^T P B̃)^{-1} B̃^T P Ã`.
//! We want the *stabilizing* solution: `rho(Ã - B̃ K) < 1` with
//! `K = (R + B̃^T P B̃)^{-1} B̃^T P Ã = gamma (R + gamma B^T P B)^{-1} B^T P A`.
//!
//! Method:
//! 1. **Structure-preserving doubling** (SDA, Chu–Fan–Lin 2005, [`super::sda`]): with
//!    `A_0 = Ã`, `G_0 = B̃ R^{-1} B̃^T`, `H_0 = Q` and `W_j = I + G_j H_j`,
//!    `A_{j+1} = A_j W_j^{-1} A_j`, `G_{j+1} = G_j + A_j W_j^{-1} G_j A_j^T`,
//!    `H_{j+1} = H_j + A_j^T H_j W_j^{-1} A_j`; `H_j -> P` quadratically. Its first
//!    steps, while `G_j` has low rank, go through Woodbury's identity.
//! 2. **Newton (Hewer) refinement** in correction form: with the gain `K` of the
//!    current `P`, `L̃ = Ã - B̃ K` and the residual `E = Q + K^T R K + L̃^T P L̃ - P`,
//!    solve the Stein equation `D = E + L̃^T D L̃` and set `P <- P + D`. The Stein
//!    solve also certifies that `K` is stabilizing.
//! 3. If SDA fails (it needs `(Ã, Q^{1/2})` detectable, e.g. not `Q = 0` with an
//!    unstable `Ã`), SDA on `Q + eps I` gives a stabilizing gain, from which Hewer's
//!    Newton iteration on the true `Q` converges to the stabilizing solution
//!    (Hewer 1971). If that fails too, the Hautus test ([`super::stabilizability`])
//!    decides what to say: [`RiccatiError::NotStabilizable`] with an unstable mode that
//!    `B` does not reach, else [`RiccatiError::IllConditioned`] or
//!    [`RiccatiError::BadlyScaled`].
//!
//! **Single precision first.** From [`SINGLE_PRECISION_SDA_MIN_N`] states on (and unless
//! [`Precision::Double`] is asked for), step 1 runs in single precision to `1e-7`–`1e-6` of
//! `P`, and step 2's corrections are solved in single precision from residuals formed in
//! double precision ([`super::single`]): the returned `P` meets the same residual check.
//! Where that path does not reach it (single precision's range or accuracy is not enough
//! for the problem), the double-precision path above solves from the start, and
//! [`RiccatiSolution::precision`] says which one ran.
//!
//! Every iteration is bounded ([`MAX_SDA_STEPS`], [`MAX_NEWTON_STEPS`]); the result
//! carries its relative residual, at most [`RICCATI_TOLERANCE`].

use faer::{Mat, MatRef};

use super::sda::{sda, LowRank, SdaFailure};
use super::single::{sda_single, stein_single};
use super::stabilizability::{unstable_modes, UnstableModes};
use super::stein::{doubling_from, solve_stein, MAX_DOUBLING_STEPS};
use crate::error::{RiccatiError, SteinError};
use crate::linalg::{fro, inverse_spd, mul, mul_sym, symmetrize};

/// Relative residual every returned Riccati solution meets.
pub const RICCATI_TOLERANCE: f64 = 1e-12;
/// Bound on SDA steps (quadratic convergence: 10–20 suffice for any stabilizable problem of interest).
pub const MAX_SDA_STEPS: usize = 64;
/// Bound on Newton (Hewer) steps.
pub const MAX_NEWTON_STEPS: usize = 60;
/// A Newton (Hewer) iteration that runs out of steps with its last relative increment
/// `||D||_F / ||P||_F` at most this is at rounding level, amplified by the Stein operator's
/// conditioning (about `1 / (1 - rho^2)` near `rho(sqrt(gamma)(A - B K)) = 1`): its `P` is
/// returned if its Riccati residual meets [`RICCATI_TOLERANCE`], which is the contract.
/// (It was `1e-12`: `Q = 0` with an unstable `A` at n = 200, k = 50 (`lqc generate --seed 9
/// --a-scale 3`, then `Q = 0`, closed-loop rho 0.998) stalled at increments of 2.6e-12 to
/// 6e-12. That was an error, although its residual was at rounding level.)
pub const NEWTON_STALL_INCREMENT: f64 = 1e-8;

/// Problems with at least this many states take SDA's doublings (low-rank first, as in
/// double precision) and the Newton corrections in single precision first (module docs):
/// from here on it measured faster at both `k = n/4` and `k = n/2`, the products' time
/// being most of the solve's; at 400 states it was even, and its residual is higher
/// (BENCHMARKS.md, "Single precision first").
pub const SINGLE_PRECISION_SDA_MIN_N: usize = 500;

/// Newton steps allowed after single-precision SDA: one takes its `1e-7`–`1e-6` below the
/// polish's stopping residual (module docs of [`super::single`]), the others are margin.
const MIXED_NEWTON_STEPS: usize = 4;

/// Which arithmetic a solve may use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Precision {
    /// Single precision first from [`SINGLE_PRECISION_SDA_MIN_N`] states on, double
    /// precision otherwise and wherever single precision does not reach the tolerance.
    #[default]
    Auto,
    /// Single precision first at any size (where it does not reach the tolerance, double
    /// precision); for measuring where it pays.
    Single,
    /// Double precision only.
    Double,
}

/// Which arithmetic the returned solution's SDA ran in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdaPrecision {
    /// SDA and the Newton steps in double precision.
    Double,
    /// SDA and the Newton corrections in single precision, the residuals and the check in
    /// double precision.
    SingleThenDouble,
}

impl SdaPrecision {
    /// The name in output files: `"double"` or `"single, then double"`.
    pub fn name(self) -> &'static str {
        match self {
            SdaPrecision::Double => "double",
            SdaPrecision::SingleThenDouble => "single, then double",
        }
    }
}

/// The stabilizing solution of the discounted Riccati equation.
#[allow(non_snake_case)]
#[derive(Clone, Debug)]
pub struct RiccatiSolution {
    /// The stabilizing solution `P` (symmetric PSD).
    pub P: Mat<f64>,
    /// The optimal gain `K* = gamma (R + gamma B^T P B)^{-1} B^T P A`.
    pub K: Mat<f64>,
    /// `H = R + gamma B^T P B`.
    pub H: Mat<f64>,
    /// Relative residual of the Riccati equation at `P` (see [`riccati_residual`]).
    pub residual: f64,
    /// SDA steps taken.
    pub sda_steps: usize,
    /// Newton steps taken.
    pub newton_steps: usize,
    /// The arithmetic of SDA and the Newton corrections.
    pub precision: SdaPrecision,
}

/// Solve the discounted Riccati equation of Theorem 2.1 for the stabilizing `P`
/// ([`Precision::Auto`]).
///
/// Preconditions (guaranteed by [`crate::Problem`]): `A` n×n, `B` n×k, `Q` symmetric
/// PSD, `R` symmetric PD, `0 < gamma < 1`.
#[allow(non_snake_case)]
pub fn solve_riccati(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    gamma: f64,
) -> Result<RiccatiSolution, RiccatiError> {
    solve_riccati_with(A, B, Q, R, gamma, Precision::Auto)
}

/// [`solve_riccati`] in the arithmetic `precision` allows.
#[allow(non_snake_case)]
pub fn solve_riccati_with(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    gamma: f64,
    precision: Precision,
) -> Result<RiccatiSolution, RiccatiError> {
    let n = A.nrows();
    // SDA's start `A_0 = sqrt(gamma) A`, `G_0 = gamma B R^{-1} B^T` and `G_0`'s factor
    // `(sqrt(gamma) B, R)`; built again for the robust path (SDA takes them over as its
    // iterates' storage).
    let start = || -> Result<(Mat<f64>, Mat<f64>, LowRank), RiccatiError> {
        let s = gamma.sqrt();
        let At = Mat::from_fn(n, n, |i, j| s * A[(i, j)]);
        let Bt = Mat::from_fn(n, B.ncols(), |i, j| s * B[(i, j)]);
        let Rinv = inverse_spd(R).ok_or(RiccatiError::Inaccurate {
            residual: f64::INFINITY,
            tolerance: RICCATI_TOLERANCE,
        })?;
        let G0 = mul_sym(
            mul(Bt.as_ref(), Rinv.as_ref()).as_ref(),
            Bt.transpose(),
            1.0,
        );
        let low_rank = LowRank {
            U: Bt,
            Sinv: R.to_owned(),
        };
        Ok((At, G0, low_rank))
    };

    // Fastest path: single-precision SDA, then Newton steps with single-precision
    // corrections of double-precision residuals.
    let single_first = match precision {
        Precision::Auto => n >= SINGLE_PRECISION_SDA_MIN_N,
        Precision::Single => true,
        Precision::Double => false,
    };
    if single_first {
        let Rinv = inverse_spd(R).ok_or(RiccatiError::Inaccurate {
            residual: f64::INFINITY,
            tolerance: RICCATI_TOLERANCE,
        })?;
        let single = sda_single(A, B, Q, R, Rinv.as_ref(), gamma, true, MAX_SDA_STEPS);
        if let Some((P0, steps, _)) = single {
            let polished = newton(A, B, Q, R, gamma, P0, MIXED_NEWTON_STEPS, Polish::Single);
            if let Ok((P, newton_steps, parts)) = polished {
                if let Some(mut sol) = finish(A, B, Q, R, gamma, P, parts, steps, newton_steps) {
                    sol.precision = SdaPrecision::SingleThenDouble;
                    return Ok(sol);
                }
            }
        }
    }
    // Fast path: SDA on the true Q, then one Newton step (more only if needed).
    let mut sda_steps = 0;
    let (At, G0, low_rank) = start()?;
    if let Ok((P0, steps)) = sda(At, G0, Q.to_owned(), Some(low_rank), MAX_SDA_STEPS) {
        sda_steps = steps;
        if let Ok((P, newton_steps, parts)) = newton(A, B, Q, R, gamma, P0, 3, Polish::Double) {
            if let Some(sol) = finish(A, B, Q, R, gamma, P, parts, sda_steps, newton_steps) {
                return Ok(sol);
            }
        }
    }
    // Robust path: SDA on Q + eps I yields a stabilizing gain (Q + eps I makes the
    // pair detectable), then Hewer's Newton iteration on the true Q.
    let eps = 1e-3 * Q.norm_max().max(R.norm_max()).max(1.0);
    let Qeps = Mat::from_fn(n, n, |i, j| Q[(i, j)] + if i == j { eps } else { 0.0 });
    let (At, G0, low_rank) = start()?;
    let (Peps, steps) = match sda(At, G0, Qeps, Some(low_rank), MAX_SDA_STEPS) {
        Ok(ok) => ok,
        Err(SdaFailure::Diverged(step)) => {
            // Doubling can fail on badly scaled problems (max|Q|/max|R| = 1e200: I + G H
            // loses its identity to rounding). When K = 0 stabilizes, Hewer's iteration
            // from the value of K = 0 converges without doubling.
            if let Some(sol) = newton_from_zero_gain(A, B, Q, R, gamma, sda_steps) {
                return Ok(sol);
            }
            return Err(no_solution_found(
                A,
                B,
                Q,
                R,
                gamma,
                format!("the doubling iteration on Q + {eps:.0e} I diverged at step {step}"),
            ));
        }
        Err(SdaFailure::MaxSteps(increment)) => {
            return Err(RiccatiError::NoConvergence {
                iterations: MAX_SDA_STEPS,
                increment,
            })
        }
    };
    sda_steps += steps;
    match newton(A, B, Q, R, gamma, Peps, MAX_NEWTON_STEPS, Polish::No) {
        Ok((P, newton_steps, parts)) => {
            finish(A, B, Q, R, gamma, P.clone(), parts, sda_steps, newton_steps).ok_or_else(|| {
                RiccatiError::Inaccurate {
                    residual: riccati_residual(A, B, Q, R, gamma, P.as_ref()),
                    tolerance: RICCATI_TOLERANCE,
                }
            })
        }
        Err(RiccatiError::Stein(SteinError::NotStable { spectral_radius })) => {
            Err(no_solution_found(
                A,
                B,
                Q,
                R,
                gamma,
                format!(
                    "the best gain found leaves rho(sqrt(gamma)(A - B K)) = {spectral_radius:.6}"
                ),
            ))
        }
        Err(RiccatiError::NoConvergence {
            iterations,
            increment,
        }) => Err(no_solution_found(
            A,
            B,
            Q,
            R,
            gamma,
            format!(
                "Hewer's iteration from a stabilizing gain did not converge in {iterations} \
                 steps (its last step still changed P by {increment:.1e} of its norm)"
            ),
        )),
        Err(e) => Err(e),
    }
}

/// The error for a problem on which every path failed to find the stabilizing solution
/// (`detail` says how the last one failed), by the Hautus test of
/// `(sqrt(gamma) A, B)` ([`unstable_modes`]): "not stabilizable" only with an unreachable
/// mode `|lambda| >= 1` in hand; when `K = 0` stabilizes, the scales of `Q` and `R`
/// ([`RiccatiError::BadlyScaled`]); when every unstable mode is reachable, a stabilizing
/// gain exists and double precision was not enough ([`RiccatiError::IllConditioned`]:
/// `lqc generate --n 10 --k 2 --seed 1 --a-scale 30` has `rho(sqrt(gamma) A) = 15` and `||P|| ~ 1e10`,
/// and SciPy's `solve_discrete_are` returns stabilizing gains at relative residuals of 3.2e-7
/// (`Q` as generated) and 1.3e-6 (`Q = 0`) there).
#[allow(non_snake_case)]
fn no_solution_found(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    gamma: f64,
    detail: String,
) -> RiccatiError {
    let scale_ratio = Q.norm_max() / R.norm_max();
    let ill_conditioned = |detail| RiccatiError::IllConditioned {
        norm_A: A.norm_max(),
        scale_ratio,
        detail,
    };
    match unstable_modes(A, B, gamma) {
        UnstableModes::Unreachable { eigenvalue, reach } => RiccatiError::NotStabilizable {
            detail: format!(
                "the mode lambda = {} of sqrt(gamma) A is not reachable from B: its left \
                 eigenvector w has |w^T B| = {reach:.1e} |w| |B|_F; {detail}",
                complex(eigenvalue)
            ),
        },
        UnstableModes::None { spectral_radius } => RiccatiError::BadlyScaled {
            spectral_radius,
            scale_ratio,
            detail,
        },
        UnstableModes::Reachable {
            spectral_radius,
            least_reach,
        } => ill_conditioned(format!(
            "{detail}, yet every mode of sqrt(gamma) A with |lambda| >= 1 is reachable from B \
             (the largest |lambda| is {spectral_radius:.4}; the least reach |w^T B| / (|w| |B|_F) \
             is {least_reach:.1e}), so a stabilizing gain exists"
        )),
        UnstableModes::Unknown => ill_conditioned(format!(
            "{detail}; the eigenvectors of A, which would tell whether a stabilizing gain \
             exists, could not be computed"
        )),
    }
}

/// `a`, `a + bi` or `a - bi` with 6 significant digits.
fn complex(z: faer::c64) -> String {
    if z.im == 0.0 {
        format!("{:.6}", z.re)
    } else {
        format!(
            "{:.6} {} {:.6}i",
            z.re,
            if z.im < 0.0 { "-" } else { "+" },
            z.im.abs()
        )
    }
}

/// The solution at `P` if its residual meets [`RICCATI_TOLERANCE`]; `parts` are those of
/// this `P` when the caller already evaluated them (the Newton polish does).
#[allow(non_snake_case, clippy::too_many_arguments)]
fn finish(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    gamma: f64,
    P: Mat<f64>,
    parts: Option<ResidualParts>,
    sda_steps: usize,
    newton_steps: usize,
) -> Option<RiccatiSolution> {
    let parts = parts.unwrap_or_else(|| residual_parts(A, B, Q, R, gamma, P.as_ref()));
    if parts.residual.is_nan() || parts.residual > RICCATI_TOLERANCE {
        return None;
    }
    Some(RiccatiSolution {
        P,
        K: parts.K,
        H: parts.H,
        residual: parts.residual,
        sda_steps,
        newton_steps,
        precision: SdaPrecision::Double,
    })
}

/// What one evaluation of the Riccati operator at `P` gives.
#[allow(non_snake_case)]
struct ResidualParts {
    /// `K = gamma H^{-1} B^T P A`.
    K: Mat<f64>,
    /// `H = R + gamma B^T P B`.
    H: Mat<f64>,
    /// `Res(P) = Q + gamma A^T P A - K^T H K - P`.
    Res: Mat<f64>,
    /// `||Res||_F / (||Q||_F + ||gamma A^T P A||_F + ||K^T H K||_F + ||P||_F)`.
    residual: f64,
}

/// Evaluate the Riccati operator at `P`, using `gamma^2 A^T P B H^{-1} B^T P A = K^T H K`.
#[allow(non_snake_case)]
fn residual_parts(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    gamma: f64,
    P: MatRef<'_, f64>,
) -> ResidualParts {
    let PB = mul(P, B);
    let mut H = mul_sym(B.transpose(), PB.as_ref(), gamma);
    H += R;
    let BtPA = mul(PB.transpose(), A) * faer::Scale(gamma);
    let K = match crate::matrix::solve_spd(H.as_ref(), BtPA.as_ref()) {
        Some(K) => K,
        None => crate::linalg::Lu::new(H.as_ref()).solve(BtPA.as_ref()),
    };
    let AtPA = mul_sym(A.transpose(), mul(P, A).as_ref(), gamma);
    let KtHK = mul_sym(K.transpose(), BtPA.as_ref(), 1.0);
    let mut Res = Q.to_owned();
    Res += &AtPA;
    Res -= &KtHK;
    Res -= P;
    let denom = fro(Q) + fro(AtPA.as_ref()) + fro(KtHK.as_ref()) + fro(P);
    let residual = if denom == 0.0 {
        0.0
    } else {
        fro(Res.as_ref()) / denom
    };
    let residual = if residual.is_finite() {
        residual
    } else {
        f64::INFINITY
    };
    ResidualParts {
        K,
        H,
        Res,
        residual,
    }
}

/// Relative residual of the discounted Riccati equation at `P`:
/// `||Q + gamma A^T P A - gamma^2 A^T P B H^{-1} B^T P A - P||_F` divided by the sum of
/// the Frobenius norms of the four terms.
#[allow(non_snake_case)]
pub fn riccati_residual(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    gamma: f64,
    P: MatRef<'_, f64>,
) -> f64 {
    residual_parts(A, B, Q, R, gamma, P).residual
}

/// Hewer's iteration from `K = 0` when it stabilizes (`rho(sqrt(gamma) A) < 1`): the
/// value `P_0 = Q + gamma A^T P_0 A` of `K = 0`, then Newton steps on the true `Q`.
#[allow(non_snake_case)]
fn newton_from_zero_gain(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    gamma: f64,
    sda_steps: usize,
) -> Option<RiccatiSolution> {
    let P0 = super::stein::solve_stein(A, Q, gamma).ok()?.X;
    let (P, newton_steps, parts) =
        newton(A, B, Q, R, gamma, P0, MAX_NEWTON_STEPS, Polish::No).ok()?;
    let sol = finish(A, B, Q, R, gamma, P, parts, sda_steps, newton_steps)?;
    // Accept only the stabilizing solution: H positive definite, the closed loop stable.
    let L = A - mul(B, sol.K.as_ref());
    let stable = gamma.sqrt() * crate::linalg::spectral_radius(L.as_ref()) < 1.0;
    (stable && inverse_spd(sol.H.as_ref()).is_some()).then_some(sol)
}

/// How [`newton`] solves its correction equations.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Polish {
    /// Each correction is a full, residual-checked Stein solve.
    No,
    /// `P` is already accurate (from SDA): the correction equation is solved by doubling
    /// to a loose relative accuracy (`1e-6` of a correction that is itself at rounding
    /// level), which still certifies `rho(sqrt(gamma) L) < 1`.
    Double,
    /// `P` is accurate to single precision: the corrections are solved in single
    /// precision to `1e-5` ([`stein_single`]), which certifies `rho(sqrt(gamma) L) < 1`
    /// for `L` rounded to single precision; double precision where that fails.
    Single,
}

/// Newton (Hewer) iteration in correction form from `P`, at most `max_steps` steps:
/// `P <- P + D` with `D = Res(P) + gamma L^T D L`, `L = A - B K(P)`. Returns the final
/// `P`, the steps taken, and the Riccati operator's parts at that `P` when the stopping
/// test evaluated them. `polish` says how the corrections are solved.
#[allow(non_snake_case, clippy::too_many_arguments)]
fn newton(
    A: MatRef<'_, f64>,
    B: MatRef<'_, f64>,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    gamma: f64,
    mut P: Mat<f64>,
    max_steps: usize,
    polish_with: Polish,
) -> Result<(Mat<f64>, usize, Option<ResidualParts>), RiccatiError> {
    let polish = polish_with != Polish::No;
    let (mut last, mut before_last) = (f64::INFINITY, f64::INFINITY);
    for step in 0..max_steps {
        let parts = residual_parts(A, B, Q, R, gamma, P.as_ref());
        if polish && step > 0 && parts.residual <= 0.1 * RICCATI_TOLERANCE {
            return Ok((P, step, Some(parts)));
        }
        // Stalled at rounding level: the increments stop halving, they are at most
        // NEWTON_STALL_INCREMENT, and the residual already meets the tolerance. More steps only
        // move P by its rounding (near rho = 1 such a run would take all MAX_NEWTON_STEPS).
        if step > 1
            && last <= NEWTON_STALL_INCREMENT
            && last > 0.5 * before_last
            && parts.residual <= 0.1 * RICCATI_TOLERANCE
        {
            return Ok((P, step, Some(parts)));
        }
        let D = if polish {
            // F = sqrt(gamma) L in L's storage, and the doubling starts from Res itself
            // (at n = 5000 each n×n copy is 200 MB).
            let mut F = A - mul(B, parts.K.as_ref());
            F *= faer::Scale(gamma.sqrt());
            let single = (polish_with == Polish::Single)
                .then(|| stein_single(F.as_ref(), parts.Res.as_ref(), MAX_DOUBLING_STEPS))
                .flatten()
                .map(|D| (D, 0));
            match single.or_else(|| doubling_from(F.as_ref(), parts.Res, MAX_DOUBLING_STEPS, 1e-6))
            {
                Some((D, _)) => D,
                None => {
                    drop(F);
                    let parts = residual_parts(A, B, Q, R, gamma, P.as_ref());
                    solve_stein(
                        (A - mul(B, parts.K.as_ref())).as_ref(),
                        parts.Res.as_ref(),
                        gamma,
                    )?
                    .X
                }
            }
        } else {
            let L = A - mul(B, parts.K.as_ref());
            solve_stein(L.as_ref(), parts.Res.as_ref(), gamma)?.X
        };
        let dn = fro(D.as_ref());
        P += &D;
        symmetrize(&mut P);
        let pn = fro(P.as_ref());
        before_last = last;
        last = dn / pn.max(f64::MIN_POSITIVE);
        if dn <= 1e-15 * pn || dn == 0.0 || (polish && step + 1 == max_steps) {
            return Ok((P, step + 1, None));
        }
    }
    if last <= NEWTON_STALL_INCREMENT {
        // Ran out of steps at rounding level: accept (the caller checks the residual).
        return Ok((P, max_steps, None));
    }
    Err(RiccatiError::NoConvergence {
        iterations: max_steps,
        increment: last,
    })
}
