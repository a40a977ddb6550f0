//! Discount annealing: start from any policy (Perdomo, Umenberger, Simchowitz,
//! *Stabilizing dynamical systems via policy gradient methods*, NeurIPS 2021).
//!
//! Every algorithm needs a start with finite cost, `rho(sqrt(gamma)(A - B K0)) < 1`. For a
//! small enough discount every policy has one: the schedule starts at
//! `gamma_0 = min(gamma, c / rho(A - B K0)^2)` (margin `c < 1`), runs the algorithm on the
//! problem with discount `gamma_i` (a *stage*), and raises the discount as far as the
//! stage's policy `K_i` stays stabilizing with margin:
//!
//! `gamma_{i+1} = min(gamma, gamma_i + c (1/rho(A - B K_i)^2 - gamma_i))`,
//!
//! i.e. a fraction `c` of the way to the boundary `1/rho^2` where `K_i` stops being
//! stabilizing; then `rho(sqrt(gamma_{i+1})(A - B K_i))^2 = r_i^2 + c (1 - r_i^2) < 1` with
//! `r_i = rho(sqrt(gamma_i)(A - B K_i))`. Once `gamma_i = gamma` the algorithm runs on the
//! original problem as without annealing.
//!
//! **How many stages.** If every stage ends with a discounted radius `r_i <= r` (the
//! stage's optimum, reached by IPO in a few iterations, typically has `r` well below 1), each
//! raise multiplies the discount by at least `1 + c (1/r^2 - 1)`, so at most
//! `ceil(log(gamma / gamma_0) / log(1 + c (1/r^2 - 1)))` stages come before the original
//! problem ([`stage_bound`]).
//!
//! **When there is none.** A system that is not stabilizable has a mode `|lambda| >= 1`
//! that no `K` moves: the exact schedule finds it first ([`crate::solve_optimal`] of the
//! original problem fails with `RiccatiError::NotStabilizable`); the model-free schedule
//! ends with [`AlgorithmError::AnnealStalled`] when a raise falls below
//! [`AnnealSettings::min_increase`] or after [`AnnealSettings::max_stages`] stages.
//!
//! **Model-free** ([`anneal_on_env`]): `rho` is unknown. The raise is the largest of
//! `gamma_i + (gamma - gamma_i) / 2^j`, `j = 0, 1, ...`, that the current policy passes a
//! rollout test of cost growth ([`passes_growth_test`]); a stage is a fixed number of
//! iterations ([`AnnealSettings::model_free_stage_iterations`]).

use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::algorithms::Update;
use crate::error::{AlgorithmError, SettingsError};
use crate::evaluate::closed_loop;
use crate::linalg::spectral_radius;
use crate::model_free::{
    default_horizon, iteration_seed, learn_on_env, EntropyMode, Environment, Objective,
    PolicyBatch, RolloutRequest,
};
use crate::optimal::solve_optimal;
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;
use crate::run::{run, Observer, Record, Run, RunSettings, Stop};
use crate::settings::ModelFreeSettings;

/// The schedule's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnnealSettings {
    /// The margin `c` in `(0, 1)`: `gamma_0 = c / rho(A - B K0)^2`, and each raise goes this
    /// fraction of the way to the stability boundary.
    pub margin: f64,
    /// An exact stage ends when its normalized error (against the stage's own optimum) is
    /// at most this.
    pub stage_tolerance: f64,
    /// Largest number of iterations of an exact stage before the original problem.
    pub stage_iterations: usize,
    /// Iterations of a model-free stage before the original problem.
    pub model_free_stage_iterations: usize,
    /// Smallest raise of the discount; a smaller one ends with
    /// [`AlgorithmError::AnnealStalled`].
    pub min_increase: f64,
    /// Largest number of stages before the original problem.
    pub max_stages: usize,
    /// Rollouts of a model-free growth test.
    pub test_rollouts: usize,
}

impl Default for AnnealSettings {
    fn default() -> Self {
        Self {
            margin: 0.9,
            stage_tolerance: 1e-6,
            stage_iterations: 100,
            model_free_stage_iterations: 4,
            min_increase: 1e-6,
            max_stages: 60,
            test_rollouts: 200,
        }
    }
}

