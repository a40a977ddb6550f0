"""Tests of the Python package: agreement with SciPy and the CLI, errors, layouts, GIL."""
import json
import math
import os
import shutil
import subprocess
import threading

import numpy as np
import pytest
import scipy
import scipy.linalg as sl

import lqc


def random_problem(seed, n=6, k=3):
    rng = np.random.default_rng(seed)
    G = rng.standard_normal((n, n))
    g = 0.9
    A = G / np.linalg.norm(G, 2) * 0.9 / math.sqrt(g)
    B = rng.standard_normal((n, k)) / math.sqrt(n)
    GQ = rng.standard_normal((n, n))
    Q = GQ.T @ GQ / n + 0.1 * np.eye(n)
    GR = rng.standard_normal((k, k))
    R = np.eye(k) + GR.T @ GR / k
    return A, B, Q, R, g


def test_solve_in_single_precision_first_meets_the_residual_and_says_so():
    # 500 states: SDA and the Newton corrections in single precision, the residual check
    # in double precision. The residual is recomputed here with NumPy, and the double-only
    # path (the one test_solve_agrees_with_scipy checks against SciPy) is the reference.
    p = lqc.generate(500, 125, seed=3)
    sol = p.solve()
    double = p.solve(precision="double")
    assert sol.sda_precision == "single, then double"
    assert double.sda_precision == "double"
    g = p.gamma
    At, Bt, Q, R = math.sqrt(g) * p.A, math.sqrt(g) * p.B, p.Q, p.R
    for s in (sol, double):
        P = s.P
        res = Q + At.T @ P @ At - At.T @ P @ Bt @ np.linalg.solve(R + Bt.T @ P @ Bt, Bt.T @ P @ At) - P
        assert np.linalg.norm(res) <= 1e-12 * (np.linalg.norm(P) + np.linalg.norm(Q))
    assert np.linalg.norm(sol.P - double.P) <= 1e-11 * np.linalg.norm(double.P)
    assert np.linalg.norm(sol.K - double.K) <= 1e-10 * np.linalg.norm(double.K)
    assert lqc.generate(6, 3, seed=1).solve().sda_precision == "double"
    with pytest.raises(lqc.InvalidInputError, match="precision"):
        p.solve(precision="half")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_solve_agrees_with_scipy(seed):
    A, B, Q, R, g = random_problem(seed)
    tau = 0.7
    sol = lqc.Problem(A, B, Q, R, gamma=g, tau=tau).solve()
    P = sl.solve_discrete_are(math.sqrt(g) * A, math.sqrt(g) * B, Q, R)
    H = R + g * B.T @ P @ B
    K = g * np.linalg.solve(H, B.T @ P @ A)
    assert np.linalg.norm(sol.P - P) <= 1e-9 * np.linalg.norm(P)
    assert np.linalg.norm(sol.K - K) <= 1e-9 * np.linalg.norm(K)
    assert np.allclose(sol.Sigma, 0.5 * tau * np.linalg.inv(H), rtol=1e-9, atol=0)
    assert sol.riccati_residual <= 1e-12
    assert isinstance(sol.cost, float) and isinstance(sol.q, float)


def test_evaluate_agrees_with_scipy_lyapunov():
    A, B, Q, R, g = random_problem(3)
    p = lqc.Problem(A, B, Q, R, gamma=g, tau=1.0)
    k, n = B.shape[1], B.shape[0]
    K = np.full((k, n), 0.01)
    Sigma = np.eye(k)
    ev = p.evaluate(K, Sigma)
    L = A - B @ K
    P = sl.solve_discrete_lyapunov(math.sqrt(g) * L.T, Q + K.T @ R @ K)
    S = sl.solve_discrete_lyapunov(math.sqrt(g) * L, np.eye(n) + g / (1 - g) * (B @ Sigma @ B.T))
    H = R + g * B.T @ P @ B
    E = H @ K - g * B.T @ P @ A
    assert np.allclose(ev.P, P, rtol=1e-9, atol=1e-12)
    assert np.allclose(ev.S, S, rtol=1e-9, atol=1e-12)
    assert np.allclose(ev.grad_K, 2 * E @ S, rtol=1e-8, atol=1e-10)
    assert ev.spectral_radius == pytest.approx(math.sqrt(g) * max(abs(np.linalg.eigvals(L))), rel=1e-9)


