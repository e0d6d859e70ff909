"""Hybrid-simulation targets (issue 8): J1-J9 per controller / structure / record, the cross-check against the
independent numpy loop, and the speed of a 50 s record at 4096 Hz on the Python path. Prints Markdown tables.

    .venv/bin/python benchmarks/bench_hybrid_targets.py [--quick] [--only j|crosscheck|speed]

--quick: the first 15 s of each record and fewer combinations.
"""
from __future__ import annotations

import argparse
import time

from lsffc_cosim.hybrid.crosscheck import run_loop
from lsffc_cosim.hybrid.feedforward import train_feedforward
from lsffc_cosim.hybrid.scenario import HybridSetup, simulate


def fmt(v, nd=3):
    return "-" if v is None else f"{v:.{nd}g}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", choices=["j", "crosscheck", "speed"], default=None, help="one table only")
    args = ap.parse_args()
    dur = 15.0 if args.quick else None
    t0 = time.perf_counter()
    model = train_feedforward()
    print(f"feed-forward model: trained/loaded in {time.perf_counter() - t0:.1f} s "
          f"(band-limited noise 0.1-20 Hz, 60 s, linear-kernel LS-SVM, gamma {model.gamma_:.3g})\n")

    if args.only in (None, "j"):
        table_j(args, dur, model)
    if args.only in (None, "crosscheck"):
        table_crosscheck(dur)
    if args.only in (None, "speed"):
        table_speed(args, model)


def table_j(args, dur, model):
    print("## J1-J9 (nominal plant, sensor noise on; J on the measured x_m as the benchmark defines them)\n")
    print("| structure | record x 0.4 | controller | stable | J1 ms | J2 % | J3 % | J4 % | J5 % | J6 % | J7 % | J8 % "
          "| J9 % | J2 % (actuator) | J4 % (actuator) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    combos = [(s, r) for s in ("case1", "case2") for r in ("elcentro", "kobe")]
    ctrls = ["none", "sample", "poly", "lssvm", "lssvm+fb"]
    if args.quick:
        combos, ctrls = combos[:2], ["sample", "lssvm"]
    for s, r in combos:
        for c in ctrls:
            run = simulate(HybridSetup(structure=s, record=r, controller=c, duration=dur, feedforward=model))
            J, Ja = run.J or {}, run.J_actuator or {}
            cells = [fmt(J.get(f"J{i}")) for i in range(1, 10)]
            print(f"| {s} | {r} | {c} | {run.stable} | " + " | ".join(cells) + f" | {fmt(Ja.get('J2'))} | "
                  f"{fmt(Ja.get('J4'))} |", flush=True)



def table_crosscheck(dur):
    print("\n## Cross-check: master scenario vs the independent numpy loop (case1, El Centro x 0.4, noise on)\n")
    print("| controller | J | scenario | numpy loop | rel. diff % |")
    print("|---|---|---|---|---|")
    for c in ("sample", "poly"):
        run = simulate(HybridSetup(controller=c, duration=dur))
        ref = run_loop(controller=c, duration=dur)
        for k in ("J1", "J2", "J3", "J4"):
            a, b = run.J[k], ref["J"][k]
            rel = 100 * abs(a - b) / abs(b) if b else 0.0
            print(f"| {c} | {k} | {a:.4g} | {b:.4g} | {rel:.2f} |", flush=True)



def table_speed(args, model):
    print("\n## Speed: Kobe, first 50 s at 4096 Hz (204 800 steps), Python master path\n")
    print("| controller | structure | feed-forward | wall s | us/step | x real time |")
    print("|---|---|---|---|---|---|")
    sdur = 15.0 if args.quick else 50.0
    rows = [(c, fmu, "-") for c in ("poly", "sample") for fmu in (False, True)]
    rows += [("lssvm", fmu, ff) for ff in ("slave", "fmu") for fmu in (False, True)]
    for name, fmu, ff in rows:
        run = simulate(HybridSetup(record="kobe", controller=name, duration=sdur, feedforward=model,
                                   structure_fmu=fmu, feedforward_backend=ff if ff != "-" else "fmu"))
        ffname = {"-": "-", "slave": "Python slave", "fmu": "native C FMU"}[ff]
        print(f"| {name} | {'CasADi FMU' if fmu else 'native slave'} | {ffname} | {run.wall_s:.2f} | "
              f"{run.us_per_step:.1f} | {sdur / run.wall_s:.1f} |", flush=True)


if __name__ == "__main__":
    main()
