//! `lqc bounds`: the constants and bounds of Theorems 4.1, 5.1, 5.3 and Lemma 4.3.

use std::path::PathBuf;

use lqc::theory::{
    lemma_4_3_steps, optimum_summary, theorem_4_1_constants, theorem_5_1, theorem_5_3, RhoChoice,
};
use lqc::{evaluate_value, GaussianPolicy};
use serde_json::{json, Value};

use crate::error::{CliError, CliResult};
use crate::input::{load_policy, load_problem};
use crate::output::{number, write_json};

/// Flags of `lqc bounds`.
#[derive(clap::Args, Debug)]
pub struct BoundsArgs {
    /// Problem file.
    #[arg(long)]
    pub problem: PathBuf,
    /// Policy at which to evaluate the initial-policy constants (default K0 = 0.01, Sigma0 = I).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// rho of Theorem 5.3 (default: the one maximizing the super-linear region).
    #[arg(long)]
    pub rho: Option<f64>,
    /// Target accuracy epsilon of the iteration bounds (gap C - C* <= epsilon).
    #[arg(long, default_value_t = 1e-8)]
    pub epsilon: f64,
    /// Write here instead of stdout.
    #[arg(long)]
    pub output: Option<PathBuf>,
}

fn opt(v: Option<f64>) -> CliResult<Value> {
    match v {
        Some(x) if x.is_finite() => number(x),
        _ => Ok(Value::Null),
    }
}

/// Compute and write the constants.
pub fn run_cmd(args: &BoundsArgs) -> CliResult<()> {
    let problem = load_problem(&args.problem)?;
    if !(args.epsilon > 0.0 && args.epsilon.is_finite()) {
        return Err(CliError::input(format!(
            "--epsilon {}: must be a positive number",
            args.epsilon
        )));
    }
    let init = match &args.policy {
        Some(p) => load_policy(p, &problem)?,
        None => GaussianPolicy::paper_initial(&problem),
    };
    let label = args
        .policy
        .as_ref()
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| args.problem.display().to_string());
    let ev = evaluate_value(&problem, &init)
        .map_err(|e| CliError::input(format!("{label}: initial policy: {e}")))?;
    let s = optimum_summary(&problem).map_err(|e| super::problem_error(&args.problem, e))?;
    let gap0 = ev.cost - s.optimum.cost;
    let t41 = theorem_4_1_constants(&problem, &init, ev.cost);
    let l43 = lemma_4_3_steps(&problem, &init, &ev);
    let t51 = theorem_5_1(&problem, &s);
    let rho = match args.rho {
        Some(r) => RhoChoice::Given(r),
        None => RhoChoice::Best,
    };
    let t53 = theorem_5_3(&problem, &s, rho);
    let value = json!({
        "problem": {
            "n": problem.n(), "k": problem.k(), "gamma": number(problem.gamma())?, "tau": number(problem.tau())?,
            "mu": number(problem.mu())?, "sigma_min_R": number(problem.sigma_min_R())?, "sigma_min_W": number(problem.sigma_min_W())?,
        },
        "optimum": {
            "cost": number(s.optimum.cost)?, "norm_S": number(s.S_norm)?, "sigma_min_S": number(s.S_min)?,
            "norm_H": number(s.H_norm)?, "sigma_min_H": number(s.H_min)?, "norm_K": number(s.K_norm)?,
            "norm_closed_loop": number(s.closed_loop_norm)?,
        },
        "initial_policy": {"source": label, "cost": number(ev.cost)?, "gap": number(gap0)?},
        "epsilon": number(args.epsilon)?,
        "theorem_4_1": {
            "M_tau": opt(Some(t41.M_tau))?, "r0": opt(Some(t41.r0))?, "eta1": opt(Some(t41.eta1))?, "eta2": opt(Some(t41.eta2))?,
            "tau_le_2_sigma_min_R": t41.tau_condition, "Sigma0_le_I": t41.sigma0_condition,
            "iteration_bound": opt(t41.iteration_bound(&problem, s.S_norm, gap0, args.epsilon))?,
        },
        "lemma_4_3": {
            "eta1": opt(Some(l43.eta1))?, "a": opt(Some(l43.a))?, "eta2": opt(Some(l43.eta2))?,
            "zeta": opt(Some(l43.zeta(&problem, s.S_norm)))?,
        },
        "theorem_5_1": {
            "rate_mu_over_norm_S": opt(Some(t51.rate))?,
            "iteration_bound": opt(t51.iteration_bound(gap0, args.epsilon))?,
        },
        "theorem_5_3": {
            "rho": number(t53.rho)?, "rho_source": t53.rho_source,
            "xi": opt(t53.xi)?, "zeta": opt(t53.zeta)?, "omega": opt(t53.omega)?, "kappa": opt(t53.kappa)?,
            "c": opt(t53.c)?, "c1": opt(t53.c1)?, "c2": opt(t53.c2)?, "delta": opt(t53.delta)?,
            "superlinear_region_gap": opt(t53.region)?, "rate_constant": opt(t53.rate_constant)?,
            "initial_policy_in_region": t53.region.is_some_and(|r| gap0 <= r),
        },
    });
    write_json(args.output.as_deref(), &value)
}
