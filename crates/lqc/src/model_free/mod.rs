//! Learning without `A, B, Q, R`: the learner interacts with an [`Environment`]
//! (reset, step -> next states and costs) and never sees the matrices — the types
//! enforce it: learners take `&mut dyn Environment` and an [`Objective`] (`gamma`,
//! `tau`: the definition of the cost being minimized, not the model).
//!
//! * [`Simulator`]: the environment `x' = A x + B u + w`, many rollouts as one n×m matrix;
//! * [`rollout`]: batched rollouts of a Gaussian policy, seeded per chunk of rollouts;
//! * [`estimate_gradients`]: Algorithm 1 (zeroth-order gradients and `S`), corrected;
//! * [`ModelFreeRpg`], [`ModelFreeIpo`] (LSTD-Q): learners; [`learn`]: their driver.

mod aligned;
mod columns;
mod env;
mod estimator;
mod lanes;
mod learner;
mod lower;
mod lstdq;
mod rollout;
mod simulator;
mod streams;

pub use env::{Environment, Objective};
pub use estimator::{
    cholesky_chain_rule, estimate_gradients, EntropyMode, GradientEstimate, Smoothing,
};
pub use learner::{
    iteration_seed, learn, LearnSettings, MfRecord, ModelFreeIpo, ModelFreeLearner, ModelFreeRpg,
    ModelFreeRun,
};
pub use lstdq::{lstdq, QFunction};
pub use rollout::{rollout, rollout_shared, PolicyBatch, RolloutStats, Transition};
pub use simulator::Simulator;
pub use streams::{stream_rng, StreamRng, CHUNK, STREAMS};

/// A deterministic r×c test matrix with entries in [-0.5, 0.5), varied by `seed`.
#[cfg(test)]
pub(crate) fn test_matrix(r: usize, c: usize, seed: usize) -> faer::Mat<f64> {
    faer::Mat::from_fn(r, c, |i, j| {
        (((i * 31 + j * 17 + seed * 7) % 23) as f64) / 23.0 - 0.5
    })
}