impl AnnealSettings {
    /// Check the ranges.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let bad = |what: String| Err(SettingsError::Malformed(what));
        if !(self.margin > 0.0 && self.margin < 1.0) {
            return bad(format!(
                "anneal margin must be in (0, 1), got {}",
                self.margin
            ));
        }
        if self.stage_tolerance.is_nan() || self.stage_tolerance <= 0.0 {
            return bad(format!(
                "anneal stage_tolerance must be positive, got {}",
                self.stage_tolerance
            ));
        }
        if self.stage_iterations == 0 || self.model_free_stage_iterations == 0 {
            return bad("anneal stage iterations must be at least 1".into());
        }
        if self.min_increase.is_nan()
            || self.min_increase <= 0.0
            || self.max_stages == 0
            || self.test_rollouts < 2
        {
            return bad("anneal min_increase must be positive, max_stages at least 1 and test_rollouts at least 2".into());
        }
        Ok(())
    }
}

/// One stage of an annealed run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stage {
    /// The stage's discount `gamma_i`.
    pub gamma: f64,
    /// Updates made in the stage.
    pub iterations: usize,
    /// `rho(sqrt(gamma_i)(A - B K))` of the stage's last policy (NaN in a model-free run
    /// without a reference problem).
    pub spectral_radius_at_end: f64,
}

/// An annealed run: the whole history (every record carries its `stage`; `iter` counts
/// updates across stages; earlier stages' normalized errors are against their own
/// optimum), the final policy and stop, and the stages (the last is the original problem).
#[derive(Clone, Debug)]
pub struct Annealed {
    /// The run; `run.optimal_cost` is the original problem's `C*`.
    pub run: Run,
    /// The stages, in order.
    pub stages: Vec<Stage>,
}

/// The stage bound of the module documentation: stages before the original problem when
/// every stage ends with discounted radius at most `r` (`None` if `r >= 1`).
pub fn stage_bound(gamma: f64, gamma_0: f64, margin: f64, r: f64) -> Option<usize> {
    if r.is_nan() || r >= 1.0 {
        return None;
    }
    if gamma_0 >= gamma {
        return Some(0);
    }
    let factor = 1.0 + margin * (1.0 / (r * r).max(f64::MIN_POSITIVE) - 1.0);
    Some(((gamma / gamma_0).ln() / factor.ln()).ceil() as usize)
}

/// `rho(A - B K)`, undiscounted.
fn radius(problem: &Lqc, K: &Mat<f64>) -> f64 {
    spectral_radius(closed_loop(problem, K.as_ref()).as_ref())
}

/// `gamma_i + c (1/rho^2 - gamma_i)`, capped at `gamma`.
fn raise(gamma_i: f64, gamma: f64, margin: f64, rho: f64) -> f64 {
    if rho <= 0.0 {
        return gamma;
    }
    (gamma_i + margin * (1.0 / (rho * rho) - gamma_i)).min(gamma)
}

/// Append `stage`'s records to `history`: its iteration 0 (the previous stage's last
/// policy, evaluated at the new discount) keeps the previous `iter`; later ones count on.
fn append(history: &mut Vec<Record>, stage_run: &Run, stage: usize) {
    let offset = history.last().map_or(0, |r| r.iter);
    for r in &stage_run.history {
        history.push(Record {
            iter: r.iter + offset,
            stage,
            ..r.clone()
        });
    }
}

/// An observer that tags records with their stage and iteration across stages before
/// passing them on.
///
/// In an earlier stage of an exact run (`stall_check`), it also ends the stage when the
/// exact cost stops decreasing (relative change below 1e-12): an algorithm that cannot
/// reach the stage's optimum (Gauss–Newton with `Sigma` fixed) has converged, and the
/// stage's policy is as good as it gets.
struct Staged<'a> {
    inner: &'a mut dyn Observer,
    stage: usize,
    offset: usize,
    stall_check: bool,
    last_cost: Option<f64>,
    stalled: bool,
}

impl<'a> Staged<'a> {
    fn new(inner: &'a mut dyn Observer, stage: usize, offset: usize, stall_check: bool) -> Self {
        Self {
            inner,
            stage,
            offset,
            stall_check,
            last_cost: None,
            stalled: false,
        }
    }
}

