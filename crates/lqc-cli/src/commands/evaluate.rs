//! `lqc evaluate`: exact cost, value, state correlation and gradients of a policy.

use std::path::PathBuf;

use lqc::evaluate::evaluate_no_radius;

use crate::error::{CliError, CliResult};
use crate::input::{load_policy, load_problem};
use crate::output::{write_object, Object};

/// Flags of `lqc evaluate`.
#[derive(clap::Args, Debug)]
pub struct EvaluateArgs {
    /// Problem file (.json or .toml).
    #[arg(long)]
    pub problem: PathBuf,
    /// Policy file: {"K": [[...]], "Sigma": [[...]]}.
    #[arg(long)]
    pub policy: PathBuf,
    /// Write the evaluation here instead of stdout.
    #[arg(long)]
    pub output: Option<PathBuf>,
}

/// Evaluate and write `cost`, `P`, `q`, `S`, `grad_K`, `grad_Sigma`, `spectral_radius`.
pub fn run(args: &EvaluateArgs) -> CliResult<()> {
    let problem = load_problem(&args.problem)?;
    let policy = load_policy(&args.policy, &problem)?;
    // The spectral radius (an eigenvalue computation, mostly sequential) runs beside the
    // Stein solves and the rendering of the matrices (`mat_direct` renders at once).
    let (spectral_radius, rendered) = rayon::join(
        || lqc::evaluate::discounted_spectral_radius(&problem, policy.K()),
        || -> CliResult<(lqc::Evaluation, Object)> {
            let ev = evaluate_no_radius(&problem, &policy)
                .map_err(|e| CliError::input(format!("{}: {e}", args.policy.display())))?;
            let mut o = Object::new();
            o.num("cost", ev.value.cost)?
                .num("q", ev.value.q)?
                .num("stein_residual_P", ev.value.stein_residual)?
                .num("stein_residual_S", ev.stein_residual_S)?
                .mat_direct("P", ev.value.P.as_ref())?
                .mat_direct("S", ev.S.as_ref())?
                .mat_direct("grad_K", ev.grad_K.as_ref())?
                .mat_direct("grad_Sigma", ev.grad_Sigma.as_ref())?
                .mat_direct("E_K", ev.value.E.as_ref())?;
            Ok((ev, o))
        },
    );
    let (ev, mut o) = rendered?;
    o.num("spectral_radius", spectral_radius)?;
    write_object(args.output.as_deref(), &o)?;
    if let Some(p) = &args.output {
        eprintln!(
            "wrote {}: cost {:.12e}, rho(sqrt(gamma)(A-BK)) = {:.6}",
            p.display(),
            ev.value.cost,
            spectral_radius
        );
    }
    Ok(())
}
