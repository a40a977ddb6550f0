"""lqc: entropy-regularized discounted linear-quadratic control, from a Rust core.

The problem: x_{t+1} = A x_t + B u_t + w_t (Cov w = W, E x0 x0^T = D0), Gaussian policies
u ~ N(-K x, Sigma), cost C(K, Sigma) = E sum_t gamma^t (x'Qx + u'Ru + tau log pi(u|x)).

    >>> import lqc, numpy as np
    >>> p = lqc.Problem(A, B, Q, R, gamma=0.9, tau=1.0)
    >>> sol = p.solve()          # Theorem 2.1: sol.K, sol.Sigma, sol.P, sol.cost
    >>> ev = p.evaluate(K, Sigma)  # exact cost, P_K, S, gradients, spectral radius
    >>> run = p.train("ipo", iterations=10)  # run.normalized_errors, run.policy

Without a model: lqc.model_free(env, gamma, tau, "ipo") learns on any batched environment
(your numpy simulator, a Gymnasium VectorEnv); lqc.gym has Gymnasium environments of a
problem (lqc.gym.LqcEnv, lqc.gym.LqcVectorEnv, "lqc/Lqc-v0").

Many runs: lqc.sweep(spec, output, client=None) runs a sweep spec (problems x algorithms x
seeds) here or, with a dask.distributed Client, on a cluster; the same folder as `lqc sweep`.

Every computation releases the GIL. Errors: lqc.LqcError and its subclasses
(InvalidInputError and NotStabilizingError are also ValueError; EnvError for a user
environment that fails). Ctrl-C stops a run: the KeyboardInterrupt carries the run so far
as .partial (a TrainResult) for train and model_free.
"""
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import _lqc
from ._errors import AlgorithmError, EnvError, InvalidInputError, LqcError, NotStabilizableError, NotStabilizingError
from ._sweep import sweep

__all__ = [
    "Problem", "Solution", "Evaluation", "Policy", "TrainResult", "Simulator", "generate", "model_free", "sweep",
    "LqcError", "InvalidInputError", "NotStabilizingError", "NotStabilizableError", "AlgorithmError", "EnvError",
]


