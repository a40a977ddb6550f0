//! `lqc train`: RPG, IPO or Gauss–Newton on a problem, with exact evaluation of every iterate.

use std::path::PathBuf;

use lqc::{
    run, solve_optimal, GaussNewton, GaussianPolicy, Ipo, Lqc, Rpg, Run, Settings, StepRule, Update,
};
use serde_json::Value;

use crate::error::{CliError, CliResult};
use crate::input::{load_policy, load_problem};
use crate::output::write_json;
use crate::progress::Progress;
use crate::runfile::{finish, run_json, write_csv};

/// Algorithms of `lqc train`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algorithm {
    /// Regularized policy gradient, eq. (RPG).
    Rpg,
    /// Iterative policy optimization, eq. (IPO).
    Ipo,
    /// Gauss–Newton on K with Sigma = sigma I fixed, eq. (7.1).
    GaussNewton,
}

/// RPG step-size rules.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepArg {
    /// Theorem 4.1 (conservative, preconditions checked).
    Theorem,
    /// Lemma 4.3, recomputed every iteration.
    Lemma,
    /// Backtracking on the exact cost.
    Backtracking,
}

/// Flags shared by runs: stopping rules, output, progress.
#[derive(clap::Args, Debug, Clone)]
pub struct RunFlags {
    /// Largest number of iterations.
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Stop when the normalized error (C - C*)/|C*| is at most this.
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// Stop when ||grad_K C||_F + ||grad_Sigma C||_F is at most this.
    #[arg(long)]
    pub grad_tolerance: Option<f64>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub max_seconds: Option<f64>,
    /// Do not compute ||grad_K C|| (saves one Stein solve per iteration).
    #[arg(long)]
    pub no_gradients: bool,
    #[command(flatten)]
    pub out: OutputFlags,
}

/// Where a run is written and whether progress is shown (shared by `train`, `transfer`, `model-free`).
#[derive(clap::Args, Debug, Clone)]
pub struct OutputFlags {
    /// Write the run here (JSON).
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// Also write the history as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl RunFlags {
    /// The library's driver settings with `default_iterations` updates, the flags applied
    /// and validated.
    pub fn settings(&self, default_iterations: usize) -> CliResult<Settings> {
        let s = Settings {
            max_iterations: self.iterations.unwrap_or(default_iterations),
            target_error: self.tolerance,
            grad_tolerance: self.grad_tolerance,
            max_seconds: self.max_seconds,
            record_gradients: !self.no_gradients,
            ..Settings::default()
        };
        s.validate()
            .map_err(|e| CliError::input(format!("--{}", e.to_string().replace('_', "-"))))?;
        Ok(s)
    }

    /// The settings as JSON for the output file.
    pub fn json(&self, s: &Settings) -> Value {
        serde_json::to_value(s).expect("settings serialize")
    }
}

impl OutputFlags {
    /// Check, before any work, that `--output` and `--csv` can be written.
    pub fn check_writable(&self) -> CliResult<()> {
        if let Some(p) = &self.output {
            crate::atomic::check_writable(p, "--output")?;
        }
        if let Some(p) = &self.csv {
            crate::atomic::check_writable(p, "--csv")?;
        }
        Ok(())
    }
}

/// Flags of `lqc train`.
#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    /// Problem file (.json or .toml).
    #[arg(long)]
    pub problem: PathBuf,
    /// The algorithm.
    #[arg(long, value_enum)]
    pub algorithm: Algorithm,
    /// RPG: constant K step size (with --eta2).
    #[arg(long, requires = "eta2", conflicts_with = "step")]
    pub eta1: Option<f64>,
    /// RPG: constant Sigma step size (with --eta1).
    #[arg(long, requires = "eta1", conflicts_with = "step")]
    pub eta2: Option<f64>,
    /// RPG: step-size rule (default: lemma).
    #[arg(long, value_enum)]
    pub step: Option<StepArg>,
    /// Gauss–Newton: the fixed covariance Sigma = sigma I (default 1).
    #[arg(long)]
    pub sigma: Option<f64>,
    /// Initial policy file; default K0 = 0.01 in every entry, Sigma0 = I (Section 7).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Start from any policy: if it is not stabilizing, run stages of smaller discount
    /// first (discount annealing); --iterations bounds the last stage, each earlier stage
    /// stops at normalized error 1e-6 or 100 iterations.
    #[arg(long)]
    pub anneal: bool,
    #[command(flatten)]
    pub run: RunFlags,
}

/// The hint added to a "not stabilizing" error of a run started without `--anneal`.
pub fn anneal_hint(e: &lqc::AlgorithmError) -> &'static str {
    match e {
        lqc::AlgorithmError::NotStabilizing { eta1: None, .. } => {
            "; use --anneal to start from it (discount annealing)"
        }
        _ => "",
    }
}

/// Build the update from the flags, with its settings JSON.
pub fn update_from(args: &TrainArgs) -> CliResult<(Box<dyn Update>, Value)> {
    let bad = |e: lqc::SettingsError| CliError::input(format!("lqc train: {e}"));
    if args.algorithm != Algorithm::Rpg && (args.eta1.is_some() || args.step.is_some()) {
        return Err(CliError::input(
            "lqc train: --eta1/--eta2/--step apply to --algorithm rpg only",
        ));
    }
    if args.algorithm != Algorithm::GaussNewton && args.sigma.is_some() {
        return Err(CliError::input(
            "lqc train: --sigma applies to --algorithm gauss-newton only",
        ));
    }
    fn to_json(v: &impl serde::Serialize) -> Value {
        serde_json::to_value(v).expect("settings serialize")
    }
    Ok(match args.algorithm {
        Algorithm::Ipo => (Box::new(Ipo), to_json(&lqc::IpoSettings::default())),
        Algorithm::GaussNewton => {
            let mut settings = lqc::GaussNewtonSettings::default();
            if let Some(sigma) = args.sigma {
                settings.sigma = sigma;
            }
            let j = to_json(&settings);
            (Box::new(GaussNewton::new(settings).map_err(bad)?), j)
        }
        Algorithm::Rpg => {
            let step = args.step.map(|s| match s {
                StepArg::Theorem => "theorem",
                StepArg::Lemma => "lemma",
                StepArg::Backtracking => "backtracking",
            });
            let settings = lqc::RpgSettings {
                step: StepRule::from_options(args.eta1, args.eta2, step).map_err(bad)?,
                ..lqc::RpgSettings::default()
            };
            let j = to_json(&settings);
            (Box::new(Rpg::new(settings).map_err(bad)?), j)
        }
    })
}

