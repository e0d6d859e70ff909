"""Results of a run: in-memory arrays (`Results`), the streaming CSV writer (`CSVWriter`) and a writer that
summarizes what passes through it (`Extremes`).

The CSV has a header ``time,comp.var,...`` and one row per communication point; values are written with
``repr`` (shortest round-trip form, so reading the file back gives the same doubles). The writer flushes after
every chunk the master hands it, so a run that fails or is interrupted leaves every row computed so far on disk.
"""
from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..csvtable import read_csv
from ..errors import InputError


class Results:
    """``Results.time`` (n,), ``Results[name]`` (n,) for each recorded ``comp.var``; ``names``; ``stats`` (dict:
    steps, wall_s, us_per_step, and realtime / loop figures when those features were on)."""

    def __init__(self, time: np.ndarray, names: Sequence[str], data: np.ndarray, stats: dict | None = None):
        self.time = time
        self.names = list(names)
        self.data = data
        self.stats = stats or {}
        self._index = {n: i for i, n in enumerate(self.names)}

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self._index[name]]
        except KeyError:
            raise KeyError(f"{name!r} was not recorded; recorded: {', '.join(self.names)}") from None

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def keys(self):
        return list(self.names)

    def __len__(self):
        return len(self.time)

    def __repr__(self):
        return f"Results({len(self.time)} rows, {self.names})"


class CSVWriter:
    """Streams rows to ``path`` (columns ``time`` + names); ``begin(names)``, ``write(t, rows)``, ``close()``.

    Each chunk goes to the file in whole lines: when a write fails part way (a full disk, a file-size limit, a
    signal) the file is cut back to the end of the last complete chunk, so no line is ever torn and ``rows``
    counts exactly the rows in the file.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._fd: int | None = None  # open between begin() and close()
        self._size = 0
        self.rows = 0

    def begin(self, names: Sequence[str]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        buf = io.StringIO(newline="")
        csv.writer(buf, lineterminator="\n").writerow(["time", *names])
        self._append(buf.getvalue().encode())

    def _append(self, data: bytes, rows: int = 0) -> None:
        fd = self._fd
        if fd is None:
            raise RuntimeError(f"CSVWriter({self.path}): write before begin() or after close()")
        done = 0
        try:
            while done < len(data):
                done += os.write(fd, data[done:])
        except BaseException:
            os.ftruncate(fd, self._size)
            os.lseek(fd, self._size, os.SEEK_SET)
            raise
        # no call between the two updates, so a signal cannot fall between them (CPython takes signals at calls
        # and backward jumps): ``rows`` always counts exactly the lines in the file
        self._size += len(data)
        self.rows += rows

    def write(self, t: np.ndarray, rows: np.ndarray) -> None:
        if len(t) == 0:
            return
        block = np.column_stack([t, rows]) if rows.size else t[:, None]
        self._append(("\n".join(",".join(map(repr, r)) for r in block.tolist()) + "\n").encode(), len(t))

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class Extremes:
    """A writer that hands every row on to ``writer`` and keeps each column's min, max and last value: the
    summary of a run whose rows are not kept in memory (``variables()``, the names given to ``begin``)."""

    def __init__(self, writer: Any) -> None:
        self.writer = writer
        self.names: list[str] = []
        self._lo = self._hi = self._last = None

    @property
    def rows(self) -> int:
        return self.writer.rows

    def begin(self, names: Sequence[str]) -> None:
        self.names = list(names)
        self.writer.begin(names)

    def write(self, t: np.ndarray, rows: np.ndarray) -> None:
        self.writer.write(t, rows)       # first: rows that did not reach the file are not summarized
        if len(t) == 0 or not self.names:
            return
        lo, hi = rows.min(axis=0), rows.max(axis=0)
        self._lo = lo if self._lo is None else np.minimum(self._lo, lo)
        self._hi = hi if self._hi is None else np.maximum(self._hi, hi)
        self._last = rows[-1].copy()

    def close(self) -> None:
        self.writer.close()

    def variables(self) -> dict[str, dict[str, float]]:
        """``{name: {"min", "max", "final"}}`` over the rows written so far (empty before the first)."""
        if self._last is None:
            return {}
        return {n: {"min": float(self._lo[i]), "max": float(self._hi[i]), "final": float(self._last[i])}
                for i, n in enumerate(self.names)}


def read_results_csv(path: str | Path) -> Results:
    """Read a results CSV written by `CSVWriter` back into `Results`."""
    table = read_csv(path, what="results file", strict=True)
    if table.names[0] != "time":
        raise InputError(f"{table.path}: not a results file (first column must be 'time')")
    data = table.numbers(finite=False)  # a diverged run's last rows may hold inf/NaN
    return Results(data[:, 0].copy(), table.names[1:], data[:, 1:].copy())
