//! `lqc model-free`: learn from a simulator only. The problem file drives the simulator;
//! the exact evaluator is used for reporting (cost, normalized error) only.

use std::path::{Path, PathBuf};

use lqc::model_free::{
    learn, EntropyMode, LearnSettings, MfRecord, ModelFreeIpo, ModelFreeLearner, ModelFreeRpg,
    ModelFreeRun, Objective, Simulator, Smoothing,
};
use lqc::{evaluate_value, solve_optimal, AlgorithmError, GaussianPolicy, Lqc, Stop};
use serde_json::{json, Value};

use crate::error::{CliError, CliResult};
use crate::input::{load_policy, load_problem};
use crate::output::{matrix, number, write_json};
use crate::progress::Progress;

/// Model-free algorithms.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MfAlgorithm {
    /// RPG with Algorithm 1's zeroth-order estimates.
    Rpg,
    /// IPO with an LSTD-Q estimate of the Q-function.
    Ipo,
}

/// Entropy handling in sampled costs.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntropyArg {
    /// The sampled tau log pi(u|x) (Algorithm 1).
    Sampled,
    /// Its exact mean (less variance).
    Exact,
}

/// Gradient smoothing.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SmoothingArg {
    /// One-point estimate of Algorithm 1.
    OnePoint,
    /// Antithetic two-point estimate with common random numbers.
    Antithetic,
    /// Antithetic differences fitted by least squares over the directions (needs m >= k n).
    Regression,
}

/// Flags of `lqc model-free`.
#[derive(clap::Args, Debug)]
pub struct ModelFreeArgs {
    /// Problem file: drives the simulator only.
    #[arg(long)]
    pub problem: PathBuf,
    /// The learner.
    #[arg(long, value_enum)]
    pub algorithm: MfAlgorithm,
    /// Updates (default: rpg 500, ipo 8).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Rollouts per update (rpg: perturbations m; default rpg 1000, ipo 1000).
    #[arg(long)]
    pub rollouts: Option<usize>,
    /// Rollout length l (default: gamma^l <= 1e-3, at most 200).
    #[arg(long)]
    pub horizon: Option<usize>,
    /// RPG smoothing radius r (default 0.05).
    #[arg(long)]
    pub radius: Option<f64>,
    /// RPG K step size (default: Lemma 4.3's 1/(2||H_K||) with H_K estimated from the Sigma gradient).
    #[arg(long)]
    pub eta1: Option<f64>,
    /// RPG Sigma step size (default: Lemma 4.3's rule with the estimated H_K).
    #[arg(long)]
    pub eta2: Option<f64>,
    /// RPG: step sizes decay as min(1, T/t) after T updates (0: constant steps).
    #[arg(long, default_value_t = 200)]
    pub decay_after: usize,
    /// RPG: multiplier of the automatic Lemma 4.3 step sizes.
    #[arg(long, default_value_t = 1.0)]
    pub step_scale: f64,
    /// Entropy term in sampled costs (RPG).
    #[arg(long, value_enum, default_value = "exact")]
    pub entropy: EntropyArg,
    /// Gradient smoothing (RPG).
    #[arg(long, value_enum, default_value = "antithetic")]
    pub smoothing: SmoothingArg,
    /// Master seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Initial policy (default K0 = 0.01, Sigma0 = I).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    #[command(flatten)]
    pub out: super::train::OutputFlags,
}

