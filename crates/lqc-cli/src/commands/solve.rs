//! `lqc solve`: the exact optimum of Theorem 2.1.

use std::path::PathBuf;

use lqc::solve_optimal;

use crate::error::CliResult;
use crate::input::load_problem;
use crate::output::{write_json, Object};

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
    let opt = solve_optimal(&problem).map_err(|e| super::problem_error(&args.problem, e))?;
    let mut o = Object::new();
    o.mat("K", &opt.policy.K().to_owned())?
        .mat("Sigma", &opt.policy.Sigma().to_owned())?
        .mat("P", &opt.P)?
        .num("q", opt.q)?
        .num("cost", opt.cost)?
        .num("riccati_residual", opt.riccati_residual)?
        .num("spectral_radius", opt.spectral_radius)?
        .int("sda_steps", opt.sda_steps)
        .int("newton_steps", opt.newton_steps);
    write_json(args.output.as_deref(), &o.into_value())?;
    if let Some(p) = &args.output {
        eprintln!(
            "wrote {}: optimal cost {:.12e}, Riccati residual {:.1e}, rho(sqrt(gamma)(A-BK*)) = {:.6}",
            p.display(),
            opt.cost,
            opt.riccati_residual,
            opt.spectral_radius
        );
    }
    Ok(())
}
