//! Constants and bounds of the paper's convergence theory, computed for a problem.
//!
//! All operator norms are spectral norms (`q = 2` in Section 6). Where a constant
//! needs the paper's `rho` (a bound with `||A - B K|| <= rho < 1/sqrt(gamma)` along the
//! iterates), callers pass it ([`RhoChoice::Given`]) or let it be chosen: at
//! `rho = ||A - B K*||` the radius `delta` of Theorem 5.3 is exactly 0, so the default
//! ([`RhoChoice::Best`]) maximizes the guaranteed region over a grid of
//! `rho in (||A - B K*||, min(1, 1/sqrt(gamma)))` (the formulas need `rho < 1`).
//! Values that do not exist (e.g. `rho >= 1`) are `None`.

use faer::Mat;

use crate::error::AlgorithmError;
use crate::evaluate::{state_correlation, ValueEvaluation};
use crate::linalg::{eigenvalues_sym, mul, norm_2, sigma_min, tiny};
use crate::optimal::{solve_optimal_with, OptimalParams, Optimum};
use crate::policy::GaussianPolicy;
use crate::problem::Problem;

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// What the theory needs of the optimum: `C*`, `S* = S_{K*,Sigma*}` and norms.
#[allow(non_snake_case)]
#[derive(Clone, Debug)]
pub struct OptimumSummary {
    /// The optimum (Theorem 2.1).
    pub optimum: Optimum,
    /// `S* = S_{K*, Sigma*}`.
    pub S: Mat<f64>,
    /// `||S*||`.
    pub S_norm: f64,
    /// `sigma_min(S*)`.
    pub S_min: f64,
    /// `sigma_min(H*)`, `H* = R + gamma B^T P_{K*} B`.
    pub H_min: f64,
    /// `||H*||`.
    pub H_norm: f64,
    /// `||K*||`.
    pub K_norm: f64,
    /// `||A - B K*||` (spectral norm).
    pub closed_loop_norm: f64,
}

/// Solve for the optimum and the quantities the bounds use.
#[allow(non_snake_case)]
pub fn optimum_summary(problem: &Problem) -> Result<OptimumSummary, AlgorithmError> {
    let params = OptimalParams {
        spectral_radius: false,
        ..OptimalParams::default()
    };
    let optimum = solve_optimal_with(problem, params).map_err(AlgorithmError::Optimal)?;
    let (S, _) = state_correlation(problem, &optimum.policy)?;
    let se = eigenvalues_sym(S.as_ref()).unwrap_or_default();
    let he = eigenvalues_sym(optimum.H.as_ref()).unwrap_or_default();
    let L = problem.A() - mul(problem.B(), optimum.policy.K());
    Ok(OptimumSummary {
        S_norm: se.last().copied().unwrap_or(f64::NAN),
        S_min: se.first().copied().unwrap_or(f64::NAN),
        H_norm: he.last().copied().unwrap_or(f64::NAN),
        H_min: he.first().copied().unwrap_or(f64::NAN),
        K_norm: norm_2(optimum.policy.K()),
        closed_loop_norm: norm_2(L.as_ref()),
        optimum,
        S,
    })
}

/// Theorem 4.1 (global linear convergence of RPG).
#[allow(non_snake_case)]
#[derive(Clone, Debug)]
pub struct Theorem41 {
    /// `M_tau = tau k / (2 (1-gamma)) log(sigma_min(R) / (pi tau))` (lower bound on `C`, Lemma 4.4).
    pub M_tau: f64,
    /// `r0 = max{2/(tau sigma_min(Sigma0)), ||R|| + gamma ||B^T B|| (C(K0,Sigma0) - M_tau)/(mu + gamma/(1-gamma) sigma_min(W))}`.
    pub r0: f64,
    /// `eta1 = 1/(2 r0)`.
    pub eta1: f64,
    /// `eta2 = tau (1-gamma) / (2 r0^2)`.
    pub eta2: f64,
    /// `tau <= 2 sigma_min(R)`.
    pub tau_condition: bool,
    /// `Sigma0 <= I` (largest eigenvalue of `Sigma0` at most 1).
    pub sigma0_condition: bool,
}