/// The learner and its settings JSON, from flags (shared with the experiment).
pub fn learner_for(
    algorithm: MfAlgorithm,
    problem_gamma: f64,
    a: &ModelFreeArgs,
) -> CliResult<(Box<dyn ModelFreeLearner>, Value, usize)> {
    let horizon = a
        .horizon
        .unwrap_or_else(|| (((1e-3f64).ln() / problem_gamma.ln()).ceil() as usize).clamp(1, 200));
    for (name, v) in [
        ("--radius", a.radius),
        ("--eta1", a.eta1),
        ("--eta2", a.eta2),
    ] {
        if let Some(x) = v {
            if !(x > 0.0 && x.is_finite()) {
                return Err(CliError::input(format!(
                    "{name} {x}: must be a positive number"
                )));
            }
        }
    }
    if matches!(a.rollouts, Some(0)) || matches!(a.horizon, Some(0)) {
        return Err(CliError::input(
            "--rollouts and --horizon must be at least 1",
        ));
    }
    Ok(match algorithm {
        MfAlgorithm::Rpg => {
            let l = ModelFreeRpg {
                // 1000: with 200, 2 of 4 systems with n = 5, k = 3 ended above RPG's 5e-2
                // target (6.5e-2, 1.8e-1); with 1000 all 10 of a sweep over n <= 5, k <= 3
                // ended within 1.7e-2, in 6-10 s each.
                rollouts: a.rollouts.unwrap_or(1000),
                horizon,
                radius: a.radius.unwrap_or(0.05),
                eta1: a.eta1,
                eta2: a.eta2,
                smoothing: match a.smoothing {
                    SmoothingArg::OnePoint => Smoothing::OnePoint,
                    SmoothingArg::Antithetic => Smoothing::Antithetic,
                    SmoothingArg::Regression => Smoothing::Regression,
                },
                entropy: if a.entropy == EntropyArg::Sampled {
                    EntropyMode::Sampled
                } else {
                    EntropyMode::Exact
                },
                decay_after: (a.decay_after > 0).then_some(a.decay_after),
                step_scale: a.step_scale,
                t: 0,
            };
            let j = json!({"rollouts": l.rollouts, "horizon": l.horizon, "radius": l.radius, "eta1": l.eta1.map_or(json!("lemma 4.3 with estimated H_K"), |x| json!(x)), "eta2": l.eta2.map_or(json!("lemma 4.3 with estimated H_K"), |x| json!(x)),
                "smoothing": format!("{:?}", l.smoothing).to_lowercase(), "entropy": format!("{:?}", l.entropy).to_lowercase(),
                "decay_after": l.decay_after, "step_scale": l.step_scale});
            (Box::new(l), j, a.iterations.unwrap_or(500))
        }
        MfAlgorithm::Ipo => {
            let l = ModelFreeIpo {
                rollouts: a.rollouts.unwrap_or(1000),
                horizon,
            };
            let j = json!({"rollouts": l.rollouts, "horizon": l.horizon, "estimator": "LSTD-Q, quadratic features, expected next features, exact entropy mean"});
            (Box::new(l), j, a.iterations.unwrap_or(8))
        }
    })
}

/// A warning before a model-free IPO run whose LSTD-Q system is large: its `D = (n+k)(n+k+1)/2
/// + 1` features make a D×D system and `N D^2 + 2/3 D^3` multiply-adds an iteration (`N`
/// transitions), growing as `(n+k)^4`. `None` below ~1e11 multiply-adds (seconds here).
fn lstdq_cost_note(n: usize, k: usize, settings: &Value) -> Option<String> {
    let d = (n + k) as f64;
    let features = d * (d + 1.0) / 2.0 + 1.0;
    let transitions = settings["rollouts"].as_f64()? * settings["horizon"].as_f64()?;
    let work = transitions * features * features + 2.0 / 3.0 * features.powi(3);
    (work >= 1e11).then(|| {
        format!(
            "note: model-free IPO estimates {features} Q-function features by LSTD-Q (n + k = {}): \
             a {:.2} GB system and ~{work:.1e} multiply-adds an iteration, growing as (n + k)^4 \
             (--algorithm rpg: as (n + k)^2 a sample)",
            n + k,
            features * features * 8.0 / 1e9
        )
    })
}

/// The exact evaluator used for reporting only.
pub fn reporter(
    problem: &Lqc,
    optimal_cost: f64,
) -> impl FnMut(&GaussianPolicy) -> Result<(f64, f64), AlgorithmError> + '_ {
    move |p: &GaussianPolicy| {
        let v = evaluate_value(problem, p)?;
        Ok((v.cost, lqc::run::normalized_error(v.cost, optimal_cost)))
    }
}

/// Run JSON of a model-free run.
pub fn run_json(run: &ModelFreeRun, settings: Value, optimal_cost: f64) -> CliResult<Value> {
    let mut iters = Vec::new();
    for r in &run.history {
        iters.push(json!({"iter": r.iter, "cost": number(r.cost)?, "normalized_error": number(r.normalized_error)?,
            "samples": r.samples, "seconds": number(r.seconds)?, "sigma_shortened": r.sigma_shortened}));
    }
    let stop = match &run.stop {
        Stop::Failed { iteration, cause } => {
            json!({"reason": "failed", "iteration": iteration, "message": cause.to_string()})
        }
        s => json!({"reason": s.name()}),
    };
    Ok(json!({
        "algorithm": run.algorithm, "settings": settings, "iterations": iters,
        "policy": {"K": matrix(run.policy.K())?, "Sigma": matrix(run.policy.Sigma())?},
        "optimal_cost": number(optimal_cost)?, "stop": stop,
    }))
}

