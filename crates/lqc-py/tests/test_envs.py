"""Model-free learning on the user's own environments (lqc.model_free), Gymnasium both ways
(lqc.gym), and what a bad environment raises."""
import json
import os
import time
import signal
import warnings

import numpy as np
import pytest

import lqc

gymnasium = pytest.importorskip("gymnasium")
import lqc.gym  # noqa: E402  (needs gymnasium)
from gymnasium.utils.env_checker import check_env  # noqa: E402


def sqrt_psd(W):
    w, V = np.linalg.eigh(W)
    return (V * np.sqrt(np.clip(w, 0, None))) @ V.T


class NumpyEnv:
    """x' = A x + B u + w written in numpy, as a user would: the batched protocol."""

    def __init__(self, p):
        self.A, self.B, self.Q, self.R = p.A, p.B, p.Q, p.R
        self.state_dim, self.action_dim = p.n, p.k
        self.W_sqrt, self.D0_chol = sqrt_psd(p.W), np.linalg.cholesky(p.D0)
        self.steps = 0

    def reset(self, m, seed):
        self.rng = np.random.default_rng(seed)
        return self.rng.standard_normal((m, self.state_dim)) @ self.D0_chol.T

    def step(self, X, U):
        self.steps += 1
        costs = np.einsum("ij,jk,ik->i", X, self.Q, X) + np.einsum("ij,jk,ik->i", U, self.R, U)
        X_next = X @ self.A.T + U @ self.B.T + self.rng.standard_normal(X.shape) @ self.W_sqrt.T
        return X_next, costs


@pytest.fixture(scope="module")
def p():
    return lqc.generate(4, 2, seed=1)


def exact_error(p, policy):
    return (p.evaluate(policy.K, policy.Sigma).cost - p.solve().cost) / abs(p.solve().cost)


def test_ipo_on_a_numpy_environment_reaches_the_optimum_and_agrees_with_problem_model_free(p):
    mine = lqc.model_free(NumpyEnv(p), p.gamma, p.tau, "ipo", reference=p)
    ours = p.model_free("ipo")
    # Defaults: the replayed critic, 200 updates of 2 rollouts of 66 steps (gamma = 0.9).
    assert mine.samples[-1] == ours.samples[-1] == 200 * 2 * 66
    assert 0 <= mine.normalized_errors[-1] <= 1e-3
    assert 0 <= ours.normalized_errors[-1] <= 1e-3
    assert exact_error(p, mine.policy) == pytest.approx(mine.normalized_errors[-1], rel=1e-9)
    # numpy's and the core's noise streams differ: the two policies agree statistically
    # (measured: 1.2% apart in K from 26 400 transitions; 5% is several standard errors).
    rel = np.linalg.norm(mine.policy.K - ours.policy.K) / np.linalg.norm(ours.policy.K)
    assert rel < 0.05, rel
    assert np.all(np.isfinite(mine.estimated_costs[1:]))
    # On-policy LSTD-Q stays an option: 8 updates of 1000 rollouts.
    on = lqc.model_free(NumpyEnv(p), p.gamma, p.tau, "ipo", critic="on-policy", reference=p)
    assert on.samples[-1] == 8 * 1000 * 66 and 0 <= on.normalized_errors[-1] <= 1e-3
    assert on.settings["critic"] == "on-policy" and on.settings["rollouts"] == 1000


def test_problem_model_free_is_lqc_model_free_on_its_simulator(p):
    a = p.model_free("rpg", iterations=5, rollouts=100, seed=3)
    b = lqc.model_free(lqc.Simulator(p), p.gamma, p.tau, "rpg", iterations=5, rollouts=100, seed=3, reference=p)
    np.testing.assert_array_equal(a.costs, b.costs)
    np.testing.assert_array_equal(a.policy.K, b.policy.K)
    np.testing.assert_array_equal(a.samples, b.samples)


