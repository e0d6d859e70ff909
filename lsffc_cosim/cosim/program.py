"""The per-step program of a run: typed operations, built from a validated master, and the passes that fuse them.

Per macro step k the program runs ``A`` (inputs at t_k), records ``rec`` at t_k, runs ``B`` (steps) and ``C``
(outputs at t_{k+1}). Both executions take the same program: the generated Python loop (`pyloop.PyLoop`) and the
compiled C loop (`fastpath.FastPlan`), which is why they agree bit for bit.

Operations (each a frozen dataclass with a `Guard`; equal only to an op of the same kind): `Set` (an input
buffer from a source: `Ext` external sample, `Out` a published output, `Extrap` an extrapolator), `Push` (hand a
component its input buffer), `Pull` (refresh its published outputs), `Step`, and the fused forms `Sync` (push +
step + pull: one FFI call for an FMU) and `Exchange` (push + pull), and `Loop` (an algebraic loop iterated with
state rollback). Recorded values and bounds refer to `In` (an input buffer slot) or `Out`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .graph import feeds, resolution_order, split_name
from .inputs import ExternalInputs
from .slave import Slave


@dataclass(frozen=True)
class Guard:
    """When an op runs: ``always``; ``at`` k % rate == 0 (a component's communication point); ``end`` (k+1) %
    rate == 0 or k+1 == n (the end of its step)."""

    kind: str = "always"
    rate: int = 1


ALWAYS = Guard()


@dataclass(frozen=True)
class Ext:
    j: int               # index into Program.ext_keys


@dataclass(frozen=True)
class Out:
    comp: str
    index: int           # into Program.outs[comp]


@dataclass(frozen=True)
class In:
    comp: str
    index: int           # into Program.ins[comp]


@dataclass(frozen=True)
class Extrap:
    j: int               # index into Program.extrapolated


@dataclass(frozen=True)
class Set:
    guard: Guard
    comp: str
    index: int           # input index of comp
    src: Ext | Out | Extrap


@dataclass(frozen=True)
class Push:
    guard: Guard
    comp: str


@dataclass(frozen=True)
class Pull:
    guard: Guard
    comp: str


@dataclass(frozen=True)
class Step:
    guard: Guard
    comp: str
    rate: int


@dataclass(frozen=True)
class Sync:
    guard: Guard
    comp: str


@dataclass(frozen=True)
class Exchange:
    guard: Guard
    comp: str


@dataclass(frozen=True)
class Loop:
    block: tuple         # nodes ("in" | "out", comp, var) of one algebraic loop
    guard: Guard = ALWAYS
    comp: Any = None


@dataclass(frozen=True)
class Extrapolated:
    key: tuple[str, str]  # the receiving input
    comp: str             # its source component
    index: int            # output index of the source
    order: int
    lagged: bool          # the source's value is one step old (jacobi + feedthrough)
    at_end: bool          # read after the source stepped in this macro step (gauss-seidel)


@dataclass(frozen=True)
class Bound:
    ref: str
    value: In | Out
    lo: float
    hi: float


Op = Set | Push | Pull | Step | Sync | Exchange | Loop


class Program:
    """The program of one run of the validated master ``m`` (its slaves, connections ``driven``, ``algorithm``,
    ``order_``, ``rates``, ``bounds`` and extrapolation), external inputs ``ext`` and recorded names ``rec``."""

    def __init__(self, m: Any, ext: ExternalInputs, rec: list[str]):
        comps = list(m.slaves)
        self.comps = comps
        self.slaves = m.slaves
        self.algorithm = m.algorithm
        jacobi = m.algorithm == "jacobi"
        self.jacobi = jacobi
        rate = {c: m.rates.get(c, 1) for c in comps}
        self.rate = rate
        ins: dict[str, list[str]] = {c: [] for c in comps}
        outs: dict[str, list[str]] = {c: [] for c in comps}
        for (dc, dv) in list(m.driven) + list(ext):
            ins[dc].append(dv)
        for (sc, sv) in m.driven.values():
            if sv not in outs[sc]:
                outs[sc].append(sv)
        rec_src: list[In | Out] = []
        for r in rec:
            c, v = split_name(r)
            if (c, v) in ext or (c, v) in m.driven:
                rec_src.append(In(c, ins[c].index(v)))
            else:
                if v not in outs[c]:
                    outs[c].append(v)
                rec_src.append(Out(c, outs[c].index(v)))
        for r in m.bounds:
            c, v = split_name(r)
            if (c, v) not in ext and (c, v) not in m.driven and v not in outs[c]:
                outs[c].append(v)
        self.ins, self.outs, self.rec = ins, outs, rec_src
        self.ext_keys = list(ext)
        self.extrapolated: list[Extrapolated] = []
        self._m, self._ext = m, ext
        self.bounds = []
        for ref, (lo, hi) in m.bounds.items():
            c, v = split_name(ref)
            value = In(c, ins[c].index(v)) if (c, v) in ext or (c, v) in m.driven else Out(c, outs[c].index(v))
            self.bounds.append(Bound(ref, value, lo, hi))
        self.fused: set[str] = set()
        self.deferred: set[str] = set()
        if m.algorithm == "gauss-seidel":
            self._gauss_seidel()
        else:
            self._parallel()

    # -- building -------------------------------------------------------------------------------------------
    def _source(self, c: str, v: str, at_end: bool = False):
        """Where input ``c.v`` takes its value from; ``at_end``: after its source stepped in this macro step."""
        m = self._m
        if (c, v) in self._ext:
            return Ext(self.ext_keys.index((c, v)))
        sc, sv = m.driven[(c, v)]
        if (c, v) in m._extrap:
            self.extrapolated.append(Extrapolated((c, v), sc, self.outs[sc].index(sv), m._extrap[(c, v)],
                                                  bool(feeds(m.slaves[sc], sv)) and self.jacobi, at_end))
            return Extrap(len(self.extrapolated) - 1)
        return Out(sc, self.outs[sc].index(sv))

    def _guard(self, c: str, kind: str = "at") -> Guard:
        return ALWAYS if self.rate[c] == 1 else Guard(kind, self.rate[c])

    def _set(self, c: str, v: str, at_end: bool = False) -> Set:
        return Set(self._guard(c), c, self.ins[c].index(v), self._source(c, v, at_end))

    def _parallel(self) -> None:
        """sampled-data and jacobi: every input set at t_k, then every component steps."""
        m, ins, outs, g = self._m, self.ins, self.outs, self._guard
        A: list[Op] = []
        if self.jacobi:
            for c in self.comps:
                if ins[c]:
                    A += [self._set(c, v) for v in ins[c]]
                    A.append(Push(g(c), c))
        else:
            rec_ft = [(x.comp, outs[x.comp][x.index]) for x in self.rec if isinstance(x, Out)]
            rec_ft += [split_name(r) for r in m.bounds]
            blocks, _ = resolution_order(m.slaves, m.driven, self.ext_keys, rec_ft)
            for block in blocks:
                if len(block) > 1:
                    A.append(Loop(tuple(block)))
                    continue
                kind, c, v = block[0]
                if kind == "in":
                    A += [self._set(c, v), Push(g(c), c)]
                else:
                    A.append(Pull(g(c), c))
            A = merge_pushes(A)
        self.A = A
        self.B: list[Op] = [Step(g(c), c, self.rate[c]) for c in self.comps]
        self.C: list[Op] = []
        for c in self.comps:
            if not outs[c]:
                continue
            if not self.jacobi and self.rate[c] == 1 and all(feeds(m.slaves[c], v) for v in outs[c]):
                continue  # every output it publishes depends on its inputs: read again at t_{k+1} in A
            self.C.append(Pull(g(c, "end"), c))
        fuse(self)

    def _gauss_seidel(self) -> None:
        """Components step one after another in ``m.order_``; an input fed by a component stepped before it in
        the same macro step takes that component's output at t_{k+1}, every other input its value at t_k.

        ``A`` only fills input buffers at t_k (external values, inputs fed from later components, and the recorded
        inputs: a row shows each input equal to its source at t_k); ``B`` per component: the inputs from earlier
        components, then set + step + get (one `Sync`); ``C`` is empty (outputs are read right after a step)."""
        m, ins, outs, g = self._m, self.ins, self.outs, self._guard
        pos = {c: i for i, c in enumerate(m.order_)}
        shown = {(x.comp, ins[x.comp][x.index]) for x in self.rec if isinstance(x, In)}
        shown |= {(b.value.comp, ins[b.value.comp][b.value.index]) for b in self.bounds if isinstance(b.value, In)}

        def forward(c, v):
            return (c, v) in m.driven and pos[m.driven[(c, v)][0]] < pos[c]

        self.A = [self._set(c, v) for c in self.comps for v in ins[c] if not forward(c, v) or (c, v) in shown]
        self.B = []
        for c in m.order_:
            self.B += [self._set(c, v, at_end=True) for v in ins[c] if forward(c, v)]
            if self.rate[c] == 1 and ins[c]:
                self.B.append(Sync(ALWAYS, c))
                self.fused.add(c)
                continue
            if ins[c]:
                self.B.append(Push(g(c), c))
            self.B.append(Step(g(c), c, self.rate[c]))
            if outs[c]:
                self.B.append(Pull(g(c, "end"), c))
        self.C = []

    def in_loop(self) -> set[str]:
        """Components inside iterated algebraic loops."""
        return {c for op in self.A if isinstance(op, Loop) for _, c, _ in op.block}


# -- passes -----------------------------------------------------------------------------------------------------
def merge_pushes(ops: list[Op]) -> list[Op]:
    """A push followed only by more sets of the same component (same guard) is dropped: those inputs then go
    in one set call; a pull right after the same pull is dropped."""
    out: list[Op] = []
    for op in ops:
        if isinstance(op, Pull) and out and out[-1] == op:
            continue
        if isinstance(op, Set) and out:
            j = len(out) - 1
            while j >= 0 and isinstance(out[j], Set) and out[j].comp == op.comp:
                j -= 1
            if j >= 0 and isinstance(out[j], Push) and out[j].comp == op.comp and out[j].guard == op.guard:
                out.pop(j)
        out.append(op)
    return out


def fuse(prog: Program) -> None:
    """A component whose outputs nobody reads while its inputs are resolved (no pull of it in A, not in a loop)
    gets its set call moved next to its step: `Sync` = set inputs, step, get outputs (one FFI call for an FMU).
    A Python slave whose published outputs all have feedthrough and that is set again before anyone reads it
    steps without the (wasted) post-step refresh (``deferred``). A push directly followed by a pull of the same
    component becomes one `Exchange`. Same values, same order of effects on every component."""
    in_loop = prog.in_loop()
    pulled_in_a = {op.comp for op in prog.A if isinstance(op, Pull)}
    fused = {c for c in prog.comps if prog.rate[c] == 1 and c not in in_loop and c not in pulled_in_a}
    prog.A = [op for op in prog.A if not (isinstance(op, Push) and op.comp in fused)]
    pushed = {op.comp for op in prog.A if isinstance(op, Push)}
    prog.deferred = {c for c in prog.comps if c in pushed and c not in fused and c not in in_loop
                     and prog.rate[c] == 1 and prog.outs[c]
                     and all(feeds(prog.slaves[c], v) for v in prog.outs[c])
                     and not prog.jacobi and plain_step(prog.slaves[c])}
    prog.B = [Sync(ALWAYS, op.comp) if op.comp in fused else op for op in prog.B]
    prog.C = [op for op in prog.C if op.comp not in fused]
    prog.fused = fused
    merged: list[Op] = []
    for op in prog.A:
        last = merged[-1] if merged else None
        if isinstance(op, Pull) and isinstance(last, Push) and last.comp == op.comp and last.guard == op.guard:
            merged[-1] = Exchange(op.guard, op.comp)
        else:
            merged.append(op)
    prog.A = merged


def plain_step(s) -> bool:
    """A Python slave with the base class's step/set (so `Slave.step_deferred` is equivalent to step)."""
    cls = type(s)
    return isinstance(s, Slave) and not hasattr(s, "bind_step") and cls.step is Slave.step and \
        cls.set is Slave.set and hasattr(s, "step_deferred")


class PlanBase:
    """What both executions of a run (Python `pyloop.PyLoop`, C `fastpath.FastPlan`) start from."""

    def __init__(self, m: Any, ext: ExternalInputs, rec: list[str], n: int):
        self.m, self.n = m, n
        self.prog = Program(m, ext, rec)
        self.comps = self.prog.comps
        self.cid = {c: i for i, c in enumerate(self.comps)}
