"""Progress for long work, written to stderr so stdout stays machine-readable."""
from __future__ import annotations

import sys
import time


class Progress:
    """Minimal progress line: ``Progress(total, label)``; call ``update(done)``; ``close()`` at the end.

    Redraws at most every 0.2 s; silent when ``enabled`` is False.
    """

    def __init__(self, total: float, label: str = "", enabled: bool = True, stream=None):
        self.total = float(total) if total else 1.0
        self.label = label
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self._t0 = time.perf_counter()
        self._last = 0.0

    def update(self, done: float, extra: str = "") -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self._last < 0.2 and done < self.total:
            return
        self._last = now
        frac = min(max(done / self.total, 0.0), 1.0)
        self.stream.write(f"\r{self.label} {100 * frac:5.1f}%  {now - self._t0:6.1f} s {extra}")
        self.stream.flush()

    def close(self, extra: str = "") -> None:
        if self.enabled:
            self.update(self.total, extra)
            self.stream.write("\n")
            self.stream.flush()


def log(msg: str, enabled: bool = True) -> None:
    """One progress message line on stderr."""
    if enabled:
        sys.stderr.write(msg + "\n")
        sys.stderr.flush()
