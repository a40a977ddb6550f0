//! `lqc evaluate`: exact cost, value, state correlation and gradients of a policy.

use std::path::PathBuf;

use lqc::evaluate::evaluate_beside;

use lqc_io::error::{UserError, UserResult};
use lqc_io::input::read_policy;
use lqc_io::json_stream::JsonStream;

/// Flags of `lqc evaluate`.
#[derive(clap::Args, Debug)]
pub struct EvaluateArgs {
    #[command(flatten)]
    pub problem: super::problem_source::ProblemSource,
    /// Policy file: {"K": [[...]], "Sigma": [[...]]}.
    #[arg(long)]
    pub policy: PathBuf,
    /// Write the evaluation here instead of stdout.
    #[arg(long)]
    pub output: Option<PathBuf>,
}

/// Evaluate and write `cost`, `q`, the Stein residuals, `P`, `S`, `grad_K`, `grad_Sigma`,
/// `E_K` and `spectral_radius`.
pub fn run(args: &EvaluateArgs) -> UserResult<()> {
    if let Some(p) = &args.output {
        lqc_io::atomic::check_writable(p, "--output")?;
        let mut inputs = args.problem.inputs();
        inputs.push(("--policy", args.policy.as_path()));
        lqc_io::atomic::refuse_alias(p, "--output", &inputs)?;
    }
    // The policy file is read while the problem loads; the problem's errors come first.
    let (problem, policy) = rayon::join(|| args.problem.load(), || read_policy(&args.policy));
    let problem = problem?;
    let policy = policy?.for_problem(&problem)?;
    // The spectral radius is computed on one core while the other writes the rest.
    let write = |ev: &lqc::Evaluation| -> UserResult<JsonStream> {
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
    };
    let (ev, o) = evaluate_beside(&problem, &policy, write)
        .map_err(|e| UserError::input(format!("{}: {e}", args.policy.display())))?;
    let mut o = o?;
    o.num("spectral_radius", ev.spectral_radius)?;
    o.finish()?;
    if let Some(p) = &args.output {
        eprintln!(
            "wrote {}: cost {:.12e}, rho(sqrt(gamma)(A-BK)) = {:.6}",
            p.display(),
            ev.value.cost,
            ev.spectral_radius
        );
    }
    Ok(())
}
