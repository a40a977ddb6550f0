"""Property-based test of the Python API ("Reliability III"): random shapes, dtypes and
values into Problem, evaluate, train, model_free on generated environments, and gym steps.
Nothing may crash the interpreter, hang or raise anything but an lqc exception: every call
either returns or raises lqc.LqcError. The whole file runs in well under 60 s (a fixed
number of examples, no deadline per example)."""
import warnings

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import lqc  # noqa: E402

gymnasium = pytest.importorskip("gymnasium")
import lqc.gym  # noqa: E402

FAST = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.sampled_from([0.0, 1.0, -1.0, 1e-300, 1e300, 0.5, 2.0]),
)


@st.composite
def arrays(draw, shape=None):
    """Arrays of random shape (or `shape`), dtype and values, or odd non-arrays."""
    kind = draw(st.sampled_from(["float", "float32", "int", "complex", "bool", "object", "list", "scalar", "none"]))
    if shape is None:
        shape = (draw(st.integers(0, 4)), draw(st.integers(0, 4)))
    size = int(np.prod(shape))
    vals = draw(st.lists(VALUES, min_size=size, max_size=size))
    a = np.array(vals, dtype=np.float64).reshape(shape)
    if kind == "float32":
        with np.errstate(over="ignore"):
            return a.astype(np.float32)
    if kind == "int":
        return np.nan_to_num(a, nan=0, posinf=1, neginf=-1).clip(-1e6, 1e6).astype(np.int64)
    if kind == "complex":
        return a + 1j
    if kind == "bool":
        return a > 0
    if kind == "object":
        return a.astype(object)
    if kind == "list":
        return a.tolist()
    if kind == "scalar":
        return vals[0] if vals else 1.0
    if kind == "none":
        return None
    return a


