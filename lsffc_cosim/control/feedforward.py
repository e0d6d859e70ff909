"""`FeedForwardController`: the trained LS-SVM inverse hysteresis model as a Python slave (paper Fig. 4).

Input ``x_des`` (desired displacement, m) and ``x_des_next`` (x_des one step ahead, used with ``preview``); output
``u`` (the command, in the units of the model's training data v) and ``x_des_out_of_range`` (1 while ``x_des`` is
outside the model's training range ``x_range_``, else 0).

At communication point k the output is the model's streaming prediction for ``x_des[k]`` (direct feedthrough):
features from ``x_des[k]``, the previous input (the backward-difference derivative over the model's sample time
``dt_``) and the stop-operator memory of all inputs before k; ``step(t, h)`` commits that sample to the memory.
So set/get/step over a sequence reproduces ``InverseHysteresisModel.predict`` of the sequence bit for bit.

Right after ``step`` (before any input is set again) the outputs are still those for the ``x_des`` the step used:
a master that reads outputs after the step (libcosim, ecos, FMU containers; "Jacobi") gets the prediction of
the sample it stepped, never a re-evaluation of that sample on the memory that already holds it (which would see
a zero derivative). Setting an input or parameter recomputes them from the current memory. With the Boolean
parameter ``preview`` true the outputs after ``step(t, h)`` are instead the prediction for ``x_des_next`` (to be
given as x_des(t + h)) on the new memory: the value for the next sample, which a Jacobi master applies over the
next step, so it gets the tracking of a master that sets x_des before reading u (Gauss-Seidel, ours). Under a
sequential master that steps the controller before the plant, leave ``preview`` off.
The model is defined per training sample: a step ``h`` different from ``dt_`` is reported once as a warning
(the features stay those of the model).

Parameters: ``model`` (path of a model file written by ``lsffc-cosim train``; alternatively pass a fitted
`InverseHysteresisModel` as the first constructor argument), ``clamp`` (Boolean: hold ``x_des`` inside the
training range before it reaches the model), ``u_min`` / ``u_max`` (output limits, on top of the model's own
output clip), ``preview`` (Boolean, above).

Out-of-range inputs never raise: each excursion outside the training range is reported once through
``on_warning`` (a callable taking a message; default: the ``lsffc_cosim.control`` logger; a Python FMU routes it
to the FMI logger).
"""
from __future__ import annotations

import copy
import logging
import math
import os
import warnings
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..cosim.slave import Slave
from ..errors import InputError

log = logging.getLogger("lsffc_cosim.control")

#: relative tolerance of the training-range test (as the model's own check)
RANGE_RTOL = 1e-9


def check_model_file(path: str | os.PathLike):
    """Load a model file for use as a feed-forward controller; errors name the file and what is wrong.

    Missing file -> FileNotFoundError; corrupt or foreign file -> InputError; a model that needs inputs other than
    the desired displacement (extra channels) or has a non-scalar output -> InputError. Returns the model.
    """
    from ..learning.inverse import InverseHysteresisModel

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"model file {path} does not exist")
    if path.is_dir():
        raise InputError(f"model file {path} is a directory")
    try:
        model = InverseHysteresisModel.load(path)
    except FileNotFoundError:
        raise
    except (ValueError, OSError, KeyError, TypeError) as exc:
        msg = str(exc)
        raise InputError(msg if str(path) in msg else f"model file {path}: {msg}") from None
    check_model(model, str(path))
    return model


def check_model(model, where: str = "model") -> None:
    """Refuse models a feed-forward controller cannot run (only ``x_des`` is available at run time)."""
    if not hasattr(model, "regressor_"):
        raise InputError(f"{where}: the inverse model is not fitted")
    names = list(getattr(model, "extra_names_", []))
    if names:
        raise InputError(f"{where}: the model needs {len(names)} extra input channel(s) ({', '.join(names)}); "
                         f"a feed-forward controller has only x_des")


