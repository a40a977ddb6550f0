"""A Gymnasium agent against lqc's learners, on the problem whose optimum lqc knows.

Stable-Baselines3's SAC (maximum-entropy RL: it maximizes E sum_t gamma^t (r + alpha H(pi)),
with r = -c that is exactly lqc's objective for alpha = tau) learns on lqc.gym.LqcEnv;
lqc's model-free learners (certainty equivalence, IPO on the replayed critic, RPG from the
critic, zeroth-order RPG) learn on the same problem. Every method's normalized error
(C - C*)/|C*| is plotted against the state-steps it simulated:

* lqc's learners return Gaussian policies N(-K x, Sigma), evaluated exactly;
* SAC's policy is a tanh-squashed Gaussian network: it is scored by ``lqc.score`` (Monte
  Carlo in the true dynamics with the optimal policy on the same initial states and noise
  as a control variate, so the 95% interval shrinks with the gap).

SAC needs a bounded action space: the agent acts in [-1, 1]^k, scaled to
[-bound, bound]^k with bound = 4 x the largest action the optimal policy takes on sampled
states (so the optimum is representable up to the squashing); the log-density in u-space
is SAC's minus k log(bound).

    pip install ./crates/lqc-py "stable-baselines3>=2" gymnasium matplotlib
    python examples/python/gymnasium_agents.py [--steps 30000] [--out results/agents]

(``pip install "stable-baselines3>=2"`` pulls PyTorch from PyPI: about 3 GB with its CUDA
libraries, which it runs without.)

Not run in CI (torch is large). The table it prints is in BENCHMARKS.md.
"""
import argparse
import json
import os
import time

import numpy as np

import lqc
import lqc.gym


def parse():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--k", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1, help="problem and agent seed")
    ap.add_argument("--steps", type=int, default=30_000, help="SAC's environment steps")
    ap.add_argument("--evals", type=int, default=10, help="evaluations of SAC's policy")
    ap.add_argument("--mc", type=int, default=400, help="lqc.score rollouts an evaluation")
    ap.add_argument("--out", default="results/agents")
    return ap.parse_args()


def main():
    a = parse()
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback
    import gymnasium
    import torch

    torch.manual_seed(a.seed)
    p = lqc.generate(a.n, a.k, seed=a.seed)
    opt = p.solve()
    horizon = lqc._lqc.default_horizon(p.gamma)
    rng = np.random.default_rng(a.seed)
    X = rng.standard_normal((1000, p.n)) @ np.linalg.cholesky(p.D0).T
    bound = 4.0 * float(np.max(np.abs(X @ opt.K.T)) + 3 * np.sqrt(np.max(np.diag(opt.Sigma))))

    class Scaled(gymnasium.ActionWrapper):
        def __init__(self, env):
            super().__init__(env)
            self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (p.k,), np.float64)

        def action(self, act):
            return bound * np.asarray(act, dtype=np.float64)

    env = Scaled(lqc.gym.LqcEnv(p, max_episode_steps=horizon))

    def sac_score(model):
        """lqc.score of SAC's stochastic policy: actions in u-space and their log-densities
        (SAC's, minus k log(bound) for the scaling)."""
        actor = model.policy.actor

        def policy(X):
            with torch.no_grad():
                act, logp = actor.action_log_prob(torch.as_tensor(X, dtype=torch.float32))
            U = bound * act.numpy().astype(np.float64)
            return U, logp.numpy().astype(np.float64) - p.k * np.log(bound)

        return lqc.score(policy, p, rollouts=a.mc, seed=10_000 + a.seed)

    rows = []

    class Eval(BaseCallback):
        def __init__(self, every):
            super().__init__()
            self.every = every

        def _on_step(self):
            if self.num_timesteps % self.every == 0:
                sc = sac_score(self.model)
                e, h = sc.normalized_error, sc.ci95
                rows.append({"samples": self.num_timesteps, "error": e, "half_width": h})
                print(f"SAC {self.num_timesteps:7d} steps: normalized error {e:.3e} ± {h:.1e}", flush=True)
            return True

    t0 = time.time()
    model = SAC("MlpPolicy", env, gamma=p.gamma, ent_coef=p.tau, seed=a.seed, verbose=0, learning_starts=1000)
    model.learn(total_timesteps=a.steps, callback=Eval(max(a.steps // a.evals, 1)))
    sac_seconds = time.time() - t0

    lqc_runs = {}
    learners = (("ce", "ce", {}), ("ipo", "ipo", {}), ("rpg-critic", "rpg", {"gradient": "critic"}),
                ("rpg", "rpg", {"iterations": 300}))
    for name, alg, kw in learners:
        t = time.time()
        r = p.model_free(alg, seed=a.seed, **kw)
        lqc_runs[name] = {"samples": r.samples.tolist(), "errors": r.normalized_errors.tolist(),
                          "seconds": time.time() - t}

    os.makedirs(a.out, exist_ok=True)
    summary = {"problem": {"n": p.n, "k": p.k, "seed": a.seed, "gamma": p.gamma, "tau": p.tau},
               "optimal_cost": opt.cost, "action_bound": bound, "sac": rows, "sac_seconds": sac_seconds,
               "lqc": lqc_runs}
    with open(os.path.join(a.out, "agents.json"), "w") as f:
        json.dump(summary, f, indent=1)

    def first_below(samples, errors, level):
        hit = [s for s, e in zip(samples, errors) if e <= level]
        return f"{hit[0]:.2e}" if hit else "not reached"

    print("\n| method | samples | final normalized error | samples to 1e-1 | to 1e-2 | to 1e-4 | seconds |")
    print("|---|---|---|---|---|---|---|")
    s, e = [r["samples"] for r in rows], [r["error"] for r in rows]
    print(f"| SAC (SB3, ent_coef = tau; lqc.score) | {s[-1]:.2e} | {e[-1]:.2e} ± {rows[-1]['half_width']:.0e} | "
          f"{first_below(s, e, 0.1)} | {first_below(s, e, 0.01)} | {first_below(s, e, 1e-4)} | {sac_seconds:.0f} |")
    for alg, r in lqc_runs.items():
        print(f"| lqc model-free {alg} | {r['samples'][-1]:.2e} | {r['errors'][-1]:.2e} | "
              f"{first_below(r['samples'][1:], r['errors'][1:], 0.1)} | "
              f"{first_below(r['samples'][1:], r['errors'][1:], 0.01)} | "
              f"{first_below(r['samples'][1:], r['errors'][1:], 1e-4)} | {r['seconds']:.1f} |")

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.errorbar(s, np.maximum(e, 1e-8), yerr=[r["half_width"] for r in rows], marker="o", label="SAC (Stable-Baselines3)")
    for alg, r in lqc_runs.items():
        ax.plot(r["samples"][1:], np.maximum(r["errors"][1:], 1e-16), label=f"lqc model-free {alg}")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("state-steps simulated")
    ax.set_ylabel("normalized error (C - C*)/|C*|")
    ax.set_title(f"n = {p.n}, k = {p.k}, gamma = {p.gamma}, tau = {p.tau:.3g}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "agents.png"), dpi=120)
    print("plot:", os.path.join(a.out, "agents.png"))


if __name__ == "__main__":
    main()
