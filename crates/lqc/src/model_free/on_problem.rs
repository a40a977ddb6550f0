//! Model-free learning on the simulator of a known problem, with exact reporting: what
//! `lqc model-free`, Python's `Problem.model_free` and the experiments run, through this
//! one function.

use super::{Environment, ModelFreeIpo, ModelFreeRpg, Objective, Simulator};
use crate::algorithms::Update;
use crate::error::AlgorithmError;
use crate::optimal::solve_optimal;
use crate::policy::GaussianPolicy;
use crate::problem::Lqc;
use crate::run::{learn, ExactEvaluator, Observer, Run, RunSettings};
use crate::settings::ModelFreeSettings;

/// A model-free update, as the driver takes it.
pub type BoxedLearner = Box<dyn for<'e> Update<dyn Environment + 'e> + Send>;

/// The learner of `settings` for `objective`, with its settings resolved (horizon).
pub fn learner(
    settings: &ModelFreeSettings,
    objective: Objective,
) -> Result<(BoxedLearner, ModelFreeSettings), AlgorithmError> {
    Ok(match settings {
        ModelFreeSettings::Rpg(s) => {
            let l = ModelFreeRpg::new(s.clone(), objective)?;
            let resolved = ModelFreeSettings::Rpg(l.settings().clone());
            (Box::new(l), resolved)
        }
        ModelFreeSettings::Ipo(s) => {
            let l = ModelFreeIpo::new(s.clone(), objective)?;
            let resolved = ModelFreeSettings::Ipo(l.settings().clone());
            (Box::new(l), resolved)
        }
    })
}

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
    run_settings.validate()?;
    let objective = Objective {
        gamma: problem.gamma(),
        tau: problem.tau(),
    };
    let (mut update, resolved) = learner(settings, objective)?;
    let optimum = solve_optimal(problem).map_err(AlgorithmError::Optimal)?;
    let mut evaluator = ExactEvaluator::new(problem, optimum.cost, run_settings.record_gradients);
    let mut env = Simulator::new(problem);
    let init = init.unwrap_or_else(|| GaussianPolicy::paper_initial(problem));
    let run = learn(
        &mut env,
        update.as_mut(),
        init,
        run_settings,
        &mut evaluator,
        observer,
    )?;
    Ok((run, resolved))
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
