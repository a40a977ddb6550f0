//! `lqc train`: RPG, IPO or Gauss–Newton on a problem, with exact evaluation of every iterate.

use std::path::PathBuf;

use lqc::{Algorithm, Init, Job, RunSettings, Source, StepRule};
use serde_json::Value;

use super::finish;
use crate::progress::Progress;
use lqc_io::error::{UserError, UserResult};
use lqc_io::input::{load_policy, load_problem};
use lqc_io::output::write_rendered;
use lqc_io::runfile::{render_outcome, settings_json, write_csv, PAPER_INITIAL};

/// Algorithms of `lqc train`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum AlgorithmArg {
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
    /// and validated, cancelled by the command's signal handler.
    pub fn settings(&self, default_iterations: usize) -> UserResult<RunSettings> {
        let s = RunSettings {
            max_iterations: self.iterations.unwrap_or(default_iterations),
            target_error: self.tolerance,
            grad_tolerance: self.grad_tolerance,
            max_seconds: self.max_seconds,
            record_gradients: !self.no_gradients,
            cancel: crate::progress::token().clone(),
            ..RunSettings::default()
        };
        s.validate()
            .map_err(|e| UserError::input(format!("--{}", e.to_string().replace('_', "-"))))?;
        Ok(s)
    }
}

impl OutputFlags {
    /// Check, before any work, that `--output` and `--csv` can be written.
    pub fn check_writable(&self) -> UserResult<()> {
        if let Some(p) = &self.output {
            lqc_io::atomic::check_writable(p, "--output")?;
        }
        if let Some(p) = &self.csv {
            lqc_io::atomic::check_writable(p, "--csv")?;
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
    pub algorithm: AlgorithmArg,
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
    if e.is_unstable_start() {
        "; use --anneal to start from it (discount annealing)"
    } else {
        ""
    }
}

/// The algorithm of the flags, with the library's defaults for what they leave out.
pub fn algorithm_from(args: &TrainArgs) -> UserResult<Algorithm> {
    let bad = |e: lqc::SettingsError| UserError::input(format!("lqc train: {e}"));
    if args.algorithm != AlgorithmArg::Rpg && (args.eta1.is_some() || args.step.is_some()) {
        return Err(UserError::input(
            "lqc train: --eta1/--eta2/--step apply to --algorithm rpg only",
        ));
    }
    if args.algorithm != AlgorithmArg::GaussNewton && args.sigma.is_some() {
        return Err(UserError::input(
            "lqc train: --sigma applies to --algorithm gauss-newton only",
        ));
    }
    let algorithm = match args.algorithm {
        AlgorithmArg::Ipo => Algorithm::Ipo(lqc::IpoSettings::default()),
        AlgorithmArg::GaussNewton => {
            let mut settings = lqc::GaussNewtonSettings::default();
            if let Some(sigma) = args.sigma {
                settings.sigma = sigma;
            }
            Algorithm::GaussNewton(settings)
        }
        AlgorithmArg::Rpg => {
            let step = args.step.map(|s| match s {
                StepArg::Theorem => "theorem",
                StepArg::Lemma => "lemma",
                StepArg::Backtracking => "backtracking",
            });
            Algorithm::Rpg(lqc::RpgSettings {
                step: StepRule::from_options(args.eta1, args.eta2, step).map_err(bad)?,
                ..lqc::RpgSettings::default()
            })
        }
    };
    // Settings are checked before any work (the problem's gamma matters to model-free
    // learners only).
    algorithm.clone().validated(0.5).map_err(bad)?;
    Ok(algorithm)
}

/// Run and write the history.
pub fn run_cmd(args: &TrainArgs) -> UserResult<()> {
    args.run.out.check_writable()?;
    let problem = load_problem(&args.problem)?;
    let algorithm = algorithm_from(args)?;
    let mut job = Job::new(algorithm);
    job.run = args.run.settings(job.run.max_iterations)?;
    job.anneal = args.anneal.then(lqc::AnnealSettings::default);
    let init_json = match &args.policy {
        Some(p) => {
            job.init = Init::Policy(load_policy(p, &problem)?);
            Value::String(p.display().to_string())
        }
        None => Value::String(PAPER_INITIAL.into()),
    };
    let label = job.algorithm.tag();
    let mut progress = Progress::new(label, job.run.max_iterations, args.run.out.quiet);
    let fail = |e: lqc::AlgorithmError| match (&e, &args.policy) {
        (lqc::AlgorithmError::Optimal(_), _) => super::problem_error(&args.problem, e),
        (lqc::AlgorithmError::AnnealStalled { .. }, _) => super::problem_error(&args.problem, e),
        (_, Some(p)) => UserError::input(format!(
            "{}: initial policy: {e}{}",
            p.display(),
            anneal_hint(&e)
        )),
        (_, None) => UserError::input(format!(
            "{}: the default initial policy K0 = 0.01: {e}{}",
            args.problem.display(),
            anneal_hint(&e)
        )),
    };
    let out = lqc::learn(Source::Problem(&problem), &job, &mut progress);
    progress.finish();
    let out = out.map_err(fail)?;
    let settings = settings_json(
        &out.algorithm,
        &job.run,
        &args.problem.display().to_string(),
        init_json,
    );
    let text = render_outcome(&out, job.anneal.as_ref(), settings)?;
    write_rendered(args.run.out.output.as_deref(), text)?;
    if let Some(csv) = &args.run.out.csv {
        write_csv(csv, &out.run)?;
    }
    finish(&out.run, &format!("lqc train {label}"))
}