impl Observer for Staged<'_> {
    fn observe(&mut self, r: &Record) -> bool {
        let go_on = self.inner.observe(&Record {
            iter: r.iter + self.offset,
            stage: self.stage,
            ..r.clone()
        });
        if self.stall_check {
            if let Some(last) = self.last_cost {
                if (last - r.cost).abs() <= 1e-12 * r.cost.abs() {
                    self.stalled = true;
                    return false;
                }
            }
            self.last_cost = Some(r.cost);
        }
        go_on
    }
}

/// The end of an annealed run that stopped in stage `stage` (failed or interrupted).
fn stopped(
    mut history: Vec<Record>,
    stage_run: Run,
    stages: Vec<Stage>,
    optimal_cost: f64,
) -> Annealed {
    let stage = stages.len().saturating_sub(1);
    append(&mut history, &stage_run, stage);
    Annealed {
        run: Run {
            history,
            optimal_cost,
            ..stage_run
        },
        stages,
    }
}

/// Exact annealing: `update` on `problem` from `init` (any policy), through stages of
/// smaller discount when `init` is not stabilizing at `problem.gamma()`. `settings` is the
/// last stage's (the original problem), exactly as for [`run`]; earlier stages stop at
/// [`AnnealSettings::stage_tolerance`] or [`AnnealSettings::stage_iterations`]. A stabilizing
/// `init` gives one stage: the same run as without annealing.
pub fn run_annealed(
    problem: &Lqc,
    update: &mut dyn Update<Lqc>,
    init: GaussianPolicy,
    settings: &RunSettings,
    anneal: &AnnealSettings,
    observer: &mut dyn Observer,
) -> Result<Annealed, AlgorithmError> {
    anneal.validate()?;
    settings.validate()?;
    init.check_for(problem)
        .map_err(|e| AlgorithmError::Eval(crate::error::EvalError::Policy(e)))?;
    // No stabilizing K at all: the original problem has no optimum (NotStabilizable).
    let target = solve_optimal(problem).map_err(AlgorithmError::Optimal)?;
    let gamma = problem.gamma();
    let rho0 = radius(problem, &init.K().to_owned());
    let mut gamma_i = if rho0 > 0.0 {
        (anneal.margin / (rho0 * rho0)).min(gamma)
    } else {
        gamma
    };
    if gamma.sqrt() * rho0 < 1.0 {
        gamma_i = gamma; // a stabilizing start: one stage
    }
    let (mut history, mut stages, mut policy) = (Vec::new(), Vec::new(), init);
    while gamma_i < gamma {
        if stages.len() >= anneal.max_stages {
            return Err(AlgorithmError::AnnealStalled {
                gamma: gamma_i,
                target: gamma,
                stages: stages.len(),
                spectral_radius: radius(problem, &policy.K().to_owned()),
            });
        }
        let stage_problem = problem
            .with_gamma(gamma_i)
            .map_err(|e| AlgorithmError::Eval(crate::error::EvalError::Policy(e)))?;
        let optimum = solve_optimal(&stage_problem).map_err(AlgorithmError::Optimal)?;
        let stage_settings = RunSettings {
            max_iterations: anneal.stage_iterations,
            target_error: Some(anneal.stage_tolerance),
            grad_tolerance: None,
            max_seconds: None,
            ..settings.clone()
        };
        let offset = history.last().map_or(0, |r: &Record| r.iter);
        let mut staged = Staged::new(observer, stages.len(), offset, true);
        let mut stage_run = run(
            &stage_problem,
            update,
            policy,
            optimum.cost,
            &stage_settings,
            &mut staged,
        )?;
        if staged.stalled && stage_run.stop == Stop::Interrupted {
            stage_run.stop = Stop::GradientTolerance; // converged: the cost stopped changing
        }
        let K = stage_run.policy.K().to_owned();
        let rho = radius(problem, &K);
        stages.push(Stage {
            gamma: gamma_i,
            iterations: stage_run.history.len() - 1,
            spectral_radius_at_end: gamma_i.sqrt() * rho,
        });
        if matches!(stage_run.stop, Stop::Failed { .. } | Stop::Interrupted) {
            return Ok(stopped(history, stage_run, stages, target.cost));
        }
        let next = raise(gamma_i, gamma, anneal.margin, rho);
        if next < gamma && next - gamma_i < anneal.min_increase {
            return Err(AlgorithmError::AnnealStalled {
                gamma: gamma_i,
                target: gamma,
                stages: stages.len(),
                spectral_radius: rho,
            });
        }
        append(&mut history, &stage_run, stages.len() - 1);
        policy = stage_run.policy;
        gamma_i = next;
    }
    let offset = history.last().map_or(0, |r: &Record| r.iter);
    let mut staged = Staged::new(observer, stages.len(), offset, false);
    let last = run(problem, update, policy, target.cost, settings, &mut staged)?;
    let rho = radius(problem, &last.policy.K().to_owned());
    stages.push(Stage {
        gamma,
        iterations: last.history.len() - 1,
        spectral_radius_at_end: gamma.sqrt() * rho,
    });
    append(&mut history, &last, stages.len() - 1);
    Ok(Annealed {
        run: Run { history, ..last },
        stages,
    })
}

