//! Running a computation from Python: on a worker thread without the GIL, on the asked
//! number of threads, with this call's own cancellation token (Ctrl-C cancels it, and
//! only it), panics caught.

use lqc::CancelToken;
use pyo3::prelude::*;

use crate::errors::{internal, Failure};

/// Run `f` without the GIL on `threads` threads (`None`: `LQC_THREADS`, else every
/// core), handing it this call's cancellation token; panics become `LqcError`. Returns
/// the result and, separately, the `KeyboardInterrupt` that stopped the computation, if
/// one did: a caller that can attach the partial result to it (`e.partial`) does so.
pub(crate) fn compute_raw<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    f: impl FnOnce(CancelToken) -> Result<T, Failure> + Send,
) -> (PyResult<T>, Option<PyErr>) {
    // The computation runs on a worker thread without the GIL; this thread takes the GIL
    // back every 20 ms to let Python's signal handlers run. A KeyboardInterrupt (Ctrl-C)
    // cancels this call's token (the computation stops at its next iteration or rollout
    // step; other calls, in other threads, carry their own tokens and go on); it is
    // returned beside the result once the computation has stopped. A worker that calls
    // back into Python (a user environment) takes the GIL while this thread sleeps.
    let cancel = CancelToken::new();
    let token = cancel.clone();
    let mut signal: Option<PyErr> = None;
    let out = std::thread::scope(|scope| {
        let worker = scope.spawn(move || {
            lqc::with_threads(threads, || {
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(token)))
            })
        });
        loop {
            if worker.is_finished() {
                break worker.join();
            }
            if signal.is_none() {
                if let Err(e) = py.check_signals() {
                    cancel.cancel();
                    signal = Some(e);
                }
            }
            py.detach(|| std::thread::sleep(std::time::Duration::from_millis(20)));
        }
    });
    let out = match out {
        Ok(Ok(Ok(Ok(v)))) => Ok(v),
        Ok(Ok(Ok(Err(e)))) => Err(e.into_py(py)),
        Ok(Err(e)) => Err(Failure::Settings(e).into_py(py)),
        Ok(Ok(Err(_))) | Err(_) => Err(internal(py)),
    };
    (out, signal)
}

/// [`compute_raw`], raising the KeyboardInterrupt if there was one.
fn compute_on<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    f: impl FnOnce() -> Result<T, Failure> + Send,
) -> PyResult<T> {
    match compute_raw(py, threads, move |_| f()) {
        (_, Some(signal)) => Err(signal),
        (out, None) => out,
    }
}

/// [`compute_on`] with the default thread count.
pub(crate) fn compute<T: Send>(
    py: Python<'_>,
    f: impl FnOnce() -> Result<T, Failure> + Send,
) -> PyResult<T> {
    compute_on(py, None, f)
}
