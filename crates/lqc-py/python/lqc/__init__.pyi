from typing import Optional
import numpy as np
from ._errors import AlgorithmError as AlgorithmError, InvalidInputError as InvalidInputError, LqcError as LqcError
from ._errors import NotStabilizableError as NotStabilizableError, NotStabilizingError as NotStabilizingError
from ._errors import EnvError as EnvError

class Policy:
    K: np.ndarray
    Sigma: np.ndarray

class Solution:
    K: np.ndarray
    Sigma: np.ndarray
    P: np.ndarray
    q: float
    cost: float
    riccati_residual: float
    spectral_radius: float
    @property
    def policy(self) -> Policy: ...

class Evaluation:
    cost: float
    P: np.ndarray
    q: float
    S: np.ndarray
    grad_K: np.ndarray
    grad_Sigma: np.ndarray
    spectral_radius: float

class TrainResult:
    costs: np.ndarray
    normalized_errors: np.ndarray
    policy: Policy
    optimal_cost: float
    stop: str
    extra: dict
    samples: Optional[np.ndarray]
    estimated_costs: Optional[np.ndarray]

class Problem:
    def __init__(self, A, B, Q, R, gamma: float, tau: float, W=None, D0=None) -> None: ...
    n: int
    k: int
    gamma: float
    tau: float
    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    W: np.ndarray
    D0: np.ndarray
    def solve(self) -> Solution: ...
    def evaluate(self, K, Sigma) -> Evaluation: ...
    def train(self, algorithm: str, iterations: Optional[int] = None, tolerance: Optional[float] = None, eta1: Optional[float] = None,
              eta2: Optional[float] = None, step: Optional[str] = None, sigma: Optional[float] = None, K0=None, Sigma0=None,
              threads: Optional[int] = None, anneal: bool = False) -> TrainResult: ...
    def transfer(self, target: "Problem", iterations: Optional[int] = None, threads: Optional[int] = None) -> TrainResult: ...
    def bounds(self) -> dict: ...
    def model_free(self, algorithm: str, iterations: Optional[int] = None, rollouts: Optional[int] = None,
                   horizon: Optional[int] = None, seed: int = 0, threads: Optional[int] = None,
                   anneal: bool = False, K0=None, Sigma0=None, **settings) -> TrainResult: ...

class Simulator:
    def __init__(self, problem: Problem) -> None: ...
    state_dim: int
    action_dim: int
    samples: int
    def reset(self, m: int, seed: int) -> np.ndarray: ...
    def step(self, X, U) -> tuple[np.ndarray, np.ndarray]: ...

def model_free(env, gamma: float, tau: float, algorithm: str = "ipo", *, iterations: Optional[int] = None,
               rollouts: Optional[int] = None, horizon: Optional[int] = None, seed: int = 0,
               reference: Optional[Problem] = None, threads: Optional[int] = None, anneal: bool = False,
               K0=None, Sigma0=None, **settings) -> TrainResult: ...

def generate(n: int, k: int, seed: int = 0, gamma: float = 0.9, tau: Optional[float] = None) -> Problem: ...
