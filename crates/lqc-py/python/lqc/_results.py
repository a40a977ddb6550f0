"""The typed results of lqc: optimum, evaluation, runs (with their stop and stages),
theory constants and sweep reports. All are frozen dataclasses of numpy arrays and
numbers."""
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

__all__ = [
    "Policy", "Transitions", "Solution", "Evaluation", "Stop", "Stage", "TransferBound", "TrainResult",
    "Theorem41", "Lemma43", "Theorem53", "Bounds", "SweepReport",
]


@dataclass(frozen=True)
class Policy:
    """A Gaussian policy ``u ~ N(-K x, Sigma)``.

    Attributes
    ----------
    K : numpy.ndarray
        The gain, k x n.
    Sigma : numpy.ndarray
        The covariance, k x k symmetric positive definite.
    """
    K: np.ndarray
    Sigma: np.ndarray


@dataclass(frozen=True)
class Transitions:
    """A batch of rollouts, as a learner's ``sample(K, Sigma, rollouts, horizon)`` returns
    it: ``rollouts * horizon`` rows, rollout-major (row ``i * horizon + t`` is step ``t`` of
    rollout ``i``), every rollout from the environment's initial distribution.

    Attributes
    ----------
    X : numpy.ndarray
        The states ``x_t``, (rollouts * horizon) x n.
    U : numpy.ndarray
        The actions ``u_t ~ N(-K x_t, Sigma)``, (rollouts * horizon) x k.
    cost : numpy.ndarray
        The stage costs ``c(x_t, u_t)`` (without the entropy term), (rollouts * horizon,).
    X_next : numpy.ndarray
        The next states ``x_{t+1}``, (rollouts * horizon) x n.
    rollouts, horizon : int
        The batch's shape.
    """
    X: np.ndarray
    U: np.ndarray
    cost: np.ndarray
    X_next: np.ndarray
    rollouts: int
    horizon: int


@dataclass(frozen=True)
class Solution:
    """The optimum of Theorem 2.1.

    ``K* = gamma H^-1 B' P A``, ``Sigma* = tau/2 H^-1`` with ``H = R + gamma B' P B`` and
    ``P`` the stabilizing solution of the discounted Riccati equation; the optimal cost is
    ``C* = Tr(P D0) + q``.

    Attributes
    ----------
    K, Sigma : numpy.ndarray
        The optimal policy.
    P : numpy.ndarray
        The Riccati solution (n x n).
    q : float
        The constant of the value function ``x' P x + q``.
    cost : float
        ``C*``.
    riccati_residual : float
        Relative residual of ``P`` (at most 1e-12).
    spectral_radius : float
        ``rho(sqrt(gamma)(A - B K*))``, below 1.
    sda_precision : str
        ``"single, then double"`` when the doublings and Newton corrections ran in single
        precision first (500 states and more), ``"double"`` otherwise.
    """
    K: np.ndarray
    Sigma: np.ndarray
    P: np.ndarray
    q: float
    cost: float
    riccati_residual: float
    spectral_radius: float
    sda_precision: str

    @property
    def policy(self) -> Policy:
        """The optimal policy ``N(-K* x, Sigma*)``."""
        return Policy(self.K, self.Sigma)


@dataclass(frozen=True)
class Evaluation:
    """The exact evaluation of a policy ``N(-K x, Sigma)``.

    ``P_K = Q + K' R K + gamma L' P_K L`` with ``L = A - B K``;
    ``S = sum_t gamma^t E x_t x_t'``; ``grad_K = 2 E_K S`` with
    ``E_K = H_K K - gamma B' P_K A``; ``grad_Sigma = (H_K - tau/2 Sigma^-1)/(1 - gamma)``.

    Attributes
    ----------
    cost : float
        ``C(K, Sigma) = Tr(P_K D0) + q``.
    P : numpy.ndarray
        ``P_K``.
    q : float
        The constant of the value function.
    S : numpy.ndarray
        The discounted state correlation.
    grad_K, grad_Sigma : numpy.ndarray
        The gradients of the cost.
    spectral_radius : float
        ``rho(sqrt(gamma)(A - B K))``.
    """
    cost: float
    P: np.ndarray
    q: float
    S: np.ndarray
    grad_K: np.ndarray
    grad_Sigma: np.ndarray
    spectral_radius: float


@dataclass(frozen=True)
class Stop:
    """Why a run (or an annealing stage) stopped.

    Attributes
    ----------
    reason : str
        ``"max_iterations"``, ``"target_error"``, ``"gradient_tolerance"``,
        ``"wall_time"``, ``"cost_stalled"``, ``"interrupted"`` or ``"failed"``.
    message : str or None
        A failure's cause.
    iteration : int or None
        The iteration a failure could not compute.
    """
    reason: str
    message: Optional[str] = None
    iteration: Optional[int] = None

    def __str__(self) -> str:
        if self.reason == "failed":
            return f"failed at iteration {self.iteration}: {self.message}"
        return self.reason


@dataclass(frozen=True)
class Stage:
    """One stage of a discount-annealed run.

    Attributes
    ----------
    gamma : float
        The stage's discount.
    iterations : int
        Updates made in the stage.
    spectral_radius_at_end : float
        ``rho(sqrt(gamma_i)(A - B K))`` of the stage's last policy (NaN without a model).
    stop : Stop
        Why the stage ended (the last stage's is the run's).
    """
    gamma: float
    iterations: int
    spectral_radius_at_end: float
    stop: Stop


