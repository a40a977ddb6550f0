//! Model-free learning on the simulator of a known problem, with exact reporting: what
//! `lqc model-free`, Python's `Problem.model_free` and the experiments run, through this
//! one function (itself [`learn_on_env`] with the problem as the reference).

use super::{learn_on_env, Objective, Simulator};
use crate::error::AlgorithmError;
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;
use crate::run::{Observer, Run, RunSettings};
use crate::settings::ModelFreeSettings;

/// A model-free run on the [`Simulator`] of `problem` from `init` (default: the paper's
/// `K0 = 0.01`, `Sigma0 = I`): the learner sees the simulator only; every iterate is
/// reported with its exact cost and normalized error against `C*`. Returns the run and
/// the settings in force (horizon resolved).
pub fn learn_on_problem(
    problem: &Lqc,
    settings: &ModelFreeSettings,
    init: Option<GaussianPolicy>,
    run_settings: &RunSettings,
    observer: &mut dyn Observer,
) -> Result<(Run, ModelFreeSettings), AlgorithmError> {
    let objective = Objective {
        gamma: problem.gamma(),
        tau: problem.tau(),
    };
    let mut env = Simulator::new(problem);
    learn_on_env(
        &mut env,
        objective,
        settings,
        init,
        run_settings,
        Some(problem),
        observer,
    )
}

/// The LSTD-Q system of model-free IPO on `n` states and `k` actions with `transitions`
/// an iteration: `(features D, bytes of the D×D system, multiply-adds an iteration)`,
/// `D = (n+k)(n+k+1)/2 + 1`, work `N D^2 + 2/3 D^3` (grows as `(n + k)^4`).
pub fn lstdq_size(n: usize, k: usize, transitions: f64) -> (f64, f64, f64) {
    let d = (n + k) as f64;
    let features = d * (d + 1.0) / 2.0 + 1.0;
    let work = transitions * features * features + 2.0 / 3.0 * features.powi(3);
    (features, features * features * 8.0, work)
}
