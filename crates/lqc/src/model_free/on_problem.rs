//! The size of model-free IPO's LSTD-Q system, for the notes front ends print before a
//! large run.

/// The LSTD-Q system of model-free IPO on `n` states and `k` actions with `transitions`
/// an iteration: `(features D, bytes of the D×D system, multiply-adds an iteration)`,
/// `D = (n+k)(n+k+1)/2 + 1`, work `N D^2 + 2/3 D^3` (grows as `(n + k)^4`).
pub fn lstdq_size(n: usize, k: usize, transitions: f64) -> (f64, f64, f64) {
    let d = (n + k) as f64;
    let features = d * (d + 1.0) / 2.0 + 1.0;
    let work = transitions * features * features + 2.0 / 3.0 * features.powi(3);
    (features, features * features * 8.0, work)
}
