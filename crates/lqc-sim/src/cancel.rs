//! Cancellation of one run. A front end makes a [`CancelToken`] for each run it starts
//! (the CLI one for its command, its signal handler cancels it; Python one per call,
//! cancelled by the KeyboardInterrupt of that call only), hands clones of it to the run,
//! and the run's long loops check it at least every ~0.5 s of work (rollout steps here,
//! LSTD-Q blocks and iterations in `lqc`) and stop early, so that what was computed can
//! still be written. Nothing here is process-wide: two runs with two tokens never stop
//! each other.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A cancellation flag shared by the clones of one token.
#[derive(Clone, Debug, Default)]
pub struct CancelToken(Option<Arc<AtomicBool>>);

/// The token of runs that nobody cancels.
static NEVER: CancelToken = CancelToken(None);

impl CancelToken {
    /// A fresh token, not cancelled.
    pub fn new() -> Self {
        Self(Some(Arc::new(AtomicBool::new(false))))
    }

    /// A token that is never cancelled (for calls with no way to stop them).
    pub fn never() -> &'static CancelToken {
        &NEVER
    }

    /// Ask every run holding a clone of this token to stop.
    pub fn cancel(&self) {
        if let Some(flag) = &self.0 {
            flag.store(true, Ordering::SeqCst);
        }
    }

    /// Whether this token was cancelled.
    pub fn is_cancelled(&self) -> bool {
        self.0.as_ref().is_some_and(|f| f.load(Ordering::Relaxed))
    }
}

/// Tokens are not part of what a run computes: any two compare equal, so settings that
/// carry one compare by their values.
impl PartialEq for CancelToken {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::CancelToken;

    /// Clones share the flag; another token does not.
    #[test]
    fn clones_share_a_flag_and_tokens_are_independent() {
        let (a, b) = (CancelToken::new(), CancelToken::new());
        let a2 = a.clone();
        a2.cancel();
        assert!(a.is_cancelled() && a2.is_cancelled());
        assert!(!b.is_cancelled());
        CancelToken::never().cancel();
        assert!(!CancelToken::never().is_cancelled());
    }
}
