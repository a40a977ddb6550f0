"""Side-by-side benchmark of lqc against SciPy, in one run, on the same problems.

    python3 bench/compare.py            # full: n in {100, 400, 1000}, process runs at n=500
    python3 bench/compare.py --quick    # n in {100, 400}, fewer repeats

Problems are written once by `lqc generate --npy` and read by both sides. Kernels are
timed in-process (Rust: crates/lqc-cli/examples/kernel_timings.rs; SciPy: this script),
whole commands as processes (`lqc solve|evaluate` against bench/scipy_solve.py and
bench/scipy_evaluate.py, which load the same .npy files and write the same JSON keys).
Medians of the repeats are reported with the ratio SciPy / lqc. OPENBLAS_CORETYPE and
OPENBLAS_L2_SIZE are unset for the SciPy side (they slow current numpy).
Results: bench/results/latest.json and a markdown table on stdout.
"""
import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy
import scipy.linalg as sl

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LQC = os.path.join(ROOT, "target", "release", "lqc")
KT = os.path.join(ROOT, "target", "release", "examples", "kernel_timings")
ENV = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")}


def run(cmd):
    subprocess.run(cmd, check=True, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def timed(f, reps):
    ts = []
    out = None
    for _ in range(reps):
        t = time.perf_counter()
        out = f()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), ts, out


def generate(d, n, k, seed=1):
    p = os.path.join(d, f"p{n}.json")
    run([LQC, "generate", "--n", str(n), "--k", str(k), "--seed", str(seed), "--npy", "--output", p])
    return p, f"p{n}"