impl Theorem41 {
    /// `N >= max{||S*|| r0/(mu sigma_min(R)), 8 r0^3/(tau^2 sigma_min(R))} log(gap0/eps)`.
    pub fn iteration_bound(
        &self,
        problem: &Problem,
        S_norm: f64,
        gap0: f64,
        eps: f64,
    ) -> Option<f64> {
        let smr = problem.sigma_min_R();
        let a = S_norm * self.r0 / (problem.mu() * smr);
        let b = 8.0 * self.r0.powi(3) / (problem.tau().powi(2) * smr);
        finite(a.max(b) * (gap0 / eps).ln().max(0.0))
    }
}

/// Theorem 4.1's constants from the initial policy and its cost, without checking the preconditions.
#[allow(non_snake_case)]
pub fn theorem_4_1_constants(
    problem: &Problem,
    init: &GaussianPolicy,
    init_cost: f64,
) -> Theorem41 {
    let (g, tau, k) = (problem.gamma(), problem.tau(), problem.k() as f64);
    let smr = problem.sigma_min_R();
    let M_tau = tau * k / (2.0 * (1.0 - g)) * (smr / (std::f64::consts::PI * tau)).ln();
    let sev = eigenvalues_sym(init.Sigma()).unwrap_or_default();
    let (smin_S, smax_S) = (
        sev.first().copied().unwrap_or(f64::NAN),
        sev.last().copied().unwrap_or(f64::NAN),
    );
    let BtB = mul(problem.B().transpose(), problem.B());
    let second = norm_2(problem.R())
        + g * norm_2(BtB.as_ref()) * (init_cost - M_tau)
            / (problem.mu() + g / (1.0 - g) * problem.sigma_min_W());
    let r0 = (2.0 / (tau * smin_S)).max(second);
    Theorem41 {
        M_tau,
        r0,
        eta1: 1.0 / (2.0 * r0),
        eta2: tau * (1.0 - g) / (2.0 * r0 * r0),
        tau_condition: tau <= 2.0 * smr,
        sigma0_condition: smax_S <= 1.0 + 1e-12,
    }
}

/// Theorem 4.1's step sizes, with its preconditions checked (`tau <= 2 sigma_min(R)`, `Sigma0 <= I`).
pub fn theorem_4_1(
    problem: &Problem,
    init: &GaussianPolicy,
    init_cost: f64,
) -> Result<Theorem41, AlgorithmError> {
    let t = theorem_4_1_constants(problem, init, init_cost);
    if !t.tau_condition {
        return Err(AlgorithmError::Precondition {
            rule: "Theorem 4.1",
            what: format!(
                "tau = {} > 2 sigma_min(R) = {}",
                problem.tau(),
                2.0 * problem.sigma_min_R()
            ),
        });
    }
    if !t.sigma0_condition {
        return Err(AlgorithmError::Precondition {
            rule: "Theorem 4.1",
            what: "Sigma0 is not <= I".to_string(),
        });
    }
    Ok(t)
}

/// Lemma 4.3 step sizes at a policy.
#[derive(Clone, Debug)]
pub struct Lemma43 {
    /// `eta1 = 1/(2 ||H_K||)`.
    pub eta1: f64,
    /// `a = 0.99 min{tau/(2 ||H_K||), sigma_min(Sigma)}` (the lemma needs `a` strictly below the minimum).
    pub a: f64,
    /// `eta2 = 2 (1-gamma) a^2 / tau`.
    pub eta2: f64,
}

impl Lemma43 {
    /// The contraction `zeta = min{2 mu eta1 sigma_min(R)/||S*||, eta2 a sigma_min(R)/(2(1-gamma))}`:
    /// `C' - C* <= (1 - zeta)(C - C*)`.
    #[allow(non_snake_case)]
    pub fn zeta(&self, problem: &Problem, S_norm: f64) -> f64 {
        let smr = problem.sigma_min_R();
        (2.0 * problem.mu() * self.eta1 * smr / S_norm)
            .min(self.eta2 * self.a * smr / (2.0 * (1.0 - problem.gamma())))
    }
}