def _matrix(x, name):
    """Any array-like -> C-contiguous float64 2-D array (scalars and 1-D are refused)."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name} cannot be converted to a float64 array: {e}") from None
    if a.ndim != 2:
        raise InvalidInputError(f"{name} must be a 2-D array, got {a.ndim} dimension(s) with shape {a.shape}")
    return np.ascontiguousarray(a)


@dataclass(frozen=True)
class Policy:
    """A Gaussian policy N(-K x, Sigma)."""
    K: np.ndarray
    Sigma: np.ndarray


@dataclass(frozen=True)
class Solution:
    """Theorem 2.1: K* = gamma H^-1 B'PA, Sigma* = tau/2 H^-1 (H = R + gamma B'PB), C* = Tr(P D0) + q."""
    K: np.ndarray
    Sigma: np.ndarray
    P: np.ndarray
    q: float
    cost: float
    riccati_residual: float
    spectral_radius: float

    @property
    def policy(self) -> Policy:
        return Policy(self.K, self.Sigma)


@dataclass(frozen=True)
class Evaluation:
    """Exact evaluation: P_K = Q + K'RK + gamma L'P_K L (L = A - BK), S = sum_t gamma^t E x_t x_t',
    grad_K = 2 E_K S, grad_Sigma = (H_K - tau/2 Sigma^-1)/(1 - gamma)."""
    cost: float
    P: np.ndarray
    q: float
    S: np.ndarray
    grad_K: np.ndarray
    grad_Sigma: np.ndarray
    spectral_radius: float


@dataclass(frozen=True)
class TrainResult:
    """A learning run: entry 0 of every array is the initial policy's, entry t the t-th
    iterate's.

    costs, normalized_errors: exact cost and (C - C*)/|C*| (NaN in a model-free run without
    a reference problem); samples: state-steps simulated so far (0 in exact runs);
    estimated_costs: the learner's own estimate, from its rollouts, of the cost of the
    policy it started iteration t from (NaN at 0 and in exact runs); stop: why it stopped
    ("max_iterations", "target_error", "interrupted", "failed at iteration t: ...").
    """
    costs: np.ndarray
    normalized_errors: np.ndarray
    policy: Policy
    optimal_cost: float
    stop: str
    extra: dict = field(default_factory=dict)
    samples: Optional[np.ndarray] = None
    estimated_costs: Optional[np.ndarray] = None


_FIELDS = ("costs", "normalized_errors", "K", "Sigma", "optimal_cost", "stop", "samples", "estimated_costs")


def _run(d):
    extra = {k: v for k, v in d.items() if k not in _FIELDS}
    return TrainResult(d["costs"], d["normalized_errors"], Policy(d["K"], d["Sigma"]), d.get("optimal_cost", float("nan")),
                       d["stop"], extra, d.get("samples"), d.get("estimated_costs"))


def _with_partial(call):
    """call(), with the dict a KeyboardInterrupt or EnvError carries as .partial made a TrainResult."""
    try:
        return _run(call())
    except (KeyboardInterrupt, EnvError) as e:
        if isinstance(getattr(e, "partial", None), dict):
            e.partial = _run(e.partial)
        raise


class Problem:
    """A validated problem (A, B, Q, R, W, D0, gamma, tau).

    A n x n, B n x k, Q n x n symmetric PSD, R k x k symmetric PD, W n x n PSD (default 0),
    D0 = E[x0 x0'] n x n PD (default I), 0 < gamma < 1, tau > 0. Any float64-convertible
    array layout is accepted. Bad input raises InvalidInputError naming the matrix.
    """

    def __init__(self, A, B, Q, R, gamma, tau, W=None, D0=None):
        args = [_matrix(A, "A"), _matrix(B, "B"), _matrix(Q, "Q"), _matrix(R, "R")]
        W = None if W is None else _matrix(W, "W")
        D0 = None if D0 is None else _matrix(D0, "D0")
        self._p = _lqc.Problem(*args, float(gamma), float(tau), W, D0)

    @classmethod
    def _wrap(cls, inner):
        self = cls.__new__(cls)
        self._p = inner
        return self

    n = property(lambda self: self._p.n, doc="state dimension")
    k = property(lambda self: self._p.k, doc="action dimension")
    gamma = property(lambda self: self._p.gamma, doc="discount factor")
    tau = property(lambda self: self._p.tau, doc="entropy weight")
    A = property(lambda self: self._p.A)
    B = property(lambda self: self._p.B)
    Q = property(lambda self: self._p.Q)
    R = property(lambda self: self._p.R)
    W = property(lambda self: self._p.W)
    D0 = property(lambda self: self._p.D0)

    def solve(self) -> Solution:
        """The optimum of Theorem 2.1 (Riccati by doubling + Newton, residual <= 1e-12)."""
        return Solution(**self._p.solve())

    def evaluate(self, K, Sigma) -> Evaluation:
        """Exact cost, value matrix, state correlation, gradients of N(-K x, Sigma).

        Raises NotStabilizingError (with .spectral_radius) if rho(sqrt(gamma)(A - BK)) >= 1.
        """
        return Evaluation(**self._p.evaluate(_matrix(K, "K"), _matrix(Sigma, "Sigma")))

    def train(self, algorithm, iterations=None, tolerance=None, eta1=None, eta2=None, step=None, sigma=None, K0=None, Sigma0=None, threads=None, anneal=False) -> TrainResult:
        """RPG ("rpg": eta1/eta2 or step = "theorem" | "lemma" | "backtracking"), IPO ("ipo")
        or Gauss-Newton with Sigma = sigma I ("gauss-newton") from (K0, Sigma0)
        (default K0 = 0.01, Sigma0 = I as in the paper). Defaults are the library's (as
        `lqc train`); threads: worker threads (default LQC_THREADS, else every core).
        anneal=True starts from any (K0, Sigma0): if K0 is not stabilizing, stages of
        smaller discount run first (discount annealing, as `lqc train --anneal`);
        extra["stages"] lists them (gamma, iterations, spectral_radius_at_end) and
        extra["stage"] gives each iterate's stage."""
        K0 = None if K0 is None else _matrix(K0, "K0")
        Sigma0 = None if Sigma0 is None else _matrix(Sigma0, "Sigma0")
        return _with_partial(lambda: self._p.train(algorithm, iterations, tolerance, eta1, eta2, step, sigma, K0, Sigma0, threads,
                                                   bool(anneal)))

    def transfer(self, target: "Problem", iterations=None, threads=None) -> TrainResult:
        """IPO on `target` from this problem's optimum (Section 6); extra holds Theorem 6.1's
        threshold, the distance ||A - A'|| + ||B - B'|| and whether it is satisfied."""
        return _run(self._p.transfer(target._p, iterations, threads))

    def bounds(self) -> dict:
        """Constants of Theorems 4.1, 5.1, 5.3 and Lemma 4.3 at the paper's initial policy."""
        return self._p.bounds()

    def model_free(self, algorithm, iterations=None, rollouts=None, horizon=None, seed=0, threads=None, anneal=False,
                   K0=None, Sigma0=None, **settings) -> TrainResult:
        """Learn from the simulator of this problem only: "rpg" (Algorithm 1) or "ipo" (LSTD-Q).

        The same as lqc.model_free(lqc.Simulator(self), self.gamma, self.tau, algorithm,
        reference=self, ...): the learner sees the simulator only, the errors are exact.
        Every setting left out is the library's default, the same as `lqc model-free`'s."""
        return model_free(Simulator(self), self.gamma, self.tau, algorithm, iterations=iterations, rollouts=rollouts,
                          horizon=horizon, seed=seed, reference=self, threads=threads, anneal=anneal, K0=K0,
                          Sigma0=Sigma0, **settings)

    def __reduce__(self):
        """Pickling (and copy.deepcopy, which gymnasium.make applies to its kwargs): by value."""
        return (Problem, (self.A, self.B, self.Q, self.R, self.gamma, self.tau, self.W, self.D0))

    def __repr__(self):
        return f"lqc.Problem(n={self.n}, k={self.k}, gamma={self.gamma}, tau={self.tau})"