def test_without_a_reference_errors_are_nan_and_the_estimates_are_the_record(p):
    r = lqc.model_free(NumpyEnv(p), p.gamma, p.tau, "ipo", critic="on-policy", iterations=4)
    assert np.all(np.isnan(r.normalized_errors)) and np.all(np.isnan(r.costs)) and np.isnan(r.optimal_cost)
    assert np.isnan(r.estimated_costs[0])
    # The last estimate is of the policy iteration 4 started from (the 3rd iterate); its
    # exact cost within 5% (1000 rollouts; C ~ 10 here, standard error ~ 0.1).
    third = lqc.model_free(NumpyEnv(p), p.gamma, p.tau, "ipo", critic="on-policy", iterations=3).policy
    truth = p.evaluate(third.K, third.Sigma).cost
    assert abs(r.estimated_costs[-1] - truth) <= 0.05 * abs(truth)


def test_rpg_learns_on_a_numpy_environment(p):
    r = lqc.model_free(NumpyEnv(p), p.gamma, p.tau, "rpg", iterations=60, rollouts=200, reference=p)
    assert r.normalized_errors[-1] < 0.5 * r.normalized_errors[0]
    assert r.samples[-1] > 0 and r.stop.reason == "max_iterations"


def test_the_core_calls_step_once_per_batched_step(p):
    env = NumpyEnv(p)
    lqc.model_free(env, p.gamma, p.tau, "ipo", iterations=2, rollouts=300)
    assert env.steps == 2 * 66


def test_lqc_vector_env_as_the_environment_reaches_the_same_accuracy(p):
    env = lqc.gym.LqcVectorEnv(p, num_envs=250)
    r = lqc.model_free(env, p.gamma, p.tau, "ipo", reference=p)
    assert 0 <= r.normalized_errors[-1] <= 1e-3
    # The replayed critic keeps every rollout of a batch the vector env simulates anyway:
    # 2 rollouts an update become one batch of 250.
    assert r.samples[-1] == 200 * 250 * 66
    on = lqc.model_free(env, p.gamma, p.tau, "ipo", critic="on-policy", reference=p)
    assert 0 <= on.normalized_errors[-1] <= 1e-3
    assert on.samples[-1] == 8 * 1000 * 66  # four batches of 250 an iteration


def test_certainty_equivalence_on_a_gymnasium_vector_env_matches_the_simulator(p):
    # A Gymnasium VectorEnv of 4 copies: each update's 2 rollouts become a batch of 4.
    env = gymnasium.vector.SyncVectorEnv([lambda: lqc.gym.LqcEnv(p) for _ in range(4)])
    r = lqc.model_free(env, p.gamma, p.tau, "ce", iterations=40, reference=p)
    sim = p.model_free("ce", iterations=40, rollouts=4)
    assert r.samples[-1] == sim.samples[-1] == 40 * 4 * 66
    # Different noise streams: both errors small and of the same order (measured: 5e-5 and
    # 4e-5 here; the error after N transitions falls as 1/N).
    assert 0 <= r.normalized_errors[-1] <= 1e-3 and 0 <= sim.normalized_errors[-1] <= 1e-3
    assert r.normalized_errors[-1] <= 20 * sim.normalized_errors[-1]


def test_a_sync_vector_env_of_lqc_envs_learns_too(p):
    env = gymnasium.vector.SyncVectorEnv([lambda: lqc.gym.LqcEnv(p) for _ in range(50)])
    r = lqc.model_free(env, p.gamma, p.tau, "ipo", iterations=4, rollouts=400, reference=p)
    assert r.normalized_errors[-1] <= 1e-2


def test_lqc_env_passes_check_env_and_is_registered(p):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded Box spaces draw recommendations only
        check_env(lqc.gym.LqcEnv(p))
        check_env(lqc.gym.LqcEnv(p, max_episode_steps=7))
        env = gymnasium.make("lqc/Lqc-v0", problem=p, max_episode_steps=5)
        check_env(env.unwrapped)
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, terminated, truncated, _ = env.step(np.zeros(p.k))
        steps += 1
        assert not terminated
        if truncated:
            break
    assert steps == 5
    vec = gymnasium.make_vec("lqc/Lqc-v0", num_envs=3, vectorization_mode="vector_entry_point", problem=p)
    obs, _ = vec.reset(seed=1)
    assert obs.shape == (3, p.n) and vec.observation_space.shape == (3, p.n)


