#!/usr/bin/env python3
"""`lqc solve --precision single` (single precision first) against `--precision double`, side by side by size.

    python3 bench/scale/precision.py                          # n = 400, 500, 700, 1000, 2000; 5 rounds
    python3 bench/scale/precision.py --sizes 500,1000 --runs 7 --k-ratio 0.5

Problems come from `lqc generate --n N --k K --seed 2 --npy`, K = N/4 (or `--k-ratio` N). Each round runs both
commands as whole processes, in turn (the order alternates from round to round); the table has the medians, the
median of the paired ratios (double / single: above 1, single precision first is faster), the path the default
(`--precision auto`) takes at that size, both Riccati residuals, and how far the single-first P, K and C* are
from the double-only ones (relative Frobenius norms). Results: bench/results/precision_by_size_k<ratio>n.json.
"""
import json
import os
import statistics
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import benchlib  # noqa: E402


def rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def main():
    ap = benchlib.parser(__doc__)
    ap.add_argument("--sizes", default="400,500,700,1000,2000", help="state dimensions n")
    ap.add_argument("--k-ratio", type=float, default=0.25, help="k = this times n")
    ap.add_argument("--runs", type=int, default=5, help="rounds (each runs both commands once)")
    args = ap.parse_args()
    rows = []
    for n in map(int, args.sizes.split(",")):
        k = max(1, round(args.k_ratio * n))
        with tempfile.TemporaryDirectory() as d:
            benchlib.timed_process([benchlib.LQC, "generate", "--n", str(n), "--k", str(k), "--seed", "2", "--npy",
                                    "--output", "p.json"], cwd=d)
            argv = {"single": [benchlib.LQC, "solve", "--problem", "p.json", "--output", "single.json",
                                "--precision", "single"],
                    "double": [benchlib.LQC, "solve", "--problem", "p.json", "--output", "double.json",
                               "--precision", "double"]}
            times = {"single": [], "double": []}
            for r in range(args.runs):
                for name in (("single", "double") if r % 2 == 0 else ("double", "single")):
                    times[name].append(benchlib.timed_process(argv[name], cwd=d)[0])
            benchlib.timed_process([benchlib.LQC, "solve", "--problem", "p.json", "--output", "path.json"], cwd=d)
            path = json.load(open(os.path.join(d, "path.json")))["sda_precision"]
            single, double = (json.load(open(os.path.join(d, f))) for f in ("single.json", "double.json"))
            row = {"n": n, "k": k, "path": path,
                   "single_seconds": statistics.median(times["single"]),
                   "double_seconds": statistics.median(times["double"]),
                   "paired_ratio": statistics.median(b / a for a, b in zip(times["single"], times["double"])),
                   "times": times,
                   "residual_single": single["riccati_residual"], "residual_double": double["riccati_residual"],
                   "steps_single": [single["sda_steps"], single["newton_steps"]],
                   "steps_double": [double["sda_steps"], double["newton_steps"]],
                   "rel_diff_P": rel(single["P"], double["P"]), "rel_diff_K": rel(single["K"], double["K"]),
                   "rel_diff_cost": abs(single["cost"] - double["cost"]) / abs(double["cost"])}
            rows.append(row)
            print(f"n={n}: single first {row['single_seconds']:.3f} s against {row['double_seconds']:.3f} s",
                  file=sys.stderr)
    benchlib.write_result(f"precision_by_size_k{args.k_ratio:g}n", {"command": "python3 bench/scale/precision.py " + " ".join(sys.argv[1:]),
                                                "rows": rows})
    print("| n | k | the default's path | `--precision single` | `--precision double` | double / single (paired) | "
          "residual (single, double) | SDA + Newton steps (single, double) | P, K, C* rel. diff |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['k']} | {r['path']} | {r['single_seconds']:.3f} s | {r['double_seconds']:.3f} s | "
              f"{r['paired_ratio']:.2f} | {r['residual_single']:.1e}, {r['residual_double']:.1e} | "
              f"{'+'.join(map(str, r['steps_single']))}, {'+'.join(map(str, r['steps_double']))} | "
              f"{r['rel_diff_P']:.1e}, {r['rel_diff_K']:.1e}, {r['rel_diff_cost']:.1e} |")


if __name__ == "__main__":
    main()