def kernels(d, n, k, reps, scipy_dare):
    path, stem = generate(d, n, k)
    g = json.load(open(path))["gamma"]
    out = subprocess.run([KT, d, stem, str(g), str(reps)], check=True, stdout=subprocess.PIPE, env=ENV).stdout
    rust = json.loads(out)
    A, B, Q, R = (np.load(os.path.join(d, f"{stem}_{m}.npy")) for m in "ABQR")
    K0 = np.full((k, n), 0.01)
    L = A - B @ K0
    M = Q + K0.T @ R @ K0
    rho = math.sqrt(g) * max(abs(np.linalg.eigvals(L)))
    L99 = L * (0.99 / rho)
    sg = math.sqrt(g)
    row = {"n": n, "k": k, "rust": rust}
    row["scipy_stein"], _, X = timed(lambda: sl.solve_discrete_lyapunov(sg * L.T, M), reps)
    row["scipy_stein99"], _, X99 = timed(lambda: sl.solve_discrete_lyapunov(sg * L99.T, M), reps)
    if scipy_dare:
        row["scipy_riccati"], _, P = timed(lambda: sl.solve_discrete_are(sg * A, sg * B, Q, R), max(1, reps // 2))
    def ipo_iteration():
        # One IPO iteration as a SciPy user writes it: P_K by a Stein solve, then the update.
        P = sl.solve_discrete_lyapunov(sg * L.T, M)
        H = R + g * B.T @ P @ B
        E = H @ K0 - g * B.T @ P @ A
        return K0 - np.linalg.solve(H, E), 0.5 * np.linalg.inv(H)
    row["scipy_ipo"], _, _ = timed(ipo_iteration, reps)
    res = lambda X, F: np.linalg.norm(X - M - F.T @ X @ F) / (np.linalg.norm(X) + np.linalg.norm(M) + np.linalg.norm(F.T @ X @ F))
    row["scipy_stein_residual"] = float(res(X, sg * L))
    row["scipy_stein99_residual"] = float(res(X99, sg * L99))
    return row


def processes(d, n, k, reps):
    path, stem = generate(d, n, k, seed=2)
    here = os.path.dirname(os.path.abspath(__file__))
    sol_l, sol_s = os.path.join(d, "sol_lqc.json"), os.path.join(d, "sol_scipy.json")
    t_l, _, _ = timed(lambda: run([LQC, "solve", "--problem", path, "--output", sol_l]), reps)
    t_s, _, _ = timed(lambda: run([sys.executable, os.path.join(here, "scipy_solve.py"), path, sol_s]), reps)
    a, b = json.load(open(sol_l)), json.load(open(sol_s))
    agree_K = float(np.linalg.norm(np.array(a["K"]) - np.array(b["K"])) / np.linalg.norm(np.array(b["K"])))
    agree_C = abs(a["cost"] - b["cost"]) / abs(b["cost"])
    pol = os.path.join(d, "pol.json")
    json.dump({"K": np.full((k, n), 0.01).tolist(), "Sigma": np.eye(k).tolist()}, open(pol, "w"))
    ev_l, ev_s = os.path.join(d, "ev_lqc.json"), os.path.join(d, "ev_scipy.json")
    e_l, _, _ = timed(lambda: run([LQC, "evaluate", "--problem", path, "--policy", pol, "--output", ev_l]), reps)
    e_s, _, _ = timed(lambda: run([sys.executable, os.path.join(here, "scipy_evaluate.py"), path, pol, ev_s]), reps)
    c, e = json.load(open(ev_l)), json.load(open(ev_s))
    agree_gK = float(np.linalg.norm(np.array(c["grad_K"]) - np.array(e["grad_K"])) / np.linalg.norm(np.array(e["grad_K"])))
    return {"n": n, "k": k, "lqc_solve": t_l, "scipy_solve": t_s, "solve_rel_diff_K": agree_K, "solve_rel_diff_cost": agree_C,
            "lqc_evaluate": e_l, "scipy_evaluate": e_s, "evaluate_rel_diff_grad_K": agree_gK}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=None)
    args = ap.parse_args()
    reps = args.repeats or (3 if args.quick else 5)
    subprocess.run(["cargo", "build", "--release", "-p", "lqc-cli", "--bin", "lqc", "--example", "kernel_timings"],
                   check=True, cwd=ROOT)
    sizes = [(100, 50), (400, 200)] + ([] if args.quick else [(1000, 500)])
    out = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform()},
           "versions": {"scipy": scipy.__version__, "numpy": np.__version__, "python": platform.python_version()},
           "repeats": reps, "kernels": [], "processes": None}
    with tempfile.TemporaryDirectory() as d:
        for n, k in sizes:
            print(f"kernels n={n} k={k} ...", file=sys.stderr)
            out["kernels"].append(kernels(d, n, k, reps if n < 1000 else max(1, reps // 2), scipy_dare=True))
        print("processes n=500 k=250 ...", file=sys.stderr)
        out["processes"] = processes(d, 500, 250, reps)
    os.makedirs(os.path.join(ROOT, "bench", "results"), exist_ok=True)
    json.dump(out, open(os.path.join(ROOT, "bench", "results", "latest.json"), "w"), indent=1)
    print(f"SciPy {scipy.__version__}, NumPy {np.__version__}, {os.cpu_count()} CPUs, medians of {reps} runs (seconds)\n")
    print("| kernel | n | k | lqc | SciPy | SciPy / lqc | lqc residual | SciPy residual |")
    print("|---|---|---|---|---|---|---|---|")
    for r in out["kernels"]:
        ru = r["rust"]
        print(f"| Stein, L = A - B K0 (rho {ru['stein_rho']:.2f}) | {r['n']} | {r['k']} | {ru['stein']:.4f} | {r['scipy_stein']:.4f} | "
              f"{r['scipy_stein'] / ru['stein']:.1f}x | {ru['stein_residual']:.1e} | {r['scipy_stein_residual']:.1e} |")
        print(f"| Stein, rho(sqrt(g) L) = 0.99 | {r['n']} | {r['k']} | {ru['stein99']:.4f} | {r['scipy_stein99']:.4f} | "
              f"{r['scipy_stein99'] / ru['stein99']:.1f}x | {ru['stein99_residual']:.1e} | {r['scipy_stein99_residual']:.1e} |")
        print(f"| IPO iteration (Stein + update) | {r['n']} | {r['k']} | {ru['ipo']:.4f} | {r['scipy_ipo']:.4f} | "
              f"{r['scipy_ipo'] / ru['ipo']:.1f}x | | |")
        if "scipy_riccati" in r:
            print(f"| Riccati (Theorem 2.1 P) | {r['n']} | {r['k']} | {ru['riccati']:.4f} | {r['scipy_riccati']:.4f} | "
                  f"{r['scipy_riccati'] / ru['riccati']:.1f}x | {ru['riccati_residual']:.1e} | |")
    p = out["processes"]
    print("\n| whole process | n | k | lqc | SciPy script | SciPy / lqc | agreement |")
    print("|---|---|---|---|---|---|---|")
    print(f"| `lqc solve` (.npy inputs) | {p['n']} | {p['k']} | {p['lqc_solve']:.3f} | {p['scipy_solve']:.3f} | "
          f"{p['scipy_solve'] / p['lqc_solve']:.1f}x | K rel. diff {p['solve_rel_diff_K']:.1e}, C* {p['solve_rel_diff_cost']:.1e} |")
    print(f"| `lqc evaluate` | {p['n']} | {p['k']} | {p['lqc_evaluate']:.3f} | {p['scipy_evaluate']:.3f} | "
          f"{p['scipy_evaluate'] / p['lqc_evaluate']:.1f}x | grad_K rel. diff {p['evaluate_rel_diff_grad_K']:.1e} |")


if __name__ == "__main__":
    main()