def test_lqc_env_transitions_and_rewards_match_the_problem(p):
    env = lqc.gym.LqcEnv(p)
    x, _ = env.reset(seed=5)
    rng = np.random.default_rng(0)
    N = 20_000
    res = np.empty((N, p.n))
    for t in range(N):
        u = 0.3 * rng.standard_normal(p.k)
        x_next, reward, *_ = env.step(u)
        assert reward == pytest.approx(-(x @ p.Q @ x + u @ p.R @ u), rel=1e-12)
        res[t] = x_next - p.A @ x - p.B @ u
        x = x_next
    W = p.W
    se = np.sqrt((np.outer(np.diag(W), np.diag(W)) + W**2) / N)
    assert np.all(np.abs(res.mean(0)) < 5 * np.sqrt(np.diag(W) / N) + 1e-15)
    assert np.all(np.abs(np.cov(res.T) - W) < 5 * se + 1e-15)
    # x0 ~ N(0, D0): the sample second moment of many resets.
    X0 = np.array([env.reset(seed=s)[0] for s in range(4000)])
    assert np.abs(X0.T @ X0 / 4000 - p.D0).max() < 0.15


def test_lqc_vector_env_steps_the_same_system(p):
    env = lqc.gym.LqcVectorEnv(p, num_envs=5000)
    X, _ = env.reset(seed=2)
    U = 0.2 * np.random.default_rng(1).standard_normal((5000, p.k))
    Xn, reward, terminated, truncated, _ = env.step(U)
    np.testing.assert_allclose(reward, -(np.einsum("ij,jk,ik->i", X, p.Q, X) + np.einsum("ij,jk,ik->i", U, p.R, U)),
                               rtol=1e-12)
    res = Xn - X @ p.A.T - U @ p.B.T
    assert np.abs(np.cov(res.T) - p.W).max() < 5 * np.sqrt(2 * np.max(np.diag(p.W)) ** 2 / 5000) + 1e-15
    assert not terminated.any() and not truncated.any()


class Bad(NumpyEnv):
    def __init__(self, p, mode):
        super().__init__(p)
        self.mode = mode

    def reset(self, m, seed):
        X = super().reset(m, seed)
        return {"reset-shape": X.T, "reset-dtype": X.astype(np.float32)}.get(self.mode, X)

    def step(self, X, U):
        X_next, c = super().step(X, U)
        if self.mode == "step-shape":
            return X_next[:, :-1], c
        if self.mode == "nan-state" and self.steps == 5:
            X_next[7, 1] = np.nan
        if self.mode == "inf-cost" and self.steps == 70:
            c[3] = np.inf
        if self.mode == "raises" and self.steps == 3:
            raise RuntimeError("my simulator broke")
        return X_next, c


@pytest.mark.parametrize("mode, iteration, words", [
    ("reset-shape", 1, ["reset", "shape (3, 1000)", "expected", "(1000, 3)"]),
    ("reset-dtype", 1, ["reset", "float32", "expected a float64"]),
    ("step-shape", 1, ["step", "shape (1000, 2)", "(1000, 3)"]),
    ("nan-state", 1, ["non-finite state", "rollout 7", "step 4"]),
    ("inf-cost", 2, ["non-finite cost", "rollout 3", "step 3"]),
    ("raises", 1, ["step", "RuntimeError: my simulator broke"]),
])
def test_a_bad_environment_raises_env_error_naming_what_is_wrong(mode, iteration, words):
    # On-policy IPO: 1000 rollouts of 66 steps an update, so the steps above fall where named.
    p = lqc.generate(3, 2, seed=1)
    with pytest.raises(lqc.EnvError) as info:
        lqc.model_free(Bad(p, mode), p.gamma, p.tau, "ipo", critic="on-policy", reference=p)
    e = info.value
    for w in words:
        assert w in str(e), (w, str(e))
    assert e.iteration == iteration and f"iteration {iteration}" in str(e)
    assert isinstance(e.partial, lqc.TrainResult) and len(e.partial.costs) == iteration
    if mode == "raises":
        assert isinstance(e.__cause__, RuntimeError) and e.__cause__.__traceback__ is not None
    else:
        assert e.__cause__ is None


