"""The Python package under hostile input ("Reliability III"): no crash, no hang, no silent
acceptance. Each case of the probe, and its class."""
import warnings

import numpy as np
import pytest

import lqc

gymnasium = pytest.importorskip("gymnasium")
import lqc.gym  # noqa: E402  (needs gymnasium)


@pytest.fixture(scope="module")
def p():
    return lqc.Problem(np.array([[0.5, 0.1], [0.0, 0.4]]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1), 0.9, 1.0,
                       W=0.01 * np.eye(2))


@pytest.mark.parametrize("call", [
    lambda p: p.model_free("rpg", rollouts=10**12, iterations=1),
    lambda p: p.model_free("ipo", rollouts=10**9, iterations=1),
    lambda p: lqc.Simulator(p).reset(10**12, 0),
    lambda p: lqc.generate(100000, 1),
])
def test_sizes_are_checked_before_allocating(p, call):
    with pytest.raises(lqc.InvalidInputError, match="of memory"):
        call(p)


def test_an_environment_too_large_for_memory_is_refused():
    class Huge:
        state_dim, action_dim = 10**9, 1

        def reset(self, m, seed):
            return np.zeros((m, self.state_dim))

        def step(self, X, U):
            return X, np.zeros(len(X))

    with pytest.raises(lqc.InvalidInputError, match="state_dim 1000000000"):
        lqc.model_free(Huge(), 0.9, 1.0, "ipo", iterations=1)


def test_stepping_before_reset_is_an_lqc_error_that_says_what_to_do(p):
    with pytest.raises(lqc.InvalidInputError, match="call reset"):
        lqc.Simulator(p).step(np.zeros((3, 2)), np.zeros((3, 1)))
    s = lqc.Simulator(p)
    s.reset(0, 0)
    with pytest.raises(lqc.InvalidInputError, match="last reset started 0"):
        s.step(np.zeros((3, 2)), np.zeros((3, 1)))
    with pytest.raises(lqc.InvalidInputError, match="before reset"):
        lqc.gym.LqcVectorEnv(p, 3).step(np.zeros((3, 1)))
    with pytest.raises(lqc.InvalidInputError, match="before reset"):
        lqc.gym.LqcEnv(p).step(np.zeros(1))


@pytest.mark.parametrize("action, says", [
    (None, "is None"), (np.array([np.nan]), "non-finite"), (np.array([np.inf]), "non-finite"),
    (np.array([1j]), "complex"), ("x", "cannot be converted"), (np.zeros(3), "shape"),
])
def test_bad_actions_are_refused(p, action, says):
    env = lqc.gym.LqcEnv(p)
    env.reset(seed=0)
    with pytest.raises(lqc.InvalidInputError, match=says):
        env.step(action)
    vec = lqc.gym.LqcVectorEnv(p, 2)
    vec.reset(seed=0)
    batch = None if action is None else np.stack([np.atleast_1d(action)] * 2) if not isinstance(action, str) else action
    with pytest.raises(lqc.InvalidInputError):
        vec.step(batch)


def test_complex_matrices_and_non_integer_sizes_are_refused(p):
    A = p.A + 1j * np.array([[0.0, 5.0], [5.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(lqc.InvalidInputError, match="complex"):
            lqc.Problem(A, p.B, p.Q, p.R, 0.9, 1.0)
        with pytest.raises(lqc.InvalidInputError, match="complex"):
            p.evaluate(np.zeros((1, 2)) + 0j, np.eye(1))
    for n in (3.5, -1, True, "3"):
        with pytest.raises(lqc.InvalidInputError, match="n"):
            lqc.generate(n, 1)
    with pytest.raises(lqc.InvalidInputError, match="must be an integer"):
        lqc.Simulator(p).reset(2.5, 0)
    assert lqc.generate(np.int64(3), 1).n == 3


BLOCKING = r'''
import signal, sys, time
import numpy as np
import lqc
# Python's own SIGINT handler: a child of a test run started from a background job inherits
# SIGINT ignored, and would never raise KeyboardInterrupt.
signal.signal(signal.SIGINT, signal.default_int_handler)
class E:
    state_dim, action_dim = 2, 1
    def reset(self, m, seed):
        return np.random.default_rng(seed).standard_normal((m, 2))
    def step(self, X, U):
        if sys.argv[1] == "sleep":
            time.sleep(10**6)
        else:
            while True:
                pass
        return X, (X**2).sum(1)
print("ready", flush=True)
try:
    lqc.model_free(E(), 0.9, 1.0, "ipo", iterations=10, rollouts=50, horizon=20)
except KeyboardInterrupt as e:
    print("raised KeyboardInterrupt", type(e.partial).__name__, e.partial.stop.reason, flush=True)
'''


@pytest.mark.parametrize("mode", ["sleep", "spin"])
def test_ctrl_c_stops_an_environment_whose_step_blocks(tmp_path, mode):
    import signal
    import subprocess
    import sys
    import time
    script = tmp_path / "blocking.py"
    script.write_text(BLOCKING)
    child = subprocess.Popen([sys.executable, str(script), mode], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        time.sleep(1.0)
        child.send_signal(signal.SIGINT)
        out, _ = child.communicate(timeout=20)
    finally:
        if child.poll() is None:
            child.kill()
    assert "raised KeyboardInterrupt TrainResult interrupted" in out, out


@pytest.mark.parametrize("exc", [KeyboardInterrupt, SystemExit])
def test_keyboard_interrupt_and_system_exit_in_an_environment_propagate_as_themselves(exc):
    class E:
        state_dim, action_dim = 2, 1

        def reset(self, m, seed):
            return np.ones((m, 2))

        def step(self, X, U):
            raise exc()

    with pytest.raises(exc) as info:
        lqc.model_free(E(), 0.9, 1.0, "ipo", iterations=2, rollouts=50, horizon=20)
    assert info.value.partial.stop.reason == "interrupted"
