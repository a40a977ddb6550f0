//! `lqc solve`: the exact optimum of Theorem 2.1.

use std::path::PathBuf;

use lqc::evaluate::discounted_spectral_radius;
use lqc::optimal::solve_optimal_no_radius;

use crate::error::CliResult;
use crate::input::load_problem;
use crate::output::{write_object, Object};

/// Flags of `lqc solve`.
#[derive(clap::Args, Debug)]
pub struct SolveArgs {
    /// Problem file (.json or .toml).
    #[arg(long)]
    pub problem: PathBuf,
    /// Write the solution here instead of stdout.
    #[arg(long)]
    pub output: Option<PathBuf>,
}

/// Solve and write `K`, `Sigma`, `P`, `q`, `cost`, `riccati_residual`, `spectral_radius`.
pub fn run(args: &SolveArgs) -> CliResult<()> {
    let problem = load_problem(&args.problem)?;
    let opt =
        solve_optimal_no_radius(&problem).map_err(|e| super::problem_error(&args.problem, e))?;
    // The spectral radius of the optimal closed loop (an eigenvalue computation, mostly
    // sequential) runs on one core while the matrices are rendered on the other.
    let (spectral_radius, rendered) = rayon::join(
        || discounted_spectral_radius(&problem, opt.policy.K()),
        || -> CliResult<Object> {
            let mut o = Object::new();
            o.mat_direct("K", opt.policy.K())?
                .mat_direct("Sigma", opt.policy.Sigma())?
                .mat_direct("P", opt.P.as_ref())?;
            Ok(o)
        },
    );
    let mut o = rendered?;
    o.num("q", opt.q)?
        .num("cost", opt.cost)?
        .num("riccati_residual", opt.riccati_residual)?
        .num("spectral_radius", spectral_radius)?
        .int("sda_steps", opt.sda_steps)
        .int("newton_steps", opt.newton_steps);
    write_object(args.output.as_deref(), &o)?;
    if let Some(p) = &args.output {
        eprintln!(
            "wrote {}: optimal cost {:.12e}, Riccati residual {:.1e}, rho(sqrt(gamma)(A-BK*)) = {:.6}",
            p.display(),
            opt.cost,
            opt.riccati_residual,
            spectral_radius
        );
    }
    Ok(())
}
