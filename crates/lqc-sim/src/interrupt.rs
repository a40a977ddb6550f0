//! A process-wide stop request. Front ends set it (the CLI on SIGINT, SIGTERM and SIGHUP;
//! Python on KeyboardInterrupt); every long loop checks it at least every ~0.5 s of work
//! (rollout steps here, LSTD-Q blocks and iterations in `lqc`) and stops early, so that
//! what was computed can still be written.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Ask every running loop to stop.
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Withdraw the request (before a new run in a long-lived process).
pub fn clear() {
    REQUESTED.store(false, Ordering::SeqCst);
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}
