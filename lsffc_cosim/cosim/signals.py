"""Built-in signal sources: functions of time usable as master inputs and as slaves.

``make_signal(kind, **params)`` returns a `Signal`: a callable ``t -> value`` that also accepts a numpy array of
times (vectorised, so the master samples a whole run at once). `SignalSlave` wraps one as a slave with the single
output ``y``. Kinds and parameters (SI units, seconds and hertz):

=========== ==========================================================================================
``constant`` ``value``
``step``     ``amplitude``, ``t_step`` (0), ``offset`` (0): offset before ``t_step``, offset + amplitude from it on
``ramp``     ``slope``, ``t_start`` (0), ``offset`` (0)
``sine``     ``amplitude``, ``frequency`` (Hz), ``phase`` (rad, 0), ``offset`` (0), ``t_start`` (0, zero before)
``square``   ``amplitude``, ``frequency``, ``offset`` (0): +amplitude on the first half period
``chirp``    ``amplitude``, ``f0``, ``f1``, ``duration``, ``method`` ("linear"|"logarithmic"), ``offset`` (0):
             instantaneous frequency sweeps f0 -> f1 over ``duration``; zero (offset) after it
``table``    ``time``, ``value`` (sequences; time strictly increasing): held between samples (zero-order hold),
             the first value before the first time, the last value after the last
=========== ==========================================================================================

`load_table_csv(path)` reads a two-column CSV (header row; first column time in s, second the value).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..csvtable import read_csv
from ..errors import InputError
from .slave import Slave

_KINDS: dict[str, tuple[dict[str, Any], Callable]] = {}


def _kind(name: str, **defaults):
    """Register a signal kind; ``defaults`` lists every parameter (``...`` = required)."""

    def deco(fn):
        _KINDS[name] = (defaults, fn)
        return fn

    return deco


@_kind("constant", value=...)
def _constant(t, value):
    return np.full(np.shape(t), float(value))


@_kind("step", amplitude=..., t_step=0.0, offset=0.0)
def _step(t, amplitude, t_step, offset):
    return np.where(np.asarray(t) >= t_step, offset + amplitude, offset).astype(float)


@_kind("ramp", slope=..., t_start=0.0, offset=0.0)
def _ramp(t, slope, t_start, offset):
    return offset + slope * np.maximum(np.asarray(t, float) - t_start, 0.0)


@_kind("sine", amplitude=..., frequency=..., phase=0.0, offset=0.0, t_start=0.0)
def _sine(t, amplitude, frequency, phase, offset, t_start):
    tt = np.asarray(t, float) - t_start
    return np.where(tt >= 0, offset + amplitude * np.sin(2 * math.pi * frequency * tt + phase), offset)


@_kind("square", amplitude=..., frequency=..., offset=0.0)
def _square(t, amplitude, frequency, offset):
    frac = np.mod(np.asarray(t, float) * frequency, 1.0)
    return offset + np.where(frac < 0.5, amplitude, -amplitude)


def chirp_phase(t, w0: float, w1: float, duration: float, method: str = "linear"):
    """Phase (rad) of a sweep whose angular frequency goes from ``w0`` to ``w1`` (rad/s) over ``duration``:
    linearly, ``w0 t + (w1 - w0) t^2 / (2 duration)``, or geometrically ("logarithmic"),
    ``w0 (k^t - 1) / ln k`` with ``k = (w1 / w0)^(1 / duration)``. The one chirp of the package: `chirp`
    signals, the hybrid training sweep and the paper's untrained-excitation protocol are ``A sin`` of it."""
    t = np.asarray(t, float)
    if method == "linear":
        return w0 * t + 0.5 * ((w1 - w0) / duration) * t * t
    k = (w1 / w0) ** (1.0 / duration)
    return w0 * (k ** t - 1.0) / math.log(k)


@_kind("chirp", amplitude=..., f0=..., f1=..., duration=..., method="linear", offset=0.0)
def _chirp(t, amplitude, f0, f1, duration, method, offset):
    tt = np.asarray(t, float)
    phase = chirp_phase(np.clip(tt, 0.0, duration), 2 * math.pi * f0, 2 * math.pi * f1, duration, method)
    return np.where((tt >= 0) & (tt <= duration), offset + amplitude * np.sin(phase), offset)


@_kind("table", time=..., value=...)
def _table(t, time, value):
    idx = np.searchsorted(time, np.asarray(t, float), side="right") - 1
    return value[np.clip(idx, 0, len(value) - 1)]


