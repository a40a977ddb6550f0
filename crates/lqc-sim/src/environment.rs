//! The environment interface and the rollout request every engine answers.

use crate::CancelToken;
use faer::{Mat, MatMut, MatRef};

/// What is being minimized: `E sum_t gamma^t (c(x_t, u_t) + tau log pi(u_t|x_t))`.
/// A learner knows these (they define its objective), not the dynamics or `Q, R`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Objective {
    /// Discount factor.
    pub gamma: f64,
    /// Entropy weight.
    pub tau: f64,
}

/// How the entropy term `tau log pi(u_t|x_t)` enters the sampled cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EntropyMode {
    /// The sampled `log pi(u_t|x_t) = -1/2 (k log 2 pi + log det Sigma + z^T z)` (the
    /// paper's Algorithm 1).
    Sampled,
    /// Its exact mean `-1/2 (k + k log 2 pi + log det Sigma)`: same expectation, less
    /// variance.
    Exact,
}

/// The policies of a batch, `u = -K x + L z` with `Sigma = L L^T`: one for all rollouts,
/// or one per rollout.
#[derive(Clone, Copy)]
pub enum PolicyBatch<'a> {
    /// All rollouts use `(K, L)`.
    Shared {
        /// Gain (k×n).
        K: MatRef<'a, f64>,
        /// Lower Cholesky factor of Sigma (k×k).
        L: MatRef<'a, f64>,
    },
    /// Rollout `j` uses `(Ks.get(j), Ls.get(j))`.
    PerRollout {
        /// Gains.
        Ks: Factors<'a>,
        /// Cholesky factors.
        Ls: Factors<'a>,
    },
}

/// One factor of a [`PolicyBatch::PerRollout`]: the same matrix for every rollout (the
/// half of Algorithm 1's rollouts that perturb only the other factor), or one each. A
/// shared factor is one matrix the engines read from cache, not `m` copies streamed from
/// memory; the actions are the same numbers either way.
#[derive(Clone, Copy)]
pub enum Factors<'a> {
    /// Every rollout uses this matrix.
    Same(MatRef<'a, f64>),
    /// Rollout `j` uses the `j`-th.
    Each(&'a [Mat<f64>]),
}

impl<'a> Factors<'a> {
    /// Rollout `j`'s matrix.
    #[inline]
    pub fn get(&self, j: usize) -> MatRef<'a, f64> {
        match *self {
            Factors::Same(M) => M,
            Factors::Each(Ms) => Ms[j].as_ref(),
        }
    }

    /// The number of rows of the matrices (0 for an empty list).
    pub fn nrows(&self) -> usize {
        match *self {
            Factors::Same(M) => M.nrows(),
            Factors::Each(Ms) => Ms.first().map_or(0, |M| M.nrows()),
        }
    }

    /// The number of distinct matrices: 1 if shared, else one a rollout.
    pub fn len(&self) -> usize {
        match *self {
            Factors::Same(_) => 1,
            Factors::Each(Ms) => Ms.len(),
        }
    }

    /// Whether there is no matrix (an empty list).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The factors of rollouts `first..first + width` (a shared factor is itself).
    pub fn block(&self, first: usize, width: usize) -> Factors<'a> {
        match *self {
            Factors::Same(M) => Factors::Same(M),
            Factors::Each(Ms) => Factors::Each(&Ms[first..first + width]),
        }
    }

    /// Each distinct matrix in turn (one if shared).
    pub fn each(&self) -> impl Iterator<Item = MatRef<'a, f64>> + 'a {
        let this = *self;
        (0..this.len()).map(move |j| this.get(j))
    }
}

impl<'a> PolicyBatch<'a> {
    /// The action dimension k.
    pub fn action_dim(&self) -> usize {
        match self {
            PolicyBatch::Shared { K, .. } => K.nrows(),
            PolicyBatch::PerRollout { Ks, .. } => Ks.nrows(),
        }
    }

    /// The policies of the rollouts `first..first + width` (a shared batch is itself).
    pub fn block(&self, first: usize, width: usize) -> PolicyBatch<'a> {
        match *self {
            PolicyBatch::Shared { .. } => *self,
            PolicyBatch::PerRollout { Ks, Ls } => PolicyBatch::PerRollout {
                Ks: Ks.block(first, width),
                Ls: Ls.block(first, width),
            },
        }
    }

    /// `log det Sigma_j = 2 sum_i log |L_j[i, i]|` of every policy (one for a shared
    /// batch or a shared `L`).
    pub fn log_dets(&self) -> Vec<f64> {
        let log_det = |L: MatRef<'_, f64>| (0..L.nrows()).map(|i| 2.0 * L[(i, i)].abs().ln()).sum();
        match self {
            PolicyBatch::Shared { L, .. } => vec![log_det(*L)],
            PolicyBatch::PerRollout { Ls, .. } => Ls.each().map(log_det).collect(),
        }
    }
}

/// One step of a batch: states `X_t` (n×m), actions `U_t` (k×m), stage costs `c_t`,
/// next states `X_{t+1}`.
pub type Transition = (Mat<f64>, Mat<f64>, Vec<f64>, Mat<f64>);

/// A batch of rollouts to run: `rollouts` of `horizon` steps from the initial
/// distribution, with the policies, the objective and what to record.
#[derive(Clone, Copy)]
pub struct RolloutRequest<'a> {
    /// The policies.
    pub policies: PolicyBatch<'a>,
    /// Number of rollouts m.
    pub rollouts: usize,
    /// Steps per rollout l.
    pub horizon: usize,
    /// The seed of every random draw of the batch (environment and actions).
    pub seed: u64,
    /// Discount and entropy weight of the costs.
    pub objective: Objective,
    /// Sampled or exact entropy term.
    pub entropy: EntropyMode,
    /// Record `S`.
    pub want_S: bool,
    /// Record the transitions.
    pub want_transitions: bool,
    /// The run's cancellation token, checked every step.
    pub cancel: &'a CancelToken,
}

