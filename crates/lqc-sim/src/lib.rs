//! # lqc-sim — the rollout engines of `lqc`
//!
//! Model-free learning (Section 6 of Guo, Li, Xu) only ever asks one thing of the world:
//! *roll out this batch of Gaussian policies `u = -K x + L z`, `z ~ N(0, I)`, for `l`
//! steps from the initial distribution, and tell me the discounted soft costs* (and, when
//! asked, the discounted state correlation `S` and the transitions). This crate answers
//! it, behind one boundary:
//!
//! * [`Environment`]: a plain batched `reset`/`step` (states are the columns of an n×m
//!   matrix), with one provided method, [`Environment::rollout`], whose default is the
//!   plain loop of [`reference::rollout`]. Any environment works with it;
//! * [`ReferenceSimulator`]: the linear system `x' = A x + B u + w` in ~100 plain lines
//!   (faer products, `rand_distr` normals): the definition the fast engine is tested
//!   against;
//! * [`Simulator`]: the fast engine for the same system. It overrides
//!   [`Environment::rollout`] with a fused loop: rollouts advance in column groups on
//!   their own threads, every product avoids faer's masked edge kernels, Gaussian draws
//!   come from eight vectorized xoshiro256++ lanes with the ziggurat, per-rollout loops
//!   are dispatched to AVX-512/AVX2 at run time. All `unsafe` code of `lqc` lives here.
//!
//! The contract (tested in `tests/contract.rs`): both engines draw `x_0 ~ N(0, D0)`, noise
//! `N(0, W)` and actions from the policy, so their statistics agree in distribution; the
//! fast engine's results are bitwise the same whatever the number of threads, and its
//! noiseless step is the linear system to rounding.
//!
//! Parallelism is the rayon pool the call runs in (`lqc` sets it from `--threads`,
//! `LQC_THREADS` or Python's `threads=`); nothing here reads a thread-local switch.
#![allow(non_snake_case)]
#![warn(missing_docs)]

mod actions;
mod cancel;
mod environment;
mod fast;
pub mod kernels;
pub mod one_tile;
pub mod reference;
mod small_product;
mod system;

pub use cancel::CancelToken;
pub use environment::{
    EntropyMode, EnvError, Environment, Factors, Objective, PolicyBatch, RolloutRequest,
    RolloutStats, Transition,
};
pub use fast::streams::{stream_rng, StreamRng, CHUNK, STREAMS};
pub use fast::Simulator;
pub use reference::ReferenceSimulator;
pub use small_product::{small_product, SMALL_PRODUCT_MAX_MNK};
pub use system::{LinearSystem, SystemError};

/// A deterministic r×c test matrix with entries in [-0.5, 0.5), varied by `seed`.
#[cfg(test)]
pub(crate) fn test_matrix(r: usize, c: usize, seed: usize) -> faer::Mat<f64> {
    faer::Mat::from_fn(r, c, |i, j| {
        (((i * 31 + j * 17 + seed * 7) % 23) as f64) / 23.0 - 0.5
    })
}
