"""lqc: entropy-regularized discounted linear-quadratic control, from a Rust core.

The problem: x_{t+1} = A x_t + B u_t + w_t (Cov w = W, E x0 x0^T = D0), Gaussian policies
u ~ N(-K x, Sigma), cost C(K, Sigma) = E sum_t gamma^t (x'Qx + u'Ru + tau log pi(u|x)).

    >>> import lqc, numpy as np
    >>> p = lqc.Problem(np.diag([0.9, 0.5]), np.eye(2), np.eye(2), np.eye(2), gamma=0.9, tau=1.0)
    >>> sol = p.solve()                        # Theorem 2.1: K*, Sigma*, P, C*
    >>> ev = p.evaluate(sol.K, sol.Sigma)      # exact cost, P_K, S, gradients, radius
    >>> run = p.train("ipo", iterations=10)    # every iterate evaluated exactly
    >>> bool(abs(run.costs[-1] - sol.cost) < 1e-9 * abs(sol.cost))
    True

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
from typing import Any, Dict, Optional

import numpy as np

from . import _lqc
from ._errors import AlgorithmError, EnvError, InvalidInputError, LqcError, NotStabilizableError, NotStabilizingError
from ._results import (Bounds, Evaluation, Lemma43, Policy, Solution, Stage, Stop, SweepReport, Theorem41, Theorem53,
                       TrainResult, TransferBound, Transitions)
from ._score import Score, score
from ._sweep import sweep

__all__ = [
    "Problem", "plant", "plants", "Cancel", "Solution", "Evaluation", "Policy", "TrainResult", "Stop", "Stage", "TransferBound", "Bounds",
    "Theorem41", "Lemma43", "Theorem53", "SweepReport", "Score", "Simulator", "Transitions", "algorithms",
    "generate", "model_free", "score", "sweep",
    "LqcError", "InvalidInputError", "NotStabilizingError", "NotStabilizableError", "AlgorithmError", "EnvError",
]


def _real_array(x, name):
    """Any array-like as a float64 array; complex or non-numeric values are refused."""
    try:
        raw = np.asarray(x)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name} cannot be converted to a float64 array: {e}") from None
    if np.iscomplexobj(raw):
        raise InvalidInputError(f"{name} is complex ({raw.dtype}); lqc takes real numbers")
    try:
        return raw.astype(np.float64)
    except (TypeError, ValueError) as e:
        raise InvalidInputError(f"{name} cannot be converted to a float64 array: {e}") from None


def _matrix(x, name):
    """Any array-like -> C-contiguous float64 2-D array (scalars and 1-D are refused)."""
    a = _real_array(x, name)
    if a.ndim != 2:
        raise InvalidInputError(f"{name} must be a 2-D array, got {a.ndim} dimension(s) with shape {a.shape}")
    return np.ascontiguousarray(a)


def _integer(v, name, minimum=0):
    """``v`` as an int of at least ``minimum`` and below 2^64: integers (Python's or
    numpy's) only; ``3.5``, ``True`` or ``-1`` are refused."""
    import operator
    if isinstance(v, bool):
        raise InvalidInputError(f"{name} must be an integer, got {v!r}")
    try:
        i = operator.index(v)
    except TypeError:
        raise InvalidInputError(f"{name} must be an integer, got {v!r}") from None
    if i < minimum or i >= 2**64:
        raise InvalidInputError(f"{name} = {i}: must be an integer in [{minimum}, 2^64)")
    return i


def _opt_integer(v, name, minimum=0):
    """``None``, or ``v`` as an int (see :func:`_integer`)."""
    return None if v is None else _integer(v, name, minimum)


def _real(v, name):
    """``v`` as a float: a real number (Python's or numpy's); strings, booleans and complex
    numbers are refused (range checks are the library's)."""
    import numbers
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise InvalidInputError(f"{name} must be a real number, got {v!r}")
    return float(v)


def _opt_real(v, name):
    """``None``, or ``v`` as a float (see :func:`_real`)."""
    return None if v is None else _real(v, name)


def _stop(d) -> Stop:
    return Stop(d["reason"], d.get("message"), d.get("iteration"))


def _run(d: Dict[str, Any]) -> TrainResult:
    """The core's dict of a run as a TrainResult."""
    import json
    stages = tuple(Stage(s["gamma"], int(s["iterations"]), s["spectral_radius_at_end"], _stop(s["stop"]))
                   for s in d.get("stages", ()))
    transfer = None
    if "distance" in d:
        transfer = TransferBound(d["threshold"], d["distance"], bool(d["satisfied"]))
    settings = json.loads(d["settings"]) if "settings" in d else None
    return TrainResult(
        costs=d["costs"], normalized_errors=d["normalized_errors"], policy=Policy(d["K"], d["Sigma"]),
        optimal_cost=d.get("optimal_cost", float("nan")), stop=_stop(d["stop"]), samples=d.get("samples"),
        estimated_costs=d.get("estimated_costs"), grad_norms_K=d.get("grad_norms_K"),
        sigma_halvings=d.get("sigma_halvings"), stages=stages, stage=d.get("stage"), settings=settings,
        transfer=transfer, kept=tuple(d["kept"]) if "kept" in d else None,
        diagnostics=dict(d["diagnostics"]) if "diagnostics" in d else None)


class Cancel:
    """A cancellation token for one long call (``train``, ``transfer``, ``model_free``,
    ``lqc.sweep``, ``lqc.score``): give it as ``cancel=``, and ``cancel()`` from any thread
    stops that call at its next check, which raises ``KeyboardInterrupt`` with the run so
    far as ``.partial``, as Ctrl-C does. Ctrl-C itself reaches only the main thread's call;
    a call made from another thread stops by its token.

    Examples
    --------
    >>> import lqc, threading
    >>> p, token = lqc.generate(4, 2, seed=1), lqc.Cancel()
    >>> threading.Timer(0.2, token.cancel).start()
    >>> try:
    ...     p.train("rpg", iterations=10**7, cancel=token)
    ... except KeyboardInterrupt as e:
    ...     print(e.partial.stop.reason, token.cancelled)
    interrupted True
    """

    def __init__(self):
        self._t = _lqc.CancelToken()

    def cancel(self):
        """Ask the call holding this token to stop (at its next iteration or rollout step).

        Examples
        --------
        >>> import lqc
        >>> token = lqc.Cancel()
        >>> token.cancel()
        >>> token.cancelled
        True
        """
        self._t.cancel()

    @property
    def cancelled(self) -> bool:
        """Whether :meth:`cancel` was called."""
        return bool(self._t.cancelled)


def _cancellable(cancel, call):
    """call() with ``cancel`` (an :class:`lqc.Cancel` or None) as this thread's token."""
    if cancel is None:
        return call()
    if not isinstance(cancel, Cancel):
        raise InvalidInputError(f"cancel must be an lqc.Cancel, got {type(cancel).__name__}")
    _lqc._set_cancel(cancel._t)
    try:
        return call()
    finally:
        _lqc._set_cancel(None)


def _with_partial(call, cancel=None):
    """call(), with the dict a KeyboardInterrupt, SystemExit, EnvError or AlgorithmError carries as
    .partial made a TrainResult."""
    try:
        return _run(_cancellable(cancel, call))
    except (KeyboardInterrupt, SystemExit, EnvError, AlgorithmError) as e:
        if isinstance(getattr(e, "partial", None), dict):
            e.partial = _run(e.partial)
        raise


class Problem:
    """A validated entropy-regularized LQC problem ``(A, B, Q, R, W, D0, gamma, tau)``.

    Dynamics ``x' = A x + B u + w`` with ``Cov w = W``, ``E x0 x0' = D0``; cost
    ``E sum_t gamma^t (x'Qx + u'Ru + tau log pi(u|x))`` of a policy ``u ~ N(-K x, Sigma)``.

    Parameters
    ----------
    A : array_like, n x n
        Dynamics.
    B : array_like, n x k
        Input matrix.
    Q : array_like, n x n
        State cost, symmetric positive semi-definite.
    R : array_like, k x k
        Action cost, symmetric positive definite.
    gamma : float
        Discount, ``0 < gamma < 1``.
    tau : float
        Entropy weight, ``tau > 0``.
    W : array_like, n x n, optional
        Noise covariance, positive semi-definite (default 0).
    D0 : array_like, n x n, optional
        ``E[x0 x0']``, positive definite (default I).

    Raises
    ------
    InvalidInputError
        A shape, symmetry, definiteness or range problem; the message names the matrix.

    Examples
    --------
    >>> import numpy as np, lqc
    >>> p = lqc.Problem([[0.9, 0.2], [0.0, 0.8]], [[0.0], [1.0]], np.eye(2), [[1.0]], 0.9, 0.5)
    >>> (p.n, p.k)
    (2, 1)
    """

    def __init__(self, A, B, Q, R, gamma, tau, *, W=None, D0=None):
        args = [_matrix(A, "A"), _matrix(B, "B"), _matrix(Q, "Q"), _matrix(R, "R")]
        W = None if W is None else _matrix(W, "W")
        D0 = None if D0 is None else _matrix(D0, "D0")
        self._p = _lqc.Problem(*args, _real(gamma, "gamma"), _real(tau, "tau"), W, D0)

    @classmethod
    def _wrap(cls, inner):
        self = cls.__new__(cls)
        self._p = inner
        return self

    @property
    def n(self) -> int:
        """The state dimension."""
        return self._p.n

    @property
    def k(self) -> int:
        """The action dimension."""
        return self._p.k

    @property
    def gamma(self) -> float:
        """The discount factor."""
        return self._p.gamma

    @property
    def tau(self) -> float:
        """The entropy weight."""
        return self._p.tau

    @property
    def A(self) -> np.ndarray:
        """The dynamics matrix (a copy)."""
        return self._p.A

    @property
    def B(self) -> np.ndarray:
        """The input matrix (a copy)."""
        return self._p.B

    @property
    def Q(self) -> np.ndarray:
        """The state cost (a copy)."""
        return self._p.Q

    @property
    def R(self) -> np.ndarray:
        """The action cost (a copy)."""
        return self._p.R

    @property
    def W(self) -> np.ndarray:
        """The noise covariance (a copy)."""
        return self._p.W

    @property
    def D0(self) -> np.ndarray:
        """``E[x0 x0']`` (a copy)."""
        return self._p.D0

    def solve(self, *, precision: str = "auto") -> Solution:
        """The optimum of Theorem 2.1.

        Parameters
        ----------
        precision : {"auto", "single", "double"}
            ``"auto"`` takes SDA's doublings and the Newton corrections in single
            precision first from 500 states on (the residual check stays in double
            precision; ``Solution.sda_precision`` says which path ran); ``"single"`` does
            so at any size; ``"double"`` uses double precision only.

        Returns
        -------
        Solution
            ``K* = gamma H^-1 B'PA``, ``Sigma* = tau/2 H^-1``, ``P``, ``q``, ``C*``, the
            Riccati residual (at most 1e-12) and ``rho(sqrt(gamma)(A - B K*))``.

        Raises
        ------
        NotStabilizableError
            No ``K`` makes ``rho(sqrt(gamma)(A - B K)) < 1``.
        LqcError
            The Riccati solution cannot reach its residual tolerance.

        Examples
        --------
        >>> import lqc
        >>> sol = lqc.generate(4, 2, seed=1).solve()
        >>> sol.riccati_residual < 1e-12 and sol.spectral_radius < 1
        True
        """
        return Solution(**self._p.solve(precision))

    def evaluate(self, K, Sigma) -> Evaluation:
        """The exact evaluation of the policy ``N(-K x, Sigma)``.

        Parameters
        ----------
        K : array_like, k x n
            The gain.
        Sigma : array_like, k x k
            The covariance, symmetric positive definite.

        Returns
        -------
        Evaluation
            Cost, ``P_K``, ``q``, ``S``, both gradients and the spectral radius.

        Raises
        ------
        NotStabilizingError
            ``rho(sqrt(gamma)(A - B K)) >= 1`` (its ``.spectral_radius`` says by how much).
        InvalidInputError
            A shape or definiteness problem.

        Examples
        --------
        >>> import lqc
        >>> p = lqc.generate(4, 2, seed=1)
        >>> opt = p.solve()
        >>> ev = p.evaluate(opt.K, opt.Sigma)
        >>> abs(ev.cost - opt.cost) < 1e-9 * abs(opt.cost)
        True
        """
        return Evaluation(**self._p.evaluate(_matrix(K, "K"), _matrix(Sigma, "Sigma")))

    def train(self, algorithm, *, iterations=None, tolerance=None, eta1=None, eta2=None, step=None, sigma=None,
              K0=None, Sigma0=None, threads=None, anneal=False, cancel=None) -> TrainResult:
        """Learn with the model: RPG, IPO or Gauss-Newton, every iterate evaluated exactly.

        Parameters
        ----------
        algorithm : {"rpg", "ipo", "gauss-newton"}
            Regularized policy gradient (eq. RPG), iterative policy optimization (eq. IPO)
            or Gauss-Newton with ``Sigma = sigma I`` fixed (eq. 7.1).
        iterations : int, optional
            Largest number of updates (default 100).
        tolerance : float, optional
            Stop at normalized error ``(C - C*)/|C*| <= tolerance``.
        eta1, eta2 : float, optional
            RPG's constant step sizes (both or neither).
        step : {"theorem", "lemma", "backtracking"}, optional
            RPG's step-size rule (default Lemma 4.3's).
        sigma : float, optional
            Gauss-Newton's fixed covariance scale (default 1).
        K0, Sigma0 : array_like, optional
            The initial policy (default the paper's ``K0 = 0.01``, ``Sigma0 = I``).
        threads : int, optional
            Worker threads (default ``LQC_THREADS``, else every core); results do not
            depend on it.
        anneal : bool
            Start from any ``K0``: if it is not stabilizing, stages of smaller discount run
            first (discount annealing, as ``lqc train --anneal``); ``stages`` lists them.

        Returns
        -------
        TrainResult
            The history, the last policy and the stop.

        Raises
        ------
        NotStabilizingError
            ``K0`` is not stabilizing (and ``anneal`` is off).
        InvalidInputError
            A bad setting or shape.
        KeyboardInterrupt
            Ctrl-C stopped this call (only this one); ``.partial`` is the run so far.

        Examples
        --------
        >>> import lqc
        >>> run = lqc.generate(5, 2, seed=3).train("ipo", iterations=10)
        >>> run.stop.reason, bool(run.normalized_errors[-1] < 1e-10)
        ('max_iterations', True)
        """
        K0 = None if K0 is None else _matrix(K0, "K0")
        Sigma0 = None if Sigma0 is None else _matrix(Sigma0, "Sigma0")
        iterations, threads = _opt_integer(iterations, "iterations"), _opt_integer(threads, "threads", 1)
        tolerance, eta1, eta2 = _opt_real(tolerance, "tolerance"), _opt_real(eta1, "eta1"), _opt_real(eta2, "eta2")
        sigma = _opt_real(sigma, "sigma")
        return _with_partial(lambda: self._p.train(algorithm, iterations, tolerance, eta1, eta2, step, sigma, K0, Sigma0,
                                                   threads, bool(anneal)), cancel)

    def transfer(self, target: "Problem", *, iterations=None, threads=None, cancel=None) -> TrainResult:
        """Transfer learning (Section 6): IPO on ``target`` from this problem's optimum.

        Parameters
        ----------
        target : Problem
            The same problem with other ``A, B``.
        iterations : int, optional
            IPO updates (default 10).
        threads : int, optional
            Worker threads.

        Returns
        -------
        TrainResult
            The run on the target; ``transfer`` holds Theorem 6.1's threshold, the
            distance ``||A - A'|| + ||B - B'||`` and whether it is satisfied.

        Raises
        ------
        InvalidInputError
            The problems differ in more than ``A, B``.

        Examples
        --------
        >>> import lqc, numpy as np
        >>> p = lqc.generate(4, 2, seed=1)
        >>> q = lqc.Problem(p.A + 1e-4, p.B, p.Q, p.R, p.gamma, p.tau, W=p.W, D0=p.D0)
        >>> run = p.transfer(q, iterations=4)
        >>> bool(abs(run.normalized_errors[-1]) < 1e-10), run.transfer.distance > 0
        (True, True)
        """
        if not isinstance(target, Problem):
            raise InvalidInputError(f"target must be an lqc.Problem, got {type(target).__name__}")
        iterations, threads = _opt_integer(iterations, "iterations"), _opt_integer(threads, "threads", 1)
        return _with_partial(lambda: self._p.transfer(target._p, iterations, threads), cancel)

    def bounds(self) -> Bounds:
        """The theory's constants at the paper's initial policy.

        Returns
        -------
        Bounds
            Theorem 4.1's constants and steps, Lemma 4.3's steps, Theorem 5.1's rate,
            Theorem 5.3's region and the initial gap ``C(K0, Sigma0) - C*``.

        Examples
        --------
        >>> import lqc
        >>> b = lqc.generate(4, 2, seed=1).bounds()
        >>> 0 < b.theorem_5_1_rate < 1 and b.lemma_4_3.eta1 > 0
        True
        """
        d = self._p.bounds()
        return Bounds(Theorem41(**d["theorem_4_1"]), Lemma43(**d["lemma_4_3"]), d["theorem_5_1_rate"],
                      Theorem53(**d["theorem_5_3"]), d["initial_gap"])

    def model_free(self, algorithm, *, iterations=None, rollouts=None, horizon=None, seed=0, threads=None,
                   anneal=False, K0=None, Sigma0=None, cancel=None, **settings) -> TrainResult:
        """Learn from this problem's simulator only (the errors are still exact).

        The same as ``lqc.model_free(lqc.Simulator(self), self.gamma, self.tau, algorithm,
        reference=self, ...)``; see :func:`lqc.model_free` for the parameters.

        Parameters
        ----------
        algorithm : {"rpg", "ipo", "ce"}
            Model-free RPG (Algorithm 1's or a critic's gradient), IPO (LSTD-Q) or
            certainty equivalence.
        iterations, rollouts, horizon, seed, threads, anneal, K0, Sigma0, **settings
            As for :func:`lqc.model_free`.

        Returns
        -------
        TrainResult

        Raises
        ------
        InvalidInputError
            A bad setting.

        Examples
        --------
        >>> import lqc
        >>> run = lqc.generate(3, 2, seed=1).model_free("ipo", iterations=3, rollouts=200)
        >>> bool(run.samples[-1] > 0)
        True
        """
        return model_free(Simulator(self), self.gamma, self.tau, algorithm, iterations=iterations, rollouts=rollouts,
                          horizon=horizon, seed=seed, reference=self, threads=threads, anneal=anneal, K0=K0,
                          Sigma0=Sigma0, cancel=cancel, **settings)

    @classmethod
    def from_statespace(cls, sys, Q, R, *, gamma, tau, W=None, D0=None, dt=None) -> "Problem":
        """The problem of a python-control ``StateSpace`` (any object with ``A``, ``B``,
        ``C``, ``D`` and ``dt``) with full state feedback.

        A continuous-time system (``sys.dt == 0``) is held over steps of ``dt`` (the
        zero-order hold: ``[[A, B], [0, I]] = expm(dt [[A_c, B_c], [0, 0]])``, as SciPy's
        ``cont2discrete(method="zoh")``), and ``dt`` is then required; a discrete-time one
        keeps its own step (``dt`` must then be ``None`` or equal to ``sys.dt``).

        Parameters
        ----------
        sys : control.StateSpace
            Its outputs must be the state (``C = I``, ``D = 0``): output feedback is not
            supported.
        Q, R : array_like
            State and action costs.
        gamma, tau : float
            Discount and entropy weight.
        W, D0 : array_like, optional
            Noise covariance (default 0) and ``E[x0 x0']`` (default I).
        dt : float, optional
            The step of a continuous-time system's hold.

        Returns
        -------
        Problem

        Raises
        ------
        InvalidInputError
            Outputs that are not the state, a feedthrough ``D``, a missing or mismatched
            ``dt``; or a bad ``Q``, ``R``, ``W``, ``D0``, ``gamma``, ``tau``.

        Examples
        --------
        >>> import control, numpy as np, lqc
        >>> sys = control.ss([[0, 1], [0, 0]], [[0], [1]], np.eye(2), np.zeros((2, 1)))
        >>> p = lqc.Problem.from_statespace(sys, np.eye(2), [[1.0]], gamma=0.99, tau=0.1, dt=0.1)
        >>> np.round(p.A, 3).tolist(), np.round(p.B, 3).tolist()
        ([[1.0, 0.1], [0.0, 1.0]], [[0.005], [0.1]])
        """
        for attr in ("A", "B", "C", "D", "dt"):
            if not hasattr(sys, attr):
                raise InvalidInputError(f"sys must be a state-space system (python-control's StateSpace): it has no {attr}")
        A, B = _matrix(sys.A, "sys.A"), _matrix(sys.B, "sys.B")
        C, D = _matrix(sys.C, "sys.C"), _matrix(sys.D, "sys.D")
        n = A.shape[0]
        if A.shape != (n, n) or B.shape[0] != n:
            raise InvalidInputError(f"sys.A is {A.shape[0]}x{A.shape[1]} and sys.B {B.shape[0]}x{B.shape[1]}: "
                                    "A must be square with as many rows as B")
        if C.shape != (n, n) or not np.array_equal(C, np.eye(n)):
            raise InvalidInputError(f"sys.C is {C.shape[0]}x{C.shape[1]}, not the {n}x{n} identity: the outputs must be "
                                    "the state (output feedback is not supported; give the full-state model)")
        if np.any(D != 0):
            raise InvalidInputError("sys.D is not zero: a feedthrough from the action to the output is not supported "
                                    "(the outputs must be the state)")
        sys_dt = sys.dt
        if sys_dt is None or sys_dt is True:
            raise InvalidInputError(f"sys.dt = {sys_dt!r}: a discrete-time system needs its step (a number) here")
        if sys_dt == 0:
            if dt is None:
                raise InvalidInputError("sys is continuous-time (sys.dt = 0): give dt=, the step of its zero-order hold")
            dt = _real(dt, "dt")
            if not (dt > 0 and np.isfinite(dt)):
                raise InvalidInputError(f"dt = {dt!r}: must be positive and finite")
            A, B = _lqc.zero_order_hold(A, B, dt)
        elif dt is not None and float(dt) != float(sys_dt):
            raise InvalidInputError(f"dt = {dt!r} but sys is discrete-time with dt = {sys_dt!r}: give no dt (or its own)")
        return cls(A, B, Q, R, gamma, tau, W=W, D0=D0)

    def to_statespace(self, K, dt=True):
        """The closed loop of the policy ``u = -K x + v`` as a python-control
        ``StateSpace``: ``x' = (A - B K) x + B v``, outputs the state (``C = I``, ``D =
        0``), discrete time with step ``dt`` (``True``: unspecified).

        Parameters
        ----------
        K : array_like, k x n
            The policy's gain.
        dt : float or True
            The step of the system (``True``: discrete time, step unspecified).

        Returns
        -------
        control.StateSpace

        Raises
        ------
        InvalidInputError
            ``K`` not ``k x n``, or python-control not installed.

        Examples
        --------
        >>> import lqc
        >>> p = lqc.plant("dean2019")
        >>> cl = p.to_statespace(p.solve().K)
        >>> bool(max(abs(cl.poles())) < 1)
        True
        """
        try:
            import control
        except ImportError as e:
            raise InvalidInputError("to_statespace needs python-control: pip install control") from e
        K = _matrix(K, "K")
        if K.shape != (self.k, self.n):
            raise InvalidInputError(f"K is {K.shape[0]}x{K.shape[1]}, expected {self.k}x{self.n} (k x n)")
        A, B = self.A, self.B
        return control.ss(A - B @ K, B, np.eye(self.n), np.zeros((self.n, self.k)), dt)

    def __reduce__(self):
        """Pickling (and copy.deepcopy, which gymnasium.make applies to its kwargs): by value."""
        return (_rebuild, (self.A, self.B, self.Q, self.R, self.gamma, self.tau, self.W, self.D0))

    def __repr__(self):
        return f"lqc.Problem(n={self.n}, k={self.k}, gamma={self.gamma}, tau={self.tau})"


def _rebuild(A, B, Q, R, gamma, tau, W, D0):
    """Unpickle a Problem."""
    return Problem(A, B, Q, R, gamma, tau, W=W, D0=D0)


class Simulator:
    """The Rust simulator of a problem, with the batched protocol.

    ``x' = A x + B u + w``, ``w ~ N(0, W)``, ``x0 ~ N(0, D0)``, stage cost
    ``x'Qx + u'Ru``; rows are rollouts. Given to :func:`lqc.model_free` it runs on the
    core's fast engine (no Python call a step).

    Parameters
    ----------
    problem : Problem
        The system to simulate.

    Examples
    --------
    >>> import lqc, numpy as np
    >>> sim = lqc.Simulator(lqc.generate(3, 2, seed=1))
    >>> X = sim.reset(5, seed=0)
    >>> X_next, costs = sim.step(X, np.zeros((5, 2)))
    >>> X_next.shape, costs.shape
    ((5, 3), (5,))
    """

    def __init__(self, problem: "Problem"):
        self._s = _lqc.Simulator(problem._p)

    @property
    def state_dim(self) -> int:
        """n."""
        return self._s.state_dim

    @property
    def action_dim(self) -> int:
        """k."""
        return self._s.action_dim

    @property
    def samples(self) -> int:
        """State-steps simulated so far."""
        return self._s.samples

    def reset(self, m, seed) -> np.ndarray:
        """Start ``m`` rollouts.

        Parameters
        ----------
        m : int
            Rollouts.
        seed : int
            Seed of the initial states and of the noise of the steps that follow.

        Returns
        -------
        numpy.ndarray
            The initial states, m x n.
        """
        return self._s.reset(_integer(m, "m"), _integer(seed, "seed"))

    def step(self, X, U):
        """One step of every rollout.

        Parameters
        ----------
        X : array_like, m x n
            States.
        U : array_like, m x k
            Actions.

        Returns
        -------
        X_next : numpy.ndarray
            Next states, m x n.
        costs : numpy.ndarray
            Stage costs ``x'Qx + u'Ru``, (m,).
        """
        return self._s.step(_matrix(X, "X"), _matrix(U, "U"))

    def __repr__(self):
        return repr(self._s)


def algorithms() -> list:
    """The library's learners, each setting with its default and doc (the registry every
    front end reads: ``lqc algorithms --json`` prints the same).

    Returns
    -------
    list of dict
        ``[{"name", "kind": "exact" | "model-free", "summary", "settings": {KEY:
        {"default", "doc"}}}]``; a model-free learner's short name (``lqc.model_free``'s
        ``algorithm``) is its name without ``model-free-``.

    Examples
    --------
    >>> import lqc
    >>> [a["name"] for a in lqc.algorithms() if a["kind"] == "model-free"][:2]
    ['model-free-rpg', 'model-free-ipo']
    >>> lqc.algorithms()[0]["settings"]["step"]["default"]
    'lemma'
    """
    import json
    return json.loads(_lqc.algorithms_json())


def plants() -> list:
    """The named plants from the literature, each at its default parameters (``lqc plants
    --json`` prints the same).

    Returns
    -------
    list of dict
        ``[{"name", "title", "n", "k", "rho" (open-loop rho(A)), "source", "reference"
        (a DOI, ISBN or report number), "conventions", "states", "inputs", "problem":
        {"A", "B", "Q", "R", "W", "D0", "gamma", "tau"}, "continuous": {"A", "B", "dt"} or
        None, "params": {KEY: {"default", "min", "max", "integer", "doc"}}}]``, matrices
        as numpy arrays.

    Examples
    --------
    >>> import lqc
    >>> [p["name"] for p in lqc.plants()][:3]
    ['batch_reactor', 'boeing747', 'cartpole']
    """
    import json
    out = json.loads(_lqc.plants_json())
    for p in out:
        p["problem"] = {k: (np.array(v) if isinstance(v, list) else v) for k, v in p["problem"].items()}
        if p["continuous"] is not None:
            p["continuous"] = {k: (np.array(v) if isinstance(v, list) else v) for k, v in p["continuous"].items()}
    return out


def plant(name, **params) -> Problem:
    """A named plant from the literature as a problem (``lqc.plants()`` lists them).

    Parameters
    ----------
    name : str
        The plant, e.g. ``"cartpole"``, ``"dean2019"``, ``"heat"``.
    **params : float
        Its parameters: ``gamma`` and ``tau`` for every plant, ``dt`` for a continuous one,
        a family's own (``heat``: ``N``, ``k``, ``alpha``, ``c``; ``mass_spring``: ``N``).

    Returns
    -------
    Problem

    Raises
    ------
    InvalidInputError
        An unknown name (the message lists the plants), an unknown parameter (it lists the
        plant's), or a value out of its range (it names the plant, the key and the range).

    Examples
    --------
    >>> import lqc
    >>> p = lqc.plant("heat", N=50, k=5)
    >>> (p.n, p.k)
    (50, 5)
    """
    if not isinstance(name, str):
        raise InvalidInputError(f"name must be a plant's name (a str), got {type(name).__name__}")
    values = [(str(k), _real(v, k)) for k, v in params.items()]
    return Problem._wrap(_lqc.plant(name, values))


def model_free(env, gamma, tau, algorithm="ipo", *, iterations=None, rollouts=None, horizon=None, seed=0,
               reference=None, threads=None, anneal=False, K0=None, Sigma0=None, cancel=None,
               **settings) -> TrainResult:
    """Learn a Gaussian policy ``N(-K x, Sigma)`` on any environment, without a model.

    Parameters
    ----------
    env : object
        One of: an object with the batched protocol (attributes ``state_dim`` (n) and
        ``action_dim`` (k); ``reset(m, seed) -> X`` (m x n); ``step(X, U) -> (X_next,
        costs)`` with ``U`` m x k and ``costs`` (m,) the stage cost; optionally
        ``batch_size`` and a third item of ``step``, ``terminated``); a
        ``gymnasium.vector.VectorEnv`` with Box spaces (reward = -cost); or
        :class:`lqc.Simulator`. The core calls ``env.step`` once per batched step, with
        the GIL held only for the call.
    gamma, tau : float
        The objective ``E sum_t gamma^t (c(x_t, u_t) + tau log pi(u_t|x_t))``.
    algorithm : str or object
        A model-free learner of the registry by its short name (:func:`lqc.algorithms`):
        ``"ipo"`` (LSTD-Q, eq. IPO), ``"rpg"`` (eq. RPG with Algorithm 1's zeroth-order
        gradients, or ``gradient="critic"``), ``"ce"`` (certainty equivalence: least
        squares for ``A, B, Q, R, W`` from every transition so far, then Theorem 2.1 on the
        estimate) or ``"reinforce"`` (likelihood-ratio gradients with a baseline). Or your
        own learner: any object with ``update(self, policy, sample)`` returning the next
        :class:`lqc.Policy` (or a pair ``(K, Sigma)``), where ``sample(K, Sigma, rollouts,
        horizon)`` rolls ``env`` out and returns :class:`lqc.Transitions`; the driver
        records it as it records the library's learners (state-steps, exact errors with a
        ``reference``, stop reasons, Ctrl-C with ``.partial``). It takes no ``rollouts``,
        ``horizon`` or keyword settings: it chooses its own batches.
    iterations : int, optional
        Updates (default: the learner's, as ``lqc model-free``).
    rollouts : int, optional
        Fresh rollouts an update (default: the learner's; IPO on the replayed critic and
        certainty equivalence 2, on-policy IPO and zeroth-order RPG 1000; RPG from the
        critic takes ``critic_rollouts``). On an environment with a fixed batch size the
        learners that keep every transition (IPO's replayed critic, certainty
        equivalence) keep whole batches.
    horizon : int, optional
        Rollout length (default: the smallest ``l`` with ``gamma^l <= 1e-3``, at most 200).
    seed : int
        Master seed; every random draw derives from it.
    reference : Problem, optional
        The problem behind ``env``, when known: the errors are then exact (otherwise NaN,
        and ``estimated_costs`` is the record).
    threads : int, optional
        Worker threads.
    anneal : bool
        Start from a ``K0`` that is not stabilizing: stages of smaller discount first,
        each raised by a rollout test of cost growth.
    K0, Sigma0 : array_like, optional
        The initial policy (default ``K0 = 0.01``, ``Sigma0 = I``).
    cancel : lqc.Cancel, optional
        A token whose ``cancel()``, from any thread, stops this call as Ctrl-C does (Ctrl-C
        reaches only the main thread's call).
    **settings
        The learner's other settings by name: IPO's ``critic`` (``"replayed"``, the
        default: LSTD-Q over every transition so far, or ``"on-policy"``), ``warmup``,
        ``forget``, ``explore`` (the rollouts' covariance as a multiple of ``Sigma``,
        default 8; 1 in an annealed run); RPG's ``radius``, ``eta1``, ``eta2``, ``smoothing``, ``entropy``,
        ``decay_after``, ``step_scale``, ``sigma_halvings``, ``gradient``
        (``"zeroth-order"`` or ``"critic"``), ``critic_rollouts``, ``critic_warmup``,
        ``critic_forget``, ``critic_every``, ``critic_explore``. An unknown key, or one of another
        estimator, is an ``InvalidInputError`` that lists the known ones.

    Returns
    -------
    TrainResult
        With ``samples``, ``estimated_costs`` and the ``settings`` in force.

    Raises
    ------
    EnvError
        ``env`` failed (its exception is the ``__cause__``; ``.iteration``; ``.partial``
        is the run so far).
    AlgorithmError
        Your learner's ``update`` raised or returned what is not a policy of the
        environment's sizes (its exception is the ``__cause__``; ``.iteration``;
        ``.partial`` is the run so far).
    InvalidInputError
        A bad setting, or an environment that is not one of the above.
    KeyboardInterrupt
        Ctrl-C stopped this call; ``.partial`` is the run so far.

    Examples
    --------
    >>> import lqc
    >>> p = lqc.generate(3, 2, seed=1)
    >>> run = lqc.model_free(lqc.Simulator(p), p.gamma, p.tau, "ipo", iterations=4, reference=p)
    >>> bool(abs(run.normalized_errors[-1]) < 1e-2)
    True
    """
    gamma, tau = _real(gamma, "gamma"), _real(tau, "tau")
    iterations, rollouts = _opt_integer(iterations, "iterations"), _opt_integer(rollouts, "rollouts")
    horizon, threads = _opt_integer(horizon, "horizon"), _opt_integer(threads, "threads", 1)
    if reference is not None and not isinstance(reference, Problem):
        raise InvalidInputError(f"reference must be an lqc.Problem, got {type(reference).__name__}")
    if not isinstance(env, Simulator):
        env = _batched(env, gamma, horizon)
    else:
        env = env._s
    ref = None if reference is None else reference._p
    K0 = None if K0 is None else _matrix(K0, "K0")
    Sigma0 = None if Sigma0 is None else _matrix(Sigma0, "Sigma0")
    return _with_partial(lambda: _lqc.model_free(env, gamma, tau, algorithm, iterations, rollouts, horizon,
                                                 _integer(seed, "seed"), ref, threads, bool(anneal), K0, Sigma0, **settings),
                         cancel)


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


def generate(n, k, *, seed=0, gamma=0.9, tau=None) -> Problem:
    """A random problem in the paper's setup (Section 7), as ``lqc generate``.

    Parameters
    ----------
    n, k : int
        State and action dimensions.
    seed : int
        The generator's seed.
    gamma : float
        Discount (default 0.9).
    tau : float, optional
        Entropy weight (default ``sigma_min(R)``).

    Returns
    -------
    Problem

    Raises
    ------
    InvalidInputError
        A bad size or value.

    Examples
    --------
    >>> import lqc
    >>> lqc.generate(4, 2, seed=1)
    lqc.Problem(n=4, k=2, gamma=0.9, tau=...)
    """
    return Problem._wrap(_lqc.generate(_integer(n, "n"), _integer(k, "k"), _integer(seed, "seed"), float(gamma), tau))
