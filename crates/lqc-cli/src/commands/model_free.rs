//! `lqc model-free`: learn from a simulator only. The problem file drives the simulator;
//! the exact evaluator is used for reporting (cost, normalized error) only. Every default
//! is the library's (`lqc::settings`); a flag overrides one field.

use std::path::PathBuf;

use lqc::model_free::{lstdq_size, EntropyMode, Smoothing};
use lqc::settings::{CriticSettings, Gradient, IpoCritic, ZerothOrderSettings};
use lqc::{Algorithm, Init, Job, Lqc, RunSettings, Source};
use serde_json::Value;

use super::finish;
use crate::progress::Progress;
use lqc_io::error::{UserError, UserResult};
use lqc_io::input::{load_policy, load_problem};
use lqc_io::output::write_rendered;
use lqc_io::runfile::{render_outcome, settings_json, write_csv, PAPER_INITIAL};

/// Model-free algorithms.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum MfAlgorithm {
    /// RPG with Algorithm 1's zeroth-order estimates.
    Rpg,
    /// IPO with an LSTD-Q estimate of the Q-function.
    Ipo,
    /// Certainty equivalence: least squares for A, B, Q, R, W, then Theorem 2.1.
    Ce,
}

impl MfAlgorithm {
    /// The library's name.
    pub fn name(self) -> &'static str {
        match self {
            MfAlgorithm::Rpg => "rpg",
            MfAlgorithm::Ipo => "ipo",
            MfAlgorithm::Ce => "ce",
        }
    }
}

/// Entropy handling in sampled costs.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntropyArg {
    /// The sampled tau log pi(u|x) (Algorithm 1).
    Sampled,
    /// Its exact mean (less variance; the default).
    Exact,
}

/// How model-free RPG estimates its gradient.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum GradientArg {
    /// Algorithm 1's zeroth-order estimates (the paper; the default).
    ZerothOrder,
    /// The blocks of an LSTD-Q critic over every transition so far.
    Critic,
}

/// Which transitions model-free IPO estimates its Q-function from.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum CriticArg {
    /// Every transition so far (off-policy LSTD-Q; the default).
    Replayed,
    /// The update's own fresh rollouts only.
    OnPolicy,
}

/// Gradient smoothing.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum SmoothingArg {
    /// One-point estimate of Algorithm 1.
    OnePoint,
    /// Antithetic two-point estimate with common random numbers (the default).
    Antithetic,
    /// Antithetic differences fitted by least squares over the directions (needs m >= k n).
    Regression,
}

/// Flags of `lqc model-free`; every one left out takes the library's default.
#[derive(clap::Args, Debug, Clone)]
pub struct ModelFreeArgs {
    /// Problem file: drives the simulator only.
    #[arg(long)]
    pub problem: PathBuf,
    /// The learner.
    #[arg(long, value_enum)]
    pub algorithm: MfAlgorithm,
    /// Updates (default: rpg 500, critic rpg 1000, ipo 200 (on-policy 8), ce 200).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Rollouts per update (rpg: perturbations m, default 1000; ipo: fresh rollouts,
    /// default 2, on-policy 1000; ce: default 2).
    #[arg(long)]
    pub rollouts: Option<usize>,
    /// IPO's Q-function estimate: replayed (every transition so far, the default) or
    /// on-policy (the update's own rollouts).
    #[arg(long, value_enum)]
    pub critic: Option<CriticArg>,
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
    /// RPG: step sizes decay as min(1, T/t) after T updates (0: constant steps; default 200).
    #[arg(long)]
    pub decay_after: Option<usize>,
    /// RPG: multiplier of the automatic Lemma 4.3 step sizes (default 1).
    #[arg(long)]
    pub step_scale: Option<f64>,
    /// RPG: halvings of a Sigma step that leaves the PD cone before the run fails (default 40).
    #[arg(long)]
    pub sigma_halvings: Option<usize>,
    /// Entropy term in sampled costs (RPG; default exact).
    #[arg(long, value_enum)]
    pub entropy: Option<EntropyArg>,
    /// Gradient smoothing (RPG; default antithetic).
    #[arg(long, value_enum)]
    pub smoothing: Option<SmoothingArg>,
    /// RPG's gradient: zeroth-order (Algorithm 1, default) or critic (LSTD-Q blocks, at
    /// IPO's sample cost; 1000 iterations by default).
    #[arg(long, value_enum)]
    pub gradient: Option<GradientArg>,
    /// RPG with --gradient critic: fresh rollouts an iteration.
    #[arg(long)]
    pub critic_rollouts: Option<usize>,
    /// Any setting of the learner by its run-file name, KEY=VALUE (repeatable; VALUE is
    /// JSON, or a string): e.g. --set warmup=4, --set critic_warmup=10. Applied after
    /// the flags, checked as a sweep's [[run]] keys are.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Master seed (default 0).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Initial policy (default K0 = 0.01, Sigma0 = I).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Start from any policy: stages of smaller discount first, raised by a rollout test
    /// of cost growth (discount annealing); --iterations bounds the last stage, each
    /// earlier stage is 4 iterations.
    #[arg(long)]
    pub anneal: bool,
    #[command(flatten)]
    pub out: super::train::OutputFlags,
}

