//! The driver: iterate an [`Update`] from an initial policy, evaluate every iterate
//! exactly, record the history, stop by rule, and never lose what was computed.
//!
//! `iterations[0]` is the initial policy. On failure (a step that leaves `Sigma` not PD
//! or `K` not stabilizing, ...) the run stops with [`Stop::Failed`], which names the
//! iteration and the cause; the history and the last good policy are kept.

use std::time::Instant;

use crate::algorithms::Update;
use crate::error::AlgorithmError;
use crate::evaluate::{covariance_gradient, evaluate_value, state_correlation, ValueEvaluation};
use crate::linalg::{fro, mul};
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;

/// Stopping rules and what to record.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Largest number of updates.
    pub max_iterations: usize,
    /// Stop when `(C - C*)/|C*| <= target_error`.
    pub target_error: Option<f64>,
    /// Stop when `||grad_K C||_F + ||grad_Sigma C||_F <= grad_tolerance` (forces gradients on).
    pub grad_tolerance: Option<f64>,
    /// Stop after this many seconds (checked after each iteration).
    pub max_seconds: Option<f64>,
    /// Record `||grad_K C||_F = ||2 E_K S||_F` (one more Stein solve per iteration).
    pub record_gradients: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            target_error: None,
            grad_tolerance: None,
            max_seconds: None,
            record_gradients: true,
        }
    }
}

/// One row of the history.
#[derive(Clone, Debug, PartialEq)]
pub struct Record {
    /// Iteration number (0 = initial policy).
    pub iter: usize,
    /// `C(K, Sigma)`.
    pub cost: f64,
    /// `(C - C*)/|C*|`.
    pub normalized_error: f64,
    /// `||grad_K C||_F`, when recorded.
    pub grad_norm_K: Option<f64>,
    /// `||grad_Sigma C||_F`.
    pub grad_norm_Sigma: f64,
    /// Seconds since the start of the run (excluding the optimum's computation).
    pub seconds: f64,
    /// K step size of the update that produced this iterate (RPG).
    pub eta1: Option<f64>,
    /// Sigma step size of the update that produced this iterate (RPG).
    pub eta2: Option<f64>,
}

/// Why a run stopped.
#[derive(Clone, Debug, PartialEq)]
pub enum Stop {
    /// `max_iterations` updates were made.
    MaxIterations,
    /// The normalized error reached the target.
    TargetError,
    /// The gradient norm reached the tolerance.
    GradientTolerance,
    /// The wall-time limit was reached.
    WallTime,
    /// An observer asked to stop (e.g. Ctrl-C in the CLI).
    Interrupted,
    /// An update or evaluation failed at `iteration` (the update from `iteration - 1`).
    Failed {
        /// The iteration that could not be computed.
        iteration: usize,
        /// The cause.
        cause: AlgorithmError,
    },
}

impl Stop {
    /// A short snake_case name for output files.
    pub fn name(&self) -> &'static str {
        match self {
            Stop::MaxIterations => "max_iterations",
            Stop::TargetError => "target_error",
            Stop::GradientTolerance => "gradient_tolerance",
            Stop::WallTime => "wall_time",
            Stop::Interrupted => "interrupted",
            Stop::Failed { .. } => "failed",
        }
    }
}

/// A finished (or stopped) run.
#[derive(Clone, Debug)]
pub struct Run {
    /// The algorithm's name.
    pub algorithm: &'static str,
    /// One record per iterate; `history[0]` is the initial policy.
    pub history: Vec<Record>,
    /// The last successfully evaluated policy.
    pub policy: GaussianPolicy,
    /// Why the run stopped.
    pub stop: Stop,
    /// `C*` used for normalized errors.
    pub optimal_cost: f64,
}

/// Watches a run; returning `false` stops it ([`Stop::Interrupted`]).
pub trait Observer {
    /// Called after each iterate is recorded (including iteration 0).
    fn observe(&mut self, record: &Record) -> bool;
}

/// An observer that does nothing.
pub struct Silent;

impl Observer for Silent {
    fn observe(&mut self, _record: &Record) -> bool {
        true
    }
}

/// `(C - C*)/|C*|` (`C*` can be negative: entropy bonus).
pub fn normalized_error(cost: f64, optimal_cost: f64) -> f64 {
    (cost - optimal_cost) / optimal_cost.abs().max(f64::MIN_POSITIVE)
}