/// A finished train run and, if it was discount-annealed, its stages and schedule.
pub struct Trained {
    /// The run (of the last stage's problem, the target, when annealed).
    pub run: Run,
    /// The annealing stages and the schedule's settings.
    pub stages: Option<(Vec<lqc::anneal::Stage>, lqc::anneal::AnnealSettings)>,
}

impl Trained {
    /// The run file: [`run_json`] with `settings`, and the stages of an annealed run.
    pub fn json(&self, settings: Value) -> CliResult<Value> {
        let mut value = run_json(&self.run, settings)?;
        if let Some((stages, anneal)) = &self.stages {
            crate::runfile::add_stages(&mut value, &self.run, stages, anneal)?;
        }
        Ok(value)
    }
}

/// Why a train run did not start: the optimum (the problem's fault) or the run (its start).
pub enum Failure {
    /// `C*` could not be computed.
    Optimal(lqc::OptimalError),
    /// The run could not start (e.g. a non-stabilizing initial policy without anneal).
    Run(lqc::AlgorithmError),
}

/// `update` on `problem` from `init`, exactly evaluated; with `anneal`, through stages of
/// smaller discount first ([`lqc::anneal::run_annealed`], the library's schedule). The one
/// path of `lqc train` and of a sweep's train jobs.
pub fn learn(
    problem: &Lqc,
    update: &mut dyn Update,
    init: GaussianPolicy,
    settings: &Settings,
    anneal: bool,
    observer: &mut dyn lqc::Observer,
) -> Result<Trained, Failure> {
    if anneal {
        let schedule = lqc::anneal::AnnealSettings::default();
        let out = lqc::anneal::run_annealed(problem, update, init, settings, &schedule, observer)
            .map_err(Failure::Run)?;
        Ok(Trained {
            run: out.run,
            stages: Some((out.stages, schedule)),
        })
    } else {
        let opt = solve_optimal(problem).map_err(Failure::Optimal)?;
        let run = run(problem, update, init, opt.cost, settings, observer).map_err(Failure::Run)?;
        Ok(Trained { run, stages: None })
    }
}

/// The `settings` object of a train run file: the driver's settings, the problem, the
/// initial policy and the algorithm's settings.
pub fn settings_json(
    settings: &Settings,
    problem: &str,
    initial_policy: Value,
    algorithm_settings: Value,
) -> Value {
    let mut s = serde_json::to_value(settings).expect("settings serialize");
    s["problem"] = Value::String(problem.to_string());
    s["initial_policy"] = initial_policy;
    if let (Value::Object(dst), Value::Object(src)) = (&mut s, algorithm_settings) {
        dst.extend(src);
    }
    s
}

/// The initial policy's description in a run file when none is given.
pub const PAPER_INITIAL: &str = "K0 = 0.01 (every entry), Sigma0 = I";

/// Run and write the history.
pub fn run_cmd(args: &TrainArgs) -> CliResult<()> {
    args.run.out.check_writable()?;
    let problem = load_problem(&args.problem)?;
    let (mut update, alg_json) = update_from(args)?;
    let settings = args.run.settings(lqc::settings::EXACT_ITERATIONS)?;
    let (init, init_json) = match &args.policy {
        Some(p) => (
            load_policy(p, &problem)?,
            Value::String(p.display().to_string()),
        ),
        None => (
            GaussianPolicy::paper_initial(&problem),
            Value::String(PAPER_INITIAL.into()),
        ),
    };
    let mut progress = Progress::new(update.name(), settings.max_iterations, args.run.out.quiet);
    let fail = |e: lqc::AlgorithmError| match (&e, &args.policy) {
        (lqc::AlgorithmError::Optimal(_), _) => super::problem_error(&args.problem, e),
        (lqc::AlgorithmError::AnnealStalled { .. }, _) => super::problem_error(&args.problem, e),
        (_, Some(p)) => CliError::input(format!(
            "{}: initial policy: {e}{}",
            p.display(),
            anneal_hint(&e)
        )),
        (_, None) => CliError::input(format!(
            "{}: the default initial policy K0 = 0.01: {e}{}",
            args.problem.display(),
            anneal_hint(&e)
        )),
    };
    let out = learn(
        &problem,
        update.as_mut(),
        init,
        &settings,
        args.anneal,
        &mut progress,
    );
    progress.finish();
    let trained = match out {
        Err(Failure::Optimal(e)) => return Err(super::problem_error(&args.problem, e)),
        Err(Failure::Run(e)) => return Err(fail(e)),
        Ok(t) => t,
    };
    let s = settings_json(
        &settings,
        &args.problem.display().to_string(),
        init_json,
        alg_json,
    );
    let value = trained.json(s)?;
    let result = &trained.run;
    write_json(args.run.out.output.as_deref(), &value)?;
    if let Some(csv) = &args.run.out.csv {
        write_csv(csv, result)?;
    }
    finish(result, &format!("lqc train {}", update.name()))
}
