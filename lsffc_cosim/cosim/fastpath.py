"""The compiled fast path: the master's per-step `program.Program` run by a C loop (``fmu/fastpath/loop.c``).

Used when ``Master(..., fastpath=True)`` (or ``"auto"``) and every component has a native form: an FMI 2.0 or
3.0 CS FMU that is a shared library without Python inside (pythonfmu FMUs are not), or a Python slave with a C form
(`cform`: the slave's own arithmetic in ``fmu/fastpath/native_ops.c``, e.g. the vRTHS converters, sensors,
structure and controllers), and the run uses no feature the C loop does not have (extrapolation, iterated
algebraic loops, real-time pacing). The loop is compiled once with
gcc (the FMUs' toolchain) into the cache and loaded with ctypes (`cloop`); it drives the very FMU instances the
Python side instantiated, through the function pointers of their libraries, in the same order with the same
values: the results are identical to the Python path's, bit for bit, under every coupling scheme. Failures are
reported exactly like the Python path.
"""
from __future__ import annotations

import ctypes
import time as _time
import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError, RunError
from .cloop import LOOP_SRC, Comp, Fail, Op, Plan, addr, library
from .failures import divergence_error, keep_rows, status_error
from .fmu_slave import FMUSlave
from .inputs import ExternalInputs
from .program import Exchange, Ext, In, PlanBase, Pull, Push, Set, Step, Sync

OP = {Set: 1, Push: 2, Pull: 3, Step: 4, Sync: 5, Exchange: 6}
ROLE = {1: "set", 2: "set", 3: "get", 4: "step", 5: "step", 6: "set"}  # C op code -> FMI function role
_P = ctypes.POINTER


def is_native_fmu(path: str | Path) -> bool:
    """True for an FMU whose binary does not embed Python (pythonfmu/pythonfmu3 FMUs need an interpreter)."""
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        if any(n.startswith("resources/") and n.endswith("slavemodule.txt") for n in names):
            return False
        for n in names:
            if n.startswith("binaries/") and n.endswith(".so"):
                data = z.read(n)
                if b"_Py_NoneStruct" in data or b"PyObject_Call" in data:
                    return False
    return True


def unsupported(m) -> str | None:
    """Why the fast path cannot run this master (None if it can)."""
    for name, s in m.slaves.items():
        if getattr(s, "isolated", False):
            return f"component {name!r} runs in a process of its own (--isolate)"
        if not isinstance(s, FMUSlave):
            if not getattr(s, "c_kind", None):
                return f"component {name!r} is a Python slave ({type(s).__name__}) without a C form"
            why = s.c_form_check(m.step) if hasattr(s, "c_form_check") else None
            if why:
                return f"component {name!r} ({type(s).__name__}) has no C form here: {why}"
            if m.rates.get(name, 1) != 1:
                return f"component {name!r} ({type(s).__name__}): C forms step at every macro step (rate 1)"
            continue
        if not is_native_fmu(s.path):
            return f"component {name!r} ({s.path.name}) runs Python inside"
    if m._extrap:
        return "input extrapolation is on"
    if m.algebraic_loops_ and m.algorithm == "sampled-data" and m.loops == "iterate":
        return "the scenario has an algebraic loop (iterated in Python)"
    if m.realtime:
        return "real-time pacing is on"
    return None


