//! Progress on stderr: an indicatif bar that appears once a run has taken a second,
//! and Ctrl-C handling that stops a run cleanly so partial results are written.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use lqc::{Observer, Record};

/// Set by the Ctrl-C handler; observers stop the run when it is set.
pub fn interrupt_flag() -> Arc<AtomicBool> {
    static FLAG: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let f = flag.clone();
        // If a handler cannot be installed (already set), Ctrl-C keeps its default.
        let _ = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst));
        flag
    })
    .clone()
}

/// A progress bar over `total` iterations, labelled `label`; silent with `quiet`.
pub struct Progress {
    bar: ProgressBar,
    start: Instant,
    shown: bool,
    quiet: bool,
    stop: Arc<AtomicBool>,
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
            stop: interrupt_flag(),
        }
    }

    /// Finish and clear the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Observer for Progress {
    fn observe(&mut self, r: &Record) -> bool {
        if !self.quiet && !self.shown && self.start.elapsed() > Duration::from_secs(1) {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.shown = true;
        }
        self.bar.set_position(r.iter as u64 + 1);
        self.bar
            .set_message(format!("error {:.3e}", r.normalized_error));
        !self.stop.load(Ordering::SeqCst)
    }
}