/// Lemma 4.3's step sizes for the current policy (its `H_K` from `eval`): `||H_K||_2` and
/// `sigma_min(Sigma)` by cyclic Jacobi for `k <= 8`, by faer's
/// SVD and EVD above.
pub fn lemma_4_3_steps(
    problem: &Problem,
    policy: &GaussianPolicy,
    eval: &ValueEvaluation,
) -> Lemma43 {
    let (H, Sigma) = (eval.H.as_ref(), policy.Sigma());
    let (h, eigenvalues) = if problem.k() <= tiny::TINY_MAX_N {
        (tiny::norm_2_sym(H), tiny::eigenvalues_sym(Sigma))
    } else {
        (norm_2(H), eigenvalues_sym(Sigma))
    };
    let smin = eigenvalues
        .and_then(|e| e.first().copied())
        .unwrap_or(f64::NAN);
    lemma_4_3(h, smin, problem.gamma(), problem.tau())
}

/// Lemma 4.3's step sizes from `h = ||H_K||` (exact, or the model-free estimate
/// `||Ĥ_K||`) and `sigma_min(Sigma)`: `eta1 = 1/(2h)`, `a = 0.99 min{tau/(2h),
/// sigma_min(Sigma)}`, `eta2 = 2 (1-gamma) a^2 / tau`. The one place these steps are
/// computed.
pub fn lemma_4_3(h: f64, sigma_min_Sigma: f64, gamma: f64, tau: f64) -> Lemma43 {
    let a = 0.99 * (tau / (2.0 * h)).min(sigma_min_Sigma);
    Lemma43 {
        eta1: 1.0 / (2.0 * h),
        a,
        eta2: 2.0 * (1.0 - gamma) * a * a / tau,
    }
}

/// Theorem 5.1 / Lemma 5.2: IPO contracts the gap by `1 - mu/||S*||` per step.
#[derive(Clone, Debug)]
pub struct Theorem51 {
    /// `mu / ||S*||`.
    pub rate: f64,
}

impl Theorem51 {
    /// `N >= ||S*||/mu log(gap0/eps)`.
    pub fn iteration_bound(&self, gap0: f64, eps: f64) -> Option<f64> {
        finite((gap0 / eps).ln().max(0.0) / self.rate)
    }
}

/// Theorem 5.1's rate.
pub fn theorem_5_1(problem: &Problem, summary: &OptimumSummary) -> Theorem51 {
    Theorem51 {
        rate: problem.mu() / summary.S_norm,
    }
}

/// How `rho` is chosen for Theorems 5.3 and 6.1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RhoChoice {
    /// A user-given `rho`.
    Given(f64),
    /// The `rho` that maximizes the guaranteed region (grid search, see the module docs).
    Best,
}

/// Theorem 5.3 (local super-linear convergence of IPO) at a given `rho`.
#[derive(Clone, Debug)]
pub struct Theorem53 {
    /// The `rho` used.
    pub rho: f64,
    /// How `rho` was chosen.
    pub rho_source: &'static str,
    /// `xi = (1 - gamma rho^2 + gamma)/(1 - gamma rho^2)^2`.
    pub xi: Option<f64>,
    /// `zeta = (2 - rho^2)/((1-rho^2)^2 (1-gamma)) + 1/((1-rho^2)^2 (1 - gamma rho^2))`.
    pub zeta: Option<f64>,
    /// `omega = 1/((1-rho^2)(1-gamma)) + 1/((1-rho^2)(1-gamma rho^2))`.
    pub omega: Option<f64>,
    /// `kappa = (rho + ||A||)/sigma_min(B)`.
    pub kappa: Option<f64>,
    /// `c` of (eqn: define C1 C2).
    pub c: Option<f64>,
    /// `c1` of (eqn: define C1 C2).
    pub c1: Option<f64>,
    /// `c2` of (eqn: define C1 C2).
    pub c2: Option<f64>,
    /// `delta = min{sigma_min(S*)/(c1+c2), (rho - ||A - B K*||)/||B||}`.
    pub delta: Option<f64>,
    /// The super-linear region: `C - C* <= (1/mu - 1/||S*||)^{-1} sigma_min(H*) delta^2`.
    pub region: Option<f64>,
    /// `(c1 + c2)/(sigma_min(S*) sqrt(mu sigma_min(H*)))`: `e_{t+1} <= this * e_t^1.5`.
    pub rate_constant: Option<f64>,
}

