"""Learn on your own simulator: a numpy environment with the batched protocol, learned by
lqc's model-free IPO and RPG, with the exact errors of the problem behind it.

    pip install ./crates/lqc-py matplotlib
    python examples/python/own_environment.py [--out results/own_environment]

The environment is the only thing the learners see. Because we wrote it from a known
problem, we also pass `reference=` so lqc reports exact normalized errors; with a real
plant you would leave it out and read `estimated_costs` instead.
"""
import argparse
import os

import numpy as np

import lqc


class MyEnvironment:
    """x' = A x + B u + w, w ~ N(0, W), x0 ~ N(0, D0), cost x'Qx + u'Ru: rows are rollouts."""

    def __init__(self, A, B, Q, R, W, D0):
        self.A, self.B, self.Q, self.R = A, B, Q, R
        self.state_dim, self.action_dim = B.shape
        w, V = np.linalg.eigh(W)
        self.W_sqrt = (V * np.sqrt(np.clip(w, 0, None))) @ V.T
        self.D0_chol = np.linalg.cholesky(D0)

    def reset(self, m, seed):
        self.rng = np.random.default_rng(seed)
        return self.rng.standard_normal((m, self.state_dim)) @ self.D0_chol.T

    def step(self, X, U):
        costs = np.einsum("ij,jk,ik->i", X, self.Q, X) + np.einsum("ij,jk,ik->i", U, self.R, U)
        X_next = X @ self.A.T + U @ self.B.T + self.rng.standard_normal(X.shape) @ self.W_sqrt.T
        return X_next, costs


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="results/own_environment")
    a = ap.parse_args()

    p = lqc.generate(4, 2, seed=1)  # the problem behind the environment (for the reference only)
    env = MyEnvironment(p.A, p.B, p.Q, p.R, p.W, p.D0)
    runs = {
        "IPO": lqc.model_free(env, p.gamma, p.tau, "ipo", reference=p),
        "RPG": lqc.model_free(env, p.gamma, p.tau, "rpg", iterations=200, reference=p),
    }
    for name, r in runs.items():
        print(f"{name}: normalized error {r.normalized_errors[-1]:.2e} after {r.samples[-1]:.2e} state-steps "
              f"({r.stop}); learned K =\n{np.round(r.policy.K, 3)}")
    print("optimal K* =\n", np.round(p.solve().K, 3))

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("(install matplotlib for the plot)")
        return
    os.makedirs(a.out, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, r in runs.items():
        ax.plot(r.samples[1:], np.maximum(r.normalized_errors[1:], 1e-16), marker=".", label=f"model-free {name}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("state-steps simulated")
    ax.set_ylabel("normalized error (C - C*)/|C*|")
    ax.set_title("lqc on a user-written numpy environment (n = 4, k = 2)")
    ax.legend()
    fig.tight_layout()
    path = os.path.join(a.out, "own_environment.png")
    fig.savefig(path, dpi=120)
    print("plot:", path)


if __name__ == "__main__":
    main()
