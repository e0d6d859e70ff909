"""`lsffc-cosim run SCENARIO --out DIR`: run a TOML or SSP scenario, streaming DIR/results.csv."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from .options import add_output_arguments


EXAMPLE = """scenario example (pidf.toml):
  [simulation]
  step = 0.001
  stop = 2.0
  algorithm = "sampled-data"          # default; or "gauss-seidel" (+ order = [...]), "jacobi"

  [components.plant]
  actuator = "sharghi2020"            # or: fmu = "plant.fmu" (relative to the file)
  parameters = { inner_loop = false }

  [components.ctrl]
  slave = "pidf"                      # built-in slaves: pidf, lssvm-feedforward, pi-lead, ...
  parameters = { kp = 40.0, ki = 400.0 }

  [[connections]]
  from = "plant.x"
  to = "ctrl.x"

  [[connections]]
  from = "ctrl.u"
  to = "plant.u_valve"

  [inputs."ctrl.x_ref"]
  signal = "sine"                     # or: file = "x_ref.csv" (time, value; held)
  amplitude = 0.01
  frequency = 2.0

  [record]
  variables = ["plant.x", "ctrl.u"]

then:  lsffc-cosim run pidf.toml --out out/pidf --plot
"""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run", help="run a co-simulation scenario (TOML or .ssp)",
        description="Run a co-simulation scenario. Writes DIR/results.csv while it runs (flushed in chunks: the "
                    "rows computed before a component failure or Ctrl-C stay on disk), DIR/summary.json, and with "
                    "--plot DIR/results.png. Exit 0 ok, 1 the run failed, 2 bad scenario.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=EXAMPLE)
    p.add_argument("scenario", type=Path, help="scenario file: .toml or .ssp")
    add_output_arguments(p)
    p.add_argument("--plot", action="store_true", help="also write DIR/results.png (recorded variables vs time)")
    p.add_argument("--stop", type=float, help="override [simulation] stop (s)")
    p.add_argument("--algorithm", choices=["sampled-data", "gauss-seidel", "jacobi"],
                   help="override [simulation] algorithm: sampled-data (default: inputs at t_k, the exact "
                        "zero-order-hold loop), gauss-seidel (components one after another, downstream ones see "
                        "t_{k+1} outputs), jacobi (every component from the values after the previous step)")
    p.add_argument("--realtime", type=float, metavar="FACTOR",
                   help="pace against the wall clock (1 = real time); overruns are reported")
    p.add_argument("--fastpath", action=argparse.BooleanOptionalAction, default=None,
                   help="use the compiled C stepping loop (every component a C FMU or a slave with a C form); "
                        "default: the scenario's [simulation] fastpath")
    p.add_argument("--step-timeout", type=float, metavar="S",
                   help="fail the run when one communication step takes more than S s of wall-clock time (a hung "
                        "FMU); every step is then flushed to results.csv")
    p.add_argument("--isolate", action="store_true",
                   help="run every FMU in a process of its own (FMUs you do not trust): a crash of its native code "
                        "(a segmentation fault) then fails the run (exit 1) with every row before it kept, "
                        "instead of killing lsffc-cosim; slower (a round trip per call), no fast path")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(func=run_command)


def run_command(args) -> int:
    from ..cosim.scenario import load_scenario
    from ..cosim.runner import run_scenario

    from ..cosim.scenario import check_steps
    from ..errors import InputError

    scn = load_scenario(args.scenario)
    if args.stop is not None:
        if not (math.isfinite(args.stop) and args.stop > scn.t0):
            raise InputError(f"--stop must be a finite time after t0 = {scn.t0} s, got {args.stop}")
        check_steps("--stop", scn.step, args.stop, scn.t0)
        scn.stop = args.stop
    if args.algorithm:
        scn.algorithm = args.algorithm
    if args.realtime is not None:
        scn.options["realtime"] = args.realtime
    if args.fastpath is not None:
        scn.options["fastpath"] = args.fastpath
    if args.isolate:
        scn.options["isolate"] = True
    summary = run_scenario(scn, args.out, plot=args.plot, progress=not args.quiet, step_timeout=args.step_timeout)
    print(summary_text(summary))
    return 0


def summary_text(s: dict) -> str:
    lines = [f"{s['scenario']}: {s['steps']} steps of {s['step']} s to t = {s['stop']} s ({s['algorithm']}"
             f"{', fast path' if s.get('fastpath') else ''}) in {s['wall_s']:.3f} s "
             f"({s['us_per_step']:.2f} us/step, {s['realtime_ratio']:.1f}x real time)"]
    if s.get("order"):
        lines.append(f"gauss-seidel order: {' -> '.join(s['order'])}")
    if "overruns" in s:
        lines.append(f"real-time pacing x{s['realtime_factor']}: {s['overruns']} overruns, "
                     f"max lateness {1e3 * s['max_lateness_s']:.3f} ms")
    lines.append("| variable | min | max | final |")
    lines.append("|---|---|---|---|")
    for name, v in s["variables"].items():
        lines.append(f"| {name} | {v['min']:.6g} | {v['max']:.6g} | {v['final']:.6g} |")
    lines.append(f"results: {s['results']}")
    return "\n".join(lines)
