"""A score for any agent: its entropy-regularized cost on a problem's true dynamics, by Monte
Carlo with the optimal policy as a control variate, against the exact optimum."""
import math
import warnings
from dataclasses import dataclass

import numpy as np

from ._errors import InvalidInputError, NotStabilizingError

__all__ = ["Score", "score"]

#: Rollouts are long enough that the discounted tail after them is below this fraction of
#: the per-step cost scale: ``gamma^horizon <= TAIL``.
TAIL = 1e-8

#: The most steps a rollout of ``lqc.score`` takes; a discount whose default horizon
#: (``gamma^horizon <= TAIL``) needs more is refused with the count it needs.
MAX_HORIZON = 100_000

#: Steps from which the closed loop's growth is judged: over the horizon's second half, the
#: discounted second moment ``gamma^t mean |x_t|^2`` of a stabilizing agent decays; one that
#: grows means ``rho(sqrt(gamma) (A - B K)) >= 1`` for a linear agent, an infinite cost.
MIN_GROWTH_STEPS = 20


@dataclass(frozen=True)
class Score:
    """An agent's score on a problem.

    Attributes
    ----------
    normalized_error : float
        ``(C(agent) - C*)/|C*|``, estimated.
    ci95 : float
        Half-width of its 95% confidence interval.
    cost : float
        ``C(agent)``, estimated: ``C*`` (exact) plus the mean paired difference.
    cost_ci95 : float
        Half-width of the cost's 95% interval.
    optimal_cost : float
        ``C*`` (Theorem 2.1, exact).
    rollouts : int
        Rollouts simulated.
    horizon : int
        Steps a rollout.
    """
    normalized_error: float
    ci95: float
    cost: float
    cost_ci95: float
    optimal_cost: float
    rollouts: int
    horizon: int


def _sqrt_psd(W):
    w, V = np.linalg.eigh((W + W.T) / 2)
    return (V * np.sqrt(np.clip(w, 0.0, None))) @ V.T


def _real_output(v, shape, name, t):
    """What ``policy(X)`` returned as ``name``: a real (not complex, not boolean) array of
    exactly ``shape``, never reshaped."""
    a = np.asarray(v)
    if a.dtype.kind not in "fiu" or a.shape != shape:
        raise InvalidInputError(f"policy(X) returned {name} of shape {a.shape} and dtype {a.dtype} at step {t}; "
                                f"expected a real array of shape {shape}")
    return a.astype(np.float64)