@pytest.mark.parametrize("layout", ["C", "F", "strided", "int"])
def test_array_layouts_give_the_same_answer(layout):
    A, B, Q, R, g = random_problem(4)
    ref = lqc.Problem(A, B, Q, R, gamma=g, tau=1.0).solve()

    def conv(M):
        if layout == "C":
            return np.ascontiguousarray(M)
        if layout == "F":
            return np.asfortranarray(M)
        if layout == "strided":
            big = np.zeros((2 * M.shape[0], 2 * M.shape[1]))
            big[::2, ::2] = M
            return big[::2, ::2]
        return M  # "int" handled below

    if layout == "int":
        R2 = np.rint(R * 0 + np.eye(R.shape[0]) * 2).astype(np.int64)
        Q2 = np.eye(Q.shape[0], dtype=np.int32)
        p = lqc.Problem(A, B, Q2, R2, gamma=g, tau=1.0)
        p_f = lqc.Problem(A, B, Q2.astype(float), R2.astype(float), gamma=g, tau=1.0)
        assert np.array_equal(p.solve().K, p_f.solve().K)
        return
    sol = lqc.Problem(conv(A), conv(B), conv(Q), conv(R), gamma=g, tau=1.0).solve()
    assert np.array_equal(sol.K, ref.K)


def test_errors_are_typed_and_name_the_matrix():
    A, B, Q, R, g = random_problem(5)
    with pytest.raises(lqc.InvalidInputError, match="R is not positive definite") as e:
        lqc.Problem(A, B, Q, -np.eye(R.shape[0]), gamma=g, tau=1.0)
    assert isinstance(e.value, ValueError) and isinstance(e.value, lqc.LqcError)
    with pytest.raises(lqc.InvalidInputError, match="A has shape"):
        lqc.Problem(A[:, :-1], B, Q, R, gamma=g, tau=1.0)
    with pytest.raises(lqc.InvalidInputError, match="Q is not symmetric"):
        lqc.Problem(A, B, Q + np.triu(np.ones_like(Q), 1), R, gamma=g, tau=1.0)
    with pytest.raises(lqc.InvalidInputError, match="gamma"):
        lqc.Problem(A, B, Q, R, gamma=1.5, tau=1.0)
    with pytest.raises(lqc.InvalidInputError, match="non-finite"):
        A2 = A.copy()
        A2[0, 1] = np.nan
        lqc.Problem(A2, B, Q, R, gamma=g, tau=1.0)
    with pytest.raises(lqc.InvalidInputError, match="2-D"):
        lqc.Problem(A, B, Q, 1.0, gamma=g, tau=1.0)
    p = lqc.Problem(A, B, Q, R, gamma=g, tau=1.0)
    with pytest.raises(lqc.NotStabilizingError) as e:
        p.evaluate(np.full((B.shape[1], A.shape[0]), -50.0), np.eye(B.shape[1]))
    assert e.value.spectral_radius >= 1.0 and isinstance(e.value, ValueError)
    with pytest.raises(lqc.InvalidInputError, match="Sigma is not positive definite"):
        p.evaluate(np.zeros((B.shape[1], A.shape[0])), -np.eye(B.shape[1]))
    with pytest.raises(lqc.NotStabilizableError, match="stabilizable"):
        lqc.Problem(np.diag([2.0, 0.5]), np.array([[0.0], [1.0]]), np.eye(2), np.eye(1), gamma=0.9, tau=1.0).solve()
    with pytest.raises(lqc.AlgorithmError, match="lower eta2"):
        r = p.train("rpg", iterations=5, eta1=1e-4, eta2=100.0)
        raise lqc.AlgorithmError(str(r.stop)) if r.stop.reason == "failed" else AssertionError("no failure")


def test_train_transfer_bounds_model_free():
    p = lqc.generate(8, 3, seed=2)
    r = p.train("ipo", iterations=8)
    assert r.normalized_errors.shape == (9,) and abs(r.normalized_errors[-1]) < 1e-12
    gn = p.train("gauss-newton", iterations=4, sigma=0.5)
    assert np.allclose(gn.policy.Sigma, 0.5 * np.eye(3))
    rpg = p.train("rpg", iterations=20, step="lemma")
    assert rpg.costs[-1] < rpg.costs[0]
    q = lqc.Problem(p.A + 1e-4, p.B, p.Q, p.R, gamma=p.gamma, tau=p.tau, W=p.W)
    t = p.transfer(q, iterations=3)
    assert abs(t.normalized_errors[-1]) < 1e-10 and t.transfer.distance > 0
    b = p.bounds()
    assert isinstance(b, lqc.Bounds) and 0 < b.theorem_5_1_rate <= 1
    assert b.lemma_4_3.eta1 > 0 and b.theorem_4_1.r0 > 0
    mf = lqc.generate(3, 2, seed=5).model_free("ipo", seed=1)
    assert abs(mf.normalized_errors[-1]) < 1e-3 and mf.samples[-1] > 0