/// CSV of a model-free history.
pub fn write_csv(path: &Path, run: &ModelFreeRun) -> CliResult<()> {
    let mut s = String::from("iter,cost,normalized_error,samples,seconds,sigma_shortened\n");
    for r in &run.history {
        s.push_str(&format!(
            "{},{:e},{:e},{},{:.6},{}\n",
            r.iter, r.cost, r.normalized_error, r.samples, r.seconds, r.sigma_shortened
        ));
    }
    std::fs::write(path, s)
        .map_err(|e| CliError::failure(format!("cannot write {}: {e}", path.display())))
}

/// Run `lqc model-free`.
pub fn run_cmd(a: &ModelFreeArgs) -> CliResult<()> {
    let problem = load_problem(&a.problem)?;
    let init = match &a.policy {
        Some(p) => load_policy(p, &problem)?,
        None => GaussianPolicy::paper_initial(&problem),
    };
    let (mut learner, mut s, iterations) = learner_for(a.algorithm, problem.gamma(), a)?;
    if matches!(a.algorithm, MfAlgorithm::Ipo) && !a.out.quiet {
        if let Some(note) = lstdq_cost_note(problem.n(), problem.k(), &s) {
            eprintln!("{note}");
        }
    }
    let opt = solve_optimal(&problem).map_err(|e| super::problem_error(&a.problem, e))?;
    let objective = Objective {
        gamma: problem.gamma(),
        tau: problem.tau(),
    };
    let mut env = Simulator::new(problem.clone());
    let mut report = reporter(&problem, opt.cost);
    let mut progress = Progress::new(learner.name(), iterations, a.out.quiet);
    let mut observe = |r: &MfRecord| {
        use lqc::Observer;
        progress.observe(&lqc::Record {
            iter: r.iter,
            cost: r.cost,
            normalized_error: r.normalized_error,
            grad_norm_K: None,
            grad_norm_Sigma: 0.0,
            seconds: r.seconds,
            eta1: None,
            eta2: None,
        })
    };
    let settings = LearnSettings {
        iterations,
        seed: a.seed,
    };
    let run = learn(
        &mut env,
        objective,
        learner.as_mut(),
        init,
        &settings,
        &mut report,
        &mut observe,
    )
    .map_err(|e| CliError::input(format!("{}: initial policy: {e}", a.problem.display())))?;
    progress.finish();
    s["problem"] = Value::String(a.problem.display().to_string());
    s["iterations"] = json!(iterations);
    s["seed"] = json!(a.seed);
    s["rng"] = json!(format!(
        "iteration t uses SplitMix64(seed, t); {}",
        lqc::model_free::STREAMS
    ));
    let value = run_json(&run, s, opt.cost)?;
    write_json(a.out.output.as_deref(), &value)?;
    if let Some(csv) = &a.out.csv {
        write_csv(csv, &run)?;
    }
    let last = run.history.last().expect("initial record");
    match &run.stop {
        Stop::Failed { iteration, cause } => Err(CliError::input(format!(
            "lqc model-free {}: stopped at iteration {iteration}: {cause} (the {} iterations before were written)",
            run.algorithm,
            run.history.len()
        ))),
        stop => {
            eprintln!("lqc model-free {}: {} iterations, {} samples, normalized error {:.3e}, stopped by {}", run.algorithm, run.history.len() - 1, last.samples, last.normalized_error, stop.name());
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The LSTD-Q warning names the features and the system's size for a large system, and
    /// stays silent for the small systems of the defaults.
    #[test]
    fn lstdq_cost_note_warns_for_large_systems_only() {
        let settings = json!({"rollouts": 1000, "horizon": 66});
        let note = lstdq_cost_note(50, 10, &settings).expect("n + k = 60 is large");
        assert!(
            note.contains("1831 Q-function features") && note.contains("n + k = 60"),
            "{note}"
        );
        assert!(note.contains("0.03 GB"), "{note}");
        assert_eq!(lstdq_cost_note(5, 3, &settings), None);
        assert_eq!(
            lstdq_cost_note(50, 10, &json!({"rollouts": 10, "horizon": 66})),
            None
        );
    }
}
