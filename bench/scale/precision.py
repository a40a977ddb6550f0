#!/usr/bin/env python3
"""`lqc solve` with single precision first (the default) against `--precision double`, side by side by size.

    python3 bench/scale/precision.py                          # n = 200, 300, 400, 500, 1000, 2000; 5 rounds
    python3 bench/scale/precision.py --sizes 500,1000 --runs 7 --k-ratio 0.5

Problems come from `lqc generate --n N --k K --seed 2 --npy`, K = N/4 (or `--k-ratio` N). Each round runs both commands as whole
processes, in turn (the order alternates from round to round); the table has the medians, the median of the
paired ratios (double / default: above 1, the default is faster), which path the default took
(`sda_precision`), both Riccati residuals, and how far the default's P, K and C* are from the double-only
ones (relative Frobenius norms). Results: bench/results/precision_by_size_k<ratio>n.json.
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
    ap.add_argument("--sizes", default="200,300,400,500,1000,2000", help="state dimensions n")
    ap.add_argument("--k-ratio", type=float, default=0.25, help="k = this times n")
    ap.add_argument("--runs", type=int, default=5, help="rounds (each runs both commands once)")
    args = ap.parse_args()
    rows = []
    for n in map(int, args.sizes.split(",")):
        k = max(1, round(args.k_ratio * n))
        with tempfile.TemporaryDirectory() as d:
            benchlib.timed_process([benchlib.LQC, "generate", "--n", str(n), "--k", str(k), "--seed", "2", "--npy",
                                    "--output", "p.json"], cwd=d)
            argv = {"default": [benchlib.LQC, "solve", "--problem", "p.json", "--output", "auto.json"],
                    "double": [benchlib.LQC, "solve", "--problem", "p.json", "--output", "double.json",
                               "--precision", "double"]}
            times = {"default": [], "double": []}
            for r in range(args.runs):
                for name in (("default", "double") if r % 2 == 0 else ("double", "default")):
                    times[name].append(benchlib.timed_process(argv[name], cwd=d)[0])
            auto, double = (json.load(open(os.path.join(d, f))) for f in ("auto.json", "double.json"))
            row = {"n": n, "k": k, "path": auto["sda_precision"],
                   "default_seconds": statistics.median(times["default"]),
                   "double_seconds": statistics.median(times["double"]),
                   "paired_ratio": statistics.median(b / a for a, b in zip(times["default"], times["double"])),
                   "times": times,
                   "residual_default": auto["riccati_residual"], "residual_double": double["riccati_residual"],
                   "steps_default": [auto["sda_steps"], auto["newton_steps"]],
                   "steps_double": [double["sda_steps"], double["newton_steps"]],
                   "rel_diff_P": rel(auto["P"], double["P"]), "rel_diff_K": rel(auto["K"], double["K"]),
                   "rel_diff_cost": abs(auto["cost"] - double["cost"]) / abs(double["cost"])}
            rows.append(row)
            print(f"n={n}: {row['path']}, {row['default_seconds']:.3f} s against {row['double_seconds']:.3f} s",
                  file=sys.stderr)
    benchlib.write_result(f"precision_by_size_k{args.k_ratio:g}n", {"command": "python3 bench/scale/precision.py " + " ".join(sys.argv[1:]),
                                                "rows": rows})
    print("| n | k | default's path | default | `--precision double` | double / default (paired) | "
          "residual (default, double) | SDA + Newton steps (default, double) | P, K, C* rel. diff |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['k']} | {r['path']} | {r['default_seconds']:.3f} s | {r['double_seconds']:.3f} s | "
              f"{r['paired_ratio']:.2f} | {r['residual_default']:.1e}, {r['residual_double']:.1e} | "
              f"{'+'.join(map(str, r['steps_default']))}, {'+'.join(map(str, r['steps_double']))} | "
              f"{r['rel_diff_P']:.1e}, {r['rel_diff_K']:.1e}, {r['rel_diff_cost']:.1e} |")


if __name__ == "__main__":
    main()
