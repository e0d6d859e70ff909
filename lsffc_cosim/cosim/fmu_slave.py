"""The FMU adapter: an FMI 2.0 or 3.0 Co-Simulation FMU (loaded with fmpy) behind the `Slave` contract.

``FMUSlave(path, name, parameters=None)`` reads the model description only (cheap, no instantiation), so a
scenario can validate names, causalities and types before anything runs. ``setup(t0)`` extracts the FMU to a
temporary folder, instantiates it, applies the parameters in initialization mode; ``close()`` terminates, frees
the instance and removes the folder (safe to call twice, also after a failure).

What differs between FMI 2.0 and 3.0 (function names and arguments, fmpy wrapper, variable-type names,
initialization) is read from the version's `binding.FMIBinding` table (`fmi2.BINDING`, `fmi3.BINDING`).
For the master's loop, `bind` / `bind_buffers` / `bind_step` return closures over the raw ctypes functions with
precomputed value-reference and value arrays (no per-step allocation, no fmpy wrapper).
Statuses: Warning is accepted; Discard, Error, Fatal raise `RunError` (`bind_step` returns the status instead, so
the master can name component, time and status). After Fatal no FMI function is called again (FMI 2.0.3 §2.1.3),
only the library is unloaded and the folder removed.
"""
from __future__ import annotations

import ctypes
import functools
import importlib
import math
import shutil
import tempfile
from pathlib import Path
from typing import Any, Sequence

from ..errors import InputError, RunError
from . import cloop, fmi2, fmi3
from .binding import STATUS_NAMES, FMIBinding, failed  # noqa: F401  (STATUS_NAMES: re-exported)
from .slave import Slave

BINDINGS: dict[int, FMIBinding] = {2: fmi2.BINDING, 3: fmi3.BINDING}


def status_name(fmi: int, status: int) -> str:
    return BINDINGS[fmi].status_name(status)


def log_message(status: int, message) -> None:
    """An FMU's log message on stdout as fmpy prints it, for any status and any bytes (fmpy's own printer raises
    inside the C callback on a status outside the standard or a message that is not UTF-8), at most 1000
    characters; never raises."""
    try:
        label = STATUS_NAMES.get(status, f"status {status}").upper()
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        if len(text) > 1000:
            text = f"{text[:1000]}... ({len(text) - 1000} more characters)"
        print(f"[{label}] {text}")
    except Exception:  # noqa: BLE001 - an exception cannot leave a C callback
        pass


_FMI2_CALLBACKS = None


def _fmi2_callbacks():
    """fmpy's FMI 2.0 callbacks (its allocator and variadic logger proxy) with `log_message` as the printer;
    one set per process, kept alive here."""
    global _FMI2_CALLBACKS
    if _FMI2_CALLBACKS is None:
        from fmpy import calloc, free
        from fmpy import fmi2 as f2

        cb = f2.fmi2CallbackFunctions()
        cb.logger = f2.fmi2CallbackLoggerTYPE(lambda comp, instance, status, category, message:
                                              log_message(status, message))
        cb.allocateMemory = f2.fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = f2.fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(cb))
        except Exception:  # noqa: BLE001 - without the proxy the format string is printed as it is
            pass
        _FMI2_CALLBACKS = cb
    return _FMI2_CALLBACKS


