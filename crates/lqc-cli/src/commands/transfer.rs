//! `lqc transfer`: IPO on a target system from the source's optimum (Section 6).

use std::path::PathBuf;

use lqc::theory::RhoChoice;
use lqc::{perturb, transfer, Perturbation};
use serde_json::{json, Value};

use super::train::RunFlags;
use crate::error::{CliError, CliResult};
use crate::input::load_problem;
use crate::output::{number, write_json};
use crate::progress::Progress;
use crate::runfile::{finish, run_json, write_csv};

/// Flags of `lqc transfer`.
#[derive(clap::Args, Debug)]
pub struct TransferArgs {
    /// Source problem file (the well-understood environment).
    #[arg(long)]
    pub problem: PathBuf,
    /// Target problem file (same Q, R, W, D0, gamma, tau are expected).
    #[arg(long, conflicts_with = "perturb", required_unless_present = "perturb")]
    pub target: Option<PathBuf>,
    /// Perturb the source's A and B entrywise: uniform:LOW:HIGH (Section 7: uniform:0:1e-3).
    #[arg(long)]
    pub perturb: Option<String>,
    /// Seed of the perturbation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// rho of Theorem 6.1 (default: the one maximizing the threshold).
    #[arg(long)]
    pub rho: Option<f64>,
    #[command(flatten)]
    pub run: RunFlags,
}

fn opt(v: Option<f64>) -> CliResult<Value> {
    v.map(number).transpose().map(|o| o.unwrap_or(Value::Null))
}

/// The run file of a transfer: [`run_json`] with `settings` and the `transfer` object
/// (both optimal costs and Theorem 6.1's bound).
pub fn run_value(out: &lqc::transfer::TransferOutcome, settings: Value) -> CliResult<Value> {
    let mut value = run_json(&out.run, settings)?;
    let b = &out.bound;
    value["transfer"] = json!({
        "source_optimal_cost": number(out.source.optimum.cost)?,
        "target_optimal_cost": number(out.target.optimum.cost)?,
        "theorem_6_1": {
            "rho": number(b.rho)?,
            "rho_source": b.rho_source,
            "c_gamma_rho": opt(b.c_gamma_rho)?,
            "delta_prime": opt(b.delta_prime)?,
            "threshold": opt(b.threshold)?,
            "distance": number(b.distance)?,
            "satisfied": b.satisfied,
            "assumptions_hold": b.assumptions_hold,
        }
    });
    Ok(value)
}

/// Run the transfer and write the run with the bound.
pub fn run_cmd(args: &TransferArgs) -> CliResult<()> {
    args.run.out.check_writable()?;
    let source = load_problem(&args.problem)?;
    let (target, target_json) = match (&args.target, &args.perturb) {
        (Some(t), _) => {
            let p = load_problem(t)?;
            lqc::transfer::check_transfer(&source, &p)
                .map_err(|e| CliError::input(format!("{}: {e}", t.display())))?;
            (p, json!({"target": t.display().to_string()}))
        }
        (None, Some(spec)) => {
            let pert: Perturbation = spec
                .parse()
                .map_err(|e: String| CliError::input(format!("--perturb: {e}")))?;
            let p = perturb(&source, pert, args.seed)
                .map_err(|e| CliError::input(format!("--perturb: {e}")))?;
            (p, json!({"perturb": spec, "seed": args.seed}))
        }
        (None, None) => {
            return Err(CliError::input(
                "lqc transfer: give --target T.json or --perturb uniform:LOW:HIGH",
            ))
        }
    };
    let settings = args.run.settings(lqc::settings::TRANSFER_ITERATIONS)?;
    let rho = match args.rho {
        Some(r) if r > 0.0 && r.is_finite() => RhoChoice::Given(r),
        Some(r) => {
            return Err(CliError::input(format!(
                "--rho {r}: must be a positive number"
            )))
        }
        None => RhoChoice::Best,
    };
    let mut progress = Progress::new("transfer", settings.max_iterations, args.run.out.quiet);
    let out = transfer(&source, &target, &settings, &mut progress, rho);
    progress.finish();
    let out = out.map_err(|e| CliError::input(format!("lqc transfer: {e}")))?;
    let mut s = args.run.json(&settings);
    s["problem"] = Value::String(args.problem.display().to_string());
    if let (Value::Object(dst), Value::Object(src)) = (&mut s, target_json) {
        dst.extend(src);
    }
    s["initial_policy"] = Value::String("the source optimum (K*, Sigma*)".into());
    let value = run_value(&out, s)?;
    let b = &out.bound;
    write_json(args.run.out.output.as_deref(), &value)?;
    if let Some(csv) = &args.run.out.csv {
        write_csv(csv, &out.run)?;
    }
    eprintln!(
        "Theorem 6.1: ||A - A'|| + ||B - B'|| = {:.3e} vs threshold {} ({})",
        b.distance,
        b.threshold
            .map(|t| format!("{t:.3e}"))
            .unwrap_or_else(|| "n/a".into()),
        if b.satisfied {
            "satisfied"
        } else {
            "not satisfied: the theorem gives no guarantee"
        }
    );
    finish(&out.run, "lqc transfer")
}