def _check_growth(moments):
    """Refuse a closed loop whose discounted second moment grows over the horizon's second
    half (see ``MIN_GROWTH_STEPS``)."""
    h = len(moments)
    if h < MIN_GROWTH_STEPS:
        return
    mid, end = moments[h // 2], moments[-1]
    if mid > 0 and end >= mid:
        rate = (end / mid) ** (1.0 / (h - 1 - h // 2))
        raise NotStabilizingError(
            f"the agent's closed loop diverges: gamma^t mean |x_t|^2 grows by {rate:.4g}x a step over steps "
            f"{h // 2}-{h - 1} ({mid:.3g} to {end:.3g}; a stabilizing agent's decays): its cost is infinite",
            float("nan"))


def _gaussian_agent(policy, seed):
    """``N(-K x, Sigma)`` as an agent ``X -> (U, log_prob)``, drawing from its own stream."""
    K = np.asarray(policy.K, dtype=np.float64)
    Sigma = np.asarray(policy.Sigma, dtype=np.float64)
    try:
        L = np.linalg.cholesky(Sigma)
    except np.linalg.LinAlgError:
        raise InvalidInputError("the policy's Sigma is not positive definite") from None
    k = K.shape[0]
    logdet = float(np.linalg.slogdet(Sigma)[1])
    rng = np.random.default_rng([int(seed), 1])

    def agent(X):
        Z = rng.standard_normal((X.shape[0], k))
        return -X @ K.T + Z @ L.T, -0.5 * (k * math.log(2 * math.pi) + logdet + (Z * Z).sum(axis=1))

    return agent


def score(policy, problem, *, rollouts=1000, horizon=None, seed=0, cancel=None) -> Score:
    """Score any agent on ``problem``'s true dynamics against the exact optimum.

    Runs ``rollouts`` rollouts of the agent and, from the same initial states and with the
    same process noise, of the optimal policy (Theorem 2.1). The agent's discounted soft
    cost ``sum_t gamma^t (x'Qx + u'Ru + tau log pi(u|x))`` minus the optimal policy's, per
    rollout, has a small variance when the agent is near the optimum (the control
    variate): the estimate is ``C* + mean(difference)`` with ``C*`` exact, so the interval
    shrinks with the gap.

    Parameters
    ----------
    policy : callable or lqc.Policy
        ``policy(X) -> (U, log_prob)``: a batch of states ``X`` (m x n) to actions ``U``
        (m x k) and their log-densities ``log pi(u|x)`` (m,). Anything: an SB3 model, a
        torch network, a linear-Gaussian rule. An :class:`lqc.Policy` (a learner's result,
        ``run.policy``) is its own Gaussian ``N(-K x, Sigma)``, its actions drawn from a
        stream of ``seed`` apart from the optimal policy's.
    problem : lqc.Problem
        The true system and cost.
    rollouts : int
        Rollouts (default 1000).
    horizon : int, optional
        Steps a rollout (default: the smallest with ``gamma^horizon <= 1e-8``, so that the
        discounted tail is far below the interval; at most ``MAX_HORIZON`` = 100 000). A
        horizon with ``gamma^horizon > 1e-8`` gives a warning: the tail beyond it is not
        in the score.
    seed : int
        Seed of the initial states, the process noise and the optimal policy's actions.
    cancel : lqc.Cancel, optional
        A token whose ``cancel()``, from any thread, stops the scoring at its next step
        with ``KeyboardInterrupt``.

    Returns
    -------
    Score

    Raises
    ------
    InvalidInputError
        A bad argument (a discount whose default horizon would exceed ``MAX_HORIZON``
        among them), or a policy that returns actions that are not a real ``(m, k)``
        array, log-densities that are not a real ``(m,)`` array, or non-finite values.
    NotStabilizingError
        The agent's closed loop diverges: its states grow without bound, or the
        discounted second moment ``gamma^t mean |x_t|^2`` grows over the horizon's second
        half (it decays for a stabilizing agent). Its cost is infinite;
        ``.spectral_radius`` is NaN (a black-box agent has none to report).

    Examples
    --------
    >>> import lqc, numpy as np
    >>> p = lqc.generate(3, 2, seed=1)
    >>> opt = p.solve()
    >>> L = np.linalg.cholesky(opt.Sigma)
    >>> rng = np.random.default_rng(5)
    >>> def agent(X):
    ...     Z = rng.standard_normal((X.shape[0], 2))
    ...     logp = -0.5 * (2 * np.log(2 * np.pi) + np.log(np.linalg.det(opt.Sigma)) + (Z * Z).sum(1))
    ...     return -X @ opt.K.T + Z @ L.T, logp
    >>> s = lqc.score(agent, p, rollouts=400)
    >>> bool(abs(s.normalized_error) <= 3 * s.ci95)
    True
    """
    from . import Policy, Problem
    from . import _integer  # type: ignore[attr-defined]  # a private helper of the package, no stub
    if not isinstance(problem, Problem):
        raise InvalidInputError(f"problem must be an lqc.Problem, got {type(problem).__name__}")
    m, seed = _integer(rollouts, "rollouts", 2), _integer(seed, "seed")
    if isinstance(policy, Policy):
        policy = _gaussian_agent(policy, seed)
    if not callable(policy):
        raise InvalidInputError(f"policy must be a callable X -> (U, log_prob) or an lqc.Policy, "
                                f"got {type(policy).__name__}")
    gamma, tau, n, k = problem.gamma, problem.tau, problem.n, problem.k
    if horizon is None:
        need = math.ceil(math.log(TAIL) / math.log(gamma))
        if need > MAX_HORIZON:
            raise InvalidInputError(f"gamma = {gamma!r}: the default horizon (gamma^h <= {TAIL:g}) is {need:.3g} "
                                    f"steps, more than the {MAX_HORIZON} lqc.score simulates; give horizon= "
                                    f"(the tail gamma^h beyond it is then not in the score)")
        horizon = int(need)
    else:
        horizon = _integer(horizon, "horizon", 1)
        if horizon > MAX_HORIZON:
            raise InvalidInputError(f"horizon = {horizon}: more than the {MAX_HORIZON} steps lqc.score simulates")
        if gamma ** horizon > TAIL:
            warnings.warn(f"lqc.score: horizon = {horizon} leaves gamma^h = {gamma ** horizon:.3g} > {TAIL:g}: the "
                          f"discounted tail beyond it is not in the score", stacklevel=2)
    opt = problem.solve()
    A, B, Q, R = problem.A, problem.B, problem.Q, problem.R
    W_sqrt, D0_chol = _sqrt_psd(problem.W), np.linalg.cholesky(problem.D0)
    L_opt = np.linalg.cholesky(opt.Sigma)
    logdet_opt = float(np.linalg.slogdet(opt.Sigma)[1])
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((m, n)) @ D0_chol.T
    Xo = X.copy()
    diff = np.zeros(m)
    disc = 1.0
    from . import Cancel
    if cancel is not None and not isinstance(cancel, Cancel):
        raise InvalidInputError(f"cancel must be an lqc.Cancel, got {type(cancel).__name__}")
    moments = np.zeros(horizon)
    for t in range(horizon):
        if cancel is not None and cancel.cancelled:
            raise KeyboardInterrupt(f"lqc.score cancelled by its lqc.Cancel at step {t}")
        out = policy(X.copy())
        if not (isinstance(out, tuple) and len(out) == 2):
            raise InvalidInputError("policy(X) must return a pair (U, log_prob)")
        U, logp = _real_output(out[0], (m, k), "U", t), _real_output(out[1], (m,), "log_prob", t)
        if not (np.isfinite(U).all() and np.isfinite(logp).all()):
            raise InvalidInputError(f"policy(X) returned a non-finite action or log-density at step {t}")
        Z = rng.standard_normal((m, k))
        Uo = -Xo @ opt.K.T + Z @ L_opt.T
        logp_o = -0.5 * (k * math.log(2 * math.pi) + logdet_opt + (Z * Z).sum(axis=1))
        c = np.einsum("ij,jk,ik->i", X, Q, X) + np.einsum("ij,jk,ik->i", U, R, U) + tau * logp
        co = np.einsum("ij,jk,ik->i", Xo, Q, Xo) + np.einsum("ij,jk,ik->i", Uo, R, Uo) + tau * logp_o
        diff += disc * (c - co)
        w = rng.standard_normal((m, n)) @ W_sqrt.T
        X = X @ A.T + U @ B.T + w
        Xo = Xo @ A.T + Uo @ B.T + w
        disc *= gamma
        if not np.isfinite(X).all():
            raise NotStabilizingError(f"the agent's states diverged (beyond floating point) at step {t}: it does not "
                                      f"stabilize the system, its cost is infinite", float("nan"))
        moments[t] = disc * float(np.mean(np.einsum("ij,ij->i", X, X)))
    _check_growth(moments)
    mean = float(diff.mean())
    half = 1.96 * float(diff.std(ddof=1)) / math.sqrt(m)
    scale = abs(opt.cost)
    return Score(normalized_error=mean / scale, ci95=half / scale, cost=opt.cost + mean, cost_ci95=half,
                 optimal_cost=opt.cost, rollouts=m, horizon=horizon)
