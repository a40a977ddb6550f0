//! The environment interface, and where a batch of rollouts is split across threads.

use faer::{Mat, MatMut, MatRef};

/// What is being minimized: `E sum_t gamma^t (c(x_t, u_t) + tau log pi(u_t|x_t))`.
/// The learner knows these (they define its objective), not the dynamics or `Q, R`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Objective {
    /// Discount factor.
    pub gamma: f64,
    /// Entropy weight.
    pub tau: f64,
}

/// An environment with state dimension n and action dimension k, advancing m
/// rollouts at once (states are the columns of an n×m matrix).
pub trait Environment: Send {
    /// State dimension n.
    fn state_dim(&self) -> usize;
    /// Action dimension k.
    fn action_dim(&self) -> usize;
    /// Start `m` rollouts: initial states (n×m) drawn from the initial distribution; the
    /// environment's noise for these rollouts comes from streams seeded by `seed`.
    fn reset(&mut self, m: usize, seed: u64) -> Mat<f64>;
    /// Apply actions `U` (k×m) in states `X` (n×m): next states and each rollout's
    /// stage cost `x^T Q x + u^T R u` (the entropy term is the learner's own).
    fn step(&mut self, X: MatRef<'_, f64>, U: MatRef<'_, f64>) -> (Mat<f64>, Vec<f64>);
    /// [`Environment::step`] into caller-owned buffers: `X_next` (n×m) and `costs` (m).
    /// Batched loops call this; the default forwards to `step`, and an environment that
    /// can avoid the allocations (the [`super::Simulator`] does) overrides it.
    fn step_into(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
        mut X_next: MatMut<'_, f64>,
        costs: &mut [f64],
    ) {
        let (Xn, c) = self.step(X, U);
        X_next.copy_from(&Xn);
        costs.copy_from_slice(&c);
    }
    /// State-steps simulated so far (rollouts × steps).
    fn samples(&self) -> u64;
    /// Split the rollouts started by the last [`Environment::reset`] into independent
    /// parts, consecutive column blocks of the given `widths` (each a multiple of
    /// [`super::CHUNK`] but the last; they sum to the batch size). Each part steps only its
    /// own rollouts, with their own random streams, exactly as stepping the whole batch
    /// would, so [`super::rollout`] runs one loop over the horizon a part, in parallel,
    /// with no synchronization between steps. `None` (the default): the environment is
    /// stepped as a whole.
    fn split(&mut self, widths: &[usize]) -> Option<Vec<Box<dyn EnvironmentPart + '_>>> {
        let _ = widths;
        None
    }
}

/// One part of a split [`Environment`]: a block of its rollouts, stepped on its own.
pub trait EnvironmentPart: Send {
    /// [`Environment::step_into`] for this part's rollouts (`X` n×w, `U` k×w), on the
    /// calling thread.
    fn step_into(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
        X_next: MatMut<'_, f64>,
        costs: &mut [f64],
    );
}

/// Where to split a block of `m` rollout columns (each `rows` tall) for `threads` workers:
/// the chunk-aligned midpoint, or `None` when the block is at most `ceil(m_total /
/// threads)` columns, rounded up to whole chunks, or too small to pay for a fork-join
/// (fewer than [`MIN_SPLIT_ENTRIES`] entries a half; then it runs on one thread).
/// Splitting on chunk boundaries keeps every chunk's random stream whole, so results do
/// not depend on the number of threads.
pub(crate) fn split_columns(
    m: usize,
    m_total: usize,
    threads: usize,
    rows: usize,
) -> Option<usize> {
    let chunk = super::streams::CHUNK;
    let target = m_total.div_ceil(threads.max(1)).div_ceil(chunk) * chunk;
    if m <= target || m <= chunk || rows * m < 2 * MIN_SPLIT_ENTRIES {
        return None;
    }
    let chunks = m.div_ceil(chunk);
    Some((chunks / 2) * chunk)
}

/// Smallest half-block (entries of the state matrix) worth a fork-join: below it the
/// wake-up of a second thread costs more than the work (measured: a model-free RPG run on
/// n = 4 spent 4 of its 6.4 s in the kernel with every step split).
pub(crate) const MIN_SPLIT_ENTRIES: usize = 1 << 14;
