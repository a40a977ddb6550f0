from dataclasses import dataclass
from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike

from ._errors import AlgorithmError as AlgorithmError
from ._errors import EnvError as EnvError
from ._errors import InvalidInputError as InvalidInputError
from ._errors import LqcError as LqcError
from ._errors import NotStabilizableError as NotStabilizableError
from ._errors import NotStabilizingError as NotStabilizingError

__all__ = [
    "Problem", "plant", "plants", "Cancel", "Solution", "Evaluation", "Policy", "TrainResult", "Stop", "Stage", "TransferBound", "Bounds",
    "Theorem41", "Lemma43", "Theorem53", "SweepReport", "Score", "Simulator", "Transitions", "algorithms",
    "generate", "model_free", "score", "sweep",
    "LqcError", "InvalidInputError", "NotStabilizingError", "NotStabilizableError", "AlgorithmError", "EnvError",
]

class Cancel:
    def __init__(self) -> None: ...
    def cancel(self) -> None: ...
    @property
    def cancelled(self) -> bool: ...

@dataclass(frozen=True)
class Policy:
    K: np.ndarray
    Sigma: np.ndarray

@dataclass(frozen=True)
class Transitions:
    X: np.ndarray
    U: np.ndarray
    cost: np.ndarray
    X_next: np.ndarray
    rollouts: int
    horizon: int

@dataclass(frozen=True)
class Solution:
    K: np.ndarray
    Sigma: np.ndarray
    P: np.ndarray
    q: float
    cost: float
    riccati_residual: float
    spectral_radius: float
    sda_precision: str
    @property
    def policy(self) -> Policy: ...

@dataclass(frozen=True)
class Evaluation:
    cost: float
    P: np.ndarray
    q: float
    S: np.ndarray
    grad_K: np.ndarray
    grad_Sigma: np.ndarray
    spectral_radius: float

@dataclass(frozen=True)
class Stop:
    reason: str
    message: Optional[str] = None
    iteration: Optional[int] = None

@dataclass(frozen=True)
class Stage:
    gamma: float
    iterations: int
    spectral_radius_at_end: float
    stop: Stop

@dataclass(frozen=True)
class TransferBound:
    threshold: Optional[float]
    distance: float
    satisfied: bool

@dataclass(frozen=True)
class TrainResult:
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
    M_tau: float
    r0: float
    eta1: float
    eta2: float
    tau_le_2_sigma_min_R: bool

@dataclass(frozen=True)
class Lemma43:
    eta1: float
    a: float
    eta2: float
    zeta: float

@dataclass(frozen=True)
class Theorem53:
    rho: float
    delta: float
    region: Optional[float]
    rate_constant: Optional[float]

@dataclass(frozen=True)
class Bounds:
    theorem_4_1: Theorem41
    lemma_4_3: Lemma43
    theorem_5_1_rate: float
    theorem_5_3: Theorem53
    initial_gap: float

@dataclass(frozen=True)
class SweepReport:
    output: str
    total: int
    before: int
    done: int
    failed: int
    plots: List[str]
    interrupted: bool
    lost: List[Tuple[str, str]] = ...

@dataclass(frozen=True)
class Score:
    normalized_error: float
    ci95: float
    cost: float
    cost_ci95: float
    optimal_cost: float
    rollouts: int
    horizon: int

def score(policy: Union[Callable[[np.ndarray], Tuple[Any, Any]], Policy], problem: Problem, *, rollouts: int = 1000,
          horizon: Optional[int] = None, seed: int = 0, cancel: Optional[Cancel] = None) -> Score: ...

class Problem:
    def __init__(self, A: ArrayLike, B: ArrayLike, Q: ArrayLike, R: ArrayLike, gamma: float, tau: float, *,
                 W: Optional[ArrayLike] = None, D0: Optional[ArrayLike] = None) -> None: ...
    @property
    def n(self) -> int: ...
    @property
    def k(self) -> int: ...
    @property
    def gamma(self) -> float: ...
    @property
    def tau(self) -> float: ...
    @property
    def A(self) -> np.ndarray: ...
    @property
    def B(self) -> np.ndarray: ...
    @property
    def Q(self) -> np.ndarray: ...
    @property
    def R(self) -> np.ndarray: ...
    @property
    def W(self) -> np.ndarray: ...
    @property
    def D0(self) -> np.ndarray: ...
    def solve(self, *, precision: str = "auto") -> Solution: ...
    def evaluate(self, K: ArrayLike, Sigma: ArrayLike) -> Evaluation: ...
    def train(self, algorithm: str, *, iterations: Optional[int] = None, tolerance: Optional[float] = None,
              eta1: Optional[float] = None, eta2: Optional[float] = None, step: Optional[str] = None,
              sigma: Optional[float] = None, K0: Optional[ArrayLike] = None, Sigma0: Optional[ArrayLike] = None,
              threads: Optional[int] = None, anneal: bool = False,
              cancel: Optional[Cancel] = None) -> TrainResult: ...
    def transfer(self, target: Problem, *, iterations: Optional[int] = None,
                 threads: Optional[int] = None, cancel: Optional[Cancel] = None) -> TrainResult: ...
    def bounds(self) -> Bounds: ...
    def model_free(self, algorithm: Any, *, iterations: Optional[int] = None, rollouts: Optional[int] = None,
                   horizon: Optional[int] = None, seed: int = 0, threads: Optional[int] = None, anneal: bool = False,
                   K0: Optional[ArrayLike] = None, Sigma0: Optional[ArrayLike] = None,
                   cancel: Optional[Cancel] = None, **settings: Any) -> TrainResult: ...
    @classmethod
    def from_statespace(cls, sys: Any, Q: ArrayLike, R: ArrayLike, *, gamma: float, tau: float,
                        W: Optional[ArrayLike] = None, D0: Optional[ArrayLike] = None,
                        dt: Optional[float] = None) -> Problem: ...
    def to_statespace(self, K: ArrayLike, dt: Any = True) -> Any: ...

class Simulator:
    def __init__(self, problem: Problem) -> None: ...
    @property
    def state_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def samples(self) -> int: ...
    def reset(self, m: int, seed: int) -> np.ndarray: ...
    def step(self, X: ArrayLike, U: ArrayLike) -> Tuple[np.ndarray, np.ndarray]: ...

def algorithms() -> List[Dict[str, Any]]: ...

def plants() -> List[Dict[str, Any]]: ...

def plant(name: str, **params: float) -> Problem: ...

def model_free(env: Any, gamma: float, tau: float, algorithm: Any = "ipo", *, iterations: Optional[int] = None,
               rollouts: Optional[int] = None, horizon: Optional[int] = None, seed: int = 0,
               reference: Optional[Problem] = None, threads: Optional[int] = None, anneal: bool = False,
               K0: Optional[ArrayLike] = None, Sigma0: Optional[ArrayLike] = None,
               cancel: Optional[Cancel] = None, **settings: Any) -> TrainResult: ...

def generate(n: int, k: int, *, seed: int = 0, gamma: float = 0.9, tau: Optional[float] = None) -> Problem: ...

def sweep(spec: Union[str, PathLike[str]], output: Union[str, PathLike[str]], client: Any = None, *,
          jobs: Optional[int] = None, threads: Optional[int] = None, quiet: bool = True,
          learners: Optional[Dict[str, Callable[..., Any]]] = None,
          cancel: Optional[Cancel] = None) -> SweepReport: ...