/// The library's defaults for the algorithm with the given flags applied: the learner's
/// settings and the driver's. A flag that does not apply to the algorithm is an error.
pub fn settings_from(a: &ModelFreeArgs) -> UserResult<(Algorithm, RunSettings)> {
    let mut s = match a.algorithm {
        MfAlgorithm::Rpg => Algorithm::ModelFreeRpg(Default::default()),
        MfAlgorithm::Ipo => Algorithm::ModelFreeIpo(Default::default()),
        MfAlgorithm::Ce => Algorithm::ModelFreeCe(Default::default()),
    };
    match &mut s {
        Algorithm::ModelFreeRpg(r) => {
            if a.horizon.is_some() {
                r.horizon = a.horizon;
            }
            if a.eta1.is_some() {
                r.eta1 = a.eta1;
            }
            if a.eta2.is_some() {
                r.eta2 = a.eta2;
            }
            if let Some(v) = a.step_scale {
                r.step_scale = v;
            }
            if let Some(v) = a.sigma_halvings {
                r.sigma_halvings = v;
            }
            r.gradient = gradient_from(a)?;
        }
        Algorithm::ModelFreeIpo(i) => {
            refuse_rpg_flags(a)?;
            match a.critic {
                Some(CriticArg::OnPolicy) => i.critic = IpoCritic::OnPolicy(Default::default()),
                Some(CriticArg::Replayed) | None => {}
            }
            if let Some(v) = a.rollouts {
                match &mut i.critic {
                    IpoCritic::Replayed(r) => r.rollouts = v,
                    IpoCritic::OnPolicy(o) => o.rollouts = v,
                }
            }
            if a.horizon.is_some() {
                i.horizon = a.horizon;
            }
        }
        Algorithm::ModelFreeCe(c) => {
            refuse_rpg_flags(a)?;
            if a.critic.is_some() {
                return Err(UserError::input(
                    "lqc model-free: --critic applies to --algorithm ipo only",
                ));
            }
            if let Some(v) = a.rollouts {
                c.rollouts = v;
            }
            if a.horizon.is_some() {
                c.horizon = a.horizon;
            }
        }
        _ => unreachable!("a model-free algorithm"),
    }
    if matches!(s, Algorithm::ModelFreeRpg(_)) && a.critic.is_some() {
        return Err(UserError::input(
            "lqc model-free: --critic applies to --algorithm ipo only (RPG's is --gradient critic)",
        ));
    }
    let s = with_set(s, &a.set)?;
    let mut run = s.default_run();
    run.cancel = crate::progress::token().clone();
    if let Some(n) = a.iterations {
        run.max_iterations = n;
    }
    if let Some(seed) = a.seed {
        run.seed = seed;
    }
    Ok((s, run))
}

