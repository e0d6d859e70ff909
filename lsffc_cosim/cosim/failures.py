"""The reports of a failed run, built the same way by the Python loop and the compiled fast path."""
from __future__ import annotations

import math

from ..errors import DivergenceError, RunError


def status_error(slave, comp: str, t: float, role: str, st: int) -> RunError:
    """The report of an FMU call (``role``: ``"set"``, ``"get"``, ``"step"``) that returned ``st`` (> Warning);
    after Fatal the slave is marked (no further FMI call on it)."""
    if st == 4 and hasattr(slave, "mark_fatal"):
        slave.mark_fatal()
    b = slave.binding
    return RunError(f"component {comp!r} failed at t={t:.9g} s: {b.function(role)} returned {b.status_name(st)} "
                    f"({st})")


def divergence_error(t: float, ref: str | None, bounds: dict, values) -> DivergenceError:
    """The report of the divergence guard at time ``t``: a bound of ``ref`` left, or the non-finite ``values``
    (pairs of name and value)."""
    if ref is not None:
        lo, hi = bounds[ref]
        return DivergenceError(f"diverged at t={t:.9g} s: {ref} left its bounds [{lo}, {hi}]")
    bad = [f"{name} = {v}" for name, v in values if not math.isfinite(v)]
    return DivergenceError(f"diverged at t={t:.9g} s: non-finite value(s): {', '.join(bad)}")


def component_error(comp: str, t: float, exc: BaseException) -> RunError:
    """An exception raised by a Python slave's step, with component and time; divergence keeps its class."""
    cls = DivergenceError if isinstance(exc, DivergenceError) else RunError
    if isinstance(exc, RunError):
        return cls(f"component {comp!r} failed at t={t:.9g} s: {exc}")
    return cls(f"component {comp!r} failed at t={t:.9g} s: {type(exc).__name__}: {exc}")


def keep_rows(exc: BaseException, rows: int) -> None:
    """Note on ``exc`` how many result rows reached the writer before it, as ``exc.rows_written`` (the master
    turns them into ``exc.results``). Any exception can carry it, Ctrl-C's KeyboardInterrupt included, so it is
    an attribute set here, not a field of one exception class; an exception that takes no attributes is left."""
    try:
        setattr(exc, "rows_written", rows)
    except AttributeError:
        pass