def test_objects_that_are_not_environments_are_refused_with_what_is_missing():
    with pytest.raises(lqc.InvalidInputError, match="state_dim"):
        lqc.model_free(object(), 0.9, 1.0)

    class Half:
        state_dim, action_dim = 3, 2

    with pytest.raises(lqc.InvalidInputError, match="no method reset"):
        lqc.model_free(Half(), 0.9, 1.0)
    with pytest.raises(lqc.InvalidInputError, match="gamma"):
        lqc.model_free(NumpyEnv(lqc.generate(3, 2)), 1.5, 1.0)
    with pytest.raises(lqc.InvalidInputError, match="reference problem has n = 4"):
        lqc.model_free(NumpyEnv(lqc.generate(3, 2)), 0.9, 1.0, reference=lqc.generate(4, 2))
    with pytest.raises(lqc.InvalidInputError, match="SyncVectorEnv"):
        lqc.model_free(lqc.gym.LqcEnv(lqc.generate(3, 2)), 0.9, 1.0)


def test_a_vector_env_that_truncates_before_the_horizon_says_which_max_episode_steps_to_set():
    p = lqc.generate(3, 2, seed=1)
    env = gymnasium.vector.SyncVectorEnv([lambda: lqc.gym.LqcEnv(p, max_episode_steps=20) for _ in range(4)])
    with pytest.raises(lqc.EnvError, match="max_episode_steps >= 66"):
        lqc.model_free(env, p.gamma, p.tau, "ipo", rollouts=8)
    # A horizon within the episode length is fine.
    r = lqc.model_free(env, p.gamma, p.tau, "ipo", rollouts=200, horizon=20, iterations=2)
    assert r.stop.reason == "max_iterations"


def test_terminated_rollouts_stop_accruing_cost():
    """A vector env whose rollouts all terminate after 3 steps: the estimated cost is the
    3-step discounted cost (measured against a run with horizon 3)."""
    p = lqc.generate(3, 2, seed=1)

    class Ending(lqc.gym.LqcVectorEnv):
        def step(self, actions):
            obs, r, term, trunc, info = super().step(actions)
            return obs, r, np.full(self.num_envs, self._t >= 3), trunc, info

    a = lqc.model_free(Ending(p, 500), p.gamma, p.tau, "rpg", iterations=1, rollouts=500, seed=4)
    b = lqc.model_free(lqc.gym.LqcVectorEnv(p, 500), p.gamma, p.tau, "rpg", iterations=1, rollouts=500, seed=4,
                       horizon=3)
    assert a.estimated_costs[1] == pytest.approx(b.estimated_costs[1], rel=1e-12)


def test_ctrl_c_stops_a_run_on_a_user_environment_with_the_partial_run_attached():
    p = lqc.generate(3, 2, seed=1)

    class Interrupting(NumpyEnv):
        # The signal reaches the call's token when the waiting main thread next polls (every
        # 20 ms): a step of 1 ms, like a real simulator's, keeps that within one update of
        # 66 steps (a numpy step of ~20 us would let several 2-rollout updates finish first).
        def step(self, X, U):
            if self.steps == 150:
                os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.001)
            return super().step(X, U)

    with pytest.raises(KeyboardInterrupt) as info:
        lqc.model_free(Interrupting(p), p.gamma, p.tau, "ipo", reference=p)
    partial = info.value.partial
    assert isinstance(partial, lqc.TrainResult) and partial.stop.reason == "interrupted"
    assert 1 <= len(partial.costs) <= 3