def lqc_only(call):
    """`call()` returns, or raises an lqc exception."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return call()
    except lqc.LqcError:
        return None


def stable_problem(n, k):
    A = 0.5 * np.eye(n)
    return lqc.Problem(A, np.ones((n, k)) / n, np.eye(n), np.eye(k), 0.9, 1.0)


@FAST
@given(st.integers(1, 3), st.integers(1, 3), st.data())
def test_problem_and_evaluate_take_anything(n, k, data):
    A, B = data.draw(arrays((n, n))), data.draw(arrays())
    Q, R = data.draw(arrays((n, n))), data.draw(arrays((k, k)))
    gamma = data.draw(st.one_of(VALUES, st.just(0.9)))
    tau = data.draw(st.one_of(VALUES, st.just(1.0)))
    lqc_only(lambda: lqc.Problem(A, B, Q, R, gamma, tau).solve())
    p = stable_problem(n, k)
    K, Sigma = data.draw(arrays((k, n))), data.draw(arrays((k, k)))
    lqc_only(lambda: p.evaluate(K, Sigma))


@FAST
@given(st.integers(1, 3), st.integers(1, 2), st.sampled_from(["rpg", "ipo", "gauss-newton", "sgd"]),
       st.one_of(st.integers(-2, 5), st.floats(allow_nan=True), st.none()), st.data())
def test_train_takes_anything(n, k, algorithm, iterations, data):
    p = stable_problem(n, k)
    K0 = data.draw(st.one_of(st.none(), arrays((k, n))))
    lqc_only(lambda: p.train(algorithm, iterations=iterations, K0=K0))


@st.composite
def environments(draw):
    """A batched environment with random dimensions and behaviours: right, wrong shapes,
    wrong dtypes, NaN states or costs, exceptions, missing attributes."""
    n, k = draw(st.integers(-1, 3)), draw(st.integers(-1, 3))
    mode = draw(st.sampled_from(["ok", "shape", "dtype", "nan", "inf-cost", "raise", "tuple", "no-step"]))

    class Env:
        state_dim, action_dim = n, k

        def reset(self, m, seed):
            X = np.random.default_rng(seed).standard_normal((m, max(n, 0)))
            if mode == "shape":
                return X.T
            if mode == "dtype":
                return X.astype(np.float32)
            return X

        def step(self, X, U):
            Xn = 0.5 * X + 0.1 * U.sum(1, keepdims=True)
            c = (X ** 2).sum(1) + (U ** 2).sum(1)
            if mode == "nan":
                Xn[0, 0] = np.nan
            if mode == "inf-cost":
                c[-1] = np.inf
            if mode == "raise":
                raise RuntimeError("broken simulator")
            if mode == "tuple":
                return Xn
            return Xn, c

    if mode == "no-step":
        del Env.step
    return Env()


@FAST
@given(environments(), st.sampled_from(["ipo", "rpg", "ce", "bogus"]),
       st.one_of(st.none(), st.integers(-1, 20)), st.one_of(st.none(), st.integers(-1, 8)))
def test_model_free_on_generated_environments(env, algorithm, rollouts, horizon):
    lqc_only(lambda: lqc.model_free(env, 0.9, 1.0, algorithm, iterations=2, rollouts=rollouts, horizon=horizon))


@FAST
@given(st.integers(1, 3), st.integers(1, 2), st.data())
def test_gym_steps_take_anything(n, k, data):
    p = stable_problem(n, k)
    env = lqc.gym.LqcEnv(p, max_episode_steps=3)
    vec = lqc.gym.LqcVectorEnv(p, 2)
    if data.draw(st.booleans()):
        env.reset(seed=0)
        vec.reset(seed=0)
    for _ in range(3):
        lqc_only(lambda: env.step(data.draw(arrays((k,)))))
        lqc_only(lambda: vec.step(data.draw(arrays((2, k)))))


@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.integers(1, 2), st.integers(1, 2), st.data())
def test_score_takes_any_agent_output(n, k, data):
    # Whatever an agent returns (shapes, dtypes, values) and whatever the arguments,
    # lqc.score returns a finite score or raises an lqc exception.
    p = stable_problem(n, k)
    U = data.draw(arrays())
    logp = data.draw(st.one_of(arrays(), st.just(np.zeros(8))))
    rollouts = data.draw(st.one_of(st.integers(-1, 8), st.floats(allow_nan=True), st.none(), st.just(True)))
    horizon = data.draw(st.one_of(st.integers(-1, 30), st.none(), st.just(True), st.just(10**7)))
    seed = data.draw(st.one_of(st.integers(-1, 3), st.none(), st.floats(allow_nan=True)))
    shaped = data.draw(st.booleans())

    def agent(X):
        if shaped:  # the right shapes, random values
            return np.broadcast_to(np.asarray(U, dtype=object).flat[0] if np.size(U) else 0.0,
                                   (X.shape[0], k)), np.zeros(X.shape[0])
        return U, logp

    s = lqc_only(lambda: lqc.score(agent, p, rollouts=rollouts, horizon=horizon, seed=seed))
    if s is not None:
        assert np.isfinite(s.cost) and np.isfinite(s.ci95), s


SPEC_VALUES = st.one_of(
    st.integers(-3, 5), st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12), st.booleans(),
    st.lists(st.integers(-1, 3), max_size=3), st.sampled_from(["rpg", "ipo", "model-free-ce", "python:x", "transfer"]),
)
SPEC_KEYS = st.sampled_from(["n", "k", "seed", "gamma", "tau", "noise", "algorithm", "iterations", "rollouts",
                             "horizon", "step", "eta1", "perturb", "anneal", "line", "files", "name", "plot", "bogus"])


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.dictionaries(SPEC_KEYS, SPEC_VALUES, max_size=4), st.dictionaries(SPEC_KEYS, SPEC_VALUES, max_size=4),
       st.dictionaries(SPEC_KEYS, SPEC_VALUES, max_size=2))
def test_the_sweep_spec_parser_takes_any_spec(problem, run, plot):
    # Any spec (JSON) is a sweep or an lqc exception naming what is wrong; a spec that
    # parses runs nothing it cannot (iterations are capped so the test stays short).
    import json
    import tempfile
    from pathlib import Path
    d = Path(tempfile.mkdtemp())
    problem = {"n": 2, "k": 1, **problem}
    run = {"algorithm": "ipo", **run, "iterations": 2}
    spec = {"problem": problem, "run": [run], "plot": plot}
    (d / "spec.json").write_text(json.dumps(spec, allow_nan=True))
    r = lqc_only(lambda: lqc.sweep(d / "spec.json", d / "out", threads=1))
    if r is not None:
        assert r.total >= 0 and r.done <= r.total