/// The model-free growth test: does `policy` keep the discounted stage cost from growing
/// at discount `gamma`? `m` rollouts of `2h` steps, `h = default_horizon(gamma)` (where
/// `gamma^h <= 1e-3`), with the stage cost only (`tau = 0`): it passes when the discounted
/// cost of steps `h..2h` is at most a quarter of that of steps `0..h`. A cost growing like
/// `q^t` under the discount (`q = rho(sqrt(gamma)(A - B K))^2` for a linear system) gives
/// the ratio `q^h`: a stabilizing policy with margin passes (`q^h <= 1/4`), a
/// non-stabilizing one (`q >= 1`) fails, and so does one whose rollouts diverge (a
/// non-finite state). Both halves come from the same seed, so they share their first `h`
/// steps.
pub fn passes_growth_test(
    env: &mut dyn Environment,
    policy: &GaussianPolicy,
    gamma: f64,
    m: usize,
    seed: u64,
) -> Result<bool, AlgorithmError> {
    let L = crate::linalg::cholesky_lower(policy.Sigma())
        .ok_or(AlgorithmError::NotPositiveDefinite { what: "Sigma" })?;
    let h = default_horizon(gamma);
    let mean_cost =
        |env: &mut dyn Environment, horizon: usize| -> Result<Option<f64>, AlgorithmError> {
            let stats = env.rollout(&RolloutRequest {
                policies: PolicyBatch::Shared {
                    K: policy.K(),
                    L: L.as_ref(),
                },
                rollouts: m,
                horizon,
                seed,
                objective: Objective { gamma, tau: 0.0 },
                entropy: EntropyMode::Exact,
                want_S: false,
                want_transitions: false,
            });
            match stats {
                Ok(s) => {
                    let mean = s.costs.iter().sum::<f64>() / s.costs.len() as f64;
                    Ok(mean.is_finite().then_some(mean))
                }
                Err(crate::model_free::EnvError::NonFinite { .. }) => Ok(None),
                Err(e) => Err(e.into()),
            }
        };
    let (Some(head), Some(all)) = (mean_cost(env, h)?, mean_cost(env, 2 * h)?) else {
        return Ok(false);
    };
    if crate::interrupt::requested() {
        return Err(AlgorithmError::Interrupted);
    }
    Ok(all - head <= 0.25 * head.abs())
}

/// The largest of `from + (gamma - from) / 2^j`, `j = 0, 1, ...`, above `from +
/// min_increase`, at which `policy` passes [`passes_growth_test`]; `None` if none does.
/// With `from = 0` this is the model-free `gamma_0`.
fn largest_passing(
    env: &mut dyn Environment,
    policy: &GaussianPolicy,
    from: f64,
    gamma: f64,
    anneal: &AnnealSettings,
    seed: u64,
) -> Result<Option<f64>, AlgorithmError> {
    let mut step = gamma - from;
    let mut j = 0;
    while step >= anneal.min_increase && j < 60 {
        let candidate = from + step;
        if passes_growth_test(
            env,
            policy,
            candidate,
            anneal.test_rollouts,
            iteration_seed(seed, j),
        )? {
            return Ok(Some(candidate));
        }
        step /= 2.0;
        j += 1;
    }
    Ok(None)
}

