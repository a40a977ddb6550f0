"""Quickstart: solve, evaluate, train and plot with lqc from Python.

    python -m venv v && v/bin/pip install ./crates/lqc-py matplotlib
    v/bin/python examples/python/quickstart.py
"""
import numpy as np

import lqc

# A problem of your own: x' = A x + B u + w, cost x'Qx + u'Ru + tau log pi(u|x), discount gamma.
A = np.array([[0.9, 0.2], [0.0, 0.8]])
B = np.array([[0.0], [1.0]])
Q = np.eye(2)
R = np.array([[1.0]])
p = lqc.Problem(A, B, Q, R, gamma=0.9, tau=0.5, W=0.01 * np.eye(2))

sol = p.solve()  # Theorem 2.1
print("K* =", sol.K, "Sigma* =", sol.Sigma, "C* =", sol.cost, "residual", sol.riccati_residual)

ev = p.evaluate(np.array([[0.1, 0.1]]), np.eye(1))  # exact evaluation of another policy
print("C(K, Sigma) =", ev.cost, "grad_K =", ev.grad_K)

# The paper's random setup, and its algorithms.
big = lqc.generate(50, 10, seed=1)
runs = {alg: big.train(alg, iterations=12 if alg != "rpg" else 300) for alg in ["ipo", "gauss-newton", "rpg"]}
for alg, r in runs.items():
    print(f"{alg:13s} final normalized error {r.normalized_errors[-1]:.2e} ({r.stop})")

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for alg, r in runs.items():
        plt.semilogy(np.maximum(np.abs(r.normalized_errors), 1e-17), label=alg)
    plt.xlabel("iteration")
    plt.ylabel("normalized error (C - C*)/|C*|")
    plt.legend()
    plt.savefig("quickstart.png", dpi=120)
    print("wrote quickstart.png")
except ImportError:
    print("matplotlib is not installed: skipping the plot")