#[allow(non_snake_case, clippy::too_many_arguments)]
fn record(
    problem: &Lqc,
    policy: &GaussianPolicy,
    eval: &ValueEvaluation,
    iter: usize,
    optimal_cost: f64,
    settings: &Settings,
    start: &Instant,
    etas: (Option<f64>, Option<f64>),
) -> Result<Record, AlgorithmError> {
    let grad_norm_Sigma = fro(covariance_gradient(problem, policy, eval.H.as_ref()).as_ref());
    let grad_norm_K = if settings.record_gradients || settings.grad_tolerance.is_some() {
        let (S, _) = state_correlation(problem, policy)?;
        Some(2.0 * fro(mul(eval.E.as_ref(), S.as_ref()).as_ref()))
    } else {
        None
    };
    Ok(Record {
        iter,
        cost: eval.cost,
        normalized_error: normalized_error(eval.cost, optimal_cost),
        grad_norm_K,
        grad_norm_Sigma,
        seconds: start.elapsed().as_secs_f64(),
        eta1: etas.0,
        eta2: etas.1,
    })
}

/// Run `update` from `init` on `problem`. `optimal_cost` is `C*` (for normalized errors).
///
/// Errors at iteration 0 (the initial policy is not stabilizing, has the wrong shape)
/// are returned as `Err`; later failures end the run with [`Stop::Failed`].
pub fn run(
    problem: &Lqc,
    update: &mut dyn Update,
    init: GaussianPolicy,
    optimal_cost: f64,
    settings: &Settings,
    observer: &mut dyn Observer,
) -> Result<Run, AlgorithmError> {
    let start = Instant::now();
    let mut policy = init;
    let mut eval = evaluate_value(problem, &policy)?;
    let first = record(
        problem,
        &policy,
        &eval,
        0,
        optimal_cost,
        settings,
        &start,
        (None, None),
    )?;
    let mut history = vec![first];
    let mut stop = Stop::MaxIterations;
    let done = |r: &Record| -> Option<Stop> {
        if settings
            .target_error
            .is_some_and(|t| r.normalized_error <= t)
        {
            return Some(Stop::TargetError);
        }
        if let (Some(tol), Some(gk)) = (settings.grad_tolerance, r.grad_norm_K) {
            if gk + r.grad_norm_Sigma <= tol {
                return Some(Stop::GradientTolerance);
            }
        }
        if settings.max_seconds.is_some_and(|s| r.seconds >= s) {
            return Some(Stop::WallTime);
        }
        None
    };
    if !observer.observe(&history[0]) {
        stop = Stop::Interrupted;
    } else if let Some(s) = done(&history[0]) {
        stop = s;
    } else {
        for iter in 1..=settings.max_iterations {
            let step = match update.step(problem, &policy, &eval) {
                Ok(s) => s,
                Err(cause) => {
                    stop = Stop::Failed {
                        iteration: iter,
                        cause,
                    };
                    break;
                }
            };
            let next_eval = match step.evaluation {
                Some(ev) => ev,
                None => match evaluate_value(problem, &step.policy) {
                    Ok(ev) => ev,
                    Err(e) => {
                        let cause = match AlgorithmError::from(e) {
                            AlgorithmError::NotStabilizing {
                                spectral_radius, ..
                            } => AlgorithmError::NotStabilizing {
                                spectral_radius,
                                eta1: step.eta1,
                            },
                            other => other,
                        };
                        stop = Stop::Failed {
                            iteration: iter,
                            cause,
                        };
                        break;
                    }
                },
            };
            let rec = match record(
                problem,
                &step.policy,
                &next_eval,
                iter,
                optimal_cost,
                settings,
                &start,
                (step.eta1, step.eta2),
            ) {
                Ok(r) => r,
                Err(cause) => {
                    stop = Stop::Failed {
                        iteration: iter,
                        cause,
                    };
                    break;
                }
            };
            policy = step.policy;
            eval = next_eval;
            history.push(rec);
            let last = history.last().expect("just pushed");
            if !observer.observe(last) {
                stop = Stop::Interrupted;
                break;
            }
            if let Some(s) = done(last) {
                stop = s;
                break;
            }
        }
    }
    Ok(Run {
        algorithm: update.name(),
        history,
        policy,
        stop,
        optimal_cost,
    })
}
