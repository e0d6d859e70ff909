"""The Python execution of a `program.Program`: straight-line code generated from the ops, run by `PyLoop`.

Each exchanged value is one assignment between preallocated buffers (ctypes arrays for FMUs, ``slave.values``
read directly for Python slaves where that is exact); an FMU whose outputs nobody reads between its set and its
step costs one FFI call per step (set + doStep + get in a compiled helper), a feedthrough FMU at t_k one more
(set + get). Recorded rows go to a list of tuples flushed every ``chunk`` steps into the results array (when the
run keeps one) and the writer (CSV, flushed); each chunk's external input samples are handed to the loop with it
(`inputs.ExternalInputs`: the time axis is never held whole). The generated source is ``PyLoop.source``
(``Master.loop_source_`` after a run).
"""
from __future__ import annotations

import functools
import math
import time as _time
from typing import Any

import numpy as np

from ..errors import RunError
from .failures import component_error, divergence_error, keep_rows, status_error
from .inputs import ExternalInputs
from .program import Exchange, Ext, Extrap, In, Loop, PlanBase, Pull, Push, Set, Step, Sync
from .slave import Slave

SYNC_ROLES = {1: "set", 2: "step", 3: "get"}  # the compiled helpers' "which" part of a failure code


class PyLoop(PlanBase):
    """Buffers, the generated loop source (``source``), chunked recording (``execute``)."""

    def __init__(self, m: Any, ext: ExternalInputs, rec: list[str], n: int):
        super().__init__(m, ext, rec, n)
        prog, comps, cid = self.prog, self.comps, self.cid
        ns: dict[str, Any] = {"t0": m.t0, "h": m.step, "n": n, "_fault": self._fault, "_status": self._status,
                              "_diverged": self._diverged, "_sync_status": self._sync_status}
        self.ns = ns
        self.bufs: dict[str, tuple] = {}
        # Python slaves whose published outputs always sit in slave.values (base-class get, or declared
        # live_values): read there directly, no pull. Not under Jacobi or multirate, where a consumer must see
        # the values as they were read (a snapshot), nor inside iterated loops.
        in_loop = prog.in_loop()
        self.live = {c for c in comps if not prog.jacobi and prog.rate[c] == 1 and c not in in_loop
                     and live_values(m.slaves[c])}
        for c in comps:
            self._bind(c, m.slaves[c])
        self.ext = ext
        for j, x in enumerate(prog.extrapolated):
            buf, idx = ((m.slaves[x.comp].values, prog.outs[x.comp][x.index]) if x.comp in self.live
                        else (ns[f"ob{cid[x.comp]}"], x.index))
            ns[f"EX{j}"] = Extrapolator(x.order, buf, idx, prog.rate[x.comp], x.lagged, m.t0, m.step)
        self.loop_blocks: list[LoopBlock] = []
        A = self.lines_of(prog.A)
        rec_exprs = [self.value_expr(x) for x in prog.rec]
        R = [f"rec(({', '.join(rec_exprs)}{',' if len(rec_exprs) == 1 else ''}))"]
        B = self.lines_of(prog.B)
        C = self.lines_of(prog.C)
        G: list[str] = []
        vals = [self.out_expr(c, j) for c in comps for j in range(len(prog.outs[c]))]
        if vals:
            G.append(f"_s = {' + '.join(vals)}")
            G.append("if _s - _s != 0.0: _diverged(k + 1, None)")
        for b in prog.bounds:
            G.append(f"if not ({b.lo!r} <= {self.value_expr(b.value)} <= {b.hi!r}): _diverged(k + 1, {b.ref!r})")
        pace = []
        if m.realtime:
            ns["_pace"] = self._pace
            pace = ["_pace(k + 1)"]
        body = A + R + B + C + G + pace
        # the external samples of the chunk come in XS (one list per input, from `inputs.ExternalInputs`)
        xs = [f"x{j}" for j in range(len(prog.ext_keys))]
        steps = "zip(range(k0, k1), *XS)" if xs else "range(k0, k1)"
        src = ["def _loop(k0, k1, rec, XS):", f"    for {', '.join(['k'] + xs)} in {steps}:", "        t = t0 + k * h"]
        src += ["        " + x for x in body]
        src += ["", "def _final(k, rec, XS):", "    t = t0 + k * h"]
        src += [f"    {x} = XS[{j}][0]" for j, x in enumerate(xs)]
        src += ["    " + x for x in A + R]
        self.source = "\n".join(src) + "\n"
        exec(compile(self.source, "<lsffc_cosim master loop>", "exec"), ns)
        self._loop, self._final = ns["_loop"], ns["_final"]

    def _bind(self, c: str, s) -> None:
        """The namespace entries of component ``c``: buffers, push/pull, step, the fused helpers."""
        prog, ns, i = self.prog, self.ns, self.cid[c]
        ins, outs = prog.ins[c], prog.outs[c]
        if hasattr(s, "bind_buffers"):
            ib, push, ob, pull = s.bind_buffers(ins, outs)
        else:
            ib, push, ob, pull = native_buffers(s, ins, outs)
        ns[f"ib{i}"], ns[f"push{i}"], ns[f"ob{i}"], ns[f"pull{i}"] = ib, push, ob, pull
        if c in self.live:
            ns[f"V{i}"] = s.values
        if hasattr(s, "bind_step"):
            ns[f"step{i}"], fmu_status = s.bind_step(), True
        elif c in prog.deferred:
            ns[f"step{i}"], fmu_status = s.step_deferred, False
        else:
            ns[f"step{i}"], fmu_status = s.step, False
        self.bufs[c] = (ins, outs, fmu_status)
        if hasattr(s, "bind_sync"):
            sync = s.bind_sync(ins, outs, ib, ob)
            if sync is not None:
                if c in prog.fused:
                    ns[f"sync{i}"] = sync
                ns[f"xchg{i}"] = sync.exchange
        pull()  # initial outputs (valid at t0 for state outputs)

    # -- code generation --------------------------------------------------------------------------------------
    def out_expr(self, c: str, j: int) -> str:
        i = self.cid[c]
        return f"V{i}[{self.prog.outs[c][j]!r}]" if c in self.live else f"ob{i}[{j}]"

    def src_expr(self, src) -> str:
        if isinstance(src, Ext):
            return f"x{src.j}"
        if isinstance(src, Extrap):
            return f"EX{src.j}(k + 1, t + h)" if self.prog.extrapolated[src.j].at_end else f"EX{src.j}(k, t)"
        return self.out_expr(src.comp, src.index)

    def value_expr(self, x: In | Any) -> str:
        return f"ib{self.cid[x.comp]}[{x.index}]" if isinstance(x, In) else self.out_expr(x.comp, x.index)

    def pull_lines(self, c: str) -> list[str]:
        return [] if c in self.live or not self.prog.outs[c] else [f"pull{self.cid[c]}()"]

    def step_lines(self, c: str, hh: str) -> list[str]:
        i = self.cid[c]
        if self.bufs[c][2]:
            return [f"st = step{i}(t, {hh})", f"if st > 1 or st < 0: _status({i}, t, st)"]
        return [f"try: step{i}(t, {hh})", f"except Exception as e: _fault({i}, t, e)"]

    @staticmethod
    def guarded(guard, lines: list[str]) -> list[str]:
        if guard.kind == "always":
            return lines
        r = guard.rate
        cond = f"k % {r} == 0" if guard.kind == "at" else f"(k + 1) % {r} == 0 or k + 1 == n"
        return [f"if {cond}:"] + ["    " + x for x in lines]

    def lines_of(self, ops) -> list[str]:
        ns, prog = self.ns, self.prog
        out: list[str] = []
        for op in ops:
            if isinstance(op, Loop):
                j = len(self.loop_blocks)
                lb = LoopBlock(self, op.block)
                self.loop_blocks.append(lb)
                ns[f"LB{j}"] = lb
                out.append(f"LB{j}(k, t)")
                continue
            c = op.comp
            i = self.cid[c]
            if isinstance(op, Set):
                body = [f"ib{i}[{op.index}] = {self.src_expr(op.src)}"]
            elif isinstance(op, Push):
                body = [f"push{i}()"]
            elif isinstance(op, Pull):
                body = self.pull_lines(c)
            elif isinstance(op, Exchange):
                if f"xchg{i}" in ns:
                    body = [f"st = xchg{i}()", f"if st: _sync_status({i}, t, st)"]
                else:
                    body = [f"push{i}()"] + self.pull_lines(c)
            elif isinstance(op, Sync):
                if f"sync{i}" in ns:
                    body = [f"st = sync{i}(t, h)", f"if st: _sync_status({i}, t, st)"]
                else:
                    body = ([f"push{i}()"] if prog.ins[c] else []) + self.step_lines(c, "h") + self.pull_lines(c)
            elif isinstance(op, Step):
                r = op.rate
                body = self.step_lines(c, "h" if r == 1 else f"(h * {r} if k + {r} <= n else h * (n - k))")
            else:
                raise TypeError(f"unknown op {op!r}")
            if body:
                out += self.guarded(op.guard, body)
        return out

    # -- failures -----------------------------------------------------------------------------------------------
    def _status(self, i, t, st):
        c = self.comps[i]
        raise status_error(self.m.slaves[c], c, t, "step", st)

    def _sync_status(self, i, t, code):
        c = self.comps[i]
        which, st = code >> 24, code & 0xFFFFFF       # loop.c's CODE(which, status)
        if st >= 0x800000:
            st -= 0x1000000
        raise status_error(self.m.slaves[c], c, t, SYNC_ROLES.get(which, "step"), st)

    def _fault(self, i, t, e):
        raise component_error(self.comps[i], t, e) from e

    def _diverged(self, k, ref):
        values = [(f"{c}.{v}", self.m.slaves[c].values[v] if c in self.live else self.ns[f"ob{self.cid[c]}"][j])
                  for c in self.comps for j, v in enumerate(self.bufs[c][1])]
        raise divergence_error(self.m.t0 + k * self.m.step, ref, self.m.bounds, values)

    def _flush(self) -> None:
        """Move the recorded rows into the results array and the writer."""
        rows = self._rows
        if not rows:
            return
        m, data, start = self.m, self._data, self._flushed
        block = np.array(rows, dtype=float).reshape(len(rows), len(self.prog.rec))
        if data is not None:
            data[start: start + len(rows)] = block
        if self._writer is not None:
            self._writer.write(m.t0 + m.step * np.arange(start, start + len(rows)), block)
        self._flushed += len(rows)
        rows.clear()  # in place: the loop appends to this very list

    def _pace(self, k):
        target = self._wall0 + (k * self.m.step) / self.m.realtime
        now = _time.perf_counter()
        late = now - target
        if late > 0:
            if late > self._max_late:
                self._max_late = late
            self._overruns += 1
            return
        if -late > 0.002:
            _time.sleep(-late - 0.001)
        while _time.perf_counter() < target:
            pass

    # execution ----------------------------------------------------------------------------------------------
    def execute(self, data: np.ndarray | None, writer, progress) -> dict:
        """Run every step; rows go to ``data`` (the whole run's array, or None: not kept) and ``writer``."""
        m, n, ext = self.m, self.n, self.ext
        chunk = m.chunk
        if m.realtime:
            chunk = max(1, min(chunk, int(0.1 * m.realtime / m.step)))
        self._rows: list[tuple] = []
        self._flushed = 0
        self._data, self._writer = data, writer
        rows = self._rows
        k = 0
        self._overruns, self._max_late = 0, 0.0
        wall0 = _time.perf_counter()
        self._wall0 = wall0
        try:
            while k < n:
                k1 = min(n, k + chunk)
                self._loop(k, k1, rows.append, ext.samples(k, k1))
                k = k1
                self._flush()
                if progress is not None:
                    progress.update(k * m.step)
            self._final(n, rows.append, ext.samples(n, n + 1))
            self._flush()
        except BaseException as exc:
            # rows recorded before the failing step are valid: keep them (data and file)
            try:
                self._flush()
            finally:
                keep_rows(exc, self._flushed)
            raise
        wall = _time.perf_counter() - wall0
        stats = {"wall_s": wall, "us_per_step": 1e6 * wall / n}
        if m.realtime:
            stats.update(realtime_factor=m.realtime, overruns=self._overruns, max_lateness_s=self._max_late)
        if getattr(self, "loop_blocks", None):
            stats["loop_iterations_max"] = max(b.max_iter for b in self.loop_blocks)
            stats["loop_iterations_mean"] = float(np.mean([b.total / max(1, b.calls) for b in self.loop_blocks]))
        return stats


