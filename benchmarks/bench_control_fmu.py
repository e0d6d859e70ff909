"""Controller FMU benchmark: microseconds per step of each controller FMU from fmpy and from C (issue 6, part 7).

Rows:

* LS-SVM feed-forward, linear kernel, 100 stop operators: native C FMU (FMI 2) from the plain C host
  (`lsffc_cosim.fmi.chost`, dlopen + fmi2 calls, set input + doStep + get outputs) and from fmpy
  (``setReal`` + ``getReal`` + ``doStep`` through fmpy's FMU2Slave); the pythonfmu FMU from fmpy (it cannot load in
  a C host: no libpython); the in-process `FeedForwardController` slave for reference.
  **Target: native <= 2 us/step from C.**
* LS-SVM feed-forward, RBF kernel, 100 stop operators, n support vectors (dual solution on n training samples, so
  every sample is a support vector): native C from the C host and from fmpy, against n. The kernel sum is the
  hand-written C of ``fmu/controller/kernel_sum.c``; with ``--casadi-loops`` also the same FMU with the sum left to
  CasADi's generated loops (``native_c=False``, the code before that C existed), from the C host.
* PIDF: native C (C host, fmpy), pythonfmu (fmpy), in-process slave.

Each C figure is the minimum over ``--repeat`` runs of ``--steps`` steps, the host process pinned to ``--cpu``; each
Python figure the minimum over ``--repeat`` loops. The models are trained here on a synthetic hysteretic record
(the benchmark measures cost, not accuracy). Build time (CasADi codegen + gcc, uncached) is reported too.

Run: .venv/bin/python benchmarks/bench_control_fmu.py [--steps 20000] [--repeat 5] [--support 50,200,1000,2000]
     [--cpu 0] [--casadi-loops] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

DT = 1e-3


def pin(cpu=0):
    try:
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError):
        pass


def record(n, amp=0.01, cycles=4.0):
    from lsffc_cosim.learning.hysteresis import stop_operator

    t = np.arange(n) * DT
    f = cycles / (n * DT)
    x = amp * np.sin(2 * np.pi * f * t) * (0.6 + 0.4 * np.sin(2 * np.pi * 0.37 * f * t))
    v = 40.0 * x + 0.02 * np.gradient(x, DT) + 25.0 * stop_operator(x, 0.2 * amp)
    return x, v


def reference_input(n):
    return 0.008 * np.sin(2 * np.pi * 1.1 * np.arange(n) * DT)


def fmpy_us_per_step(fmu, inputs: dict[str, np.ndarray], outputs, repeat):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu))
    ivr, ovr = [vr[n] for n in inputs], [vr[n] for n in outputs]
    U = np.column_stack(list(inputs.values()))
    best = float("inf")
    for _ in range(repeat):
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bench")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        rows = U.tolist()
        t0 = time.perf_counter()
        for k, row in enumerate(rows):
            f.setReal(ivr, row)
            f.getReal(ovr)
            f.doStep(k * DT, DT)
        best = min(best, (time.perf_counter() - t0) / len(rows) * 1e6)
        f.terminate()
        f.freeInstance()
    return best


def c_us_per_step(fmu, inputs, outputs, repeat, cpu=0):
    from lsffc_cosim.fmi.chost import run_fmu

    return run_fmu(fmu, inputs, outputs, h=DT, repeat=repeat, cpu=cpu).us_per_step


def slave_us_per_step(make, inputs: dict[str, np.ndarray], outputs, repeat):
    U = np.column_stack(list(inputs.values())).tolist()
    names = list(inputs)
    best = float("inf")
    for _ in range(repeat):
        s = make()
        s.setup(0.0)
        t0 = time.perf_counter()
        for k, row in enumerate(U):
            s.set(names, row)
            s.get(outputs)
            s.step(k * DT, DT)
        best = min(best, (time.perf_counter() - t0) / len(U) * 1e6)
    return best


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--support", default="50,100,200,500,1000,2000",
                    help="comma-separated numbers of RBF support vectors")
    ap.add_argument("--cpu", type=int, default=0, help="CPU to pin this process and the C host to (default 0)")
    ap.add_argument("--casadi-loops", action="store_true",
                    help="also time each RBF FMU with the kernel sum as CasADi's generated loops (native_c=False)")
    ap.add_argument("--json", help="also write the rows as JSON here")
    args = ap.parse_args(argv)
    pin(args.cpu)
    with tempfile.TemporaryDirectory(prefix="bench-control-") as work:   # FMUs and build cache, removed after
        os.environ.setdefault("LSFFC_COSIM_CACHE", str(Path(work) / "cache"))  # uncached builds
        rows = _run(args, Path(work))
    _print(args, rows)


def _run(args, tmp):
    from lsffc_cosim.control.feedforward import FeedForwardController
    from lsffc_cosim.control.fmu_native import build_feedforward_native_fmu, build_pidf_native_fmu
    from lsffc_cosim.control.fmu_python import build_feedforward_fmu, build_pidf_fmu
    from lsffc_cosim.control.pidf import PIDF
    from lsffc_cosim.learning.inverse import InverseHysteresisModel

    rows = []
    x_ref = reference_input(args.steps)
    ffwd_in, ffwd_out = {"x_des": x_ref}, ["u"]

    def row(controller, fmu_kind, host, us, build_s=None, **extra):
        rows.append({"controller": controller, "fmu": fmu_kind, "host": host, "us_per_step": us,
                     "build_s": build_s, **extra})

    # linear kernel, 100 stop operators
    x, v = record(3000)
    lin = InverseHysteresisModel(n_operators=100, kernel="linear", tune=False).fit(x, v, DT)
    model_path = lin.save(tmp / "linear.npz")
    nat, bt = timed(lambda: build_feedforward_native_fmu(lin, tmp / "lin_native.fmu"))
    name = "LS-SVM ffwd, linear, 100 stop ops"
    row(name, "native C (FMI 2)", "C host", c_us_per_step(nat, ffwd_in, ffwd_out, args.repeat, args.cpu), bt)
    row(name, "native C (FMI 2)", "fmpy", fmpy_us_per_step(nat, ffwd_in, ffwd_out, args.repeat))
    py, bt = timed(lambda: build_feedforward_fmu(model_path, tmp / "lin_python.fmu"))
    row(name, "pythonfmu (FMI 2)", "fmpy", fmpy_us_per_step(py, ffwd_in, ffwd_out, args.repeat), bt)
    row(name, "pythonfmu (FMI 2)", "C host", None, note="does not load without libpython")
    row(name, "in-process slave", "Python", slave_us_per_step(lambda: FeedForwardController(lin), ffwd_in,
                                                               ffwd_out, args.repeat))

    # RBF kernel against the number of support vectors
    for n_sv in [int(s) for s in args.support.split(",") if s.strip()]:
        x, v = record(n_sv, cycles=max(2.0, n_sv / 250))
        m, fit_s = timed(lambda: InverseHysteresisModel(n_operators=100, kernel="rbf", tune=False,
                                                        solver="dual").fit(x, v, DT))
        assert m.support_vectors_.shape[0] == n_sv
        nat, bt = timed(lambda: build_feedforward_native_fmu(m, tmp / f"rbf{n_sv}.fmu"))
        name = f"LS-SVM ffwd, RBF, 100 stop ops, {n_sv} SV"
        row(name, "native C (FMI 2)", "C host", c_us_per_step(nat, ffwd_in, ffwd_out, args.repeat, args.cpu), bt,
            n_support=n_sv)
        if args.casadi_loops:
            old, bt = timed(lambda: build_feedforward_native_fmu(m, tmp / f"rbf{n_sv}_loops.fmu", native_c=False))
            row(name, "native C, CasADi loops (FMI 2)", "C host",
                c_us_per_step(old, ffwd_in, ffwd_out, args.repeat, args.cpu), bt, n_support=n_sv)
        row(name, "native C (FMI 2)", "fmpy", fmpy_us_per_step(nat, ffwd_in, ffwd_out, args.repeat),
            n_support=n_sv)
        row(name, "in-process slave", "Python", slave_us_per_step(lambda: FeedForwardController(m), ffwd_in,
                                                                   ffwd_out, max(1, args.repeat // 2)),
            n_support=n_sv)

    # PIDF
    par = dict(kp=2.0, ki=30.0, kd=0.01, tf=0.005, kf=0.1, kr=0.5, u_min=-10.0, u_max=10.0)
    pin_in = {"x_ref": x_ref, "x": 0.9 * x_ref}
    nat, bt = timed(lambda: build_pidf_native_fmu(par, tmp / "pidf_native.fmu"))
    row("PIDF", "native C (FMI 2)", "C host", c_us_per_step(nat, pin_in, ["u"], args.repeat, args.cpu), bt)
    row("PIDF", "native C (FMI 2)", "fmpy", fmpy_us_per_step(nat, pin_in, ["u"], args.repeat))
    py, bt = timed(lambda: build_pidf_fmu(par, tmp / "pidf_python.fmu"))
    row("PIDF", "pythonfmu (FMI 2)", "fmpy", fmpy_us_per_step(py, pin_in, ["u"], args.repeat), bt)
    row("PIDF", "in-process slave", "Python", slave_us_per_step(lambda: PIDF(parameters=par), pin_in, ["u"],
                                                                 args.repeat))

    return rows


def _print(args, rows):
    print(f"Controller FMU cost per step ({args.steps} steps of {DT * 1e3:g} ms, best of {args.repeat}; "
          f"C host pinned to CPU {args.cpu}; fmpy = setReal + getReal + doStep)\n")
    print("| controller | FMU | host | us/step | build s |")
    print("|---|---|---|---:|---:|")
    for r in rows:
        us = "n/a" if r["us_per_step"] is None else f"{r['us_per_step']:.2f}"
        b = "" if r["build_s"] is None else f"{r['build_s']:.2f}"
        note = f" ({r['note']})" if r.get("note") else ""
        print(f"| {r['controller']} | {r['fmu']} | {r['host']}{note} | {us} | {b} |")
    if args.casadi_loops:
        print("\nRBF kernel sum, C host (us/step): CasADi's loops against fmu/controller/kernel_sum.c\n")
        print("| support vectors | CasADi loops | kernel_sum.c | speed-up |")
        print("|---:|---:|---:|---:|")
        for r in rows:
            if r.get("n_support") and r["fmu"] == "native C (FMI 2)" and r["host"] == "C host":
                o = next(q for q in rows if q.get("n_support") == r["n_support"] and "CasADi loops" in q["fmu"])
                print(f"| {r['n_support']} | {o['us_per_step']:.2f} | {r['us_per_step']:.2f} | "
                      f"{o['us_per_step'] / r['us_per_step']:.1f}x |")
    target = next(r for r in rows if r["controller"].startswith("LS-SVM ffwd, linear") and r["host"] == "C host"
                  and r["us_per_step"] is not None)
    print(f"\nTarget native linear/100 stop ops from C <= 2 us/step: {target['us_per_step']:.2f} us/step -> "
          f"{'met' if target['us_per_step'] <= 2.0 else 'NOT met'}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