/// The settings with every `--set KEY=VALUE` applied, by the library's one rule for
/// settings by name ([`Algorithm::with_settings`]).
fn with_set(s: Algorithm, set: &[String]) -> UserResult<Algorithm> {
    if set.is_empty() {
        return Ok(s);
    }
    let mut given = serde_json::Map::new();
    for item in set {
        let Some((key, value)) = item.split_once('=') else {
            return Err(UserError::input(format!(
                "lqc model-free: --set {item}: expected KEY=VALUE"
            )));
        };
        let value = serde_json::from_str(value.trim())
            .unwrap_or_else(|_| Value::String(value.trim().to_string()));
        given.insert(key.trim().to_string(), value);
    }
    s.with_settings(&given, &[])
        .map_err(|e| UserError::input(format!("lqc model-free: --set: {e}")))
}

/// IPO and certainty equivalence take `--rollouts` and `--horizon` only: a flag of RPG's is
/// an error that says so.
fn refuse_rpg_flags(a: &ModelFreeArgs) -> UserResult<()> {
    for (flag, given) in [
        ("--radius", a.radius.is_some()),
        ("--eta1", a.eta1.is_some()),
        ("--eta2", a.eta2.is_some()),
        ("--decay-after", a.decay_after.is_some()),
        ("--step-scale", a.step_scale.is_some()),
        ("--sigma-halvings", a.sigma_halvings.is_some()),
        ("--entropy", a.entropy.is_some()),
        ("--smoothing", a.smoothing.is_some()),
        ("--gradient", a.gradient.is_some()),
        ("--critic-rollouts", a.critic_rollouts.is_some()),
    ] {
        if given {
            return Err(UserError::input(format!(
                "lqc model-free: {flag} applies to --algorithm rpg only"
            )));
        }
    }
    Ok(())
}

/// The gradient estimator of the flags: zeroth-order (`--rollouts`, `--radius`,
/// `--decay-after`, `--entropy`, `--smoothing`) or the critic (`--critic-rollouts`); a
/// flag of the other estimator is an error.
fn gradient_from(a: &ModelFreeArgs) -> UserResult<Gradient> {
    let zeroth_order_flags = [
        ("--rollouts", a.rollouts.is_some()),
        ("--radius", a.radius.is_some()),
        ("--decay-after", a.decay_after.is_some()),
        ("--entropy", a.entropy.is_some()),
        ("--smoothing", a.smoothing.is_some()),
    ];
    if a.gradient == Some(GradientArg::Critic) {
        if let Some((flag, _)) = zeroth_order_flags.iter().find(|(_, given)| *given) {
            return Err(UserError::input(format!(
                "lqc model-free: {flag} applies to --gradient zeroth-order only (the critic uses --critic-rollouts)"
            )));
        }
        let mut c = CriticSettings::default();
        if let Some(m) = a.critic_rollouts {
            c.critic_rollouts = m;
        }
        return Ok(Gradient::Critic(c));
    }
    if a.critic_rollouts.is_some() {
        return Err(UserError::input(
            "lqc model-free: --critic-rollouts applies to --gradient critic only",
        ));
    }
    let mut z = ZerothOrderSettings::default();
    if let Some(v) = a.rollouts {
        z.rollouts = v;
    }
    if let Some(v) = a.radius {
        z.radius = v;
    }
    if let Some(t) = a.decay_after {
        z.decay_after = (t > 0).then_some(t);
    }
    if let Some(e) = a.entropy {
        z.entropy = match e {
            EntropyArg::Sampled => EntropyMode::Sampled,
            EntropyArg::Exact => EntropyMode::Exact,
        };
    }
    if let Some(m) = a.smoothing {
        z.smoothing = match m {
            SmoothingArg::OnePoint => Smoothing::OnePoint,
            SmoothingArg::Antithetic => Smoothing::Antithetic,
            SmoothingArg::Regression => Smoothing::Regression,
        };
    }
    Ok(Gradient::ZerothOrder(z))
}

/// A note before a model-free IPO run whose LSTD-Q system is large (`None` below ~1e11
/// multiply-adds an iteration, seconds here).
fn lstdq_cost_note(n: usize, k: usize, rollouts: usize, horizon: usize) -> Option<String> {
    let (features, bytes, work) = lstdq_size(n, k, rollouts as f64 * horizon as f64);
    (work >= 1e11).then(|| {
        format!(
            "note: model-free IPO estimates {features} Q-function features by LSTD-Q (n + k = {}): \
             a {:.2} GB system and ~{work:.1e} multiply-adds an iteration, growing as (n + k)^4 \
             (--algorithm rpg: as (n + k)^2 a sample)",
            n + k,
            bytes / 1e9
        )
    })
}