/// Theorem 5.3's constants for a problem (`summary` from [`optimum_summary`]).
#[allow(non_snake_case)]
pub fn theorem_5_3(problem: &Problem, summary: &OptimumSummary, rho: RhoChoice) -> Theorem53 {
    let norms = Norms53::new(problem, summary);
    match rho {
        RhoChoice::Given(r) => theorem_5_3_at(problem, summary, &norms, r, "given"),
        RhoChoice::Best => {
            let lo = summary.closed_loop_norm;
            let hi = 1.0f64.min(1.0 / problem.gamma().sqrt());
            const GRID: &str =
                "grid search maximizing the region over [||A - B K*||, min(1, 1/sqrt(gamma)))";
            let mut best = theorem_5_3_at(
                problem,
                summary,
                &norms,
                lo,
                if lo < hi {
                    GRID
                } else {
                    "||A - B K*|| (>= 1: the bounds do not apply)"
                },
            );
            if lo < hi {
                for i in 1..200 {
                    let r = lo + (hi - lo) * i as f64 / 200.0;
                    let t = theorem_5_3_at(problem, summary, &norms, r, GRID);
                    if t.region.unwrap_or(-1.0) > best.region.unwrap_or(-1.0) {
                        best = t;
                    }
                }
            }
            best
        }
    }
}

/// The norms of Theorem 5.3 that do not depend on `rho`: computed once for the whole
/// grid search (each is a singular value decomposition).
#[allow(non_snake_case)]
struct Norms53 {
    nA: f64,
    nB: f64,
    smB: f64,
    nQ: f64,
    nR: f64,
    nD0: f64,
    nBSB_W: f64,
}

impl Norms53 {
    #[allow(non_snake_case)]
    fn new(problem: &Problem, s: &OptimumSummary) -> Self {
        let B = problem.B();
        let BSB_W = mul(mul(B, s.optimum.policy.Sigma()).as_ref(), B.transpose()) + problem.W();
        Self {
            nA: norm_2(problem.A()),
            nB: norm_2(B),
            smB: sigma_min_rect(B),
            nQ: norm_2(problem.Q()),
            nR: norm_2(problem.R()),
            nD0: norm_2(problem.D0()),
            nBSB_W: norm_2(BSB_W.as_ref()),
        }
    }
}

#[allow(non_snake_case)]
fn theorem_5_3_at(
    problem: &Problem,
    s: &OptimumSummary,
    norms: &Norms53,
    rho: f64,
    source: &'static str,
) -> Theorem53 {
    let g = problem.gamma();
    let (nA, nB, smB) = (norms.nA, norms.nB, norms.smB);
    let r2 = rho * rho;
    let valid = rho < 1.0 && rho >= s.closed_loop_norm;
    let xi = (1.0 - g * r2 + g) / (1.0 - g * r2).powi(2);
    let zeta =
        (2.0 - r2) / ((1.0 - r2).powi(2) * (1.0 - g)) + 1.0 / ((1.0 - r2).powi(2) * (1.0 - g * r2));
    let omega = 1.0 / ((1.0 - r2) * (1.0 - g)) + 1.0 / ((1.0 - r2) * (1.0 - g * r2));
    let kappa = (rho + nA) / smB;
    let (nQ, nR, smR, mu) = (norms.nQ, norms.nR, problem.sigma_min_R(), problem.mu());
    let c =
        2.0 * rho * xi * nB * (nQ + nR * kappa * kappa) + s.S_norm * nR * (kappa + s.K_norm) / mu;
    let c1 = (xi * norms.nD0 + zeta * norms.nBSB_W)
        * 2.0
        * rho
        * nB
        * (1.0 + smR * s.H_norm + c * g * smR * (nB * nA + nB * nB * kappa));
    let c2 = c * problem.tau() * g * omega * nB.powi(4) / (2.0 * smR * smR);
    let delta = (s.S_min / (c1 + c2)).min((rho - s.closed_loop_norm) / nB);
    let region = s.H_min * delta * delta / (1.0 / mu - 1.0 / s.S_norm);
    let rate_constant = (c1 + c2) / (s.S_min * (mu * s.H_min).sqrt());
    let v = |x: f64| if valid { finite(x) } else { None };
    Theorem53 {
        rho,
        rho_source: source,
        xi: v(xi),
        zeta: v(zeta),
        omega: v(omega),
        kappa: v(kappa),
        c: v(c),
        c1: v(c1),
        c2: v(c2),
        delta: v(delta),
        region: v(region),
        rate_constant: v(rate_constant),
    }
}

