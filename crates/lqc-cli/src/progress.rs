//! Progress on stderr: an indicatif bar that appears once a run has taken a second,
//! and Ctrl-C handling that stops a run cleanly so partial results are written.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use lqc::{Observer, Record};

/// The cancellation token of this command's runs: every run the command starts carries a
/// clone ([`lqc::RunSettings::cancel`]); the signal handler cancels it.
pub fn token() -> &'static lqc::CancelToken {
    static TOKEN: std::sync::OnceLock<lqc::CancelToken> = std::sync::OnceLock::new();
    TOKEN.get_or_init(lqc::CancelToken::new)
}

/// Install the handler of SIGINT, SIGTERM and SIGHUP (Ctrl-C, `timeout`, a batch
/// scheduler, a closed terminal): the first cancels the command's runs ([`token`]) so
/// that what was computed is written; a second one ends the process at once (exit 130).
/// Called once, at the start.
pub fn install_signal_handler() {
    static SEEN: AtomicBool = AtomicBool::new(false);
    let cancel = token().clone();
    // If a handler cannot be installed, the signals keep their default action.
    let _ = ctrlc::set_handler(move || {
        if SEEN.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\nlqc: stopping (a second signal ends the process at once) ...");
        cancel.cancel();
    });
}

/// Whether the command's runs were cancelled (a signal, see [`install_signal_handler`]).
pub fn interrupted() -> bool {
    token().is_cancelled()
}

/// A progress bar over `total` iterations, labelled `label`; silent with `quiet`.
pub struct Progress {
    bar: ProgressBar,
    start: Instant,
    shown: bool,
    quiet: bool,
    staged: bool,
    /// When the bar's message was last set.
    last_message: Option<Instant>,
}

impl Progress {
    /// A bar for a run of at most `total` iterations.
    pub fn new(label: &str, total: usize, quiet: bool) -> Self {
        let bar =
            ProgressBar::with_draw_target(Some(total as u64 + 1), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{elapsed_precise}] {bar:30} {pos}/{len} {msg}")
                .expect("valid template"),
        );
        bar.set_prefix(label.to_string());
        Self {
            bar,
            start: Instant::now(),
            shown: false,
            quiet,
            staged: false,
            last_message: None,
        }
    }

    /// Finish and clear the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// The shortest interval between two updates of a shown bar's message (the error): the bar
/// redraws at most 20 times a second, and formatting the message at every iteration cost an
/// exact RPG run at n = 10 about 3% of its instructions (callgrind).
const MESSAGE_INTERVAL: Duration = Duration::from_millis(50);

impl Observer for Progress {
    fn observe(&mut self, r: &Record) -> bool {
        self.staged |= r.stage > 0;
        if !self.shown {
            // Hidden: nothing to draw until the run has taken a second (never with quiet).
            if self.quiet || self.start.elapsed() <= Duration::from_secs(1) {
                return !interrupted();
            }
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.shown = true;
        }
        self.bar.set_position(r.iter as u64 + 1);
        let now = Instant::now();
        if self
            .last_message
            .is_none_or(|t| now - t >= MESSAGE_INTERVAL)
        {
            self.last_message = Some(now);
            if self.staged {
                // A discount-annealed run: the stage, and the error against its own optimum.
                self.bar.set_message(format!(
                    "stage {} error {:.3e}",
                    r.stage, r.normalized_error
                ));
            } else {
                self.bar
                    .set_message(format!("error {:.3e}", r.normalized_error));
            }
        }
        !interrupted()
    }
}

/// How a command shows a study's progress: job bars on stderr (`bars`), one-line notes
/// (`notes`); its runs are cancelled by the signal handler ([`token`]).
#[derive(Clone, Copy, Debug)]
pub struct Bars {
    /// Progress bars over jobs.
    pub bars: bool,
    /// One-line notes (what runs, and how).
    pub notes: bool,
}

impl Bars {
    /// The watch of a study run by this command.
    pub fn watch(&self) -> lqc_study::Watch<'_> {
        lqc_study::Watch {
            cancel: token(),
            reporter: self,
        }
    }
}

impl lqc_study::Reporter for Bars {
    fn jobs(
        &self,
        label: &str,
        total: usize,
        done: usize,
    ) -> Box<dyn lqc_study::JobsProgress + '_> {
        Box::new(JobsBar::new(label, total, done, !self.bars))
    }
    fn notes(&self) -> bool {
        self.notes
    }
}

impl lqc_study::JobsProgress for JobsBar {
    fn done(&self, note: Option<String>) {
        JobsBar::done(self, note);
    }
    fn finish(&self) {
        JobsBar::finish(self);
    }
}

/// A progress bar over independent jobs (a sweep's runs, an experiment's series):
/// done / total, elapsed, ETA and a note (e.g. failures); silent with `quiet`.
pub struct JobsBar {
    bar: ProgressBar,
}

impl JobsBar {
    /// A bar over `total` jobs of which `done` are done already, labelled `label`.
    pub fn new(label: &str, total: usize, done: usize, quiet: bool) -> Self {
        let bar = ProgressBar::with_draw_target(
            Some(total as u64),
            if quiet {
                ProgressDrawTarget::hidden()
            } else {
                ProgressDrawTarget::stderr()
            },
        );
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix} [{elapsed_precise}] {bar:30} {pos}/{len} ETA {eta} {msg}",
            )
            .expect("valid template"),
        );
        bar.set_prefix(label.to_string());
        bar.set_position(done as u64);
        Self { bar }
    }

    /// One more job done; `note` is shown beside the count.
    pub fn done(&self, note: Option<String>) {
        self.bar.inc(1);
        if let Some(n) = note {
            self.bar.set_message(n);
        }
    }

    /// Finish and clear the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