/// What a batch of rollouts measured. Once the request's token is cancelled
/// ([`CancelToken::cancel`]) the rollouts end early and the statistics are partial:
/// callers check [`CancelToken::is_cancelled`] before using them.
pub struct RolloutStats {
    /// `sum_{t<l} gamma^t (c_t + tau log pi(u_t|x_t))` per rollout (or with the exact
    /// entropy mean, see [`EntropyMode`]).
    pub costs: Vec<f64>,
    /// `(1/m) sum_i sum_{t<l} gamma^t x_t x_t^T`, if requested.
    pub S: Option<Mat<f64>>,
    /// `(X_t, U_t, c_t, X_{t+1})` for every step, if requested (for LSTD-Q).
    pub transitions: Vec<Transition>,
}

/// Why an environment could not answer a rollout. A user's environment (a Python object,
/// a plant) can fail where the built-in simulators cannot; the learner stops with this
/// error, which names the method, the rollout and the step.
#[derive(Clone, Debug, PartialEq)]
pub enum EnvError {
    /// A method of the environment failed: it raised, or returned the wrong shape or type.
    Failed {
        /// `"reset"` or `"step"`.
        method: &'static str,
        /// What went wrong, as the environment (or its adapter) said it.
        message: String,
    },
    /// The environment returned a state or a stage cost that is not finite.
    NonFinite {
        /// `"state"` (from `reset` or `step`) or `"cost"` (from `step`).
        what: &'static str,
        /// `"reset"` or `"step"`.
        method: &'static str,
        /// The rollout (its index in the batch the learner asked for).
        rollout: usize,
        /// The step of the rollout (0 for `reset`).
        step: usize,
        /// The value returned.
        value: f64,
    },
}

impl std::fmt::Display for EnvError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EnvError::Failed { method, message } => {
                write!(f, "the environment's {method} failed: {message}")
            }
            EnvError::NonFinite {
                what,
                method,
                rollout,
                step,
                value,
            } => write!(
                f,
                "the environment's {method} returned a non-finite {what} ({value}) for rollout \
                 {rollout} at step {step} (from 0); a policy that does not stabilize the system, or an \
                 environment that diverges, gives this"
            ),
        }
    }
}

impl std::error::Error for EnvError {}

/// An environment with state dimension n and action dimension k, advancing m rollouts
/// at once (states are the columns of an n×m matrix). A learner sees only this.
///
/// The methods are fallible because an environment may be the user's (a Python object,
/// a plant): it can raise or return the wrong shapes. The built-in simulators never fail.
pub trait Environment: Send {
    /// State dimension n.
    fn state_dim(&self) -> usize;
    /// Action dimension k.
    fn action_dim(&self) -> usize;
    /// The number of rollouts the environment advances at once, when it is fixed (a
    /// Gymnasium vector environment's `num_envs`): the reference loop then runs a request
    /// in consecutive batches of this many, and `reset` is always called with it. `None`
    /// (the default): any `m`.
    fn batch_size(&self) -> Option<usize> {
        None
    }
    /// Start `m` rollouts: initial states (n×m) from the initial distribution; the
    /// environment's noise for these rollouts comes from streams seeded by `seed`.
    fn reset(&mut self, m: usize, seed: u64) -> Result<Mat<f64>, EnvError>;
    /// Apply actions `U` (k×m) in states `X` (n×m): next states and each rollout's stage
    /// cost `c(x, u)` (the entropy term is the learner's own).
    fn step(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
    ) -> Result<(Mat<f64>, Vec<f64>), EnvError>;
    /// [`Environment::step`] into caller-owned buffers: `X_next` (n×m) and `costs` (m).
    /// The default forwards to `step`.
    fn step_into(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
        mut X_next: MatMut<'_, f64>,
        costs: &mut [f64],
    ) -> Result<(), EnvError> {
        let (Xn, c) = self.step(X, U)?;
        X_next.copy_from(&Xn);
        costs.copy_from_slice(&c);
        Ok(())
    }
    /// [`Environment::step_into`], running `meanwhile` (the learner's work that does not
    /// need the step's answer: the next draws, the state statistics) while the environment
    /// computes the step, when it can. A user's Python environment runs its `step` on
    /// another thread (the one that called `lqc`), so the two overlap there. The default
    /// runs the step, then `meanwhile`.
    fn step_into_while(
        &mut self,
        X: MatRef<'_, f64>,
        U: MatRef<'_, f64>,
        X_next: MatMut<'_, f64>,
        costs: &mut [f64],
        meanwhile: &mut (dyn FnMut() + Send),
    ) -> Result<(), EnvError> {
        let out = self.step_into(X, U, X_next, costs);
        meanwhile();
        out
    }
    /// After a step: which rollouts reached a terminal state at it (an episodic
    /// environment's `terminated`). A terminated rollout's cost stops accruing after that
    /// step, and its later states are ignored. `None` (the default): none ever terminates.
    fn terminated(&self) -> Option<&[bool]> {
        None
    }
    /// State-steps simulated so far (rollouts × steps).
    fn samples(&self) -> u64;
    /// Run the batch of `request`: the plain loop of [`crate::reference::rollout`] over
    /// [`Environment::reset`] and [`Environment::step_into`] by default. An engine that
    /// fuses the loop (the fast [`crate::Simulator`]) overrides it, with the same
    /// distribution of results.
    fn rollout(&mut self, request: &RolloutRequest<'_>) -> Result<RolloutStats, EnvError> {
        crate::reference::rollout(self, request)
    }
}