/// Smallest singular value of a rectangular matrix (the paper's `|sigma_min(B)|`), with the
/// current call's parallelism ([`sigma_min`]).
fn sigma_min_rect(B: faer::MatRef<'_, f64>) -> f64 {
    if B.nrows().min(B.ncols()) == 0 {
        return f64::NAN;
    }
    sigma_min(B)
}

/// Theorem 6.1 (transfer): is the source optimum in the target's super-linear region?
#[derive(Clone, Debug)]
pub struct Theorem61 {
    /// The `rho` used (must bound both optimal closed loops).
    pub rho: f64,
    /// How `rho` was chosen.
    pub rho_source: &'static str,
    /// `c_{gamma,rho} = max{gamma/(1-gamma), gamma rho/(1 - gamma rho^2)}`.
    pub c_gamma_rho: Option<f64>,
    /// `delta'` of the target (Theorem 5.3's `delta` for `(A̅, B̅)`).
    pub delta_prime: Option<f64>,
    /// The right-hand side of (eq:close).
    pub threshold: Option<f64>,
    /// `||A - A̅|| + ||B - B̅||`.
    pub distance: f64,
    /// `distance <= threshold`.
    pub satisfied: bool,
    /// Assumption 6.1 (2)–(3): `||B|| <= 1`, `||B̅|| <= 1`, `||K*|| <= 1`.
    pub assumptions_hold: bool,
}

/// Theorem 6.1's closeness bound for a source and a target problem.
#[allow(non_snake_case)]
pub fn theorem_6_1(
    source: &Problem,
    source_summary: &OptimumSummary,
    target: &Problem,
    target_summary: &OptimumSummary,
    rho: RhoChoice,
) -> Theorem61 {
    let distance =
        norm_2((source.A() - target.A()).as_ref()) + norm_2((source.B() - target.B()).as_ref());
    // The norms that do not depend on rho, once for the whole grid search.
    let norms = Norms53::new(target, target_summary);
    let n_D0_W = norm_2((source.D0().to_owned() + source.W()).as_ref());
    let n_Q_R = norm_2(source.Q()) + norm_2(source.R());
    let assumptions_hold =
        norm_2(source.B()) <= 1.0 && norm_2(target.B()) <= 1.0 && source_summary.K_norm <= 1.0;
    let at = |r: f64, src: &'static str| -> Theorem61 {
        let g = target.gamma();
        let t53 = theorem_5_3_at(target, target_summary, &norms, r, src);
        let ok =
            r >= source_summary.closed_loop_norm && r >= target_summary.closed_loop_norm && r < 1.0;
        let c_gr = (g / (1.0 - g)).max(g * r / (1.0 - g * r * r));
        let denom = 4.0 * c_gr * (n_D0_W + g / (1.0 - g) + 1.0) * n_Q_R / (1.0 - g * r * r);
        let threshold = t53.delta.map(|d| {
            target_summary.H_min * d * d / (1.0 / source.mu() - 1.0 / source_summary.S_norm) / denom
        });
        let threshold = threshold.and_then(finite).filter(|_| ok);
        Theorem61 {
            rho: r,
            rho_source: src,
            c_gamma_rho: finite(c_gr).filter(|_| ok),
            delta_prime: t53.delta.filter(|_| ok),
            threshold,
            distance,
            satisfied: threshold.is_some_and(|t| distance <= t),
            assumptions_hold,
        }
    };
    match rho {
        RhoChoice::Given(r) => at(r, "given"),
        RhoChoice::Best => {
            let lo = source_summary
                .closed_loop_norm
                .max(target_summary.closed_loop_norm);
            let hi = 1.0f64.min(1.0 / target.gamma().sqrt());
            const GRID: &str = "grid search maximizing the threshold over [max(||A - B K*||, ||A̅ - B̅ K̅*||), min(1, 1/sqrt(gamma)))";
            let mut best = at(
                lo,
                if lo < hi {
                    GRID
                } else {
                    "max(||A - B K*||, ||A̅ - B̅ K̅*||) (>= 1: the bound does not apply)"
                },
            );
            if lo < hi {
                for i in 1..200 {
                    let r = lo + (hi - lo) * i as f64 / 200.0;
                    let t = at(r, GRID);
                    if t.threshold.unwrap_or(-1.0) > best.threshold.unwrap_or(-1.0) {
                        best = t;
                    }
                }
            }
            best
        }
    }
}