class Simulator:
    """The Rust simulator of a problem with the batched protocol: x' = A x + B u + w,
    w ~ N(0, W), x0 ~ N(0, D0), stage cost x'Qx + u'Ru; rows are rollouts.

        reset(m, seed) -> X (m x n);  step(X, U) -> (X_next (m x n), costs (m,))

    Given to lqc.model_free it runs on the core's fast engine (no Python call a step)."""

    def __init__(self, problem: "Problem"):
        self._s = _lqc.Simulator(problem._p)

    state_dim = property(lambda self: self._s.state_dim, doc="n")
    action_dim = property(lambda self: self._s.action_dim, doc="k")
    samples = property(lambda self: self._s.samples, doc="state-steps simulated so far")

    def reset(self, m, seed):
        return self._s.reset(int(m), int(seed))

    def step(self, X, U):
        return self._s.step(_matrix(X, "X"), _matrix(U, "U"))

    def __repr__(self):
        return repr(self._s)


def model_free(env, gamma, tau, algorithm="ipo", *, iterations=None, rollouts=None, horizon=None, seed=0,
               reference=None, threads=None, anneal=False, K0=None, Sigma0=None, **settings) -> TrainResult:
    """Learn an entropy-regularized Gaussian policy N(-K x, Sigma) on `env` without a model:
    "ipo" (LSTD-Q, eq. IPO) or "rpg" (Algorithm 1's zeroth-order gradients, eq. RPG).

    env is one of
      * an object with the batched protocol: attributes state_dim (n), action_dim (k);
        reset(m, seed) -> X, a float64 array m x n (initial states of m rollouts);
        step(X, U) -> (X_next, costs): X m x n, U m x k, costs (m,) the stage cost c(x, u)
        (the entropy term is the learner's). Rows are rollouts. Optionally batch_size
        (rollouts per reset, if fixed) and a third item of step, terminated (bool (m,));
      * a gymnasium.vector.VectorEnv with Box spaces (reward = -cost; num_envs rollouts a
        batch, more batches when the learner needs more; a terminated rollout stops
        accruing cost; one that truncates before the horizon is an error);
      * lqc.Simulator(problem): the core's own simulator.
    gamma, tau: the objective E sum_t gamma^t (c(x_t, u_t) + tau log pi(u_t|x_t)).
    The core calls env.step once per batched step, with the GIL held only for the call.

    Settings left out are the library's defaults (as `lqc model-free`); **settings
    override the learner's fields by name (radius=, eta1=, eta2=, smoothing=, entropy=,
    decay_after=, step_scale=, sigma_halvings=). The initial policy is (K0, Sigma0), by
    default the paper's K0 = 0.01, Sigma0 = I: it must keep the discounted cost finite on
    env, unless anneal=True.

    reference: the lqc.Problem behind env, when known: normalized_errors are then exact;
    otherwise they are NaN and estimated_costs is the record.
    anneal=True: start from a K0 that is not stabilizing (an unstable plant): stages of
    smaller discount first, each raised by a rollout test of cost growth (lqc.anneal);
    extra["stages"], extra["stage"] as for Problem.train.
    Raises EnvError if env fails (exception as __cause__; .iteration; .partial: the run
    so far); Ctrl-C raises KeyboardInterrupt with .partial.
    """
    if not isinstance(env, Simulator):
        env = _batched(env, gamma, horizon)
    else:
        env = env._s
    ref = None if reference is None else reference._p
    K0 = None if K0 is None else _matrix(K0, "K0")
    Sigma0 = None if Sigma0 is None else _matrix(Sigma0, "Sigma0")
    return _with_partial(lambda: _lqc.model_free(env, float(gamma), float(tau), algorithm, iterations, rollouts, horizon,
                                                 int(seed), ref, threads, bool(anneal), K0, Sigma0, **settings))


def _batched(env, gamma, horizon):
    """A Gymnasium VectorEnv as a batched-protocol object; anything else as it is."""
    try:
        import gymnasium
    except ImportError:
        return env
    if isinstance(env, gymnasium.vector.VectorEnv):
        from .gym import _VectorEnvBatch
        if not 0.0 < float(gamma) < 1.0:
            raise InvalidInputError(f"gamma must be in (0, 1), got {gamma}")
        return _VectorEnvBatch(env, horizon if horizon is not None else _lqc.default_horizon(float(gamma)))
    if isinstance(env, gymnasium.Env):
        raise InvalidInputError("a single gymnasium.Env cannot run a batch of rollouts: wrap it as "
                                "gymnasium.vector.SyncVectorEnv([lambda: env_i, ...]) (or give a VectorEnv)")
    return env


def generate(n, k, seed=0, gamma=0.9, tau=None) -> Problem:
    """A random problem in the paper's setup (as `lqc generate`); tau defaults to sigma_min(R)."""
    return Problem._wrap(_lqc.generate(int(n), int(k), int(seed), float(gamma), tau))