class FeedForwardController(Slave):
    """LS-SVM feed-forward controller slave (see the module docstring)."""

    inputs = {"x_des": 0.0, "x_des_next": 0.0}
    outputs = {"u": 0.0, "x_des_out_of_range": 0.0}
    parameters = {"model": "", "clamp": False, "u_min": -1e9, "u_max": 1e9, "preview": False}
    feedthrough = {"u": {"x_des"}, "x_des_out_of_range": {"x_des"}}
    types = {"model": "String", "clamp": "Boolean", "preview": "Boolean"}
    units = {"x_des": "m", "x_des_next": "m"}
    tunable = ("clamp", "u_min", "u_max", "preview")     # read at every step: tunable in the Python FMU too
    #: variable descriptions (both FMU builds use them)
    descriptions = {
        "x_des": "desired displacement",
        "x_des_next": "desired displacement one step ahead, x_des(t + h) (used with preview)",
        "u": "command (unit of the training data v)",
        "x_des_out_of_range": "1 while x_des is outside the training range, else 0",
        "clamp": "hold x_des inside the training range before the model",
        "u_min": "output lower limit",
        "u_max": "output upper limit",
        "preview": ("true: the outputs after doStep(t, h) are those for x_des_next = x_des(t + h) on the new memory "
                    "(for masters that read outputs after doStep and apply them over the next step: Jacobi); "
                    "false: those for the x_des the step used"),
    }

    def __init__(self, model: Any = None, name: str = "lssvm-feedforward", parameters: dict | None = None):
        if isinstance(model, (str, os.PathLike)):
            parameters = {"model": os.fspath(model), **(parameters or {})}
            model = None
        self._given = model
        self._model = None
        # True while the outputs do not hold the model's (non-committing) `peek` for the current input and
        # memory; `get` and `_do_step` then peek first
        self._dirty = True
        # True while the model's pending sample is the peek of the current x_des on the current memory (what a step
        # commits); False after a step (the outputs are then those the step left), a preview peek or a state restore
        self._peeked = False
        self.on_warning: Callable[[str], None] | None = None
        super().__init__(name, parameters)

    # -- helpers ----------------------------------------------------------------------------------------------
    def _warn(self, msg: str) -> None:
        (self.on_warning or log.warning)(f"{self.name}: {msg}")

    def _load(self):
        path = self.values.get("model") or ""
        if path:
            return check_model_file(path)
        if self._given is None:
            raise InputError(f"{self.name}: no model: set parameter 'model' to a model file (lsffc-cosim train)")
        check_model(self._given, self.name)
        # a private streaming memory (the fitted arrays stay shared): controllers built from one model object
        # run side by side without committing into each other's memory
        return copy.copy(self._given)

    @property
    def model(self):
        """The inverse model in use (after ``setup``)."""
        return self._model

    # -- Slave hooks ------------------------------------------------------------------------------------------
    def _setup(self, t0: float) -> None:
        if self._model is None or self._loaded_from != self.values.get("model"):
            self._model = self._load()
            self._loaded_from = self.values.get("model")
        lo, hi = (float(v) for v in self._model.x_range_)
        self._lo, self._hi = lo, hi
        self._tol = RANGE_RTOL * max(1.0, hi - lo)
        u_min, u_max = float(self.values["u_min"]), float(self.values["u_max"])
        if math.isnan(u_min) or math.isnan(u_max) or u_min > u_max:
            raise InputError(f"{self.name}: u_min ({u_min}) must not be greater than u_max ({u_max})")
        self._model.reset()
        self._out_prev = False
        self._h_warned = False
        self._dirty = True
        self._peeked = False

    def set(self, names, values):
        names = list(names)
        dirty = self._dirty
        super().set(names, values)
        if names and all(n == "x_des_next" for n in names):
            self._dirty = dirty          # the preview input only matters at the next step

    def _outputs(self) -> None:
        # lazily: the prediction (a non-committing `peek`) is made on the first `get` after the input or the
        # memory changed, so a `step` not followed by a `get` costs no prediction
        self._dirty = True

    def step(self, t: float, h: float) -> None:
        # no `_outputs()` refresh after the step: the outputs stay those `_do_step` left (module docstring)
        self._do_step(t, h)
        self.time = t + h

    step_deferred = step

    def get(self, names):
        if self._dirty and self._model is not None and hasattr(self, "time"):
            self._compute()
        return super().get(names)

    def bind(self, inputs, outputs):
        """Fast accessors as `Slave.bind` gives them, with the lazy prediction of `get`."""
        slow_set, slow_get = super().bind(inputs, outputs)     # validates the names
        inputs, outputs = tuple(inputs), tuple(outputs)
        values = self.values
        if inputs == ("x_des",):
            def set_inputs(vals):
                values["x_des"] = vals[0]
                self._dirty = True
        elif inputs == ("x_des", "x_des_next"):
            def set_inputs(vals):
                values["x_des"] = vals[0]
                values["x_des_next"] = vals[1]
                self._dirty = True
        else:
            set_inputs = slow_set

        def get_outputs():
            if self._dirty and self._model is not None and hasattr(self, "time"):
                self._compute()
            return [values[n] for n in outputs]
        return set_inputs, get_outputs

    def _compute(self, which: str = "x_des") -> None:
        x = float(self.values[which])
        if not math.isfinite(x):
            raise InputError(f"{self.name}: input {which} = {x} is not finite")
        out = x < self._lo - self._tol or x > self._hi + self._tol
        if out:
            if self.values["clamp"]:
                v = self._model.peek(min(max(x, self._lo), self._hi))
            else:
                with warnings.catch_warnings():   # reported through on_warning (once per excursion) instead
                    warnings.simplefilter("ignore")
                    v = self._model.peek(x)
        else:
            v = self._model.peek(x)
        values = self.values
        values["u"] = min(max(v, float(values["u_min"])), float(values["u_max"]))
        values["x_des_out_of_range"] = 1.0 if out else 0.0
        self._dirty = False
        self._peeked = which == "x_des"

    def _do_step(self, t: float, h: float) -> None:
        if self._dirty or not self._peeked:    # the prediction for the input this step uses, on the current memory
            self._compute()
        out = self.values["x_des_out_of_range"] != 0.0
        if out and not self._out_prev:
            what = "clamped to it" if self.values["clamp"] else "the model extrapolates"
            self._warn(f"x_des = {self.values['x_des']:.6g} m at t = {t:.6g} s is outside the training range "
                       f"[{self._lo:.6g}, {self._hi:.6g}] m; {what}")
        self._out_prev = out
        dt = self._model.dt_
        if not self._h_warned and abs(h - dt) > 1e-9 * dt:
            self._h_warned = True
            self._warn(f"communication step {h:g} s differs from the model's sample time {dt:g} s; the features "
                       f"(derivative, stop-operator memory) are those of one training sample per step")
        self._model.commit()         # the sample peeked for this input joins the memory
        if self.values["preview"]:
            self._compute("x_des_next")   # the outputs for the next sample, given one step ahead
        else:
            self._peeked = False          # the outputs stay those of the stepped sample until an input is set

    def _get_internal(self):
        m = self._model
        if m is None:
            return None
        return {"model": m.get_state(), "out_prev": self._out_prev, "h_warned": self._h_warned,
                "dirty": self._dirty}

    def _set_internal(self, internal) -> None:
        if internal is None:
            return
        self._model.set_state(internal["model"])
        self._out_prev = internal["out_prev"]
        self._h_warned = internal["h_warned"]
        # outputs held after a step are part of the state (in `values`); otherwise recompute them
        self._dirty = internal.get("dirty", True)
        self._peeked = False              # the model's state holds no pending sample