def test_agrees_with_the_cli(tmp_path):
    exe = os.environ.get("LQC_CLI") or shutil.which("lqc")
    if exe is None:
        pytest.skip("the lqc binary is not built (set LQC_CLI)")
    p = tmp_path / "p.json"
    subprocess.run([exe, "generate", "--n", "5", "--k", "2", "--seed", "9", "--output", str(p)], check=True, capture_output=True)
    cli = json.loads(subprocess.run([exe, "solve", "--problem", str(p)], check=True, capture_output=True, text=True).stdout)
    py = lqc.generate(5, 2, seed=9).solve()
    # Same core, separately compiled (the wheel vs the binary): agreement to rounding.
    assert np.allclose(np.array(cli["K"]), py.K, rtol=1e-12, atol=1e-15)
    assert cli["cost"] == pytest.approx(py.cost, rel=1e-13)


def test_the_gil_is_released():
    # While a long solve runs in a thread, the main thread keeps executing Python.
    p = lqc.generate(300, 150, seed=1)
    done = threading.Event()
    ticks = []

    def work():
        for _ in range(3):
            p.solve()
        done.set()

    t = threading.Thread(target=work)
    t.start()
    while not done.is_set():
        ticks.append(1)
        done.wait(0.001)
    t.join()
    assert len(ticks) > 20, f"main thread starved: {len(ticks)} ticks"


def test_scipy_version_recorded():
    assert scipy.__version__


@pytest.mark.parametrize("algorithm", ["ipo", "rpg"])
def test_model_free_defaults_give_the_cli_run(tmp_path, algorithm):
    # One library owns the defaults: `lqc model-free` and `Problem.model_free` with no
    # settings run the same learner on the same streams, so the runs are identical.
    exe = os.environ.get("LQC_CLI") or shutil.which("lqc")
    if exe is None:
        pytest.skip("the lqc binary is not built (set LQC_CLI)")
    A = [[0.5, 0.25, 0.0], [0.0, 0.5, 0.25], [0.125, 0.0, 0.5]]
    B = [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]
    Q = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]]
    R = [[1.0, 0.25], [0.25, 1.0]]
    W = [[0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]]
    p = tmp_path / "p.json"
    p.write_text(json.dumps({"gamma": 0.875, "tau": 0.5, "A": A, "B": B, "Q": Q, "R": R, "W": W}))
    out = subprocess.run(
        [exe, "model-free", "--problem", str(p), "--algorithm", algorithm, "--seed", "3", "--quiet"],
        check=True, capture_output=True, text=True,
    )
    cli = json.loads(out.stdout)
    prob = lqc.Problem(*(np.array(m) for m in (A, B, Q, R)), gamma=0.875, tau=0.5, W=np.array(W))
    py = prob.model_free(algorithm, seed=3)
    cli_errors = np.array([r["normalized_error"] for r in cli["iterations"]])
    assert np.array_equal(cli_errors, py.normalized_errors)
    assert np.array_equal(np.array(cli["policy"]["K"]), py.policy.K)
    assert py.settings["horizon"] == cli["settings"]["horizon"]


def test_ctrl_c_stops_a_long_call():
    # KeyboardInterrupt (here from a timer, as Ctrl-C would) stops a long model-free run at
    # its next rollout step instead of being ignored until the run ends.
    import _thread
    import time

    p = lqc.generate(4, 2, seed=3)
    returned = threading.Event()

    def interrupt():
        # At 0.5 s, and again every 3 s until the call has returned: a lost interrupt must
        # make the test fail, not wait for the whole run (the retries come long after a
        # working interrupt has ended the call, so none reaches the code after it).
        while not returned.wait(0.5 if not interrupt.sent else 3.0):
            interrupt.sent += 1
            _thread.interrupt_main()

    interrupt.sent = 0
    timer = threading.Thread(target=interrupt, daemon=True)
    start = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            # ~30 ms an iteration on this 2-core machine: ~60 s if no interrupt took.
            p.model_free("rpg", iterations=2000, rollouts=200, horizon=1000)
    finally:
        returned.set()
    timer.join()
    assert time.monotonic() - start < 10
    assert interrupt.sent == 1, f"{interrupt.sent} interrupts were needed"
    # The next call runs normally (the stop request was withdrawn).
    assert p.model_free("ipo", iterations=1).normalized_errors.shape == (2,)


