"""The co-simulation master: steps slaves (FMUs and Python slaves) at a fixed communication step.

Example::

    from lsffc_cosim.cosim.master import Master
    from lsffc_cosim.cosim.fmu_slave import FMUSlave
    from lsffc_cosim.control.pidf import PIDF

    plant = FMUSlave("actuator.fmu", "plant", parameters={"inner_loop": False})
    ctrl = PIDF("ctrl", parameters={"kp": 50.0, "ki": 10.0})
    m = Master({"plant": plant, "ctrl": ctrl},
               [("plant.x", "ctrl.x"), ("ctrl.u", "plant.u_valve")], step=1e-3)
    res = m.run(2.0, inputs={"ctrl.x_ref": lambda t: 0.01 * (t > 0.1)},
                record=["plant.x", "ctrl.u"], writer="out/results.csv")
    res.time, res["plant.x"]          # numpy arrays, one row per communication point t_0 .. t_n

Semantics of one macro step k, from t_k to t_{k+1} = t0 + (k+1)*step (inputs are held over the step, ZOH).
The three coupling schemes (``algorithm=``):

=====================  ==========================================================  ==================================
scheme                 what an input holds over [t_k, t_{k+1}]                     in which order components step
=====================  ==========================================================  ==================================
``"sampled-data"``     its source's value at t_k; inputs are resolved in the       all step from the t_k values
(default)              order of the direct-feedthrough graph, so a feedthrough     (their order changes nothing)
                       output is read after the inputs it depends on were set
``"gauss-seidel"``     the output at t_{k+1} of a source stepped before it in      one after another in ``order``
                       this macro step; the t_k value of any other source          (given, or from the connection
                       (external inputs: their sample at t_k)                      graph: a component after those
                                                                                   feeding it; a cycle is cut at the
                                                                                   input of a component without
                                                                                   feedthrough); reported in
                                                                                   ``Results.stats["order"]``
``"jacobi"``           its source's output as read after the previous step (a     all step from the same values
                       feedthrough output then lags its inputs by one step), as   (libcosim's fixed-step algorithm)
                       libcosim's fixed-step algorithm does
=====================  ==========================================================  ==================================

* ``"sampled-data"`` is the exact zero-order-hold sampled-data loop: for a plant with state outputs and a
  controller ``u_k = f(y_k)`` it is ``x_{k+1} = Ad x_k + Bd f(C x_k)``. A cycle in its graph is an algebraic
  loop: refused (`InputError`, with the loop's path) unless ``loops="iterate"``, which sweeps the loop's
  components with fixed-point iteration at t_k, restoring their state (FMU state rollback) before every sweep, to
  ``loop_tolerance``.
* ``"gauss-seidel"``: a cycle in which every component has direct feedthrough has no place to be cut: refused
  unless ``order`` is given. ``loops="iterate"`` does not apply (refused).
* Recorded rows: row k holds every output as read at t_k and every input as set at t_k; under gauss-seidel an
  input shows its source's value at t_k (the t_{k+1} value a later component stepped with is in row k+1).
* ``rates={"comp": m}``: multirate; the component steps every m macro steps with step m*step; its inputs are taken
  at its own communication points and its outputs are published at the end of its step (held in between).
* ``extrapolation={"comp.input": order}`` (or an int for every connected input): the input is the polynomial of
  that order through the latest values of its source (each stamped with the time it is valid for), evaluated at
  the receiver's communication time (under gauss-seidel, for an input fed by a component stepped before it: at
  t_{k+1}); compensates multirate holds and Jacobi lags (order 0 = plain hold). Every scheme supports
  multirate, extrapolation, real-time pacing and the fast path.
* ``realtime=factor``: pace the run against the wall clock (1.0 = real time); overruns (a step finishing after
  its deadline) are counted in ``Results.stats``.
* ``fastpath=True`` (or ``"auto"``: use it when possible): run the same program in a compiled C loop when every
  component has a native form: a C FMU (FMI 2.0 or 3.0), or a Python slave with a C form (`cform`); identical
  results.
* Guards: a NaN/Inf in any exchanged or recorded value, or a value outside ``bounds={"comp.var": (lo, hi)}``,
  stops the run with `RunError`. A component failure (FMU status Discard/Error/Fatal, an exception in a Python
  slave) raises `RunError` naming component, time and status. In every case the rows up to the failure are in the
  writer's file and in ``exc.results`` (a `Results`; None with ``keep=False``), and every slave is closed (FMU
  instances and temporary folders freed).
* The time axis is streamed (`inputs.ExternalInputs`: input samples block by block; rows chunk by chunk): with
  ``keep=False`` a run holds no row and its memory does not grow with ``stop``.

How it runs (one module each): `graph` orders the connection graph (sampled-data resolution, Gauss-Seidel
stepping order, algebraic loops); `program.Program` turns the configuration into one list of typed per-step
operations and fuses them; `pyloop.PyLoop` generates straight-line Python from it (``Master.loop_source_`` after
``run``), `fastpath.FastPlan` hands the same list to C. This module validates and runs.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Protocol, Sequence, TypeGuard

import numpy as np

from ..errors import InputError, RunError
from . import fastpath
from .graph import feeds, gauss_seidel_order, resolution_order, split_name
from .inputs import ExternalInputs
from .program import Program  # noqa: F401  (re-exported: the per-step program of a run)
from .pyloop import PyLoop
from .results import CSVWriter, Results
from .slave import Slave

ALGORITHMS = ("sampled-data", "gauss-seidel", "jacobi")
DEFAULT_ALGORITHM = "sampled-data"
__all__ = ["Master", "ALGORITHMS", "DEFAULT_ALGORITHM", "split_name"]


class Master:
    """Fixed-step co-simulation master (see the module docstring for the semantics and an example)."""

    def __init__(self, slaves: Mapping[str, Slave], connections: Sequence[tuple[str, str]], step: float,
                 algorithm: str = DEFAULT_ALGORITHM, *, t0: float = 0.0, rates: Mapping[str, int] | None = None,
                 loops: str = "error", loop_tolerance: float = 1e-12, loop_max_iterations: int = 100,
                 extrapolation: int | Mapping[str, int] | None = None, realtime: float | None = None,
                 bounds: Mapping[str, tuple[float, float]] | None = None, chunk: int = 2048,
                 fastpath: bool | str = False, order: Sequence[str] | None = None):
        self.slaves = dict(slaves)
        self.connections = [tuple(c) for c in connections]
        self.step = step
        self.algorithm = algorithm
        self.t0 = float(t0)
        self.rates = dict(rates or {})
        self.loops = loops
        self.loop_tolerance = loop_tolerance
        self.loop_max_iterations = loop_max_iterations
        self.extrapolation = extrapolation
        self.realtime = realtime
        self.bounds = dict(bounds or {})
        self.chunk = chunk
        self.fastpath = fastpath
        if isinstance(order, str):
            raise InputError(f"order must be a list of component names, got {order!r}")
        self.order = None if order is None else list(order)
        self._validate()

    # -- validation (no slave is set up here) ---------------------------------------------------------------
    def _validate(self) -> None:
        if not self.slaves:
            raise InputError("no components")
        for name, s in self.slaves.items():
            if not isinstance(name, str) or not name or "." in name:
                raise InputError(f"component name {name!r} must be a non-empty string without dots")
            for attr in ("inputs", "outputs", "setup", "step", "get", "set"):
                if not hasattr(s, attr):
                    raise InputError(f"component {name!r} is not a Slave (no {attr!r})")
        if not (isinstance(self.step, (int, float)) and math.isfinite(self.step) and self.step > 0):
            raise InputError(f"step must be a positive number, got {self.step!r}")
        self.step = float(self.step)
        if self.algorithm not in ALGORITHMS:
            raise InputError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {self.algorithm!r}")
        if self.loops not in ("error", "iterate"):
            raise InputError(f"loops must be 'error' or 'iterate', got {self.loops!r}")
        for c, m in self.rates.items():
            if c not in self.slaves:
                raise InputError(f"rates: unknown component {c!r}")
            if isinstance(m, bool) or not isinstance(m, int) or m < 1:
                raise InputError(f"rates: {c!r} needs a positive integer step multiple, got {m!r}")
        self.driven: dict[tuple[str, str], tuple[str, str]] = {}
        for i, conn in enumerate(self.connections):
            if len(conn) != 2:
                raise InputError(f"connection {i + 1}: expected (from, to), got {conn!r}")
            src, dst = conn
            where = f"connection {src!r} -> {dst!r}: "
            sc, sv = split_name(src, where)
            dc, dv = split_name(dst, where)
            for c in (sc, dc):
                if c not in self.slaves:
                    raise InputError(f"{where}unknown component {c!r}; components: {', '.join(self.slaves)}")
            S, D = self.slaves[sc], self.slaves[dc]
            if sv not in S.outputs:
                raise InputError(f"{where}{sc!r} has no output {sv!r}" + _causality_hint(S, sv))
            if dv not in D.inputs:
                raise InputError(f"{where}{dc!r} has no input {dv!r}" + _causality_hint(D, dv))
            ts, td = _type(S, sv), _type(D, dv)
            if ts != td:
                raise InputError(f"{where}type mismatch: {src} is {ts}, {dst} is {td}")
            if ts != "Real":
                raise InputError(f"{where}only Real variables can be connected ({src} is {ts})")
            if (dc, dv) in self.driven:
                raise InputError(f"{where}{dst} is already driven by {'.'.join(self.driven[(dc, dv)])}")
            self.driven[(dc, dv)] = (sc, sv)
        ex = self.extrapolation
        if ex is None:
            self._extrap: dict[tuple[str, str], int] = {}
        elif isinstance(ex, int) and not isinstance(ex, bool):
            self._extrap = {k: ex for k in self.driven} if ex > 0 else {}
        elif isinstance(ex, Mapping):
            self._extrap = {}
            for ref, order in ex.items():
                key = split_name(ref, "extrapolation: ")
                if key not in self.driven:
                    raise InputError(f"extrapolation: {ref!r} is not a connected input")
                self._extrap[key] = order
        else:
            raise InputError(f"extrapolation must be an int or a dict, got {ex!r}")
        for key, order in self._extrap.items():
            if isinstance(order, bool) or not isinstance(order, int) or not 0 <= order <= 3:
                raise InputError(f"extrapolation of {'.'.join(key)}: order must be 0..3, got {order!r}")
        for ref, b in self.bounds.items():
            c, v = split_name(ref, "bounds: ")
            self._check_var(c, v, "bounds: ")
            if len(b) != 2 or not b[0] < b[1]:
                raise InputError(f"bounds: {ref!r} needs (lo, hi) with lo < hi, got {b!r}")
        if self.realtime is not None and not (self.realtime > 0):
            raise InputError(f"realtime factor must be > 0, got {self.realtime!r}")
        if self.algorithm == "gauss-seidel":
            if self.loops == "iterate":
                raise InputError("loops='iterate' resolves the algebraic loops of the sampled-data scheme; "
                                 "gauss-seidel steps the components one after another and needs no iteration")
            self.order_ = self._gs_order()
        else:
            if self.order is not None:
                raise InputError(f"order is for algorithm 'gauss-seidel'; {self.algorithm} steps every "
                                 "component from the same values")
            self.order_ = list(self.slaves)
        self._check_loops()  # refuses an algebraic loop now, before anything runs

    def _check_var(self, c: str, v: str, where: str) -> Slave:
        if c not in self.slaves:
            raise InputError(f"{where}unknown component {c!r}; components: {', '.join(self.slaves)}")
        s = self.slaves[c]
        known = getattr(s, "variables", None) or {**s.parameters, **s.inputs, **s.outputs}
        if v not in known and v not in s.outputs and v not in s.inputs:
            raise InputError(f"{where}component {c!r} has no variable {v!r}")
        return s

    def _feeds(self, c: str, y: str) -> set[str]:
        return feeds(self.slaves[c], y)

    def _gs_order(self) -> list[str]:
        """The Gauss-Seidel stepping order: ``order`` if given (checked), else from the connection graph."""
        comps = list(self.slaves)
        if self.order is not None:
            given = self.order
            unknown = [c for c in given if c not in self.slaves]
            if unknown:
                raise InputError(f"order: unknown component {unknown[0]!r}; components: {', '.join(comps)}")
            twice = sorted({c for c in given if given.count(c) > 1})
            if twice:
                raise InputError(f"order: {twice[0]!r} listed twice")
            missing = [c for c in comps if c not in given]
            if missing:
                raise InputError(f"order: missing component(s) {', '.join(missing)} (list every component once)")
            return list(given)
        edges = {(sc, dc) for (dc, _), (sc, _) in self.driven.items() if sc != dc}
        published: dict[str, set[str]] = {c: set() for c in comps}
        for sc, sv in self.driven.values():
            published[sc].add(sv)
        no_ft = {c for c in comps if not any(self._feeds(c, y) for y in published[c])}
        order, why = gauss_seidel_order(comps, edges, no_ft)
        if order is None:
            raise InputError("gauss-seidel: the cycle " + " -> ".join(why) + " has no component without direct "
                             "feedthrough to break it at; give the order explicitly ([simulation] order = "
                             "[...], Master(order=...)), or use sampled-data with loops='iterate'")
        return order

    def _check_loops(self) -> None:
        """Record the algebraic loops of the sampled-data resolution; refuse them unless they are iterated."""
        _, self.algebraic_loops_ = resolution_order(self.slaves, self.driven)
        if self.algebraic_loops_ and self.algorithm == "sampled-data" and self.loops == "error":
            raise InputError("algebraic loop: " + " -> ".join(self.algebraic_loops_[0]) +
                             " (every link of it has direct feedthrough); set loops='iterate' "
                             "(iteration with state rollback), use jacobi or gauss-seidel, or break the feedthrough")

    # -- running --------------------------------------------------------------------------------------------
    def run(self, stop: float, inputs: Mapping[str, Any] | None = None, record: Sequence[str] | None = None,
            writer: Any = None, progress: Any = None, close: bool = True, keep: bool = True) -> Results:
        """Run from ``t0`` to ``stop``. ``inputs``: ``{"comp.var": f(t) or array sampled at the step}`` for
        inputs not connected; ``record``: variables to record (default: every connected output and every
        driven input); ``writer``: a path (CSV) or an object with ``begin(names)``, ``write(t, rows)``,
        ``close()``; ``progress``: object with ``update(t_done)``. Returns `Results` (rows at t_0..t_n).

        The time axis is streamed: time points, input samples and rows are produced chunk by chunk, so with
        ``keep=False`` (the rows go to ``writer`` only; the returned `Results` holds none, only ``stats``, and a
        failure's ``exc.results`` is None) the memory a run needs does not grow with ``stop``."""
        h, t0 = self.step, self.t0
        if not (isinstance(stop, (int, float)) and math.isfinite(stop) and stop > t0):
            raise InputError(f"stop time must be a number > t0 = {t0}, got {stop!r}")
        n = int(round((stop - t0) / h))
        if n < 1 or abs(t0 + n * h - stop) > 1e-9 * max(1.0, abs(stop)):
            raise InputError(f"stop - t0 = {stop - t0} is not a whole number of steps of {h}")
        ext = self._external(inputs or {}, n)
        ext.check()
        rec = self._record_list(record, ext)
        if isinstance(writer, (str, Path)):
            writer = CSVWriter(writer)
        use_fast = False
        if self.fastpath:
            why = fastpath.unsupported(self)
            if why is None:
                use_fast = True
            elif self.fastpath != "auto":
                raise InputError(f"fast path not possible: {why}")
        started: list[Slave] = []
        stats: dict[str, Any] = {"steps": n, "fastpath": use_fast, "algorithm": self.algorithm}
        if self.algorithm == "gauss-seidel":
            stats["order"] = list(self.order_)
        try:
            for name, s in self.slaves.items():
                try:
                    if _accepts_stop(s):
                        s.setup(t0, stop=t0 + n * h)
                    else:
                        s.setup(t0)
                except (InputError, RunError):
                    raise
                except (ValueError, FileNotFoundError) as exc:  # bad parameters/files
                    raise InputError(f"component {name!r}: {exc}") from exc
                except Exception as exc:  # a KeyError/TypeError is the slave's bug, not bad input
                    raise RunError(f"component {name!r}: setup failed: {type(exc).__name__}: {exc}") from exc
                finally:
                    started.append(s)
            plan = (fastpath.FastPlan if use_fast else PyLoop)(self, ext, rec, n)
            self.loop_source_ = plan.source
            if writer is not None:
                writer.begin(rec)
            data = np.empty((n + 1, len(rec))) if keep else None
            try:
                stats.update(plan.execute(data, writer, progress))
            except (RunError, KeyboardInterrupt) as exc:
                # the rows before the failure, also in memory: exc.results
                rows = getattr(exc, "rows_written", 0) or 0
                setattr(exc, "results", None if data is None else
                        Results(t0 + h * np.arange(rows), rec, data[:rows].copy(), stats))
                raise
            if data is None:
                return Results(np.empty(0), rec, np.empty((0, len(rec))), stats)
            return Results(t0 + h * np.arange(n + 1), rec, data, stats)
        finally:
            if writer is not None:
                try:
                    writer.close()
                except Exception:
                    pass
            if close:
                for s in started:
                    try:
                        s.close()
                    except Exception:
                        pass

    def _external(self, inputs: Mapping[str, Any], n: int) -> ExternalInputs:
        """The external inputs, checked against the components (their samples come block by block)."""
        sources = {}
        for ref, src in inputs.items():
            c, v = split_name(ref, "inputs: ")
            if c not in self.slaves:
                raise InputError(f"inputs: unknown component {c!r} in {ref!r}")
            s = self.slaves[c]
            if v not in s.inputs:
                raise InputError(f"inputs: {c!r} has no input {v!r}" + _causality_hint(s, v))
            if (c, v) in self.driven:
                raise InputError(f"inputs: {ref} is already connected to {'.'.join(self.driven[(c, v)])}")
            if _type(s, v) != "Real":
                raise InputError(f"inputs: {ref} is {_type(s, v)}; only Real inputs can be driven")
            if not callable(src):
                try:
                    vals = np.asarray(src, dtype=float).ravel()
                except (TypeError, ValueError):
                    raise InputError(f"inputs: {ref}: expected a function of t or an array of numbers") from None
                if len(vals) == n:
                    vals = np.append(vals, vals[-1])
                elif len(vals) < n + 1:
                    raise InputError(f"inputs: {ref}: {len(vals)} samples, need {n + 1} (one per step)")
                src = vals[: n + 1]
            sources[(c, v)] = (ref, src)
        return ExternalInputs(self.t0, self.step, n, sources)

    def _record_list(self, record, ext) -> list[str]:
        if record is None:
            names = []
            for (sc, sv) in self.driven.values():
                r = f"{sc}.{sv}"
                if r not in names:
                    names.append(r)
            for (c, v) in list(self.driven) + list(ext):
                r = f"{c}.{v}"
                if r not in names:
                    names.append(r)
            if not names:
                names = [f"{c}.{y}" for c, s in self.slaves.items() for y in s.outputs if _type(s, y) == "Real"]
            return names
        if isinstance(record, str):
            record = [record]
        names = []
        for r in record:
            c, v = split_name(r, "record: ")
            s = self._check_var(c, v, "record: ")
            if _type(s, v) != "Real":
                raise InputError(f"record: {r} is {_type(s, v)}; only Real variables can be recorded")
            if r in names:
                raise InputError(f"record: {r} listed twice")
            names.append(r)
        return names


class _StopAware(Protocol):
    """A slave whose ``setup`` also takes the run's stop time (e.g. to size its buffers)."""

    def setup(self, t0: float, stop: float) -> None: ...


def _accepts_stop(s: Slave) -> TypeGuard[_StopAware]:
    import inspect
    try:
        return "stop" in inspect.signature(s.setup).parameters
    except (TypeError, ValueError):
        return False


def _type(s: Slave, v: str) -> str:
    return (getattr(s, "types", None) or {}).get(v, "Real")


def _causality_hint(s: Slave, v: str) -> str:
    if v in s.outputs:
        return f" ({v!r} is an output)"
    if v in s.inputs:
        return f" ({v!r} is an input)"
    if v in (s.parameters or {}):
        return f" ({v!r} is a parameter)"
    return ""

