"""A watchdog for runs whose components may not return: a hung ``fmi2DoStep`` (native code in a loop) keeps the
main thread inside C, where Python never runs its signal handlers, so Ctrl-C and SIGTERM alone cannot stop it.

``with Watchdog(on_hang, step_timeout=None) as dog:`` for the length of a run:

- SIGINT and SIGTERM raise `KeyboardInterrupt` / `errors.Terminated` as usual when the main thread can take them;
  the C-level signal handler also wakes the watchdog thread (``signal.set_wakeup_fd``). When the main thread has
  not taken the signal within ``grace`` seconds it is stuck in a component: the watchdog calls
  ``on_hang(status, message)`` (``interrupted`` / ``terminated``), which writes what can be written, and ends the
  process with 130 / 143 (the stuck thread cannot be unwound);
- with ``step_timeout``, no ``dog.beat()`` for that many seconds of wall-clock time ends the run the same way with
  status ``failed`` and exit code 1 (the caller beats once per flushed chunk and sets the chunk to one step).

An inherited ignored SIGINT stays ignored (a program started in the background of a script, ``cmd &``, gets
SIGINT ignored from the shell so that a Ctrl-C meant for the script's foreground does not reach it; Python then
installs no KeyboardInterrupt handler, and neither does the watchdog): such a run is stopped with SIGTERM.

A crash of native code (SIGSEGV) is not caught: no handler can safely continue in a process whose memory a
component may have corrupted.
"""
from __future__ import annotations

import os
import select
import signal
import sys
import threading
import time
from types import FrameType
from typing import Any, Callable

from ..errors import Terminated

#: what signal.signal returns and takes: a Python handler, SIG_DFL / SIG_IGN, or None (set outside Python)
_Handler = Callable[[int, FrameType | None], Any] | int | None

EXIT = {"interrupted": 130, "terminated": 143, "failed": 1}


class Watchdog:
    def __init__(self, on_hang: Callable[[str, str], None], step_timeout: float | None = None,
                 grace: float = 2.0):
        self.on_hang = on_hang
        self.step_timeout = step_timeout
        self.grace = grace
        self._beat = time.monotonic()
        # signals the C handler announced, signals Python's handler took, and since when more came than were taken
        self._received = self._taken = 0
        self._last_signal: int = signal.SIGINT  # a signal number (the wakeup fd carries bytes)
        self._since: float | None = None
        self._stop = threading.Event()
        # the wakeup fd and the SIGINT/SIGTERM handlers in place before __enter__ (None outside the context)
        self._saved: tuple[int, _Handler, _Handler] | None = None

    # -- main thread ---------------------------------------------------------------------------------------
    def beat(self) -> None:
        self._beat = time.monotonic()

    def _handler(self, signum, frame):
        self._taken += 1       # the main thread runs Python: it is not stuck
        raise Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()

    def __enter__(self) -> "Watchdog":
        if threading.current_thread() is not threading.main_thread():
            return self         # signals go to the main thread only; nothing to watch from here
        self._r, self._w = os.pipe()
        os.set_blocking(self._w, False)
        os.set_blocking(self._r, False)
        sigint = signal.getsignal(signal.SIGINT)
        self._saved = (signal.set_wakeup_fd(self._w, warn_on_full_buffer=False),
                       sigint if sigint == signal.SIG_IGN else signal.signal(signal.SIGINT, self._handler),
                       signal.signal(signal.SIGTERM, self._handler))
        self._thread = threading.Thread(target=self._watch, name="lsffc-watchdog", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._saved is None:
            return
        self._stop.set()
        self._thread.join(1.0)
        fd, sigint, sigterm = self._saved
        signal.set_wakeup_fd(fd)
        signal.signal(signal.SIGINT, sigint)
        signal.signal(signal.SIGTERM, sigterm)
        os.close(self._r)
        os.close(self._w)
        self._saved = None

    # -- watchdog thread -----------------------------------------------------------------------------------
    def _watch(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._r], [], [], 0.1)
            now = time.monotonic()
            if ready:
                try:
                    data = os.read(self._r, 64)
                except BlockingIOError:
                    data = b""
                for b in data:
                    if b in (signal.SIGINT, signal.SIGTERM):
                        self._received += 1
                        self._last_signal = b
            if self._received <= self._taken:
                self._since = None
            elif self._since is None:
                self._since = now
            if self._since is not None and now - self._since > self.grace:
                status = "terminated" if self._last_signal == signal.SIGTERM else "interrupted"
                self._end(status, f"{status} while a component step did not return (after {self.grace:g} s)")
            if self.step_timeout is not None and now - self._beat > self.step_timeout:
                self._end("failed", f"a communication step took more than {self.step_timeout:g} s of wall-clock "
                                    "time (--step-timeout); the component did not return")

    def _end(self, status: str, message: str) -> None:
        try:
            self.on_hang(status, message)
        finally:
            try:
                sys.stderr.write(f"lsffc-cosim: {message}\n")
                sys.stderr.flush()
            finally:
                os._exit(EXIT[status])