def test_critic_rpg_learns_a_numpy_environment_at_ipo_like_sample_cost(p):
    r = lqc.model_free(NumpyEnv(p), p.gamma, p.tau, "rpg", gradient="critic", reference=p)
    assert 0 <= r.normalized_errors[-1] <= 1e-3
    assert r.settings["gradient"] == "critic"
    hit = next(s for s, e in zip(r.samples[1:], r.normalized_errors[1:]) if e <= 1e-2)
    ipo = lqc.model_free(NumpyEnv(p), p.gamma, p.tau, "ipo", reference=p)
    ipo_hit = next(s for s, e in zip(ipo.samples[1:], ipo.normalized_errors[1:]) if e <= 1e-2)
    assert hit <= 10 * ipo_hit, (hit, ipo_hit)


def test_settings_by_name_follow_the_librarys_one_rule():
    # An unknown name, or a setting of the other gradient estimator, is refused naming it
    # and the names that apply (the rule the sweep's [[run]] keys follow too).
    p = lqc.generate(3, 2, seed=1)
    with pytest.raises(lqc.InvalidInputError, match="unknown setting `radiuss`.*radius"):
        p.model_free("rpg", iterations=1, radiuss=0.1)
    with pytest.raises(lqc.InvalidInputError, match="unknown setting `radius`.*critic_rollouts"):
        p.model_free("rpg", iterations=1, gradient="critic", radius=0.1)
    r = p.model_free("rpg", iterations=2, gradient="critic", critic_rollouts=20, critic_warmup=50)
    assert r.settings["critic_rollouts"] == 20 and "radius" not in r.settings


def test_certainty_equivalence_on_a_numpy_environment_matches_the_simulator():
    # The same learner on the same system written in numpy (other random streams) and on the
    # core's simulator: over 3 seeds each, the final normalized errors are in the same range
    # (the error after N transitions is a random variable of order 1/N: here ~1e-5).
    p = lqc.generate(4, 2, seed=1, gamma=0.9)
    q = lqc.Problem(p.A, p.B, p.Q, p.R, p.gamma, p.tau, W=0.01 * np.eye(4))
    mine = [lqc.model_free(NumpyEnv(q), q.gamma, q.tau, "ce", reference=q, seed=s).normalized_errors[-1]
            for s in range(3)]
    ours = [q.model_free("ce", seed=s).normalized_errors[-1] for s in range(3)]
    for e in mine + ours:
        assert 0 <= e <= 1e-3, (mine, ours)
    assert max(np.mean(mine), np.mean(ours)) <= 10 * min(np.mean(mine), np.mean(ours)), (mine, ours)
    r = q.model_free("ce", iterations=3)
    assert r.settings["algorithm"] == "model-free-ce" and r.stop.reason == "max_iterations"


@pytest.mark.parametrize("algorithm, settings", [
    ("rpg", {"rollouts": 200}),
    ("ipo", {"rollouts": 1000, "horizon": 2, "critic": "on-policy"}),
    ("ce", {}),
])
def test_a_numpy_environment_gives_the_same_bits_with_any_thread_count(algorithm, settings):
    # One thread and the default (every core) run the core on the calling thread; three
    # threads on two cores need a pool of their own, whose thread sends every call back.
    # Zeroth-order RPG rolls out per-rollout policies (the reference engine's blocked
    # kernel), on-policy IPO at 1000 rollouts sums LSTD-Q's products in parallel.
    q = lqc.generate(20, 10, seed=1)
    runs = [lqc.model_free(NumpyEnv(q), q.gamma, q.tau, algorithm, iterations=2, seed=3, threads=t, **settings)
            for t in (1, None, 3)]
    for r in runs[1:]:
        assert np.array_equal(np.asarray(r.policy.K), np.asarray(runs[0].policy.K))
        assert np.array_equal(np.asarray(r.policy.Sigma), np.asarray(runs[0].policy.Sigma))
        assert np.array_equal(np.asarray(r.estimated_costs), np.asarray(runs[0].estimated_costs), equal_nan=True)