/// Every constant and bound of the theory at an initial policy: what `lqc bounds` and
/// Python's `Problem.bounds()` report.
#[derive(Clone, Debug)]
pub struct BoundsReport {
    /// The optimum and its norms.
    pub summary: OptimumSummary,
    /// `C(K0, Sigma0)`.
    pub initial_cost: f64,
    /// `C(K0, Sigma0) - C*`.
    pub initial_gap: f64,
    /// The target gap of the iteration bounds.
    pub epsilon: f64,
    /// Theorem 4.1's constants.
    pub theorem_4_1: Theorem41,
    /// Theorem 4.1's iteration bound for `epsilon`.
    pub theorem_4_1_iterations: Option<f64>,
    /// Lemma 4.3's steps at the initial policy.
    pub lemma_4_3: Lemma43,
    /// Lemma 4.3's contraction `zeta`.
    pub lemma_4_3_zeta: f64,
    /// Theorem 5.1's rate.
    pub theorem_5_1: Theorem51,
    /// Theorem 5.1's iteration bound for `epsilon`.
    pub theorem_5_1_iterations: Option<f64>,
    /// Theorem 5.3's constants.
    pub theorem_5_3: Theorem53,
    /// Whether the initial gap lies in Theorem 5.3's super-linear region.
    pub initial_in_region: bool,
}

/// The [`BoundsReport`] of `problem` at `init`, for the target gap `epsilon > 0`.
pub fn bounds(
    problem: &Problem,
    init: &GaussianPolicy,
    rho: RhoChoice,
    epsilon: f64,
) -> Result<BoundsReport, AlgorithmError> {
    crate::settings::positive("epsilon", epsilon)?;
    if let RhoChoice::Given(r) = rho {
        crate::settings::positive("rho", r)?;
    }
    let ev = crate::evaluate::evaluate_value(problem, init)?;
    let summary = optimum_summary(problem)?;
    let gap0 = ev.cost - summary.optimum.cost;
    let t41 = theorem_4_1_constants(problem, init, ev.cost);
    let l43 = lemma_4_3_steps(problem, init, &ev);
    let t51 = theorem_5_1(problem, &summary);
    let t53 = theorem_5_3(problem, &summary, rho);
    Ok(BoundsReport {
        initial_cost: ev.cost,
        initial_gap: gap0,
        epsilon,
        theorem_4_1_iterations: t41.iteration_bound(problem, summary.S_norm, gap0, epsilon),
        theorem_4_1: t41,
        lemma_4_3_zeta: l43.zeta(problem, summary.S_norm),
        lemma_4_3: l43,
        theorem_5_1_iterations: t51.iteration_bound(gap0, epsilon),
        theorem_5_1: t51,
        initial_in_region: t53.region.is_some_and(|r| gap0 <= r),
        theorem_5_3: t53,
        summary,
    })
}
