"""Progress for long work, written to stderr so stdout stays machine-readable."""
from __future__ import annotations

import sys
import time


class Progress:
    """Minimal progress line: ``Progress(total, label)``; call ``update(done)``; ``close()`` at the end.

    On a terminal one line is redrawn in place at most every 0.2 s. Into a file or pipe (CI logs, ``2> log``)
    a complete line is written at most every ``LOG_INTERVAL`` seconds, so logs stay readable. Silent when
    ``enabled`` is False.
    """

    #: seconds between lines when the stream is not a terminal
    LOG_INTERVAL = 5.0

    def __init__(self, total: float, label: str = "", enabled: bool = True, stream=None):
        self.total = float(total) if total else 1.0
        self.label = label
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self._t0 = time.perf_counter()
        self._last = None
        self._width = 0
        self._final = None       # the note of the last line if that line already showed 100 %
        isatty = getattr(self.stream, "isatty", None)
        self._tty = bool(isatty and isatty())

    def update(self, done: float, extra: str = "") -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        interval = 0.2 if self._tty else self.LOG_INTERVAL
        if self._last is not None and now - self._last < interval and done < self.total:
            return
        self._last = now
        frac = min(max(done / self.total, 0.0), 1.0)
        text = f"{self.label} {100 * frac:5.1f}%  {now - self._t0:6.1f} s {extra}".rstrip()
        if not self._tty and frac >= 1.0 and self._final is not None and extra == self._final:
            return               # a log needs the finished line once
        self._final = extra if frac >= 1.0 else None
        if self._tty:
            # pad over the remains of a longer previous line
            self.stream.write("\r" + text.ljust(self._width))
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self, extra: str = "") -> None:
        if self.enabled:
            self.update(self.total, extra)      # done == total always draws (no rate limit)
            if self._tty:
                self.stream.write("\n")
            self.stream.flush()


def log(msg: str, enabled: bool = True) -> None:
    """One progress message line on stderr."""
    if enabled:
        sys.stderr.write(msg + "\n")
        sys.stderr.flush()
