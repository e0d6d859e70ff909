"""Run a validated `Scenario` into an output folder: results.csv (streamed), summary.json, optional plot."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ..atomic import write_json
from ..errors import InputError, RunError
from ..memory import check_fits
from ..outdir import BAD_INPUT, error_text, finish_now, mark, status_of
from ..progress import Progress
from .results import CSVWriter, Extremes
from .scenario import Scenario
from .watchdog import Watchdog


def run_scenario(scn: Scenario, out_dir: str | Path, plot: bool = False, progress: bool = True,
                 step_timeout: float | None = None) -> dict:
    """Run ``scn``; returns the summary dict (also written to ``out_dir/summary.json``).

    A component step that never returns is stopped by Ctrl-C/SIGTERM (`watchdog`: the rows flushed so far stay,
    the summary says why) and, with ``step_timeout`` (s of wall-clock time per communication step; every step is
    then flushed), ends the run as failed."""
    out = Path(out_dir)
    if plot:
        check_memory(scn)
    out.mkdir(parents=True, exist_ok=True)
    if step_timeout is not None and not (math.isfinite(step_timeout) and step_timeout > 0):
        raise InputError(f"step timeout must be a number of seconds > 0, got {step_timeout!r}")
    master = scn.master()
    if "fastpath" in scn.options:
        master.fastpath = scn.options["fastpath"]
    if step_timeout is not None:
        master.chunk = 1      # every step flushed: the rows before a step that hangs are all on disk
    csv_path = out / "results.csv"
    bar = Progress(scn.stop - scn.t0, label=f"{scn.path.name}", enabled=progress)

    class _P:
        def update(self, t):
            dog.beat()
            bar.update(t)

    summary: dict[str, Any] = {"scenario": str(scn.path), "step": scn.step, "stop": scn.stop,
                               "algorithm": scn.algorithm, "results": str(csv_path)}
    # the rows stream to results.csv; only a plot needs them all in memory
    writer = Extremes(CSVWriter(csv_path))

    def on_hang(status: str, message: str) -> None:
        finish_now(out, status, message, **summary, rows_written=writer.rows)

    try:
        with Watchdog(on_hang, step_timeout) as dog:
            res = master.run(scn.stop, inputs=scn.inputs(), record=scn.record, writer=writer, progress=_P(),
                             keep=plot)
    except (RunError, KeyboardInterrupt, OSError) as exc:
        bar.close(status_of(exc))
        summary.update(status=status_of(exc), error=error_text(exc), rows_written=writer.rows)
        mark(out, **summary)
        if isinstance(exc, OSError) and not isinstance(exc, BAD_INPUT):   # a full disk: the run failed
            raise RunError(f"{exc.filename or csv_path}: {exc.strerror or exc} ({writer.rows} rows written)") \
                from None
        raise
    bar.close()
    st = res.stats
    summary.update(status="ok", steps=st["steps"], wall_s=st["wall_s"], us_per_step=st["us_per_step"],
                   realtime_ratio=(scn.stop - scn.t0) / max(st["wall_s"], 1e-12), fastpath=st.get("fastpath", False))
    for k in ("order", "overruns", "max_lateness_s", "realtime_factor", "loop_iterations_max"):
        if k in st:
            summary[k] = st[k]
    summary["variables"] = writer.variables()
    write_json(out / "summary.json", summary)
    if plot:
        summary["plot"] = str(plot_results(res, out / "results.png", title=scn.path.name,
                                           units=variable_units(master.slaves, master.connections)))
        write_json(out / "summary.json", summary)
    return summary


def check_memory(scn: Scenario) -> None:
    """Refuse a ``--plot`` run whose rows would not fit into the memory available now: better a message naming
    the option and the stop time than a MemoryError, or the machine swapping, before the first step. A plot needs
    every recorded variable (a double per step) and the time axis in memory; without ``--plot`` the rows only
    stream to results.csv."""
    n = int(round((scn.stop - scn.t0) / scn.step)) + 1
    recorded = len(scn.record) if scn.record is not None else len(scn.connections) + len(scn.input_specs)
    need = n * 8 * (1 + recorded)
    check_fits(need, f"{scn.path}: --plot of {n - 1} steps (stop {scn.stop:g} s at step {scn.step:g} s; run "
                     "without --plot, results.csv streams, or choose an earlier stop or a larger step): keeping "
                     "the results in memory")


def variable_units(slaves: dict, connections=()) -> dict[str, str]:
    """``{"comp.var": unit}`` from each FMU's modelDescription and each Python slave's ``units``; a variable
    without one takes the unit of the variable it is connected to."""
    found: dict[str, str | None] = {}
    for comp, s in slaves.items():
        md = getattr(s, "model_description", None)
        if md is not None:
            found.update({f"{comp}.{v.name}": v.unit or (v.declaredType.unit if v.declaredType else None)
                          for v in md.modelVariables})
        found.update({f"{comp}.{k}": u for k, u in getattr(s, "units", {}).items()})
    units = {k: u for k, u in found.items() if u}
    for a, b in connections:
        if a in units and b not in units:
            units[b] = units[a]
        elif b in units and a not in units:
            units[a] = units[b]
    return units


def plot_results(res, path: Path, title: str = "", units: dict[str, str] | None = None) -> Path:
    """One panel per recorded variable against time; y labels carry the unit (``units``; said when undeclared)."""
    from ..figures import save_png, subplots

    n = max(1, len(res.names))
    fig, axes = subplots(n, 1, figsize=(8, 1.8 * n + 0.6), sharex=True, squeeze=False)
    for ax, name in zip(axes[:, 0], res.names):
        ax.plot(res.time, res[name], lw=1)
        unit = (units or {}).get(name)
        ax.set_ylabel(f"{name} [{unit}]" if unit else f"{name}\n(no unit declared)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    return save_png(fig, path, dpi=110)
