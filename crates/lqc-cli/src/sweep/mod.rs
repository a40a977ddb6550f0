//! `lqc sweep SPEC --output DIR`: many problems × algorithms × seeds in one command,
//! resumable; the same job list and folder as Python's `lqc.sweep` (which can run the
//! jobs on a Dask cluster instead of this machine).
//!
//! The folder: `sweep.json` (the spec and its job list), `runs/<id>.json` (each job's run
//! file, written as it finishes), `iterations.csv`, `jobs.csv` and `plots/` (rebuilt from
//! the run files at the end). A job whose run file exists with its id is done and is not
//! run again; a stop signal loses only the jobs in flight.

pub mod figures;
pub mod job;
pub mod spec;
pub mod tables;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde_json::{json, Value};

pub use spec::{Job, Sweep};

use crate::error::{CliError, CliResult};
use crate::pool::Layout;

/// Jobs with `n` at least this run one at a time with every thread; smaller ones side by
/// side with one thread each. Measured on 2 cores (BENCHMARKS.md, "Sweeps"): two RPG runs
/// side by side on one thread each finish 2.9x sooner than one after the other on two
/// threads at n = 200, 1.5x at n = 800 and 1200, 1.36x at n = 2000 — a second job uses a
/// core better than a second kernel thread at every size measured. Above, a job's dozen
/// n×n matrices (1.5 GB at n = 4000) make one at a time the safe choice.
pub const LARGE_N: usize = 4000;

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

/// A sweep's job list and the run files already in its folder.
pub struct Plan {
    /// The sweep.
    pub sweep: Sweep,
    /// The folder.
    pub dir: PathBuf,
    /// `done[i]`: whether job `i` is done and, if so, whether it failed (its run file is
    /// `runs/<id>.json`; files are read again for the tables, never all held at once).
    pub done: Vec<Option<bool>>,
}

fn run_path(dir: &Path, id: &str) -> PathBuf {
    dir.join("runs").join(format!("{id}.json"))
}

/// The run file of job `id` in `dir`, if there is a readable one for this id.
fn read_run(dir: &Path, id: &str) -> Option<Value> {
    let text = std::fs::read_to_string(run_path(dir, id)).ok()?;
    let v: Value = serde_json::from_str(&text).ok()?;
    (v["job"]["id"].as_str() == Some(id)).then_some(v)
}

/// A run file of a job that failed (`stop.reason` `failed` or `error`).
fn is_failure(run: &Value) -> bool {
    matches!(run["stop"]["reason"].as_str(), Some("failed" | "error"))
}

impl Plan {
    /// Load the spec, prepare `dir` (`runs/`, `sweep.json`) and find the jobs done before.
    pub fn new(spec: &Path, dir: &Path) -> CliResult<Self> {
        let sweep = Sweep::load(spec)?;
        crate::atomic::check_folder(dir, "--output")?;
        let runs_dir = dir.join("runs");
        std::fs::create_dir_all(&runs_dir)
            .map_err(|e| CliError::failure(format!("cannot create {}: {e}", runs_dir.display())))?;
        let list: Vec<Value> = sweep
            .jobs
            .iter()
            .map(|j| json!({"id": j.id, "keys": j.keys}))
            .collect();
        let meta = json!({
            "name": sweep.name,
            "spec": sweep.source,
            "columns": sweep.columns,
            "jobs": list,
        });
        crate::atomic::write_atomic(
            &dir.join("sweep.json"),
            crate::output::render(&meta).as_bytes(),
        )?;
        let done = sweep
            .jobs
            .iter()
            .map(|j| read_run(dir, &j.id).map(|v| is_failure(&v)))
            .collect();
        Ok(Self {
            sweep,
            dir: dir.to_path_buf(),
            done,
        })
    }

    /// Indices of the jobs not done yet, largest first (they bound the sweep's end).
    pub fn pending(&self) -> Vec<usize> {
        let mut p: Vec<usize> = (0..self.sweep.jobs.len())
            .filter(|&i| self.done[i].is_none())
            .collect();
        p.sort_by(|&a, &b| {
            self.sweep.jobs[b]
                .work()
                .total_cmp(&self.sweep.jobs[a].work())
        });
        p
    }

    /// Write job `i`'s run file.
    pub fn store(&mut self, i: usize, run: &Value) -> CliResult<()> {
        let path = run_path(&self.dir, &self.sweep.jobs[i].id);
        crate::atomic::write_atomic(&path, crate::output::render(run).as_bytes())?;
        self.done[i] = Some(is_failure(run));
        Ok(())
    }

    /// Jobs done and, of them, failed.
    pub fn counts(&self) -> (usize, usize) {
        let done = self.done.iter().flatten();
        (done.clone().count(), done.filter(|f| **f).count())
    }

    /// Write `iterations.csv`, `jobs.csv` and the plots from the run files (read one at a
    /// time).
    pub fn write_tables(&self) -> CliResult<Vec<String>> {
        let load = |i: usize| {
            self.done[i]?;
            read_run(&self.dir, &self.sweep.jobs[i].id)
        };
        let errors = tables::write(&self.dir, &self.sweep, &load)?;
        figures::write(&self.dir, &self.sweep, &errors)
    }
}