def planned_command(model, x_des, h: float | None = None, *, t=None, clamp: bool = False, u_min: float = -1e9,
                    u_max: float = 1e9, name: str = "lssvm-feedforward", exact: bool = True):
    """(u, notes): the command sequence a `FeedForwardController` (``preview`` off) puts out when a master
    driving ``x_des`` as an external input steps it at ``h`` (default: the model's ``dt_``), computed in one
    batch.

    The controller's output at sample k depends only on x_des[0..k] (no plant signal enters it), so in an open-loop
    feed-forward run, or where the command is only added to a feedback loop's output, the whole sequence can be
    computed up front and played into the plant through the master as an input signal. ``u`` equals the
    streaming controller's output bit for bit (``predict(exact=True)`` evaluates each row with the code ``peek``
    uses); ``exact=False`` evaluates the rows in blocked matrix products (equal to round-off, about 1e-15
    relative; about 2x faster for an RBF model with 3000 support vectors). ``notes`` are the warnings the
    controller would have given (``on_warning`` messages: one per excursion outside the training range, and a
    step ``h`` different from the model's sample time). ``t``: the sample times for the messages (default k h).
    """
    check_model(model, name)
    x = np.asarray(x_des, dtype=float).ravel()
    if x.size == 0:
        raise InputError(f"{name}: x_des is empty")
    if not np.all(np.isfinite(x)):
        k = int(np.argmin(np.isfinite(x)))
        raise InputError(f"{name}: input x_des = {x[k]} is not finite")
    u_min, u_max = float(u_min), float(u_max)
    if math.isnan(u_min) or math.isnan(u_max) or u_min > u_max:
        raise InputError(f"{name}: u_min ({u_min}) must not be greater than u_max ({u_max})")
    m = copy.copy(model)                 # its own range-warning flag, as the controller's private copy
    dt = float(m.dt_)
    h = dt if h is None else float(h)
    tt = h * np.arange(x.size) if t is None else np.asarray(t, dtype=float).ravel()
    lo, hi = (float(v) for v in m.x_range_)
    tol = RANGE_RTOL * max(1.0, hi - lo)
    out = (x < lo - tol) | (x > hi + tol)
    xm = np.where(out, np.clip(x, lo, hi), x) if clamp else x
    with warnings.catch_warnings():      # reported as notes (once per excursion) instead
        warnings.simplefilter("ignore")
        v = np.asarray(m.predict(xm, dt, exact=exact), dtype=float)
    u = np.minimum(np.maximum(v, u_min), u_max)
    notes: list[str] = []
    what = "clamped to it" if clamp else "the model extrapolates"
    starts = np.flatnonzero(out & ~np.concatenate(([False], out[:-1])))
    for k in starts:
        notes.append(f"{name}: x_des = {x[k]:.6g} m at t = {tt[k]:.6g} s is outside the training range "
                     f"[{lo:.6g}, {hi:.6g}] m; {what}")
    if abs(h - dt) > 1e-9 * dt:      # given at the first step, after that step's range warning
        notes.insert(1 if starts.size and starts[0] == 0 else 0,
                     f"{name}: communication step {h:g} s differs from the model's sample time {dt:g} s; the "
                     "features (derivative, stop-operator memory) are those of one training sample per step")
    return u, notes
