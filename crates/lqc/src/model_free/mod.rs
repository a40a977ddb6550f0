//! Learning without `A, B, Q, R` (Section 6): the learner interacts with an
//! [`Environment`] (reset, step -> next states and costs) and never sees the matrices —
//! the types enforce it: learners take `&mut dyn Environment` and an [`Objective`]
//! (`gamma`, `tau`: the definition of the cost being minimized, not the model).
//!
//! * [`Environment`], [`Simulator`]: the interface, and the system `x' = A x + B u + w`
//!   of a problem; rollouts run on the engines of `lqc-sim`;
//! * [`estimate_gradients`]: Algorithm 1 (zeroth-order gradients and `S`), corrected;
//! * [`lstdq`]: the Q-function of a policy from its transitions (model-free IPO);
//! * [`Critic`]: the same estimate over every transition so far, at a constant cost an
//!   iteration (the critic of model-free RPG with `gradient = critic`);
//! * [`ModelFreeRpg`], [`ModelFreeIpo`]: the updates of eq. (RPG) and (IPO) on those
//!   estimates, run by the one driver [`crate::driver`];
//! * [`CertaintyEquivalence`]: fit `A, B, Q, R, W` by least squares from every transition
//!   so far and take the estimated problem's optimum (the model-based baseline);
//! * [`Reinforce`]: the likelihood-ratio (REINFORCE) gradient with a baseline in eq. (RPG);
//! * [`seeds`]: how every random draw derives from the run's seed.

mod certainty_equivalence;
mod critic;
mod env;
mod estimator;
mod learner;
mod lstdq;
mod on_env;
mod on_problem;
mod reinforce;
pub mod seeds;

pub use certainty_equivalence::{CertaintyEquivalence, ModelFreeCeSettings, CE_ITERATIONS};
pub use critic::{Critic, MIN_TRANSITIONS_PER_FEATURE, WEIGHT_SCALE};
pub use env::{default_horizon, Simulator};
pub use estimator::{cholesky_chain_rule, estimate_gradients, GradientEstimate, Smoothing};
pub use learner::{ModelFreeIpo, ModelFreeRpg};
pub use lqc_sim::kernels::beside_this_thread;
pub use lqc_sim::{
    CancelToken, EntropyMode, EnvError, Environment, Factors, Objective, PolicyBatch,
    ReferenceSimulator, RolloutRequest, RolloutStats, Transition,
};
pub use lstdq::{lstdq, QFunction};
pub(crate) use on_env::{learn_on_env, KeptData};
pub use on_env::{EnvLearner, LearnerData};
pub use on_problem::lstdq_size;
pub use reinforce::{reinforce_gradients, Reinforce, ReinforceSettings, REINFORCE_ITERATIONS};
pub use seeds::iteration_seed;
