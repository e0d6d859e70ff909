"""The one CSV reader: a header row naming the columns, optional ``#`` lines before it, an optional (or required)
row of units under it, then data rows; every failure is an `InputError` naming the file, the line (and data row)
and the column.

Used by every CSV the toolkit reads: results files (`cosim.results.read_results_csv`), table inputs of scenarios
(`cosim.signals.load_table_csv`), ground motions (`hybrid.excitation.read_csv`), rig logs (`paper.logs.read_log`)
and the training data of ``lsffc-cosim train``. What differs between them (which columns, which units, the time
checks) stays with the caller; the text, the header, the cells and the numbers are read here.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Sequence

import numpy as np

from .errors import InputError
from .userfiles import read_text


def is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@dataclass
class CSVTable:
    """A CSV file's header, units and data cells (blank rows left out); ``lines`` the file line of each row,
    ``comments`` the ``(line, text after '#')`` lines before the header."""

    path: Path
    names: list[str]
    header_line: int
    rows: list[list[str]]
    lines: list[int]
    units: list[str] | None = None
    units_line: int | None = None
    comments: list[tuple[int, str]] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.rows)

    def where(self, k: int) -> str:
        """``"PATH: line N (data row K)"`` for data row ``k`` (from 0)."""
        return f"{self.path}: line {self.lines[k]} (data row {k + 1})"

    def index(self, name: str) -> int:
        """The position of column ``name``; an error listing the columns when there is none."""
        if name not in self.names:
            raise InputError(f"{self.path}: no column {name!r} (columns: {', '.join(self.names)})")
        return self.names.index(name)

    def numbers(self, columns: Sequence[int] | None = None, finite: bool = True) -> np.ndarray:
        """The cells of ``columns`` (positions; default all) as a float array (rows x columns). A missing cell,
        a cell that is not a number or (with ``finite``) a NaN/infinity is an error naming line, row, column."""
        cols = list(range(len(self.names))) if columns is None else list(columns)
        need = max(cols, default=-1)
        try:
            cells = self.rows if columns is None else [[r[j] for j in cols] for r in self.rows]
            values = np.array(cells, dtype=float).reshape(len(self.rows), len(cols))
        except (ValueError, IndexError):  # a ragged row, a missing or a non-numeric cell
            values = None
        if values is None:          # find the first bad cell, in file order, for the message
            for k, r in enumerate(self.rows):
                if len(r) <= need:
                    missing = self._name(len(r)) if len(r) in cols else self._name(need)
                    raise InputError(f"{self.where(k)}: {len(r)} cells, no value for column {missing!r}")
                for j in cols:
                    if not is_number(r[j]):
                        raise InputError(f"{self.where(k)}, column {self._name(j)!r}: {r[j].strip()!r} is not a "
                                         "number")
            # every cell asked for is a number: only rows longer than the header stood in the way
            values = np.array([[r[j] for j in cols] for r in self.rows], dtype=float).reshape(len(self.rows),
                                                                                            len(cols))
        if finite and values.size:
            bad = np.argwhere(~np.isfinite(values))
            if bad.size:
                k, c = (int(i) for i in bad[0])
                raise InputError(f"{self.where(k)}, column {self._name(cols[c])!r}: value "
                                 f"{self.rows[k][cols[c]].strip()!r} is not finite")
        return values

    def _name(self, j: int) -> str:
        return self.names[j] if j < len(self.names) else f"#{j + 1}"


def read_csv(path: str | Path, *, what: str = "", units: Literal["none", "optional", "required"] = "none",
             comments: bool = False, named: bool = False, unique: bool = False, strict: bool = False,
             delimiters: str = ",", min_columns: int = 1) -> CSVTable:
    """Read ``path`` (UTF-8, a byte-order mark ignored) into a `CSVTable`.

    ``what`` names the file's role in the not-found message. ``comments``: blank and ``#`` lines before the
    header are skipped (kept in ``comments``); otherwise the first line is the header. ``units``: the row under
    the header gives units (``"required"``), or does when one of its cells is not a number (``"optional"``).
    ``named``: the header must not be numbers; ``unique``: it names every column, each once. ``strict``: every
    data row has exactly as many cells as the header (and the units row too). ``delimiters``: more than one,
    the header line decides which (``csv.Sniffer``).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: {what or 'file'} not found")
    lines = read_text(path).splitlines()
    i = 0
    notes = []
    if comments:
        while i < len(lines) and (not lines[i].strip() or lines[i].lstrip().startswith("#")):
            if lines[i].strip():
                notes.append((i + 1, lines[i].strip().lstrip("#").strip()))
            i += 1
    if i >= len(lines) or not lines[i].strip():
        raise InputError(f"{path}: empty file (expected a header row naming the columns)")
    dialect: type[csv.Dialect] | csv.Dialect = csv.excel
    if len(delimiters) > 1:
        try:
            dialect = csv.Sniffer().sniff(lines[i], delimiters=delimiters)
        except csv.Error:
            pass
    try:
        rows = list(csv.reader(lines[i:], dialect))
    except csv.Error as exc:
        raise InputError(f"{path}: malformed CSV ({exc})") from None
    header_line = i + 1
    names = [c.strip() for c in rows[0]]
    if len(names) < min_columns:
        raise InputError(f"{path}: line {header_line}: expected a header row with at least {min_columns} columns, "
                         f"got {len(names)}")
    if named and is_number(names[0]):
        raise InputError(f"{path}: line {header_line}: expected column names (a header row), found numbers "
                         f"{lines[i]!r}")
    if unique:
        if any(not n for n in names):
            raise InputError(f"{path}: line {header_line}: empty column name in header {lines[i]!r}")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(f"{path}: line {header_line}: duplicate column(s) {', '.join(dup)}")
    table = CSVTable(path, names, header_line, [], [], comments=notes)
    first = 1
    if units == "required" and len(rows) < 2:
        raise InputError(f"{path}: line {header_line + 1}: missing units line after the column names")
    if units == "required" or (units == "optional" and len(rows) > 1 and rows[1]
                               and not all(is_number(c) for c in rows[1] if c.strip())):
        table.units = [u.strip() for u in rows[1]]
        table.units_line = header_line + 1
        if strict and len(table.units) != len(names):
            raise InputError(f"{path}: line {table.units_line}: {len(table.units)} units for {len(names)} columns")
        first = 2
    for k, row in enumerate(rows[first:], start=first):
        if not row or not (row[0].strip() or any(c.strip() for c in row)):  # a blank row (the first test: speed)
            continue
        if strict and len(row) != len(names):
            raise InputError(f"{path}: line {header_line + k} (data row {len(table.rows) + 1}): {len(row)} cells "
                             f"for {len(names)} columns")
        table.rows.append(row)
        table.lines.append(header_line + k)
    return table