def test_ctrl_c_cancels_only_the_call_it_interrupted():
    # Two threads each running train: Ctrl-C (delivered to the main thread) stops the main
    # thread's call; the other thread's run carries its own cancellation token and makes
    # all of its iterations.
    import _thread
    import time

    p = lqc.generate(20, 5, seed=2)
    # ~2 s on one core: well past the interrupt at 0.5 s, so that a faster
    # machine or kernel still has the other run going when it comes.
    iterations = 40000
    other = {}

    def background():
        other["result"] = p.train("rpg", iterations=iterations, threads=1)
        other["ended"] = time.monotonic()

    worker = threading.Thread(target=background)
    worker.start()
    time.sleep(0.2)
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    with pytest.raises(KeyboardInterrupt) as info:
        p.train("rpg", iterations=10 * iterations, threads=1)
    interrupted = time.monotonic()
    timer.cancel()
    assert info.value.partial.stop.reason == "interrupted"
    assert len(info.value.partial.costs) < 10 * iterations + 1
    worker.join()
    # The interrupt came while the other run was still going (else this proves nothing).
    assert interrupted < other["ended"], "the background run ended before the interrupt"
    run = other["result"]
    assert run.stop.reason == "max_iterations"
    assert len(run.costs) == iterations + 1


def _linear_gaussian(K, Sigma, seed):
    """A black-box agent u ~ N(-K x, Sigma) with its log-density."""
    rng = np.random.default_rng(seed)
    L = np.linalg.cholesky(Sigma)
    k = Sigma.shape[0]
    logdet = np.linalg.slogdet(Sigma)[1]

    def agent(X):
        Z = rng.standard_normal((X.shape[0], k))
        return -X @ K.T + Z @ L.T, -0.5 * (k * np.log(2 * np.pi) + logdet + (Z * Z).sum(axis=1))
    return agent


def test_score_of_a_linear_gaussian_policy_is_its_exact_cost():
    # lqc.score knows nothing of the agent but its actions and log-densities; for a
    # linear-Gaussian agent its estimate must cover the exact evaluation (3 seeds, 95%
    # intervals: each covers with probability 0.95, so the check allows 2 of them; a bias of
    # the estimator beyond the interval's width would fail it).
    p = lqc.generate(4, 2, seed=1)
    opt = p.solve()
    K = opt.K * 0.7
    Sigma = 0.5 * np.eye(2)
    exact = p.evaluate(K, Sigma).cost
    covered = 0
    for seed in range(3):
        s = lqc.score(_linear_gaussian(K, Sigma, 10 + seed), p, rollouts=2000, seed=seed)
        assert s.cost_ci95 > 0 and s.normalized_error > 0
        covered += abs(s.cost - exact) <= s.cost_ci95
        assert abs(s.cost - exact) <= 2 * s.cost_ci95, (s, exact)
    assert covered >= 2


def test_score_of_the_optimal_policy_is_zero_and_its_interval_shrinks_with_the_gap():
    p = lqc.generate(4, 2, seed=1)
    opt = p.solve()
    best = lqc.score(_linear_gaussian(opt.K, opt.Sigma, 3), p, rollouts=2000, seed=1)
    assert abs(best.normalized_error) <= 2 * best.ci95
    far = lqc.score(_linear_gaussian(0.3 * opt.K, 2 * opt.Sigma, 3), p, rollouts=2000, seed=1)
    assert far.ci95 > best.ci95 and far.normalized_error > 5 * far.ci95
    assert best.optimal_cost == opt.cost and best.horizon >= 170


def test_score_refuses_a_policy_that_returns_the_wrong_thing():
    p = lqc.generate(3, 2, seed=1)
    with pytest.raises(lqc.InvalidInputError, match="expected"):
        lqc.score(lambda X: (np.zeros((X.shape[0], 3)), np.zeros(X.shape[0])), p, rollouts=10)
    with pytest.raises(lqc.InvalidInputError, match="pair"):
        lqc.score(lambda X: np.zeros((X.shape[0], 2)), p, rollouts=10)
    with pytest.raises(lqc.InvalidInputError, match="non-finite"):
        lqc.score(lambda X: (np.full((X.shape[0], 2), np.nan), np.zeros(X.shape[0])), p, rollouts=10)
