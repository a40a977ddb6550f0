//! Sizes that come from a user (file headers, shapes, flags) are checked against the
//! memory of this machine before anything is allocated: a request that cannot fit is a
//! one-line error that says how much it needs, never an aborted allocation.

use crate::error::{UserError, UserResult};

/// Bytes of memory available to a new allocation: `MemAvailable` of `/proc/meminfo`
/// (Linux); elsewhere, or if it cannot be read, 1 TiB (only the sanity bound applies).
pub fn available_bytes() -> f64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("MemAvailable:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(1024f64.powi(4), |kb| kb * 1024.0)
}

/// `bytes` in words: `1.2 GB`, `340 MB`, `12 kB`; `8.0e24 bytes` beyond an exabyte.
pub fn human(bytes: f64) -> String {
    match bytes {
        b if b >= 1e18 => format!("{b:.1e} bytes"),
        b if b >= 1e12 => format!("{:.1} TB", b / 1e12),
        b if b >= 1e9 => format!("{:.1} GB", b / 1e9),
        b if b >= 1e6 => format!("{:.0} MB", b / 1e6),
        b => format!("{:.0} kB", (b / 1e3).max(1.0)),
    }
}

/// Refuse `what` if it needs more than the memory available (`bytes` may be an
/// estimate; `f64` so that no product of user sizes can overflow).
pub fn require(bytes: f64, what: &str) -> UserResult<()> {
    let available = available_bytes();
    // NaN (an impossible estimate) is refused too.
    if bytes.is_nan() || bytes > available {
        return Err(UserError::input(format!(
            "{what} needs about {} of memory; this machine has {} available",
            human(bytes),
            human(available)
        )));
    }
    Ok(())
}

/// An upper estimate of the bytes an exact job on a problem with `n` states and `k`
/// actions holds at once (in `f64`, so that no product of user sizes overflows): the
/// generator's draws, the problem, and the Riccati and Stein solvers' dozen `n x n`
/// matrices and their scratch.
pub fn exact_job_bytes(n: usize, k: usize) -> f64 {
    let (n, k) = (n as f64, k as f64);
    8.0 * (24.0 * n * n + 8.0 * n * k + 4.0 * k * k)
}

/// An upper estimate of the bytes the random problem generator holds (`lqc generate`): a
/// handful of `n x n` and `n x k` matrices and their Gaussian draws.
pub fn generator_bytes(n: usize, k: usize) -> f64 {
    let (n, k) = (n as f64, k as f64);
    8.0 * (10.0 * n * n + 4.0 * n * k + 4.0 * k * k)
}
