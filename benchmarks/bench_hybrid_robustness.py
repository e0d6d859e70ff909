"""Robustness of the hybrid loop (issue 8): N perturbed-plant trials (benchmark sigmas), stable fraction and J
statistics, via `run_hybrid` (local processes, or Dask with --scheduler). Prints a Markdown table.

    .venv/bin/python benchmarks/bench_hybrid_robustness.py [--trials 100] [--controller lssvm] [--duration S]
"""
from __future__ import annotations

import argparse
import tempfile

from lsffc_cosim.hybrid.run import run_hybrid


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--controller", default="lssvm")
    ap.add_argument("--structure", default="case1")
    ap.add_argument("--record", default="elcentro")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="bench-hybrid-rob-")
    s = run_hybrid(structure=args.structure, record=args.record, controller=args.controller, trials=args.trials,
                   seed=args.seed, scheduler=args.scheduler, workers=args.workers, duration=args.duration,
                   out_dir=out, progress=True)
    agg = s["robustness"]
    print(f"## {args.controller}: {args.structure}, {args.record} x 0.4, {args.trials} perturbed trials "
          f"(seed {args.seed})\n")
    print(f"stable fraction: **{agg['stable_fraction']:.3f}** ({agg['n_stable']} / {agg['n_trials']}); "
          f"total {s['timing']['total_s']:.0f} s; output {out}\n")
    print("| criterion | nominal | mean | std | min | max |")
    print("|---|---|---|---|---|---|")
    for k, st in agg["J_stats"].items():
        nom = s["J"][k] if s["J"] else float("nan")
        print(f"| {k} | {nom:.3g} | {st['mean']:.3g} | {st['std']:.3g} | {st['min']:.3g} | {st['max']:.3g} |")


if __name__ == "__main__":
    main()
