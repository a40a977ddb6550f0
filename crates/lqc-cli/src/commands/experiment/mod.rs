//! `lqc experiment paper`: the numerical experiments of Section 7 (Figures 1–3).

mod anneal;
mod model_free;
mod paper;
mod summary;

use std::path::PathBuf;

use crate::error::CliResult;

/// Flags of `lqc experiment`.
#[derive(clap::Args, Debug)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    pub which: Which,
}

/// The experiments.
#[derive(clap::Subcommand, Debug)]
pub enum Which {
    /// Figures 1–3 of the paper: RPG, IPO, transfer, the effect of tau, IPO vs Gauss–Newton.
    Paper(PaperArgs),
    /// Model-free RPG and IPO: normalized error against samples over several seeds.
    ModelFree(ModelFreeExpArgs),
    /// Discount annealing from K0 = 0 on unstable systems, against a stabilizing start.
    Anneal(AnnealArgs),
}

/// Flags of `lqc experiment anneal`.
#[derive(clap::Args, Debug)]
pub struct AnnealArgs {
    /// n = 10 and 20 instead of 50 and 200.
    #[arg(long)]
    pub quick: bool,
    /// Output folder.
    #[arg(long, default_value = "results/anneal")]
    pub output: PathBuf,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
}

/// Flags of `lqc experiment model-free`.
#[derive(clap::Args, Debug)]
pub struct ModelFreeExpArgs {
    /// Fewer seeds and iterations.
    #[arg(long)]
    pub quick: bool,
    /// Output folder.
    #[arg(long, default_value = "results/model-free")]
    pub output: PathBuf,
    /// No progress lines.
    #[arg(long)]
    pub quiet: bool,
}

/// Flags of `lqc experiment paper`.
#[derive(clap::Args, Debug)]
pub struct PaperArgs {
    /// Reduced sizes (runs in seconds); the default is the paper's full scale.
    #[arg(long)]
    pub quick: bool,
    /// Output folder (created if needed).
    #[arg(long, default_value = "results/paper")]
    pub output: PathBuf,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// The end of an experiment: `summary.md` written, where everything is said on stderr,
/// and, if a stop signal cut it short, exit 1 (the files are complete for what ran; the
/// experiment is not).
fn finish(
    name: &str,
    dir: &std::path::Path,
    summary: &str,
    start: std::time::Instant,
    interrupted: bool,
) -> CliResult<()> {
    crate::atomic::write_atomic(&dir.join("summary.md"), summary.as_bytes())?;
    eprintln!(
        "lqc experiment {name}: wrote {} ({:.1} s)",
        dir.display(),
        start.elapsed().as_secs_f64()
    );
    if interrupted {
        return Err(crate::error::CliError::failure(format!(
            "interrupted; partial results are in {}",
            dir.display()
        )));
    }
    Ok(())
}

/// Run the chosen experiment.
pub fn run_cmd(args: &ExperimentArgs) -> CliResult<()> {
    match &args.which {
        Which::Paper(a) => paper::run(a),
        Which::ModelFree(a) => model_free::run(a),
        Which::Anneal(a) => anneal::run_exp(a),
    }
}
