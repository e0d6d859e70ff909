"""Numerical paper study (issue 4) targets: max steady normalized error per model / test / variant against the
0.5 % target, and the wall time of the whole study (target <= 180 s) by phase. Prints Markdown tables.

    .venv/bin/python benchmarks/bench_paper_numerical.py [--quick] [--out DIR] [--paper-seeds 0,1,2]

Runs exactly what `lsffc-cosim paper numerical --out DIR` runs (`run_numerical_study`). ``--paper-seeds``
instead reruns only the paper configuration (RBF, 100 stop operators, CSA + Nelder-Mead) with other seeds of the
CSA walkers and CV folds: how much of its error is the search's luck.
"""
from __future__ import annotations

import argparse
import os
import tempfile

from lsffc_cosim.paper.numerical import VARIANTS, StudyConfig, run_numerical_study


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=None)
    ap.add_argument("--paper-seeds", default=None, help="comma-separated seeds: paper configuration only")
    args = ap.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="bench-paper-numerical-")
    if args.paper_seeds:
        return paper_seeds([int(x) for x in args.paper_seeds.split(",")], out)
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
    print(f"Fits and runs are summed over the {s['config'].get('jobs', 1)} worker processes; `parallel_steps_wall` is "
          "their wall time.\n")
    print("| phase | s |")
    print("|---|---|")
    for k, v in s["timings"].items():
        print(f"| {k[:-2]} | {v:.1f} |")
    print(f"| **total** | **{s['elapsed_s']:.1f}** |")
    print(f"\noutput: {out}")


def paper_seeds(seeds, out):
    print("## Paper configuration, max steady normalized error (%) per seed\n")
    rows = {}
    for seed in seeds:
        cfg = StudyConfig(variants={"paper": VARIANTS["paper"]}, best_variant="paper", untrained=None, seed=seed)
        s = run_numerical_study(f"{out}/seed{seed}", progress=False, config=cfg)
        tun = {m: d["tuning"] for m, d in s["variants"]["paper"]["models"].items()}
        rows[seed] = (s["rows"], tun)
    tests = [(r["model"], r["test"]) for r in next(iter(rows.values()))[0]]
    print("| seed | " + " | ".join(f"M{m} #{n}" for m, n in tests) + " | gamma (M1, M2, M3) | sigma2 (M1, M2, M3) |")
    print("|---|" + "---|" * len(tests) + "---|---|")
    for seed, (rr, tun) in rows.items():
        g = ", ".join(f"{tun[m]['gamma']:.2g}" for m in sorted(tun))
        s2 = ", ".join(f"{tun[m]['sigma2']:.2g}" for m in sorted(tun))
        print(f"| {seed} | " + " | ".join(f"{r['lssvm_paper_max_steady_ne_pct']:.3g}" for r in rr) + f" | {g} | {s2} |")


if __name__ == "__main__":
    main()