class FastPlan(PlanBase):
    """C execution of a `Program` (same interface as the Python loop: ``source``, ``execute``)."""

    def __init__(self, m, ext: ExternalInputs, rec: list[str], n: int):
        super().__init__(m, ext, rec, n)
        prog, comps, cid = self.prog, self.comps, self.cid
        # slot layout: published outputs (contiguous per component), input buffers, external inputs
        out_slot, in_slot, pos = {}, {}, 0
        for c in comps:
            out_slot[c] = pos
            pos += len(prog.outs[c])
        n_guard = pos
        for c in comps:
            in_slot[c] = pos
            pos += len(prog.ins[c])
        ext_slot = list(range(pos, pos + len(prog.ext_keys)))
        pos += len(prog.ext_keys)
        self.V = (ctypes.c_double * max(1, pos))()
        self._keep = []
        carr = (Comp * len(comps))()
        lib = library()
        for c in comps:
            s = m.slaves[c]
            if isinstance(s, FMUSlave):
                vr = {v: s.variables[v].valueReference for v in prog.ins[c] + prog.outs[c]}
                f, b = s._f, s.binding
                inst, fns = (s._c if isinstance(s._c, int) else s._c.value), [addr(f[b.function(r)])
                                                                             for r in ("set", "get", "step")]
                fmi = b.version
            else:  # a C form: a struct the native_ops.c functions work on, value reference = position in names
                form = s.c_form(n)
                vr = {v: form.names.index(v) for v in prog.ins[c] + prog.outs[c]}
                op = form.instance()
                self._keep.append(form)
                inst = ctypes.addressof(op)
                fns = [addr(lib.lsffc_op_set), addr(lib.lsffc_op_get), addr(lib.lsffc_op_step)]
                fmi = 2  # the C forms have FMI 2.0 signatures
            vin = (ctypes.c_uint * max(1, len(prog.ins[c])))(*[vr[v] for v in prog.ins[c]])
            vout = (ctypes.c_uint * max(1, len(prog.outs[c])))(*[vr[v] for v in prog.outs[c]])
            self._keep += [vin, vout]
            carr[cid[c]] = Comp(inst, *fns, len(prog.ins[c]), len(prog.outs[c]), vin, vout, in_slot[c],
                                out_slot[c], prog.rate[c], fmi)
            for j, v in enumerate(s.get(prog.outs[c])):
                self.V[out_slot[c] + j] = v  # initial outputs, as the Python loop's first pull
            for j, v in enumerate(prog.ins[c]):
                self.V[in_slot[c] + j] = float(s.inputs.get(v, 0.0))

        n_forms = sum(not isinstance(m.slaves[c], FMUSlave) for c in comps)

        def cop(op):
            guard = op.guard
            g = {"always": 0, "at": 1, "end": 2}[guard.kind]
            dst = src = 0
            if isinstance(op, Set):
                dst = in_slot[op.comp] + op.index
                src = ext_slot[op.src.j] if isinstance(op.src, Ext) else out_slot[op.src.comp] + op.src.index
            return Op(OP[type(op)], cid[op.comp], g, guard.rate, dst, src)

        ops_a = [cop(o) for o in prog.A]
        ops_bc = [cop(o) for o in prog.B + prog.C]
        self.ops_a = (Op * max(1, len(ops_a)))(*ops_a)
        self.ops_bc = (Op * max(1, len(ops_bc)))(*ops_bc)
        self.inputs = ext
        self.ext = np.zeros((1, 1))       # the chunk's samples (`_load_ext`); a valid pointer without inputs
        self.ext_slot = (ctypes.c_int * max(1, len(ext_slot)))(*ext_slot)

        def slot(x):
            return (in_slot if isinstance(x, In) else out_slot)[x.comp] + x.index

        self.rec_slot = (ctypes.c_int * max(1, len(prog.rec)))(*[slot(x) for x in prog.rec])
        nb = len(prog.bounds)
        self.bound_slot = (ctypes.c_int * max(1, nb))(*[slot(b.value) for b in prog.bounds])
        self.bound_lo = (ctypes.c_double * max(1, nb))(*[b.lo for b in prog.bounds])
        self.bound_hi = (ctypes.c_double * max(1, nb))(*[b.hi for b in prog.bounds])
        self.plan = Plan(m.t0, m.step, n, len(comps), len(ops_a), len(ops_bc), carr, self.ops_a, self.ops_bc,
                         self.V, len(ext_slot), self.ext_slot, self.ext.ctypes.data_as(_P(ctypes.c_double)),
                         len(prog.rec), self.rec_slot, None, n_guard, 0, nb, self.bound_slot, self.bound_lo,
                         self.bound_hi, 0, 0)
        self._carr = carr
        self.out_slot = out_slot
        self.source = (f"fast path: {LOOP_SRC.name}, {len(comps)} components ({n_forms} C forms), "
                       f"{len(ops_a)} ops at t_k, "
                       f"{len(ops_bc)} ops per step")

    def _load_ext(self, k0: int, k1: int) -> None:
        """The external samples of steps k0 .. k1-1 for the C loop."""
        if self.prog.ext_keys:
            self.ext = np.ascontiguousarray(np.asarray(self.inputs.samples(k0, k1), dtype=np.float64).T)
            self.plan.ext = self.ext.ctypes.data_as(_P(ctypes.c_double))
        self.plan.ext_k0 = k0

    def execute(self, data: np.ndarray | None, writer, progress) -> dict:
        """Run every step; rows go to ``data`` (the whole run's array, or None: not kept) and ``writer``."""
        m, n = self.m, self.n
        chunk = max(m.chunk, 1) * 8
        nrec = len(self.prog.rec)
        whole = data is not None
        if whole:
            buf = np.ascontiguousarray(data) if nrec else np.zeros((n + 1, 1))
        else:   # one chunk's rows at a time (rec_k0 = the chunk's first step)
            buf = np.empty((min(n, chunk) + 1, max(1, nrec)))
        self.plan.rec = buf.ctypes.data_as(_P(ctypes.c_double))
        run = library().lsffc_fastpath_run
        fail = Fail()
        k, rows = 0, 0
        # a signal can land between writer.write returning and `rows += got`: a writer that counts its rows
        # (CSVWriter, Extremes) then says what reached the file, so no chunk is written twice
        written0 = getattr(writer, "rows", None)
        wall0 = _time.perf_counter()

        def rows_of(r0, r1):   # the rows of steps r0 .. r1-1 (the buffer starts at step rec_k0)
            base = self.plan.rec_k0
            return buf[r0 - base: r1 - base, :nrec] if nrec else np.zeros((r1 - r0, 0))

        try:
            while True:
                k1 = min(n, k + chunk)
                final = 1 if k1 == n else 0
                self._load_ext(k, k1 + final)
                if not whole:
                    self.plan.rec_k0 = k
                got = run(ctypes.byref(self.plan), k, k1, final, ctypes.byref(fail))
                if writer is not None and got:
                    writer.write(m.t0 + m.step * np.arange(rows, rows + got), rows_of(rows, rows + got))
                rows += got
                if fail.kind:
                    self._raise(fail)
                k = k1
                if progress is not None:
                    progress.update(k * m.step)
                if final:
                    break
        except RunError as exc:
            keep_rows(exc, rows)
            raise
        except KeyboardInterrupt as exc:
            # Ctrl-C/SIGTERM is taken when the C call returns: the rows it recorded are valid, write them too
            if isinstance(written0, int) and isinstance(getattr(writer, "rows", None), int):
                rows = max(rows, writer.rows - written0)
            if writer is not None and fail.rows > rows:
                writer.write(m.t0 + m.step * np.arange(rows, fail.rows), rows_of(rows, fail.rows))
                rows = fail.rows
            keep_rows(exc, rows)
            raise
        finally:
            if data is not None and buf is not data and data.shape == buf.shape:
                data[:] = buf
        wall = _time.perf_counter() - wall0
        return {"wall_s": wall, "us_per_step": 1e6 * wall / n, "fastpath": True}

    def _raise(self, fail: Fail):
        m = self.m
        t = m.t0 + fail.k * m.step
        if fail.kind == 1:
            c = self.comps[fail.comp]
            raise status_error(m.slaves[c], c, t, ROLE.get(fail.op, "step"), fail.status)
        ref = self.prog.bounds[fail.index].ref if fail.kind == 3 else None
        values = [(f"{c}.{v}", self.V[self.out_slot[c] + j]) for c in self.comps
                  for j, v in enumerate(self.prog.outs[c])]
        raise divergence_error(t, ref, m.bounds, values)


def check(m) -> None:
    """Raise InputError if ``fastpath=True`` was asked for but cannot be used."""
    why = unsupported(m)
    if why:
        raise InputError(f"fast path not possible: {why}")
