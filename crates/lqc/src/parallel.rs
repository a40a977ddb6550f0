//! The thread count of every computation, from one place.
//!
//! Kernels and rollouts use the threads of the rayon pool the call runs in (faer's `Par`
//! follows it, see `lqc_sim::kernels::par`). [`with_threads`] runs a computation in a pool
//! of the requested size; the CLI's `--threads` and Python's `threads=` call it, and
//! without either the count is [`default_threads`]: `LQC_THREADS`, else every core.
//! Results do not depend on the thread count (rollout streams are per chunk of
//! rollouts; dense kernels split their outputs, not their sums).
//!
//! The pool's threads are a ceiling, not a command: the exact core runs a problem with
//! fewer than [`PARALLEL_MIN_N`] states on the calling thread alone ([`for_size`]), where
//! waking a second thread costs more than the work it would take (BENCHMARKS.md,
//! "Parallelism by size"); the rollout engines split batches by their own thresholds
//! (`lqc_sim`'s `MIN_SPLIT_ENTRIES`).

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

/// Problems with fewer states than this run their exact kernels (the Stein and Riccati
/// solvers, the evaluation, products, an exact run's every iteration) on one thread
/// whatever the thread count: below it a second thread's wake-ups and barriers cost more
/// than it computes. Measured with `python3 bench/threads.py` (BENCHMARKS.md,
/// "Parallelism by size").
pub const PARALLEL_MIN_N: usize = 200;

/// Run `f`, the exact computation of a problem with `n` states, on the calling thread
/// alone when `n <` [`PARALLEL_MIN_N`] (`lqc_sim::kernels::sequential`), else with the
/// pool's threads. The results are the same bits either way.
pub fn for_size<T>(n: usize, f: impl FnOnce() -> T) -> T {
    if n < PARALLEL_MIN_N {
        lqc_sim::kernels::sequential(f)
    } else {
        f()
    }
}

/// Model-free runs on systems with fewer states than this run on the calling thread alone
/// (rollouts, critic and fit updates alike): the rollout batches of the default learners
/// (2 rollouts an update; 1000 of a 4-state system) are too small to repay a second
/// thread's fork-joins at every step. Measured with `python3 bench/threads.py`
/// (BENCHMARKS.md, "Parallelism by size").
pub const MODEL_FREE_PARALLEL_MIN_N: usize = 50;

/// Run `f`, a model-free run on a system with `n` states, on the calling thread alone
/// when `n <` [`MODEL_FREE_PARALLEL_MIN_N`]. The results are the same bits either way
/// (rollout streams are per chunk of rollouts).
pub fn for_model_free_size<T>(n: usize, f: impl FnOnce() -> T) -> T {
    if n < MODEL_FREE_PARALLEL_MIN_N {
        lqc_sim::kernels::sequential(f)
    } else {
        f()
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