@dataclass(frozen=True)
class TransferBound:
    """Theorem 6.1's closeness condition of a transfer.

    Attributes
    ----------
    threshold : float or None
        The largest ``||A - A'|| + ||B - B'||`` the theorem covers (None if it gives none).
    distance : float
        ``||A - A'|| + ||B - B'||`` of the two systems.
    satisfied : bool
        Whether ``distance <= threshold``.
    """
    threshold: Optional[float]
    distance: float
    satisfied: bool


@dataclass(frozen=True)
class TrainResult:
    """A learning run: entry 0 of every array is the initial policy's, entry t the t-th
    iterate's.

    Attributes
    ----------
    costs, normalized_errors : numpy.ndarray
        Exact cost and ``(C - C*)/|C*|`` (NaN in a model-free run without a reference).
    policy : Policy
        The last policy.
    optimal_cost : float
        ``C*`` (NaN without a reference).
    stop : Stop
        Why the run stopped.
    samples : numpy.ndarray or None
        State-steps simulated so far (model-free runs).
    estimated_costs : numpy.ndarray or None
        The learner's own estimate, from its rollouts, of the cost of the policy it
        started iteration t from (model-free runs; NaN at 0).
    grad_norms_K : numpy.ndarray or None
        ``||grad_K C||_F`` when recorded (NaN otherwise).
    sigma_halvings : numpy.ndarray or None
        Halvings of RPG's Sigma step in each update.
    stages : tuple of Stage
        The stages of a discount-annealed run (empty otherwise).
    stage : numpy.ndarray or None
        Each iterate's stage (annealed runs).
    settings : dict or None
        The learner's settings in force (model-free runs: the horizon resolved).
    transfer : TransferBound or None
        A transfer's Theorem 6.1 condition.
    kept : tuple of str or None, or None
        For each iterate, why its update kept the policy it started from
        (``"not_enough_data"``, ``"singular_estimate"``, ``"not_positive_definite"``,
        ``"invalid_estimate"``, ``"no_optimum"``), or None where it moved it.
    diagnostics : dict of numpy.ndarray or None
        The learner's own per-iteration values by key (e.g. REINFORCE's
        ``grad_norm_estimate``), NaN where an iterate has none.
    """
    costs: np.ndarray
    normalized_errors: np.ndarray
    policy: Policy
    optimal_cost: float
    stop: Stop
    samples: Optional[np.ndarray] = None
    estimated_costs: Optional[np.ndarray] = None
    grad_norms_K: Optional[np.ndarray] = None
    sigma_halvings: Optional[np.ndarray] = None
    stages: Tuple[Stage, ...] = ()
    stage: Optional[np.ndarray] = None
    settings: Optional[Dict[str, Any]] = None
    transfer: Optional[TransferBound] = None
    kept: Optional[Tuple[Optional[str], ...]] = None
    diagnostics: Optional[Dict[str, np.ndarray]] = None


@dataclass(frozen=True)
class Theorem41:
    """Theorem 4.1's constants and step sizes at the initial policy.

    Attributes
    ----------
    M_tau, r0 : float
        The theorem's constants.
    eta1, eta2 : float
        Its step sizes ``1/(2 r0)`` and ``tau (1 - gamma)/(2 r0^2)``.
    tau_le_2_sigma_min_R : bool
        Whether its precondition ``tau <= 2 sigma_min(R)`` holds.
    """
    M_tau: float
    r0: float
    eta1: float
    eta2: float
    tau_le_2_sigma_min_R: bool


@dataclass(frozen=True)
class Lemma43:
    """Lemma 4.3's step sizes at the initial policy.

    Attributes
    ----------
    eta1, a, eta2 : float
        ``1/(2||H_K||)``, ``0.99 min{tau/(2||H_K||), sigma_min(Sigma)}``,
        ``2(1-gamma) a^2/tau``.
    zeta : float
        The lemma's contraction constant.
    """
    eta1: float
    a: float
    eta2: float
    zeta: float


@dataclass(frozen=True)
class Theorem53:
    """Theorem 5.3 (IPO's local super-linear convergence).

    Attributes
    ----------
    rho, delta : float
        The theorem's ``rho`` and ``delta``.
    region : float or None
        The radius of the guaranteed region.
    rate_constant : float or None
        The constant of the quadratic rate.
    """
    rho: float
    delta: float
    region: Optional[float]
    rate_constant: Optional[float]


@dataclass(frozen=True)
class Bounds:
    """The theory's constants at the paper's initial policy.

    Attributes
    ----------
    theorem_4_1 : Theorem41
    lemma_4_3 : Lemma43
    theorem_5_1_rate : float
        Theorem 5.1's linear rate of IPO.
    theorem_5_3 : Theorem53
    initial_gap : float
        ``C(K0, Sigma0) - C*``.
    """
    theorem_4_1: Theorem41
    lemma_4_3: Lemma43
    theorem_5_1_rate: float
    theorem_5_3: Theorem53
    initial_gap: float


@dataclass(frozen=True)
class SweepReport:
    """What a sweep did.

    Attributes
    ----------
    output : str
        The folder.
    total : int
        Jobs in the spec.
    before : int
        Jobs done before this call (resumed).
    done : int
        Jobs done now.
    failed : int
        Failed jobs among the done (their errors are in ``jobs.csv``).
    plots : list of str
        The figures written.
    interrupted : bool
        Whether Ctrl-C ended the sweep early.
    lost : list of tuple
        Dask tasks lost with a worker: ``(job id, error)``; they run on resume.
    """
    output: str
    total: int
    before: int
    done: int
    failed: int
    plots: List[str]
    interrupted: bool
    lost: List[Tuple[str, str]] = field(default_factory=list)