/// Run `lqc model-free`.
pub fn run_cmd(a: &ModelFreeArgs) -> UserResult<()> {
    a.out.check_writable()?;
    let problem: Lqc = load_problem(&a.problem)?;
    let init = match &a.policy {
        Some(p) => Init::Policy(load_policy(p, &problem)?),
        None => Init::Paper,
    };
    let (settings, run_settings) = settings_from(a)?;
    let (n, k) = (problem.n(), problem.k());
    let horizon = settings
        .horizon()
        .unwrap_or_else(|| lqc::model_free::default_horizon(problem.gamma()));
    lqc_io::memory::require(
        settings.memory_bytes(n, k, horizon),
        &format!(
            "lqc model-free --algorithm {} with {} rollouts of {horizon} steps (n = {n}, k = {k})",
            a.algorithm.name(),
            settings.rollouts()
        ),
    )?;
    let steps = settings.state_steps_per_iteration(horizon) * run_settings.max_iterations as f64;
    if steps > 1e10 && !a.out.quiet {
        eprintln!(
            "note: this run simulates ~{steps:.1e} state-steps (n = {n}, k = {k}); at ~1e6-1e7 a second that is {:.1e} to {:.1e} hours. Ctrl-C stops it and writes the iterations done.",
            steps / 1e7 / 3600.0,
            steps / 1e6 / 3600.0
        );
    }
    if let (Algorithm::ModelFreeIpo(i), false) = (&settings, a.out.quiet) {
        if let Some(note) = lstdq_cost_note(n, k, i.rollouts(), horizon) {
            eprintln!("{note}");
        }
    }
    let mut progress = Progress::new(a.algorithm.name(), run_settings.max_iterations, a.out.quiet);
    let job = Job {
        algorithm: settings,
        run: run_settings,
        anneal: a.anneal.then(lqc::AnnealSettings::default),
        init,
    };
    let result = lqc::learn(Source::Problem(&problem), &job, &mut progress);
    progress.finish();
    let learned = result.map_err(|e| match e {
        lqc::AlgorithmError::Optimal(e) => super::problem_error(&a.problem, e),
        lqc::AlgorithmError::Settings(e) => UserError::input(format!("lqc model-free: {e}")),
        e @ lqc::AlgorithmError::AnnealStalled { .. } => super::problem_error(&a.problem, e),
        e => UserError::input(format!(
            "{}: initial policy: {e}{}",
            a.problem.display(),
            super::train::anneal_hint(&e)
        )),
    })?;
    let init_json = match &a.policy {
        Some(p) => Value::String(p.display().to_string()),
        None => Value::String(PAPER_INITIAL.into()),
    };
    let s = settings_json(
        &learned.algorithm,
        &job.run,
        &a.problem.display().to_string(),
        init_json,
    );
    let text = render_outcome(&learned, job.anneal.as_ref(), s)?;
    let run = &learned.run;
    write_rendered(a.out.output.as_deref(), text)?;
    if let Some(csv) = &a.out.csv {
        write_csv(csv, run)?;
    }
    finish(run, &format!("lqc model-free {}", run.algorithm))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The LSTD-Q note names the features and the system's size for a large system, and
    /// stays silent for the small systems of the defaults.
    #[test]
    fn lstdq_cost_note_warns_for_large_systems_only() {
        let note = lstdq_cost_note(50, 10, 1000, 66).expect("n + k = 60 is large");
        assert!(
            note.contains("1831 Q-function features") && note.contains("n + k = 60"),
            "{note}"
        );
        assert!(note.contains("0.03 GB"), "{note}");
        assert_eq!(lstdq_cost_note(5, 3, 1000, 66), None);
        assert_eq!(lstdq_cost_note(50, 10, 10, 66), None);
    }
}
