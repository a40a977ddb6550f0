//! `lqc experiment paper|model-free|anneal` (`lqc_study::experiments`).

use std::path::PathBuf;

use lqc_io::UserResult;
use lqc_study::experiments::{self, Options};

use crate::progress::Bars;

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
    Paper(ScaleArgs<PaperDefault>),
    /// Model-free RPG and IPO: normalized error against samples over several seeds.
    ModelFree(ScaleArgs<ModelFreeDefault>),
    /// Discount annealing from K0 = 0 on unstable systems, against a stabilizing start.
    Anneal(ScaleArgs<AnnealDefault>),
}

/// The default output folder of an experiment.
pub trait DefaultOutput: Clone + Send + Sync + 'static {
    /// The folder.
    const OUTPUT: &'static str;
}

/// `results/paper`.
#[derive(Clone, Debug)]
pub struct PaperDefault;
impl DefaultOutput for PaperDefault {
    const OUTPUT: &'static str = "results/paper";
}

/// `results/model-free`.
#[derive(Clone, Debug)]
pub struct ModelFreeDefault;
impl DefaultOutput for ModelFreeDefault {
    const OUTPUT: &'static str = "results/model-free";
}

/// `results/anneal`.
#[derive(Clone, Debug)]
pub struct AnnealDefault;
impl DefaultOutput for AnnealDefault {
    const OUTPUT: &'static str = "results/anneal";
}

/// Flags of each experiment.
#[derive(clap::Args, Debug)]
pub struct ScaleArgs<D: DefaultOutput> {
    /// Reduced sizes (runs in seconds); the default is the full scale.
    #[arg(long)]
    pub quick: bool,
    /// Output folder (created if needed).
    #[arg(long, default_value = D::OUTPUT)]
    pub output: PathBuf,
    /// No progress bars or lines.
    #[arg(long)]
    pub quiet: bool,
    #[arg(skip)]
    _default: std::marker::PhantomData<D>,
}

impl<D: DefaultOutput> ScaleArgs<D> {
    fn options(&self) -> (Options, Bars) {
        let options = Options {
            quick: self.quick,
            output: self.output.clone(),
        };
        let bars = Bars {
            bars: !self.quiet,
            notes: !self.quiet,
        };
        (options, bars)
    }
}

/// Run the chosen experiment.
pub fn run_cmd(args: &ExperimentArgs) -> UserResult<()> {
    match &args.which {
        Which::Paper(a) => {
            let (o, bars) = a.options();
            experiments::paper(&o, bars.watch())
        }
        Which::ModelFree(a) => {
            let (o, bars) = a.options();
            experiments::model_free(&o, bars.watch())
        }
        Which::Anneal(a) => {
            let (o, bars) = a.options();
            experiments::anneal(&o, bars.watch())
        }
    }
}
