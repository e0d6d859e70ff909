"""The external inputs of a run, sampled on its time grid t_k = t0 + k h block by block.

The whole grid is never materialized: a run of a million seconds at 1 ms needs no 8 GB time axis. Samples are
computed one block of `BLOCK` points at a time, when the loop reaches it (the functions are evaluated element by
element, so a block gives the bits the whole grid would). `check` evaluates the first block before the run: a
function that fails, or a non-finite value in it, is bad input (`InputError`) refused before any component is
set up; a run of at most `BLOCK` points is thus checked whole, as when the grid was sampled at once. A bad sample
in a later block ends the run there (`RunError`, naming the input and the time; the rows before it are kept).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import InputError, RunError

#: grid points per evaluation block (the most any run holds of its time axis)
BLOCK = 1 << 16


class ExternalInputs:
    """The inputs of a run of ``n`` steps (points t_0..t_n): ``sources`` ``{(comp, var): (ref, f(t) or an array
    of n + 1 samples)}``, already checked against the master's components (`master.Master._external`).
    Iterating gives the input keys ``(comp, var)``."""

    def __init__(self, t0: float, h: float, n: int, sources: dict[tuple[str, str], tuple[str, Any]]):
        self.t0, self.h, self.n = t0, h, n
        self._src = dict(sources)
        self._block: tuple[int, list[list[float]]] | None = None    # (block index, its samples per input)

    def __iter__(self):
        return iter(self._src)

    def __contains__(self, key) -> bool:
        return key in self._src

    def __len__(self) -> int:
        return len(self._src)

    def check(self) -> None:
        """Evaluate the first block: `InputError` naming the input and the time of the first bad sample."""
        if self._src:
            self._samples_of(0, InputError)

    def samples(self, k0: int, k1: int) -> list[list[float]]:
        """One list per input (in key order) of its samples at t_k0 .. t_(k1-1)."""
        out: list[list[float]] = [[] for _ in self._src]
        if not self._src:
            return out
        for b in range(k0 // BLOCK, (k1 - 1) // BLOCK + 1):
            lo = b * BLOCK
            for x, y in zip(out, self._samples_of(b, RunError)):
                x += y[max(k0, lo) - lo: min(k1, lo + BLOCK) - lo]
        return out

    def _samples_of(self, b: int, error: type) -> list[list[float]]:
        if self._block is None or self._block[0] != b:
            self._block = (b, self._evaluate(b * BLOCK, min(self.n + 1, (b + 1) * BLOCK), error))
        return self._block[1]

    def _evaluate(self, k0: int, k1: int, error: type) -> list[list[float]]:
        times = self.t0 + self.h * np.arange(k0, k1)
        out = []
        for ref, src in self._src.values():
            if callable(src):
                vals = None
                try:
                    y = np.asarray(src(times), dtype=float)
                    if y.shape == times.shape:
                        vals = y
                except Exception:
                    vals = None
                if vals is None:
                    try:
                        vals = np.array([float(src(float(t))) for t in times])
                    except Exception as exc:
                        raise error(f"inputs: {ref}: the function failed: {exc}") from None
            else:
                vals = src[k0:k1]
            if not np.all(np.isfinite(vals)):
                k = int(np.argmin(np.isfinite(vals)))
                raise error(f"inputs: {ref}: non-finite value at t={times[k]:.9g} s")
            out.append(vals.tolist())
        return out
