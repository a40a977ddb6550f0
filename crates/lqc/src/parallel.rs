//! The thread count of every computation, from one place.
//!
//! Kernels and rollouts use the threads of the rayon pool the call runs in (faer's `Par`
//! follows it, see `lqc_sim::kernels::par`). [`with_threads`] runs a computation in a pool
//! of the requested size; the CLI's `--threads` and Python's `threads=` call it, and
//! without either the count is [`default_threads`]: `LQC_THREADS`, else every core.
//! Results do not depend on the thread count (rollout streams are per chunk of
//! rollouts; dense kernels split their outputs, not their sums).

use crate::error::SettingsError;

/// `LQC_THREADS` if set to a positive integer, else the number of cores.
pub fn default_threads() -> Result<usize, SettingsError> {
    match std::env::var("LQC_THREADS") {
        Ok(v) => v
            .trim()
            .parse::<usize>()
            .ok()
            .filter(|&t| t >= 1)
            .ok_or(SettingsError::Unknown {
                setting: "LQC_THREADS",
                value: v,
                expected: "a positive integer",
            }),
        Err(_) => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// Run `f` with `threads` threads (`None`: [`default_threads`]).
pub fn with_threads<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> T + Send,
) -> Result<T, SettingsError> {
    let threads = match threads {
        Some(0) => return Err(SettingsError::Zero { setting: "threads" }),
        Some(t) => t,
        None => default_threads()?,
    };
    if threads == rayon::current_num_threads() {
        return Ok(f());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| SettingsError::Malformed(format!("cannot start {threads} threads: {e}")))?;
    Ok(pool.install(f))
}
