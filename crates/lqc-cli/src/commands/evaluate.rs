//! `lqc evaluate`: exact cost, value, state correlation and gradients of a policy.

use std::path::PathBuf;

use lqc::evaluate::evaluate_no_radius;

use crate::error::{CliError, CliResult};
use crate::input::{load_policy, load_problem};
use crate::json_stream::JsonStream;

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

/// Evaluate and write `cost`, `q`, the Stein residuals, `P`, `S`, `grad_K`, `grad_Sigma`,
/// `E_K` and `spectral_radius`.
pub fn run(args: &EvaluateArgs) -> CliResult<()> {
    let problem = load_problem(&args.problem)?;
    let policy = load_policy(&args.policy, &problem)?;
    let ev = evaluate_no_radius(&problem, &policy)
        .map_err(|e| CliError::input(format!("{}: {e}", args.policy.display())))?;
    // The spectral radius (an eigenvalue computation, mostly sequential) runs on one core
    // while the other renders and writes the matrices; it comes last in the file.
    let (spectral_radius, written) = rayon::join(
        || lqc::evaluate::discounted_spectral_radius(&problem, policy.K()),
        || -> CliResult<JsonStream> {
            let mut o = JsonStream::create(args.output.as_deref())?;
            o.num("cost", ev.value.cost)?
                .num("q", ev.value.q)?
                .num("stein_residual_P", ev.value.stein_residual)?
                .num("stein_residual_S", ev.stein_residual_S)?
                .mat("P", ev.value.P.as_ref())?
                .mat("S", ev.S.as_ref())?
                .mat("grad_K", ev.grad_K.as_ref())?
                .mat("grad_Sigma", ev.grad_Sigma.as_ref())?
                .mat("E_K", ev.value.E.as_ref())?;
            Ok(o)
        },
    );
    let mut o = written?;
    o.num("spectral_radius", spectral_radius)?;
    o.finish()?;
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
