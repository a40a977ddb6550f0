//! How a study is watched: a cancellation token for its runs and a reporter for its
//! progress, both given by the front end.

use lqc::CancelToken;

/// Progress over independent jobs (a sweep's runs, an experiment's series).
pub trait JobsProgress {
    /// One more job done; `note` is shown beside the count (e.g. failures).
    fn done(&self, note: Option<String>);
    /// The jobs are done (or stopped): clear the display.
    fn finish(&self);
}

/// Makes the progress displays of a study.
pub trait Reporter: Sync {
    /// A display over `total` jobs labelled `label`, `done` of them done already.
    fn jobs(&self, label: &str, total: usize, done: usize) -> Box<dyn JobsProgress + '_>;
    /// Whether one-line notes ("model-free ipo, seed 3 ...") go to stderr.
    fn notes(&self) -> bool;
}

/// A reporter that shows nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl JobsProgress for Quiet {
    fn done(&self, _note: Option<String>) {}
    fn finish(&self) {}
}

impl Reporter for Quiet {
    fn jobs(&self, _label: &str, _total: usize, _done: usize) -> Box<dyn JobsProgress + '_> {
        Box::new(Quiet)
    }
    fn notes(&self) -> bool {
        false
    }
}

/// What a study needs from its front end: the token that cancels its runs, and how to
/// show progress.
#[derive(Clone, Copy)]
pub struct Watch<'a> {
    /// Cancelled by the front end (a signal in the CLI, Ctrl-C in Python): no new run
    /// starts and the runs in flight stop at their next iteration.
    pub cancel: &'a CancelToken,
    /// Progress displays.
    pub reporter: &'a dyn Reporter,
}

impl Watch<'_> {
    /// Whether the study was cancelled.
    pub fn cancelled(&self) -> bool {
        self.cancel.is_cancelled()
    }
}
