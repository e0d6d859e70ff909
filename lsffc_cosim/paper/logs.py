"""Rig log format (CSV) for the experimental study: read, write, validate.

The virtual rig writes this format and a laboratory provides its own logs in it; both go through the same reader,
so ingestion of real logs is the code path the study always runs.

Format (UTF-8 text)::

    # lsffc-cosim rig log 1
    # sample_rate_hz = 1000
    # disp_per_volt_mm = 15
    # p_gain = 4
    # dataset = 9
    # amplitude_mm = 10
    # frequency_hz = 1
    time,x_ref,v_ref,v_fdbk,v_cmd
    s,mm,V,V,V
    0.000000,0,0,0.0003052,0
    ...

* Lines starting with ``#`` before the column line are metadata ``key = value`` (numbers where they parse).
  Blank lines there are ignored.
* The first other line names the columns, the next one gives their units, then one data row per sample.
* Known columns and accepted units (converted on reading to the unit first in each list):

  ========  ==========================================  ===========
  column    meaning                                     units
  ========  ==========================================  ===========
  time      sample time                                 s, ms
  x_ref     reference displacement                      mm, m
  v_ref     reference voltage (after D/A)               V, mV
  x_fdbk    feedback (LVDT) displacement                mm, m
  v_fdbk    feedback (LVDT) voltage (after A/D)         V, mV
  v_cmd     command (input) voltage to the servo valve  V, mV
  ========  ==========================================  ===========

  Required: ``time``; ``v_fdbk`` or ``x_fdbk``; ``v_ref`` or ``x_ref``; ``v_cmd``, or else the metadata
  ``p_gain`` so that the command follows from Eq. 8 of the paper, ``v_cmd = p_gain (v_ref - v_fdbk)``.
  Columns given in mm are turned into volts with the scale ``disp_per_volt_mm`` (metadata; 15 mm/V for
  +-150 mm <-> +-10 V), which is then required. Other columns are kept as they are (any non-empty unit).
* ``sample_rate_hz`` (metadata) is optional; when given, the time stamps must match it. Time must strictly
  increase with a constant step: a step above 1.5 nominal steps is a gap, one below 0.5 is jitter; both are
  errors naming the row. The nominal step is ``1/sample_rate_hz`` or else the median step.

Every problem raises `InputError` naming the file, the line (and data row) and the column.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import replacing
from ..csvtable import read_csv
from ..errors import InputError

MAGIC = "# lsffc-cosim rig log 1"

# column -> {unit: factor to the canonical unit (first key)}
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3},
    "x_ref": {"mm": 1.0, "m": 1e3},
    "v_ref": {"V": 1.0, "mV": 1e-3},
    "x_fdbk": {"mm": 1.0, "m": 1e3},
    "v_fdbk": {"V": 1.0, "mV": 1e-3},
    "v_cmd": {"V": 1.0, "mV": 1e-3},
}
CANONICAL_UNIT = {name: next(iter(units)) for name, units in UNITS.items()}
GAP_FACTOR = 1.5
JITTER_FACTOR = 0.5
RATE_TOLERANCE = 0.005  # relative mismatch allowed between sample_rate_hz and the median step


@dataclass
class RigLog:
    """One log in canonical units: ``time`` (s), ``v_ref``, ``v_fdbk``, ``v_cmd`` (V), ``x_ref_mm`` (mm).

    ``meta`` holds the metadata lines (numbers as floats); ``extra`` any further columns by name;
    ``source`` the file it came from (None when built in memory).
    """

    time: np.ndarray
    v_ref: np.ndarray
    v_fdbk: np.ndarray
    v_cmd: np.ndarray
    x_ref_mm: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    source: Path | None = None

    @property
    def dt(self) -> float:
        return float(self.meta.get("dt", np.median(np.diff(self.time))))

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.dt

    def __len__(self) -> int:
        return len(self.time)


def _parse_meta_value(text: str):
    try:
        return float(text)
    except ValueError:
        return text


def read_log(path, expected_rate_hz: float | None = None) -> RigLog:
    """Read and validate one log file; see the module docstring for the format."""
    table = read_csv(path, what="log file", comments=True, named=True, unique=True, units="required", strict=True)
    path = table.path
    meta: dict = {}
    for line, body in table.comments:
        if "=" in body:
            key, _, value = body.partition("=")
            key = key.strip()
            if not key:
                raise InputError(f"{path}: line {line}: metadata line has no key: {body!r}")
            meta[key] = _parse_meta_value(value.strip())
            if isinstance(meta[key], float) and not math.isfinite(meta[key]):
                raise InputError(f"{path}: line {line}: metadata {key!r} must be a finite number, got "
                                 f"{value.strip()!r}")
    names, units, unit_line = table.names, table.units or [], table.units_line
    for name, unit in zip(names, units):
        if name in UNITS and unit not in UNITS[name]:
            raise InputError(f"{path}: line {unit_line}, column {name!r}: unit {unit!r} not accepted; "
                             f"expected one of {', '.join(UNITS[name])}")
        if not unit:
            raise InputError(f"{path}: line {unit_line}, column {name!r}: empty unit")
    _check_required(path, names, meta)
    values = table.numbers()
    nrow = len(table)
    row_lines = table.lines  # line number of each data row, for the time checks below
    if nrow < 3:
        raise InputError(f"{path}: only {nrow} data rows; a log needs at least 3")

    cols = {}
    for j, name in enumerate(names):
        factor = UNITS.get(name, {}).get(units[j], 1.0)
        cols[name] = values[:, j] * factor
    dt = _check_time(path, cols["time"], row_lines, meta, expected_rate_hz)
    meta["dt"] = dt
    return _assemble(path, cols, meta)


def _check_required(path: Path, names: list[str], meta: dict) -> None:
    missing = []
    if "time" not in names:
        missing.append("time")
    if "v_fdbk" not in names and "x_fdbk" not in names:
        missing.append("v_fdbk (or x_fdbk)")
    if "v_ref" not in names and "x_ref" not in names:
        missing.append("v_ref (or x_ref)")
    if "v_cmd" not in names and "p_gain" not in meta:
        missing.append("v_cmd (or metadata p_gain)")
    if missing:
        raise InputError(f"{path}: missing required column(s): {'; '.join(missing)}; columns are {', '.join(names)}")
    needs_scale = ("v_fdbk" not in names) or ("v_ref" not in names)
    if needs_scale:
        scale = meta.get("disp_per_volt_mm")
        if not isinstance(scale, float) or not scale > 0:
            raise InputError(f"{path}: columns in mm need the metadata 'disp_per_volt_mm' (> 0), got {scale!r}")
    if "p_gain" in meta and not isinstance(meta["p_gain"], float):
        raise InputError(f"{path}: metadata 'p_gain' must be a number, got {meta['p_gain']!r}")


def _check_time(path: Path, t: np.ndarray, row_lines: list[int], meta: dict,
                expected_rate_hz: float | None) -> float:
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(f"{path}: line {row_lines[k]} (data row {k + 1}), column 'time': time does not increase "
                         f"({t[k]:.9g} s after {t[k - 1]:.9g} s)")
    rate = meta.get("sample_rate_hz")
    if rate is not None:
        if not isinstance(rate, float) or not rate > 0:
            raise InputError(f"{path}: metadata 'sample_rate_hz' must be a positive number, got {rate!r}")
    median = float(np.median(d))
    if rate is not None and abs(median * rate - 1.0) > RATE_TOLERANCE:
        raise InputError(f"{path}: column 'time': the time step is {median:.6g} s ({1 / median:.6g} Hz) but "
                         f"metadata sample_rate_hz = {rate:.6g}")
    if expected_rate_hz is not None and abs(median * expected_rate_hz - 1.0) > RATE_TOLERANCE:
        raise InputError(f"{path}: column 'time': sample rate {1 / median:.6g} Hz, expected {expected_rate_hz:.6g} Hz")
    dt = 1.0 / rate if rate is not None else median
    gap = np.flatnonzero(d > GAP_FACTOR * dt)
    if gap.size:
        k = int(gap[0]) + 1
        raise InputError(f"{path}: line {row_lines[k]} (data row {k + 1}), column 'time': gap of {d[k - 1]:.6g} s "
                         f"after t = {t[k - 1]:.9g} s (step {dt:.6g} s)")
    jit = np.flatnonzero(d < JITTER_FACTOR * dt)
    if jit.size:
        k = int(jit[0]) + 1
        raise InputError(f"{path}: line {row_lines[k]} (data row {k + 1}), column 'time': step of {d[k - 1]:.6g} s "
                         f"is far below the sample step {dt:.6g} s")
    return dt


def _assemble(path: Path | None, cols: dict, meta: dict) -> RigLog:
    scale = meta.get("disp_per_volt_mm")
    v_fdbk = cols["v_fdbk"] if "v_fdbk" in cols else cols["x_fdbk"] / scale
    v_ref = cols["v_ref"] if "v_ref" in cols else cols["x_ref"] / scale
    v_cmd = cols["v_cmd"] if "v_cmd" in cols else meta["p_gain"] * (v_ref - v_fdbk)
    x_ref_mm = cols.get("x_ref")
    if x_ref_mm is None and isinstance(scale, float):
        x_ref_mm = v_ref * scale
    extra = {k: v for k, v in cols.items() if k not in UNITS}
    return RigLog(time=cols["time"], v_ref=v_ref, v_fdbk=v_fdbk, v_cmd=v_cmd, x_ref_mm=x_ref_mm,
                  meta=meta, extra=extra, source=path)


def write_log(path, log: RigLog) -> Path:
    """Write ``log`` in the format above (atomically: temp file then rename). Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = ["time"]
    arrays = [log.time]
    fmts = ["%.6f"]
    if log.x_ref_mm is not None:
        names.append("x_ref")
        arrays.append(log.x_ref_mm)
        fmts.append("%.6f")
    for name in ("v_ref", "v_fdbk", "v_cmd"):
        names.append(name)
        arrays.append(getattr(log, name))
        fmts.append("%.7g")
    units = [CANONICAL_UNIT[n] for n in names]
    header = [MAGIC]
    for key, value in log.meta.items():
        if key == "dt":
            continue
        header.append(f"# {key} = {_format_meta(value)}")
    header.append(",".join(names))
    header.append(",".join(units))
    with replacing(path) as tmp, open(tmp, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(header) + "\n")
        np.savetxt(fh, np.column_stack(arrays), fmt=fmts, delimiter=",")
    return path


def _format_meta(value) -> str:
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def log_filename(dataset: int) -> str:
    """File name of the log of Table 5's ``Data #dataset`` inside a log folder: ``data07.csv``."""
    return f"data{int(dataset):02d}.csv"


def find_logs(log_dir) -> dict[int, Path]:
    """``{dataset: path}`` for the files ``dataNN.csv`` in ``log_dir`` (missing folder -> FileNotFoundError)."""
    log_dir = Path(log_dir)
    if not log_dir.is_dir():
        raise FileNotFoundError(f"{log_dir}: log folder not found")
    found = {}
    for p in sorted(log_dir.glob("data*.csv")):
        stem = p.stem[4:]
        if stem.isdigit():
            found[int(stem)] = p
    if not found:
        raise InputError(f"{log_dir}: no log files named dataNN.csv (NN = Table 5 data number, e.g. data09.csv)")
    return found