class Extrapolator:
    """Polynomial extrapolation of one source output, from its latest samples (time stamped), to time t."""

    def __init__(self, order, buf, idx, rate, lagged, t0, h):
        self.order, self.buf, self.idx, self.rate, self.lagged, self.t0, self.h = order, buf, idx, rate, lagged, t0, h
        self.ts: list[float] = []
        self.vs: list[float] = []

    def __call__(self, k, t):
        r = self.rate
        kk = (k - 1) if self.lagged else k
        stamp = self.t0 + self.h * r * (max(kk, 0) // r)
        v = self.buf[self.idx]
        if not self.ts or stamp > self.ts[-1]:
            self.ts.append(stamp)
            self.vs.append(v)
            if len(self.ts) > self.order + 1:
                del self.ts[0], self.vs[0]
        else:
            self.vs[-1] = v
        ts, vs = self.ts, self.vs
        if len(ts) == 1 or t == ts[-1]:
            return vs[-1]
        y = 0.0
        for i in range(len(ts)):  # Lagrange form through the stored samples
            li = 1.0
            for j in range(len(ts)):
                if j != i:
                    li *= (t - ts[j]) / (ts[i] - ts[j])
            y += li * vs[i]
        return y


class LoopBlock:
    """One algebraic loop, resolved at t_k by fixed-point sweeps with state rollback before each sweep."""

    def __init__(self, plan: PyLoop, block):
        m, prog = plan.m, plan.prog
        self.m = m
        self.comps: list[str] = []
        for _, c, _ in block:
            if c not in self.comps:
                self.comps.append(c)
        lines = []
        for c in self.comps:
            i = plan.cid[c]
            names = [v for kind, cc, v in block if kind == "in" and cc == c]
            for v in names:
                key = (c, v)
                sc, sv = m.driven[key]
                lines.append(f"ib{i}[{prog.ins[c].index(v)}] = ob{plan.cid[sc]}[{prog.outs[sc].index(sv)}]")
            if names:
                lines.append(f"push{i}()")
            if any(kind == "out" and cc == c for kind, cc, _ in block):
                lines.append(f"pull{i}()")
        outs_vals = [f"ob{plan.cid[c]}[{prog.outs[c].index(v)}]" for kind, c, v in block if kind == "out"]
        src = "def _sweep(k, t):\n" + "".join(f"    {x}\n" for x in lines)
        src += f"    return ({', '.join(outs_vals)},)\n"
        exec(compile(src, "<lsffc_cosim loop sweep>", "exec"), plan.ns)
        self.sweep = plan.ns["_sweep"]
        self.source = src
        self.rollback = all(can_state(m.slaves[c]) for c in self.comps)
        self.max_iter, self.total, self.calls = 0, 0, 0

    def __call__(self, k, t):
        m = self.m
        slaves = [m.slaves[c] for c in self.comps]
        states = None
        if self.rollback:
            # one snapshot per component for the whole run: FMU states are overwritten in place
            if getattr(self, "_states", None) is None:
                self._states = [s.get_state() for s in slaves]
            else:
                self._states = [s.update_state(st) or st if hasattr(s, "update_state") else s.get_state()
                                for s, st in zip(slaves, self._states)]
            states = self._states
        prev = self.sweep(k, t)
        it = 1
        while True:
            if states is not None:
                for s, st in zip(slaves, states):
                    s.set_state(st)
            cur = self.sweep(k, t)
            it += 1
            err = max(abs(a - b) for a, b in zip(cur, prev))
            scale = max(1.0, max(abs(a) for a in cur))
            if err <= m.loop_tolerance * scale:
                break
            if not math.isfinite(err) or it >= m.loop_max_iterations:
                raise RunError(f"algebraic loop {' -> '.join(self.comps)} did not converge at t={t:.9g} s "
                               f"after {it} sweeps (last change {err:.3g})")
            prev = cur
        self.max_iter = max(self.max_iter, it)
        self.total += it
        self.calls += 1


def native_buffers(s: Slave, ins, outs):
    set_inputs, get_outputs = s.bind(ins, outs) if hasattr(s, "bind") else (
        (lambda vals: s.set(ins, vals)), (lambda: s.get(outs)))
    ib = [float(s.inputs.get(v, 0.0)) for v in ins]
    ob = [0.0] * len(outs)
    push = functools.partial(set_inputs, ib)  # C-level binding: one Python frame less per call

    def pull():
        ob[:] = get_outputs()

    if not outs:
        pull = noop  # noqa: F811
    return ib, push, ob, pull


def noop():
    pass


def live_values(s) -> bool:
    """Outputs can be read from ``s.values`` at any time (see `Slave.live_values`)."""
    if not isinstance(s, Slave) or hasattr(s, "bind_buffers") or not isinstance(getattr(s, "values", None), dict):
        return False
    declared = getattr(type(s), "live_values", None)
    if declared is not None:
        return bool(declared)
    cls = type(s)
    return cls.get is Slave.get and cls.bind is Slave.bind and cls.set is Slave.set


def can_state(s) -> bool:
    return getattr(s, "can_get_set_state", True)