/// How the jobs of a sweep share `threads`: small ones (`n < LARGE_N`) side by side
/// (`jobs` at once, default one per thread), large ones one at a time with all threads.
pub fn layouts(threads: usize, jobs: Option<usize>) -> (Layout, Layout) {
    (
        Layout::side_by_side(threads, jobs.unwrap_or(threads)),
        Layout::one_at_a_time(threads),
    )
}

/// Run `job` until `cancel` is cancelled; its run file is [`job::Computed::into_json`],
/// built on the collecting thread.
pub fn run_job(job: &Job, cancel: &lqc::CancelToken) -> job::Computed {
    job::compute(job, cancel, &mut lqc::Silent)
}

/// What a local sweep did.
pub struct Report {
    /// Jobs in the spec.
    pub total: usize,
    /// Done before this call (resumed).
    pub before: usize,
    /// Done now.
    pub done: usize,
    /// Failed among the done.
    pub failed: usize,
    /// The plots written.
    pub plots: Vec<String>,
    /// A stop request ended the sweep early.
    pub interrupted: bool,
}

/// What a local sweep shows on stderr.
#[derive(Clone, Copy, Debug)]
pub struct Show {
    /// One line first: the jobs, those done before, and how the rest share the machine.
    pub plan: bool,
    /// The progress bar over jobs.
    pub bar: bool,
}

/// Run the pending jobs of `plan` on this machine with `threads` threads (`jobs` small jobs
/// at once), then write the tables. `cancel` stops the sweep (no new job starts, the jobs
/// in flight stop at their next iteration); `poll` is called every 50 ms on this thread
/// (Python checks for Ctrl-C there).
pub fn run_local(
    plan: &mut Plan,
    threads: usize,
    jobs: Option<usize>,
    show: Show,
    cancel: &lqc::CancelToken,
    mut poll: impl FnMut() -> bool,
) -> CliResult<Report> {
    let (small, large) = layouts(threads, jobs);
    let pending = plan.pending();
    let before = plan.done.len() - pending.len();
    let (big, little): (Vec<usize>, Vec<usize>) = pending
        .iter()
        .partition(|&&i| plan.sweep.jobs[i].n >= LARGE_N);
    if show.plan {
        let mut how = Vec::new();
        if !little.is_empty() {
            how.push(format!(
                "{} with n < {LARGE_N}: {}",
                little.len(),
                small.describe()
            ));
        }
        if !big.is_empty() {
            how.push(format!(
                "{} with n >= {LARGE_N}: {}",
                big.len(),
                large.describe()
            ));
        }
        eprintln!(
            "lqc sweep {}: {} jobs, {before} done before; to run: {}",
            plan.sweep.name,
            plan.done.len(),
            if how.is_empty() {
                "none".into()
            } else {
                how.join("; ")
            }
        );
    }
    let bar = crate::progress::JobsBar::new("jobs", plan.done.len(), before, !show.bar);
    let mut stored: CliResult<()> = Ok(());
    let (_, mut failed) = plan.counts();
    for (order, layout) in [(&big, large), (&little, small)] {
        if order.is_empty() || cancel.is_cancelled() {
            continue;
        }
        let jobs_list = plan.sweep.jobs.clone();
        crate::pool::run(
            &jobs_list,
            order,
            layout,
            cancel,
            |_, job| run_job(job, cancel),
            |i, computed| match computed.into_json(&jobs_list[i]) {
                Ok(Some(run)) => {
                    failed += usize::from(is_failure(&run));
                    if let Err(e) = plan.store(i, &run) {
                        cancel.cancel();
                        stored = Err(e);
                    }
                    bar.done((failed > 0).then(|| format!("{failed} failed")));
                }
                Ok(None) => {}
                Err(e) => {
                    cancel.cancel();
                    stored = Err(e);
                }
            },
            &mut poll,
        )?;
    }
    bar.finish();
    stored?;
    let plots = plan.write_tables()?;
    let (done, failed) = plan.counts();
    Ok(Report {
        total: plan.done.len(),
        before,
        done,
        failed,
        plots,
        interrupted: done < plan.done.len(),
    })
}

/// `lqc sweep`.
pub fn run_cmd(args: &SweepArgs) -> CliResult<()> {
    if args.jobs == Some(0) {
        return Err(CliError::input("--jobs must be at least 1"));
    }
    let start = Instant::now();
    let mut plan = Plan::new(&args.spec, &args.output)?;
    let threads = rayon::current_num_threads();
    let show = Show {
        plan: true,
        bar: !args.quiet,
    };
    let r = run_local(
        &mut plan,
        threads,
        args.jobs,
        show,
        &crate::progress::token(),
        || true,
    )?;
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
        return Err(CliError::failure(format!(
            "interrupted: {} of {} jobs done; run the same command again to resume",
            r.done, r.total
        )));
    }
    Ok(())
}
