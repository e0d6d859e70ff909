"""Numerical paper study (issue 4) targets: max steady normalized error per model / test / variant against the
0.5 % target, and the wall time of the whole study (target <= 180 s) by phase. Prints Markdown tables.

    .venv/bin/python benchmarks/bench_paper_numerical.py [--quick] [--out DIR]

Runs exactly what `lsffc-cosim paper numerical --out DIR` runs (`run_numerical_study`).
"""
from __future__ import annotations

import argparse
import os
import tempfile

from lsffc_cosim.paper.numerical import run_numerical_study


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="bench-paper-numerical-")
    s = run_numerical_study(out, quick=args.quick, progress=False)
    variants = list(s["variants"])
    print(f"## Max steady normalized error (%), target <= 0.5 % for the best variant `{s['best_variant']}`\n")
    print("| model | test | PIDF | " + " | ".join(variants) + " | paper (LS-SVM) | best <= 0.5 % |")
    print("|---|---|---|" + "---|" * len(variants) + "---|---|")
    for r in s["rows"]:
        cells = [f"{r[f'lssvm_{v}_max_steady_ne_pct']:.3f}" for v in variants]
        ok = "yes" if r["lssvm_max_steady_ne_pct"] <= 0.5 else "NO"
        print(f"| {r['model']} | Data #{r['test']} | {r['pid_max_steady_ne_pct']:.3f} | " + " | ".join(cells) +
              f" | {r['paper_lssvm_max_steady_ne_pct']} | {ok} |")
    for u in s["untrained"]:
        cells = [f"{u[f'lssvm_{v}_max_steady_ne_pct']:.3f}" for v in variants]
        print(f"| {u['model']} | {u['excitation']} | {u['pid_max_steady_ne_pct']:.3f} | " + " | ".join(cells) +
              " | - | (untrained) |")
    print(f"\n## Wall time (target <= 180 s; {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f})\n")
    print("| phase | s |")
    print("|---|---|")
    for k, v in s["timings"].items():
        print(f"| {k[:-2]} | {v:.1f} |")
    print(f"| **total** | **{s['elapsed_s']:.1f}** |")
    print(f"\noutput: {out}")


if __name__ == "__main__":
    main()