class Signal:
    """A built-in signal: ``sig(t)`` for a float or an array of times."""

    def __init__(self, kind: str, params: dict[str, Any]):
        self.kind, self.params = kind, params
        self._fn = _KINDS[kind][1]

    def __call__(self, t):
        y = self._fn(t, **self.params)
        return float(y) if np.ndim(y) == 0 else y

    def __repr__(self):
        return f"Signal({self.kind!r}, {self.params!r})"


def signal_kinds() -> list[str]:
    return sorted(_KINDS)


def make_signal(kind: str, where: str = "signal", **params) -> Signal:
    """Validated signal of ``kind``; ``where`` names the place in error messages (e.g. a scenario table)."""
    if kind not in _KINDS:
        raise InputError(f"{where}: unknown signal {kind!r}; known: {', '.join(signal_kinds())}")
    defaults, _ = _KINDS[kind]
    unknown = sorted(set(params) - set(defaults))
    if unknown:
        raise InputError(f"{where}: signal {kind!r} has no parameter {unknown[0]!r}; "
                         f"parameters: {', '.join(defaults)}")
    out: dict[str, Any] = {}
    for name, default in defaults.items():
        if name not in params:
            if default is ...:
                raise InputError(f"{where}: signal {kind!r} needs parameter {name!r}")
            out[name] = default
            continue
        v = params[name]
        if kind == "chirp" and name == "method":
            if v not in ("linear", "logarithmic"):
                raise InputError(f"{where}: chirp method must be 'linear' or 'logarithmic', got {v!r}")
            out[name] = v
        elif kind == "table":
            try:
                arr = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"{where}: table {name!r} must be a list of numbers") from None
            if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)):
                raise InputError(f"{where}: table {name!r} must be a non-empty list of finite numbers")
            out[name] = arr
        else:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"{where}: signal parameter {name!r} must be a finite number, got {v!r}")
            out[name] = float(v)
    if kind == "table":
        if len(out["time"]) != len(out["value"]):
            raise InputError(f"{where}: table 'time' and 'value' differ in length")
        if np.any(np.diff(out["time"]) <= 0):
            raise InputError(f"{where}: table 'time' must be strictly increasing")
    if kind == "chirp":
        if out["duration"] <= 0:
            raise InputError(f"{where}: chirp duration must be > 0")
        if out["method"] == "logarithmic" and (out["f0"] <= 0 or out["f1"] <= 0 or out["f0"] == out["f1"]):
            raise InputError(f"{where}: logarithmic chirp needs 0 < f0 != f1")
    return Signal(kind, out)


def load_table_csv(path: str | Path, where: str | None = None) -> Signal:
    """Two-column CSV (header; time in s, value) -> a held `table` signal. Errors name the file and row."""
    path = Path(path)
    where = where or str(path)
    if not path.is_file():
        raise FileNotFoundError(f"{where}: input file {path} not found")
    table = read_csv(path, min_columns=2)
    if not table.rows:
        raise InputError(f"{path}: no data rows")
    tv = table.numbers([0, 1])
    t, v = tv[:, 0], tv[:, 1]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        k = int(back[0]) + 1
        raise InputError(f"{table.where(k)}: time {t[k]} is not after the previous {t[k - 1]}")
    return make_signal("table", where=where, time=t.tolist(), value=v.tolist())


class SignalSlave(Slave):
    """A signal as a slave: parameters are the signal's, output ``y`` (scenario: ``slave = "sine"`` etc.)."""

    kind = "constant"
    inputs: dict[str, float] = {}
    outputs = {"y": 0.0}

    def __init__(self, name: str = "signal", parameters: dict[str, Any] | None = None, kind: str | None = None):
        self.kind = kind or self.kind
        defaults, _ = _KINDS[self.kind]
        self.parameters = {k: (None if v is ... else v) for k, v in defaults.items()}
        super().__init__(name, parameters)

    def set(self, names, values):
        for n in names:
            if n not in self.parameters:
                raise InputError(f"{self.name}: signal {self.kind!r} has no parameter {n!r}")
        super().set(names, values)

    def _setup(self, t0):
        given = {k: v for k, v in self.values.items() if k in self.parameters and v is not None}
        self._sig = make_signal(self.kind, where=self.name, **given)

    def _outputs(self):
        self.values["y"] = self._sig(self.time)

    def _do_step(self, t, h):
        pass


def _signal_slave_class(kind: str):
    return type(f"{kind.capitalize()}Signal", (SignalSlave,), {"kind": kind, "__doc__": f"{kind} signal slave"})


ConstantSignal = _signal_slave_class("constant")
StepSignal = _signal_slave_class("step")
RampSignal = _signal_slave_class("ramp")
SineSignal = _signal_slave_class("sine")
SquareSignal = _signal_slave_class("square")
ChirpSignal = _signal_slave_class("chirp")
TableSignal = _signal_slave_class("table")