/// Model-free annealing on `env` for `objective` (its `gamma` is the target): the
/// learner of `settings` runs [`AnnealSettings::model_free_stage_iterations`] iterations a
/// stage at discounts raised by [`passes_growth_test`]; then `run_settings` on the target
/// discount, as [`learn_on_env`]. A start that passes the test at the target discount gives
/// one stage: the same run as without annealing. `reference` (the problem behind `env`,
/// if known) only reports exact errors, stage by stage.
#[allow(clippy::too_many_arguments)]
pub fn anneal_on_env(
    env: &mut dyn Environment,
    objective: Objective,
    settings: &ModelFreeSettings,
    init: Option<GaussianPolicy>,
    run_settings: &RunSettings,
    reference: Option<&Lqc>,
    anneal: &AnnealSettings,
    observer: &mut dyn Observer,
) -> Result<(Annealed, ModelFreeSettings), AlgorithmError> {
    anneal.validate()?;
    run_settings.validate()?;
    let gamma = objective.gamma;
    let mut policy =
        init.unwrap_or_else(|| GaussianPolicy::paper_initial_of(env.state_dim(), env.action_dim()));
    let test_seed = |stage: usize| iteration_seed(run_settings.seed ^ 0x00A1_1EA1, stage);
    let stalled = |gamma_i: f64, stages: usize| AlgorithmError::AnnealStalled {
        gamma: gamma_i,
        target: gamma,
        stages,
        spectral_radius: f64::NAN,
    };
    let mut gamma_i =
        if passes_growth_test(env, &policy, gamma, anneal.test_rollouts, test_seed(0))? {
            gamma
        } else {
            largest_passing(env, &policy, 0.0, gamma, anneal, test_seed(0))?
                .ok_or_else(|| stalled(0.0, 0))?
        };
    let (mut history, mut stages) = (Vec::<Record>::new(), Vec::new());
    let radius_at = |p: &GaussianPolicy, g: f64| {
        reference.map_or(f64::NAN, |r| g.sqrt() * radius(r, &p.K().to_owned()))
    };
    while gamma_i < gamma {
        if stages.len() >= anneal.max_stages {
            return Err(stalled(gamma_i, stages.len()));
        }
        let stage_reference = reference
            .map(|r| r.with_gamma(gamma_i))
            .transpose()
            .map_err(|e| AlgorithmError::Eval(crate::error::EvalError::Policy(e)))?;
        let stage_settings = RunSettings {
            max_iterations: anneal.model_free_stage_iterations,
            target_error: None,
            grad_tolerance: None,
            max_seconds: None,
            seed: iteration_seed(run_settings.seed, 1_000_000 + stages.len()),
            ..run_settings.clone()
        };
        let offset = history.last().map_or(0, |r| r.iter);
        let mut staged = Staged::new(observer, stages.len(), offset, false);
        let (stage_run, _) = learn_on_env(
            env,
            Objective {
                gamma: gamma_i,
                tau: objective.tau,
            },
            settings,
            Some(policy.clone()),
            &stage_settings,
            stage_reference.as_ref(),
            &mut staged,
        )?;
        stages.push(Stage {
            gamma: gamma_i,
            iterations: stage_run.history.len() - 1,
            spectral_radius_at_end: radius_at(&stage_run.policy, gamma_i),
        });
        if matches!(stage_run.stop, Stop::Failed { .. } | Stop::Interrupted) {
            let optimal_cost = f64::NAN;
            return Ok((
                stopped(history, stage_run, stages, optimal_cost),
                settings.clone(),
            ));
        }
        append(&mut history, &stage_run, stages.len() - 1);
        policy = stage_run.policy;
        gamma_i = largest_passing(
            env,
            &policy,
            gamma_i,
            gamma,
            anneal,
            test_seed(stages.len()),
        )?
        .ok_or_else(|| stalled(gamma_i, stages.len()))?;
    }
    let offset = history.last().map_or(0, |r| r.iter);
    let mut staged = Staged::new(observer, stages.len(), offset, false);
    let (last, last_settings) = learn_on_env(
        env,
        objective,
        settings,
        Some(policy),
        run_settings,
        reference,
        &mut staged,
    )?;
    stages.push(Stage {
        gamma,
        iterations: last.history.len() - 1,
        spectral_radius_at_end: radius_at(&last.policy, gamma),
    });
    append(&mut history, &last, stages.len() - 1);
    Ok((
        Annealed {
            run: Run { history, ..last },
            stages,
        },
        last_settings,
    ))
}
