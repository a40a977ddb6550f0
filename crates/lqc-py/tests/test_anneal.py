"""Discount annealing from Python: Problem.train(anneal=True), Problem.model_free(anneal=True)
and lqc.model_free(env, anneal=True) on an unstable system from K0 = 0."""
import numpy as np
import pytest

import lqc
from test_envs import NumpyEnv


def unstable(n, k, seed, target):
    p = lqc.generate(n, k, seed=seed)
    A = p.A * target / max(abs(np.linalg.eigvals(np.sqrt(p.gamma) * p.A)))
    return lqc.Problem(A, p.B, p.Q, p.R, p.gamma, p.tau, W=p.W, D0=p.D0)


def test_train_without_anneal_says_use_anneal_and_with_it_reaches_the_optimum():
    p = unstable(8, 3, 1, 2.0)
    K0 = np.zeros((3, 8))
    with pytest.raises(lqc.NotStabilizingError):
        p.train("ipo", K0=K0)
    r = p.train("ipo", K0=K0, iterations=20, anneal=True)
    assert abs(r.normalized_errors[-1]) <= 1e-12
    stages = r.stages
    assert len(stages) >= 2 and stages[-1].gamma == p.gamma
    assert all(a.gamma < b.gamma for a, b in zip(stages, stages[1:]))
    assert r.stage[-1] == len(stages) - 1
    # Each stage says why it ended: the earlier ones at their tolerance, the last as the run.
    assert all(s.stop.reason == "target_error" for s in stages[:-1])
    assert stages[-1].stop == r.stop


def test_a_stabilizing_start_with_anneal_is_the_plain_run():
    p = lqc.generate(5, 2, seed=2)
    a = p.train("ipo", iterations=5)
    b = p.train("ipo", iterations=5, anneal=True)
    np.testing.assert_array_equal(a.costs, b.costs)
    assert len(b.stages) == 1 and a.stages == ()


def test_model_free_ipo_anneals_on_a_user_environment():
    p = unstable(3, 2, 7, 1.5)
    env = NumpyEnv(p)
    # Without annealing the exact record refuses the start (infinite cost).
    with pytest.raises(lqc.NotStabilizingError):
        lqc.model_free(NumpyEnv(p), p.gamma, p.tau, "ipo", K0=np.zeros((2, 3)), iterations=2, reference=p)
    r = lqc.model_free(env, p.gamma, p.tau, "ipo", reference=p, anneal=True, K0=np.zeros((2, 3)))
    assert len(r.stages) >= 2
    assert 0 <= r.normalized_errors[-1] <= 1e-2
    same = p.model_free("ipo", anneal=True)
    assert 0 <= same.normalized_errors[-1] <= 1e-2
