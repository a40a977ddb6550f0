//! `lqc experiment paper`: the numerical experiments of Section 7 (Figures 1–3).

mod paper;
mod plot;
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

/// Run the chosen experiment.
pub fn run_cmd(args: &ExperimentArgs) -> CliResult<()> {
    match &args.which {
        Which::Paper(a) => paper::run(a),
    }
}