class FMUSlave(Slave):
    """An FMI 2.0/3.0 CS FMU as a slave. ``parameters``: ``{name: value}`` applied at ``setup`` (start values of
    parameters or inputs); unknown names, wrong causality and wrong types raise `InputError` here."""

    def __init__(self, path: str | Path, name: str, parameters: dict[str, Any] | None = None):
        from fmpy import read_model_description

        self.path = Path(path)
        self.name = name
        if not self.path.is_file():
            raise FileNotFoundError(f"component {name!r}: FMU {self.path} not found")
        try:
            md = read_model_description(str(self.path), validate=False)
        except Exception as exc:  # fmpy raises plain Exceptions for malformed archives / XML
            raise InputError(f"component {name!r}: cannot read {self.path}: {exc}") from None
        self.model_description = md
        self.fmi = int(md.fmiVersion.split(".")[0])
        if self.fmi not in (2, 3):
            raise InputError(f"component {name!r}: {self.path} is FMI {md.fmiVersion}; only FMI 2.0/3.0 are supported")
        if md.coSimulation is None:
            raise InputError(f"component {name!r}: {self.path} has no Co-Simulation interface")
        self.binding = BINDINGS[self.fmi]
        self.model_identifier = md.coSimulation.modelIdentifier
        self.can_get_set_state = bool(md.coSimulation.canGetAndSetFMUstate)
        self.variables: dict[str, Any] = {v.name: v for v in md.modelVariables}
        self.types = {v.name: self.binding.type_names.get(v.type, v.type) for v in md.modelVariables}
        self.inputs, self.outputs, self.parameters = {}, {}, {}
        for v in md.modelVariables:
            start = _start(v, self.types[v.name])
            if v.causality == "input":
                self.inputs[v.name] = start
            elif v.causality == "output":
                self.outputs[v.name] = start
            elif v.causality in ("parameter", "structuralParameter") and v.variability != "constant":
                self.parameters[v.name] = start
        self.feedthrough = {}
        for u in md.outputs:
            deps = u.dependencies
            if deps is None:  # not declared: conservatively every input
                self.feedthrough[u.variable.name] = set(self.inputs)
            else:
                self.feedthrough[u.variable.name] = {d.name for d in deps if d.name in self.inputs}
        self.start_values: dict[str, Any] = {}
        if parameters:
            self.set_start(parameters)
        self._fmu: Any = None  # fmpy's FMU2Slave / FMU3Slave (untyped) once set up
        self._unzipdir: str | None = None
        self._fatal = False
        self._states: list = []

    # -- configuration (before setup) ---------------------------------------------------------------------
    def set_start(self, parameters: dict[str, Any]) -> None:
        for n, v in parameters.items():
            if n not in self.variables:
                raise InputError(f"component {self.name!r}: {self.path.name} has no variable {n!r}")
            var = self.variables[n]
            if var.causality not in ("parameter", "structuralParameter", "input"):
                raise InputError(f"component {self.name!r}: {n!r} is an {var.causality}, not a parameter or input")
            if var.variability == "constant":
                raise InputError(f"component {self.name!r}: {n!r} is a constant")
            self.start_values[n] = _check_type(self.name, n, self.types[n], v)

    # -- contract -----------------------------------------------------------------------------------------
    def setup(self, t0: float = 0.0, stop: float | None = None) -> None:
        from fmpy import extract

        self.close()
        self._fatal = False
        self._unzipdir = tempfile.mkdtemp(prefix=f"lsffc-{self.name}-")
        try:
            extract(str(self.path), self._unzipdir)
            b = self.binding
            mod, _, name = b.fmpy_slave.partition(":")
            cls = getattr(importlib.import_module(mod), name)
            fmu = cls(guid=getattr(self.model_description, b.token), unzipDirectory=self._unzipdir,
                      modelIdentifier=self.model_identifier, instanceName=self.name)
            self._lib = fmu
            if b.version == 2:
                fmu.instantiate(callbacks=_fmi2_callbacks())
            else:
                fmu.instantiate(logMessage=lambda env, status, category, message: log_message(status, message))
            self._fmu = fmu
            f = fmu._functions
            self._f = f
            self._c = fmu.component
            b.initialize(fmu, t0, stop, lambda: self._set_typed(self.start_values))
        except RunError:
            self.close()
            raise
        except Exception as exc:
            self.close()
            raise RunError(f"component {self.name!r}: initialization of {self.path.name} failed: {exc}") from None
        self.time = float(t0)
        self._make_io()

    def set(self, names: Sequence[str], values: Sequence[Any]) -> None:
        for n in names:
            var = self.variables.get(n)
            if var is None or var.causality not in ("input", "parameter", "structuralParameter"):
                raise InputError(f"component {self.name!r}: no settable variable {n!r}")
        self._set_typed(dict(zip(names, values)))

    def get(self, names) -> list[Any]:
        names = list(names)
        for n in names:
            if n not in self.variables:
                raise InputError(f"component {self.name!r}: no variable {n!r}")
        out = []
        for n in names:
            t = self.types[n]
            getter = getattr(self._fmu, self.binding.accessors.get(t, self.binding.accessors["String"])[0])
            v = getter([self.variables[n].valueReference])[0]
            out.append(bool(v) if t == "Boolean" else v)
        return out

    def step(self, t: float, h: float) -> None:
        st = self._step_raw(t, h)
        if failed(st):
            raise RunError(f"component {self.name!r} at t={t:.9g} s: {self.binding.function('step')} returned "
                           f"{self.binding.status_name(st)}")
        self.time = t + h

    def get_state(self):
        if not self.can_get_set_state:
            raise RunError(f"component {self.name!r}: {self.path.name} cannot get/set its FMU state")
        state = self._fmu.getFMUState()
        self._states.append(state)
        return state

    def set_state(self, state) -> None:
        if not self.can_get_set_state:
            raise RunError(f"component {self.name!r}: {self.path.name} cannot get/set its FMU state")
        self._fmu.setFMUState(state)

    def update_state(self, state) -> None:
        """Overwrite an existing state handle with the current state (no new allocation)."""
        s = ctypes.c_void_p(state.value if hasattr(state, "value") else state)
        name = self.binding.function("get_state")
        st = self._f[name](self._c, ctypes.byref(s))
        if failed(st):
            raise RunError(f"component {self.name!r}: {name} returned {self.binding.status_name(st)}")

    def close(self) -> None:
        fmu = getattr(self, "_lib", None)
        self._lib = None
        if fmu is not None:
            if not self._fatal and self._fmu is not None:
                try:
                    for s in self._states:
                        try:
                            self._fmu.freeFMUState(s)
                        except Exception:
                            pass
                    try:
                        self._fmu.terminate()
                    except Exception:
                        pass  # Terminate is not allowed in every state (e.g. after fmi2Error); free anyway
                    fmu._functions[self.binding.function("free_instance")](self._fmu.component)
                except Exception:
                    pass
            try:
                fmu.freeLibrary()
            except Exception:
                pass
        self._fmu = None
        self._states = []
        unzipdir = getattr(self, "_unzipdir", None)
        if unzipdir:
            shutil.rmtree(unzipdir, ignore_errors=True)
            self._unzipdir = None

    def mark_fatal(self) -> None:
        """The FMU returned Fatal: no further FMI call may be made on it (close only unloads and cleans up)."""
        self._fatal = True

    @property
    def temp_dir(self) -> str | None:
        return self._unzipdir

    # -- fast accessors for the master --------------------------------------------------------------------
    def bind(self, inputs, outputs):
        inbuf, push, outbuf, pull = self.bind_buffers(inputs, outputs)

        def set_inputs(values):
            inbuf[:] = values
            push()

        def get_outputs():
            pull()
            return list(outbuf)

        return set_inputs, get_outputs

    def bind_buffers(self, inputs: Sequence[str], outputs: Sequence[str]):
        """``(inbuf, push, outbuf, pull)``: write values into ``inbuf`` then ``push()``; ``pull()`` refreshes
        ``outbuf``. Real variables only (the master connects Real variables only)."""
        for n in list(inputs) + list(outputs):
            if n not in self.variables:
                raise InputError(f"component {self.name!r}: no variable {n!r}")
            if self.types[n] != "Real":
                raise InputError(f"component {self.name!r}: {n!r} is {self.types[n]}; only Real variables "
                                 "can be connected, driven or recorded")
        for n in inputs:
            if self.variables[n].causality not in ("input", "parameter"):
                raise InputError(f"component {self.name!r}: {n!r} is an {self.variables[n].causality}, not an input")
        ni, no = len(inputs), len(outputs)
        vr_in = (ctypes.c_uint32 * ni)(*[self.variables[n].valueReference for n in inputs])
        vr_out = (ctypes.c_uint32 * no)(*[self.variables[n].valueReference for n in outputs])
        inbuf, outbuf = (ctypes.c_double * ni)(), (ctypes.c_double * no)()
        comp, name, b = self._c, self.name, self.binding
        extra_in, extra_out = ((ni,), (no,)) if b.count_args else ((), ())
        # every argument bound once: one C-level call per exchange
        fset = functools.partial(self._f[b.function("set")], comp, vr_in, ni, inbuf, *extra_in)
        fget = functools.partial(self._f[b.function("get")], comp, vr_out, no, outbuf, *extra_out)

        def push():
            st = fset()
            if failed(st):
                raise RunError(f"component {name!r} at t={self.time:.9g} s: {b.function('set')} returned "
                               f"{b.status_name(st)}")

        def pull():
            st = fget()
            if failed(st):
                raise RunError(f"component {name!r} at t={self.time:.9g} s: {b.function('get')} returned "
                               f"{b.status_name(st)}")
        if ni == 0:
            push = _noop  # noqa: F811
        if no == 0:
            pull = _noop  # noqa: F811
        return inbuf, push, outbuf, pull

    def bind_step(self):
        """``step(t, h) -> status`` (0/1 fine, >1 failed); the master reports failures."""
        return self.binding.make_step(self._f[self.binding.function("step")], self._c)

    def bind_sync(self, inputs, outputs, inbuf, outbuf):
        """``sync(t, h) -> code``: set ``inbuf`` to the inputs, doStep, get the outputs into ``outbuf`` in one
        call of the compiled helper (``fmu/fastpath/loop.c``); 0 on success, else which << 24 | status & 0xFFFFFF
        (which: 1 set, 2 doStep, 3 get; the status as it was, a negative one included). ``sync.exchange() -> code``
        does set + get only. None if the helper cannot be built (the master then makes the separate calls)."""
        try:
            lib = cloop.library()
        except RunError:
            return None
        vr_in = (ctypes.c_uint32 * max(1, len(inputs)))(*[self.variables[n].valueReference for n in inputs])
        vr_out = (ctypes.c_uint32 * max(1, len(outputs)))(*[self.variables[n].valueReference for n in outputs])
        b, f = self.binding, self._f
        comp = cloop.Comp(self._c, cloop.addr(f[b.function("set")]), cloop.addr(f[b.function("get")]),
                          cloop.addr(f[b.function("step")]), len(inputs), len(outputs), vr_in, vr_out, 0, 0, 1,
                          b.version)
        sync = cloop.Sync(comp, ctypes.cast(inbuf, ctypes.POINTER(ctypes.c_double)),
                          ctypes.cast(outbuf, ctypes.POINTER(ctypes.c_double)))
        fn = getattr(lib, b.sync_helper)
        ref = ctypes.c_void_p(ctypes.addressof(sync))
        keep = (vr_in, vr_out, sync, inbuf, outbuf)

        def call(t, h, _fn=fn, _ref=ref, _keep=keep):
            return _fn(_ref, t, h)

        xfn = getattr(lib, b.exchange_helper)
        exchange = functools.partial(xfn, ref)  # set inputs + get outputs, one call
        exchange.keep = keep  # the struct and buffers live as long as either callable
        call.exchange = exchange
        return call

    def _step_raw(self, t, h):
        return self.bind_step()(t, h)

    # -- internals ----------------------------------------------------------------------------------------
    def _make_io(self):
        pass

    def _set_typed(self, values: dict[str, Any]) -> None:
        for n, v in values.items():
            t, vr = self.types[n], [self.variables[n].valueReference]
            cast = {"Real": float, "Integer": int, "Boolean": bool}.get(t, str)
            setter = getattr(self._fmu, self.binding.accessors.get(t, self.binding.accessors["String"])[1])
            try:
                setter(vr, [cast(v)])
            except Exception as exc:
                raise RunError(f"component {self.name!r}: setting {n!r} = {v!r} failed: {exc}") from None


def _noop():
    pass


def _start(var, typ: str):
    s = var.start
    if s is None:
        return 0.0 if typ == "Real" else (0 if typ == "Integer" else (False if typ == "Boolean" else ""))
    try:
        if typ == "Real":
            return float(s)
        if typ == "Integer":
            return int(s)
        if typ == "Boolean":
            return s in (True, "true", "1", 1)
    except (TypeError, ValueError):
        pass
    return s


def _check_type(comp: str, name: str, typ: str, v: Any):
    if typ == "Real":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise InputError(f"component {comp!r}: {name!r} is Real; got {v!r}")
        return float(v)
    if typ == "Integer":
        if isinstance(v, bool) or not isinstance(v, int):
            raise InputError(f"component {comp!r}: {name!r} is Integer; got {v!r}")
        return v
    if typ == "Boolean":
        if not (isinstance(v, bool) or v in (0, 1)):
            raise InputError(f"component {comp!r}: {name!r} is Boolean; got {v!r}")
        return bool(v)
    if not isinstance(v, str):
        raise InputError(f"component {comp!r}: {name!r} is String; got {v!r}")
    return v
