//! `lqc solve`: the exact optimum of Theorem 2.1.

use std::path::PathBuf;

use lqc::equations::Precision;
use lqc::evaluate::discounted_spectral_radius;
use lqc::optimal::{solve_optimal_with, OptimalParams};

use lqc_io::error::UserResult;
use lqc_io::json_stream::JsonStream;

/// Flags of `lqc solve`.
#[derive(clap::Args, Debug)]
pub struct SolveArgs {
    #[command(flatten)]
    pub problem: super::problem_source::ProblemSource,
    /// Write the solution here instead of stdout.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// The arithmetic of the Riccati solve: `auto` takes SDA's doublings and the Newton
    /// corrections in single precision first from 500 states on (the residual check stays
    /// in double precision); `single` does so at any size; `double` uses double precision
    /// only.
    #[arg(long, value_enum, default_value_t = PrecisionArg::Auto)]
    pub precision: PrecisionArg,
}

/// `--precision`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PrecisionArg {
    /// Single precision first where it pays, double precision wherever it does not reach
    /// the tolerance.
    Auto,
    /// Single precision first at any size.
    Single,
    /// Double precision only.
    Double,
}

impl From<PrecisionArg> for Precision {
    fn from(p: PrecisionArg) -> Self {
        match p {
            PrecisionArg::Auto => Precision::Auto,
            PrecisionArg::Single => Precision::Single,
            PrecisionArg::Double => Precision::Double,
        }
    }
}

/// Solve and write `q`, `cost`, `riccati_residual`, the step counts, `sda_precision`, `K`,
/// `Sigma`, `P` and `spectral_radius`.
pub fn run(args: &SolveArgs) -> UserResult<()> {
    if let Some(p) = &args.output {
        lqc_io::atomic::check_writable(p, "--output")?;
        lqc_io::atomic::refuse_alias(p, "--output", &args.problem.inputs())?;
    }
    let problem = args.problem.load()?;
    let opt = solve_optimal_with(
        &problem,
        OptimalParams {
            spectral_radius: false,
            precision: args.precision.into(),
        },
    )
    .map_err(|e| args.problem.error(e))?;
    // The spectral radius of the optimal closed loop (an eigenvalue computation,
    // sequential below lqc::tuning::PARALLEL_EIGENVALUES_MIN_N states) runs beside the rendering
    // and writing of the matrices; it comes last in the file.
    let (spectral_radius, written) = rayon::join(
        || discounted_spectral_radius(&problem, opt.policy.K()),
        || -> UserResult<JsonStream> {
            let mut o = JsonStream::create(args.output.as_deref())?;
            o.num("q", opt.q)?
                .num("cost", opt.cost)?
                .num("riccati_residual", opt.riccati_residual)?
                .int("sda_steps", opt.sda_steps)?
                .int("newton_steps", opt.newton_steps)?
                .text("sda_precision", opt.precision.name())?
                .mat("K", opt.policy.K())?
                .mat("Sigma", opt.policy.Sigma())?
                .mat("P", opt.P.as_ref())?;
            Ok(o)
        },
    );
    let mut o = written?;
    o.num("spectral_radius", spectral_radius)?;
    o.finish()?;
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
