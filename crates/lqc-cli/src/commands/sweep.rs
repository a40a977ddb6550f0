//! `lqc sweep SPEC --output DIR`: many problems × algorithms × seeds in one command,
//! resumable (`lqc_study::sweep`; the same folder as Python's `lqc.sweep`).

use std::path::PathBuf;
use std::time::Instant;

use lqc_io::{UserError, UserResult};
use lqc_study::sweep::{run_local, Plan};

use crate::progress::Bars;

/// Flags of `lqc sweep`.
#[derive(clap::Args, Debug)]
pub struct SweepArgs {
    /// The sweep spec (.toml or .json).
    pub spec: PathBuf,
    /// Output folder (created if needed; a sweep already there is resumed).
    #[arg(long)]
    pub output: PathBuf,
    /// Small jobs side by side (default: one per thread).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// No progress bar (the first and last lines are still written).
    #[arg(long)]
    pub quiet: bool,
}

/// `lqc sweep`.
pub fn run_cmd(args: &SweepArgs) -> UserResult<()> {
    if args.jobs == Some(0) {
        return Err(UserError::input("--jobs must be at least 1"));
    }
    let start = Instant::now();
    let mut plan = Plan::new(&args.spec, &args.output)?;
    let threads = rayon::current_num_threads();
    let bars = Bars {
        bars: !args.quiet,
        notes: true,
    };
    let r = run_local(&mut plan, threads, args.jobs, bars.watch(), || true)?;
    eprintln!(
        "lqc sweep {}: {}/{} jobs done ({} before this run), {} failed; wrote {} (jobs.csv, iterations.csv, {} plots) in {:.1} s",
        plan.sweep.name,
        r.done,
        r.total,
        r.before,
        r.failed,
        args.output.display(),
        r.plots.len(),
        start.elapsed().as_secs_f64()
    );
    if r.failed > 0 {
        eprintln!("lqc sweep: the failed jobs' errors are in jobs.csv (columns stop, error)");
    }
    if r.interrupted {
        return Err(UserError::failure(format!(
            "interrupted: {} of {} jobs done; run the same command again to resume",
            r.done, r.total
        )));
    }
    Ok(())
}
