"""lqc: entropy-regularized discounted linear-quadratic control, from a Rust core.

The problem: x_{t+1} = A x_t + B u_t + w_t (Cov w = W, E x0 x0^T = D0), Gaussian policies
u ~ N(-K x, Sigma), cost C(K, Sigma) = E sum_t gamma^t (x'Qx + u'Ru + tau log pi(u|x)).

    >>> import lqc, numpy as np
    >>> p = lqc.Problem(A, B, Q, R, gamma=0.9, tau=1.0)
    >>> sol = p.solve()          # Theorem 2.1: sol.K, sol.Sigma, sol.P, sol.cost
    >>> ev = p.evaluate(K, Sigma)  # exact cost, P_K, S, gradients, spectral radius
    >>> run = p.train("ipo", iterations=10)  # run.normalized_errors, run.policy

Every computation releases the GIL. Errors: lqc.LqcError and its subclasses
(InvalidInputError and NotStabilizingError are also ValueError).
"""
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from . import _lqc
from ._errors import AlgorithmError, InvalidInputError, LqcError, NotStabilizableError, NotStabilizingError

__all__ = [
    "Problem", "Solution", "Evaluation", "Policy", "TrainResult", "generate",
    "LqcError", "InvalidInputError", "NotStabilizingError", "NotStabilizableError", "AlgorithmError",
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
    """A learning run: costs[0] and normalized_errors[0] are the initial policy's."""
    costs: np.ndarray
    normalized_errors: np.ndarray
    policy: Policy
    optimal_cost: float
    stop: str
    extra: dict = field(default_factory=dict)


def _run(d):
    extra = {k: v for k, v in d.items() if k not in ("costs", "normalized_errors", "K", "Sigma", "optimal_cost", "stop")}
    return TrainResult(d["costs"], d["normalized_errors"], Policy(d["K"], d["Sigma"]), d.get("optimal_cost", float("nan")), d["stop"], extra)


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

    def train(self, algorithm, iterations=None, tolerance=None, eta1=None, eta2=None, step=None, sigma=None, K0=None, Sigma0=None, threads=None) -> TrainResult:
        """RPG ("rpg": eta1/eta2 or step = "theorem" | "lemma" | "backtracking"), IPO ("ipo")
        or Gauss-Newton with Sigma = sigma I ("gauss-newton") from (K0, Sigma0)
        (default K0 = 0.01, Sigma0 = I as in the paper). Defaults are the library's (as
        `lqc train`); threads: worker threads (default LQC_THREADS, else every core)."""
        K0 = None if K0 is None else _matrix(K0, "K0")
        Sigma0 = None if Sigma0 is None else _matrix(Sigma0, "Sigma0")
        return _run(self._p.train(algorithm, iterations, tolerance, eta1, eta2, step, sigma, K0, Sigma0, threads))

    def transfer(self, target: "Problem", iterations=None, threads=None) -> TrainResult:
        """IPO on `target` from this problem's optimum (Section 6); extra holds Theorem 6.1's
        threshold, the distance ||A - A'|| + ||B - B'|| and whether it is satisfied."""
        return _run(self._p.transfer(target._p, iterations, threads))

    def bounds(self) -> dict:
        """Constants of Theorems 4.1, 5.1, 5.3 and Lemma 4.3 at the paper's initial policy."""
        return self._p.bounds()

    def model_free(self, algorithm, iterations=None, rollouts=None, horizon=None, seed=0, threads=None, **settings) -> TrainResult:
        """Learn from a simulator of this problem only: "rpg" (Algorithm 1) or "ipo" (LSTD-Q).
        Every setting left out is the library's default, the same as `lqc model-free`'s;
        `settings` override fields by name (radius=, eta1=, eta2=, smoothing="one-point",
        entropy="sampled", decay_after=None, step_scale=, sigma_halvings=). Errors are
        reported with the exact evaluator; extra["samples"] counts state-steps,
        extra["estimated_costs"] the learner's own estimates, extra["settings"] is the
        settings in force (JSON)."""
        return _run(self._p.model_free(algorithm, iterations, rollouts, horizon, seed, threads, **settings))

    def __repr__(self):
        return f"lqc.Problem(n={self.n}, k={self.k}, gamma={self.gamma}, tau={self.tau})"


def generate(n, k, seed=0, gamma=0.9, tau=None) -> Problem:
    """A random problem in the paper's setup (as `lqc generate`); tau defaults to sigma_min(R)."""
    return Problem._wrap(_lqc.generate(int(n), int(k), int(seed), float(gamma), tau))
