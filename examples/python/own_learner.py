"""Your own learner on lqc's driver: a numpy certainty equivalence in ~30 lines.

Each update rolls the current policy out (`sample`), fits [A B] and the quadratic stage
cost by least squares over every transition so far, and returns the estimated problem's
optimum (Theorem 2.1). The driver counts state-steps, computes exact errors against the
reference problem and stops by its rules, as it does for the library's learners.

    python examples/python/own_learner.py
"""
import numpy as np

import lqc


class CertaintyEquivalence:
    def __init__(self, gamma, tau, rollouts=2, horizon=40):
        self.gamma, self.tau, self.rollouts, self.horizon = gamma, tau, rollouts, horizon
        self.Z, self.Xn, self.c = [], [], []

    def update(self, policy, sample):
        t = sample(policy.K, policy.Sigma, self.rollouts, self.horizon)
        self.Z.append(np.hstack([t.X, t.U]))
        self.Xn.append(t.X_next)
        self.c.append(t.cost)
        Z, Xn, c = np.vstack(self.Z), np.vstack(self.Xn), np.concatenate(self.c)
        n, d = t.X.shape[1], Z.shape[1]
        AB = np.linalg.lstsq(Z, Xn, rcond=None)[0].T  # x' = A x + B u + w
        F = np.einsum("ri,rj->rij", Z, Z).reshape(len(Z), -1)  # c = z^T M z
        M = np.linalg.lstsq(F, c, rcond=None)[0].reshape(d, d)
        M = (M + M.T) / 2
        w, V = np.linalg.eigh(M[:n, :n])
        Q, R = (V * np.maximum(w, 0.0)) @ V.T, M[n:, n:]
        try:
            return lqc.Problem(AB[:, :n], AB[:, n:], Q, R, self.gamma, self.tau).solve().policy
        except lqc.LqcError:
            return policy  # too few data for a stabilizable estimate: keep the policy


if __name__ == "__main__":
    p = lqc.generate(4, 2, seed=1)
    run = lqc.model_free(lqc.Simulator(p), p.gamma, p.tau, algorithm=CertaintyEquivalence(p.gamma, p.tau),
                         iterations=10, reference=p, seed=0)
    print("iteration  state-steps  normalized error")
    for t, (s, e) in enumerate(zip(run.samples, run.normalized_errors)):
        print(f"{t:9d}  {int(s):11d}  {e:.3e}")
    print(f"stopped by {run.stop.reason}; settings {run.settings}")
