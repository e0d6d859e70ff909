"""An FMU run in a process of its own (`run --isolate`): for FMUs you do not trust.

`IsolatedFMU` is a `Slave` whose FMU is loaded and stepped by a child process (``spawn``: a fresh interpreter,
nothing forked), one request and one reply per call over a pipe (a set travels with the call after it). A crash
of the FMU's native code (a segmentation fault, an abort) kills the child only: the next call finds the pipe
closed and raises `RunError` naming the component and the signal, so the run fails like on an fmi2Error, with
every row before the crash written and the summary marked ``failed``. The model description is read in this
process (no binary of the FMU is loaded here).

What it costs: a child per FMU (about half a second to start) and two round trips a step (set + step, get:
about 0.35 ms a step for one FMU measured on a loaded 2-core machine, against 0.02 ms in-process), no fast
path, and no state rollback (FMU states are pointers inside the child), so an iterated algebraic loop through
an isolated FMU runs without rollback. The child ignores SIGINT (a terminal's Ctrl-C goes to the whole group;
the master stops and closes it) and ends with the master: it exits when the pipe closes.
"""
from __future__ import annotations

import multiprocessing
import signal
from pathlib import Path
from typing import Any, Sequence

from ..errors import InputError, RunError
from .binding import failed
from .failures import status_error
from .fmu_slave import FMUSlave
from .slave import Slave

#: the exception types a reply may carry back as themselves (anything else becomes a RunError)
_KINDS: dict[str, type[Exception]] = {"InputError": InputError, "RunError": RunError, "ValueError": ValueError,
                                      "FileNotFoundError": FileNotFoundError}


class IsolatedFMU(Slave):
    """``FMUSlave(path, name, parameters)`` in a child process (see the module docstring)."""

    isolated = True
    can_get_set_state = False
    live_values = False

    def __init__(self, path: str | Path, name: str, parameters: dict[str, Any] | None = None):
        meta = FMUSlave(path, name, parameters)      # checks names, causality and types; reads XML only
        self.name, self.path, self._parameters = name, meta.path, dict(parameters or {})
        self.model_description = meta.model_description
        self.variables, self.types, self.feedthrough = meta.variables, meta.types, meta.feedthrough
        self.binding, self.fmi = meta.binding, meta.fmi
        self.inputs, self.outputs, self.parameters = meta.inputs, meta.outputs, meta.parameters
        self.values: dict[str, Any] = {}
        self._proc: Any = None
        self._conn: Any = None
        self._pending: list[tuple] = []

    def setup(self, t0: float = 0.0, stop: float | None = None) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, str(self.path), self.name, self._parameters),
                                 name=f"lsffc-isolated-{self.name}", daemon=True)
        self._proc.start()
        child.close()
        self._call("setup", t0, stop)

    def set(self, names: Sequence[str], values: Sequence[Any]) -> None:
        # sent with the next call (a step or get follows every set): one round trip less per step; a set the
        # FMU refuses is reported by that call
        self._pending.append(("set", list(names), list(values)))

    def get(self, names) -> list[Any]:
        return self._call("get", list(names))

    def step(self, t: float, h: float) -> None:
        st = self.bind_step()(t, h)
        if failed(st):
            raise status_error(self, self.name, t, "step", st)

    def bind_step(self):
        """``step(t, h) -> status`` as `FMUSlave.bind_step` (the master reports a status as for any FMU)."""
        return lambda t, h: self._call("step", t, h, at=t)

    def mark_fatal(self) -> None:
        try:
            self._call("mark_fatal")     # no FMI call after Fatal, not even freeInstance (FMUSlave.mark_fatal)
        except RunError:
            pass

    def bind(self, inputs: Sequence[str], outputs: Sequence[str]):
        inputs, outputs = list(inputs), list(outputs)
        return (lambda vals: self.set(inputs, vals)), (lambda: self._call("get", outputs))

    def close(self) -> None:
        proc, conn = self._proc, self._conn
        self._proc = self._conn = None
        if proc is None:
            return
        try:
            conn.send(("close",))
            if conn.poll(1.0):        # a child stuck in a step that never returns does not answer
                conn.recv()
        except (OSError, EOFError):
            pass
        conn.close()
        proc.join(2.0)
        if proc.is_alive():
            proc.terminate()
            proc.join(5.0)
        if proc.is_alive():
            proc.kill()
            proc.join()

    def _call(self, op: str, *args, at: float | None = None):
        if self._conn is None:
            raise RunError(f"component {self.name!r}: its process is not running (setup first)")
        try:
            if self._pending:
                self._conn.send(("batch", *self._pending, (op, *args)))
                self._pending = []
            else:
                self._conn.send((op, *args))
            reply = self._conn.recv()
        except (OSError, EOFError):
            when = "" if at is None else f" failed at t={at:.9g} s"
            raise RunError(f"component {self.name!r}{when}: the FMU's process ended during {op} ({self._death()}):"
                           " the FMU crashed; isolated, it took only its own process down") from None
        if reply[0] == "ok":
            return reply[1]
        _, kind, message = reply
        raise _KINDS.get(kind, RunError)(message if kind in _KINDS else f"{kind}: {message}")

    def _death(self) -> str:
        proc = self._proc
        proc.join(2.0)
        code = proc.exitcode
        if code is None:
            return "still running"
        if code < 0:
            try:
                return f"killed by {signal.Signals(-code).name}"
            except ValueError:
                return f"killed by signal {-code}"
        return f"exit code {code}"


def _serve(conn, path: str, name: str, parameters: dict) -> None:
    """The child: one FMUSlave; each request (or batch of them) answered with the last result or the first
    error, until ``close`` or the pipe closes (the master ended, or gave up on this child: nothing to answer)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    slave: Any = None
    try:
        while True:
            req = conn.recv()
            result = None
            try:
                for op, *args in (req[1:] if req[0] == "batch" else [req]):
                    if op == "close":
                        conn.send(("ok", None))
                        return
                    if op == "setup":
                        slave = FMUSlave(path, name, parameters)
                        slave.setup(args[0], stop=args[1])
                    elif op == "step":
                        result = slave._step_raw(*args)      # the status, reported by the master
                    else:
                        result = getattr(slave, op)(*args)
            except Exception as exc:  # noqa: BLE001 - handed to the master, which raises it there
                conn.send(("error", type(exc).__name__, str(exc)))
                continue
            conn.send(("ok", result))
    except (EOFError, OSError):
        pass
    finally:
        if slave is not None:
            slave.close()
