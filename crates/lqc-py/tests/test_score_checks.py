"""lqc.score takes checked inputs as the rest of the API does ("Reliability IV", cases 11-14):
actions must be a real (m, k) array (never reshaped), a diverging closed loop is
NotStabilizingError, the horizon is bounded and a short one warned about, and seed,
rollouts and horizon are integers as everywhere else."""
import math
import warnings

import numpy as np
import pytest

import lqc


def _optimal(p, seed=7):
    o = p.solve()
    L, ld, k = np.linalg.cholesky(o.Sigma), np.linalg.slogdet(o.Sigma)[1], p.k
    rng = np.random.default_rng(seed)

    def agent(X):
        Z = rng.standard_normal((X.shape[0], k))
        return -X @ o.K.T + Z @ L.T, -0.5 * (k * math.log(2 * math.pi) + ld + (Z * Z).sum(1))

    return agent


def test_actions_must_be_a_real_m_by_k_array():
    p = lqc.generate(3, 2, seed=1)
    agent = _optimal(p)
    assert abs(lqc.score(agent, p, rollouts=200).normalized_error) < 0.05
    for bad, what in [(lambda u: u.T.copy(), r"shape \(2, 200\)"), (lambda u: u + 1j, "complex"),
                      (lambda u: u > 0, "bool"), (lambda u: u.reshape(-1), r"shape \(400,\)")]:
        def wrapped(X, bad=bad):
            u, logp = agent(X)
            return bad(u), logp
        with pytest.raises(lqc.InvalidInputError, match=f"U .*{what}.*expected a real array of shape \\(200, 2\\)"):
            lqc.score(wrapped, p, rollouts=200)


def test_a_diverging_closed_loop_is_not_stabilizing_not_a_finite_score():
    g = 0.9
    p = lqc.Problem(np.array([[1.02 / math.sqrt(g)]]), np.eye(1), np.eye(1), np.eye(1), gamma=g, tau=1.0)
    S = p.solve().Sigma[0, 0]
    with pytest.raises(lqc.NotStabilizingError):
        p.evaluate(np.zeros((1, 1)), np.array([[S]]))
    rng = np.random.default_rng(3)

    def open_loop(X):
        Z = rng.standard_normal((X.shape[0], 1))
        return Z * math.sqrt(S), -0.5 * (math.log(2 * math.pi * S) + (Z * Z).sum(1))

    with pytest.raises(lqc.NotStabilizingError, match="diverges") as e:
        lqc.score(open_loop, p, rollouts=1000)
    assert math.isnan(e.value.spectral_radius)
    # The same system with the optimal gain is scored, near 0.
    s = lqc.score(_optimal(p), p, rollouts=500)
    assert abs(s.normalized_error) <= 4 * s.ci95 + 1e-12


def test_the_horizon_is_bounded_and_a_short_one_is_warned_about():
    p = lqc.Problem(np.eye(1) * 0.5, np.eye(1), np.eye(1), np.eye(1), gamma=0.9999999999999999, tau=1.0)
    zero = lambda X: (np.zeros((X.shape[0], 1)), np.zeros(X.shape[0]))  # noqa: E731
    with pytest.raises(lqc.InvalidInputError, match="default horizon .* more than the 100000"):
        lqc.score(zero, p, rollouts=2)
    with pytest.raises(lqc.InvalidInputError, match="more than the 100000"):
        lqc.score(zero, p, rollouts=2, horizon=10**6)
    q = lqc.generate(2, 1, seed=1)
    with pytest.warns(UserWarning, match="gamma\\^h = .* not in the score"):
        lqc.score(_optimal(q), q, rollouts=20, horizon=10)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lqc.score(_optimal(q), q, rollouts=20)  # the default horizon: no warning


@pytest.mark.parametrize("kw, message", [
    (dict(seed=-1), "seed = -1"), (dict(seed=3.5), "seed must be an integer"),
    (dict(seed=None), "seed must be an integer"), (dict(horizon=True), "horizon must be an integer"),
    (dict(rollouts=float("nan")), "rollouts must be an integer"), (dict(rollouts=1), "rollouts = 1"),
])
def test_seed_rollouts_and_horizon_are_checked_as_everywhere(kw, message):
    p = lqc.generate(2, 1, seed=1)
    args = dict(rollouts=50, horizon=200)
    args.update(kw)
    with pytest.raises(lqc.InvalidInputError, match=message):
        lqc.score(_optimal(p), p, **args)


def test_a_thread_count_above_the_maximum_is_refused_at_once():
    import time
    p = lqc.generate(3, 1, seed=1)
    start = time.monotonic()
    with pytest.raises(lqc.InvalidInputError, match="threads = 100000: at most"):
        p.train("ipo", iterations=1, threads=100000)
    with pytest.raises(lqc.InvalidInputError, match="threads = 100000: at most"):
        p.model_free("ipo", iterations=1, threads=100000)
    assert time.monotonic() - start < 5
    assert len(p.train("ipo", iterations=1, threads=2).costs) == 2
