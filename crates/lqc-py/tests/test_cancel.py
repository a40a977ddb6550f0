"""lqc.Cancel: a call made from any thread stops when its token is cancelled, with the run
so far, as Ctrl-C stops the main thread's call ("Reliability IV", case 19)."""
import threading
import time

import numpy as np
import pytest

import lqc


def _in_thread(call):
    """Run call() in a worker thread; returns (thread, box) with box["error"] or box["result"]."""
    box = {}

    def run():
        try:
            box["result"] = call()
        except BaseException as e:  # noqa: BLE001 - the test inspects what the call raised
            box["error"] = e

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t, box


@pytest.mark.parametrize("kind", ["train", "model_free", "python_env"])
def test_a_call_from_another_thread_stops_when_its_token_is_cancelled(kind):
    p = lqc.generate(6, 2, seed=1)
    token = lqc.Cancel()
    if kind == "train":
        call = lambda: p.train("rpg", iterations=10**8, threads=1, cancel=token)  # noqa: E731
    elif kind == "model_free":
        call = lambda: p.model_free("rpg", iterations=10**6, threads=1, cancel=token)  # noqa: E731
    else:
        A, B = p.A, p.B

        class Env:
            state_dim, action_dim = 6, 2

            def reset(self, m, seed):
                return np.random.default_rng(seed).standard_normal((m, 6))

            def step(self, X, U):
                return X @ A.T + U @ B.T, (X * X).sum(1) + (U * U).sum(1)

        call = lambda: lqc.model_free(Env(), p.gamma, p.tau, "ipo", iterations=10**6, threads=1,  # noqa: E731
                                      cancel=token)
    start = time.monotonic()
    t, box = _in_thread(call)
    time.sleep(0.5)
    assert t.is_alive(), box
    token.cancel()
    t.join(20)
    assert not t.is_alive(), "the call went on after its token was cancelled"
    assert time.monotonic() - start < 20
    e = box.get("error")
    assert isinstance(e, KeyboardInterrupt), box
    assert e.partial.stop.reason == "interrupted" and len(e.partial.costs) >= 1
    assert token.cancelled
    # A new call (with a new token, or none) runs normally.
    assert len(p.train("ipo", iterations=1, cancel=lqc.Cancel()).costs) == 2


def test_a_cancelled_sweep_and_score_stop_and_bad_tokens_are_refused(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('[problem]\nn = 20\nk = 5\nseed = [1, 2, 3, 4]\n[[run]]\nalgorithm = "rpg"\niterations = 100000\n')
    token = lqc.Cancel()
    t, box = _in_thread(lambda: lqc.sweep(spec, tmp_path / "out", threads=1, cancel=token))
    time.sleep(0.5)
    token.cancel()
    t.join(30)
    assert not t.is_alive() and isinstance(box.get("error"), KeyboardInterrupt), box
    assert box["error"].partial.interrupted
    p = lqc.generate(2, 1, seed=1)
    done = lqc.Cancel()
    done.cancel()
    with pytest.raises(KeyboardInterrupt, match="cancelled"):
        lqc.score(p.solve().policy, p, rollouts=10, cancel=done)
    with pytest.raises(lqc.InvalidInputError, match="cancel must be an lqc.Cancel"):
        p.train("ipo", iterations=1, cancel=object())
