"""`lsffc-cosim train`: fit the inverse hysteresis model (x -> v) on a time series and write a model file.

Input: a rig log (the format of `lsffc_cosim.paper.logs`, first line ``# lsffc-cosim rig log 1``: read by that
module, columns converted to SI, ``x_fdbk`` derived from ``v_fdbk`` and ``disp_per_volt_mm`` when absent), or any
CSV: ``#`` comment lines before the header are skipped, the delimiter (comma, semicolon, tab) is detected, and a
row of units right under the header (``s``/``ms`` for time, ``m``/``mm`` for x) is read and applied.
"""
from __future__ import annotations

import argparse
import os
import textwrap
from pathlib import Path

import numpy as np

from ..csvtable import read_csv
from ..errors import InputError
from ..memory import check_fits
from ..progress import log
from .options import seed
from .timings import RUN_TIMES

#: accepted units of the displacement column -> factor to metres (SI inside; conversion at the edge)
X_UNITS = {"m": 1.0, "mm": 1e-3}
#: accepted units of the time column -> factor to seconds
T_UNITS = {"s": 1.0, "ms": 1e-3}
#: column defaults for a rig log (displacement feedback -> valve command, as in the paper's section 4.3)
RIG_DEFAULTS = {"time_column": "time", "x_column": "x_fdbk", "v_column": "v_cmd"}
#: relative tolerance on the sample interval: logs are uniformly sampled, jitter beyond this is an error
DT_RTOL = 1e-3


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "train",
        help="fit the LS-SVM inverse hysteresis model (displacement -> command) on a CSV time series",
        description=textwrap.fill(
            "Fit the LS-SVM inverse hysteresis model v = f(x, dx/dt, stop operators of x) on a uniformly sampled "
            "time series and write a model file (JSON + arrays) for the feed-forward controller (`build-fmu "
            "controller`, scenarios with slave = \"lssvm-feedforward\"). The data: a rig log (first line "
            "'# lsffc-cosim rig log 1', lsffc_cosim/paper/logs.py; columns time, x_fdbk, v_cmd by default) or "
            "any CSV ('#' comment lines before the header, ',' ';' or tab delimited, an optional units row under "
            "the header: s/ms, m/mm).", 100),
        epilog="Examples:\n  lsffc-cosim train --data examples/data09.csv --out model.npz\n"
               f"    (a rig log, 2001 samples: {RUN_TIMES['train']} on 2 shared cores)\n"
               "  lsffc-cosim train --data log.csv --time-column t --x-column x --x-unit mm --v-column v \\\n"
               "    --kernel rbf --neurons 100 --tune --out model.npz   (any CSV)",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, metavar="CSV",
                   help="a rig log (lsffc_cosim/paper/logs.py format) or any CSV with a header row (comment lines "
                        "'#' before it and a units row after it are understood)")
    p.add_argument("--time-column", metavar="NAME", help="column of sample times [s] (rig log: time)")
    p.add_argument("--x-column", metavar="NAME", help="column of the displacement x (rig log: x_fdbk)")
    p.add_argument("--x-unit", choices=sorted(X_UNITS), default=None,
                   help="unit of the displacement column (converted to m; default: the file's units row, else m)")
    p.add_argument("--v-column", metavar="NAME",
                   help="column of the command v (the controller output u has the same unit; rig log: v_cmd)")
    p.add_argument("--kernel", choices=["linear", "rbf"], default="rbf", help="LS-SVM kernel (default rbf)")
    p.add_argument("--neurons", type=int, default=100, metavar="N",
                   help="number of stop operators (hysteresis memory neurons; default 100)")
    p.add_argument("--tune", action="store_true",
                   help="tune the LS-SVM hyper-parameters (CSA + simplex, cross-validation) instead of defaults")
    p.add_argument("--seed", type=seed, default=0, help="seed of every random choice in tuning (default 0)")
    p.add_argument("--out", required=True, metavar="MODEL", help="model file to write")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=run)


def is_rig_log(path: Path) -> bool:
    from ..paper.logs import MAGIC

    try:
        with path.open(encoding="utf-8-sig") as fh:
            return fh.readline().strip() == MAGIC
    except (OSError, UnicodeDecodeError):
        return False


def rig_log_columns(path: Path) -> dict[str, np.ndarray]:
    """A rig log's columns in SI (time s, x_ref / x_fdbk m, voltages V); errors from the log reader."""
    from ..paper.logs import read_log

    lg = read_log(path)
    cols = {"time": lg.time, "x_ref": lg.x_ref_mm * 1e-3, "v_ref": lg.v_ref, "v_fdbk": lg.v_fdbk, "v_cmd": lg.v_cmd}
    scale = lg.meta.get("disp_per_volt_mm")
    if isinstance(scale, float) and scale > 0:
        cols["x_fdbk"] = lg.v_fdbk * scale * 1e-3
    cols.update({k: np.asarray(v, float) for k, v in lg.extra.items()})
    return cols


def read_columns(path: str | os.PathLike, names: list[str]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Named float columns of a CSV with a header row, and the units the file gives for them (a units row under
    the header; {} without one). Errors name the file, the column and the row."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"--data: no such file {path}")
    table = read_csv(path, comments=True, units="optional", delimiters=",;\t")
    index = {name: table.index(name) for name in names}
    units = {} if table.units is None else {n: (table.units[j] if j < len(table.units) else "")
                                            for n, j in index.items()}
    values = table.numbers(list(index.values()))
    return {n: values[:, c].copy() for c, n in enumerate(index)}, units


def _factor(table: dict[str, float], unit: str, what: str, where: str) -> float:
    if unit not in table:
        raise InputError(f"{where}: unit {unit!r} of the {what} column is not one of {', '.join(sorted(table))}")
    return table[unit]


def sample_time(t: np.ndarray, where: str) -> float:
    """The uniform sample interval of ``t``; errors name the first offending row."""
    if t.size < 3:
        raise InputError(f"{where}: need at least 3 samples, got {t.size}")
    d = np.diff(t)
    bad = np.flatnonzero(d <= 0)
    if bad.size:
        raise InputError(f"{where}: time is not strictly increasing at data row {bad[0] + 2}")
    dt = float(np.median(d))
    bad = np.flatnonzero(np.abs(d - dt) > DT_RTOL * dt)
    if bad.size:
        raise InputError(f"{where}: time is not uniformly sampled (interval {d[bad[0]]:g} s at data row "
                         f"{bad[0] + 2}, median {dt:g} s)")
    return float((t[-1] - t[0]) / (t.size - 1))


def run(args: argparse.Namespace) -> int:
    from ..learning.inverse import InverseHysteresisModel

    if args.neurons < 1:
        raise InputError(f"--neurons must be >= 1, got {args.neurons}")
    out = Path(args.out)
    if out.is_dir():
        raise InputError(f"--out {out} is a directory; give a model file name")
    data = Path(args.data)
    if not data.is_file():
        raise FileNotFoundError(f"--data: no such file {data}")
    rig = is_rig_log(data)
    names = {k: getattr(args, k) or (RIG_DEFAULTS[k] if rig else None) for k in RIG_DEFAULTS}
    missing = [f"--{k.replace('_', '-')}" for k, v in names.items() if v is None]
    if missing:
        raise InputError(f"{data} is not a rig log (lsffc_cosim/paper/logs.py): give {', '.join(missing)}")
    tcol, xcol, vcol = names["time_column"], names["x_column"], names["v_column"]
    if rig:
        cols = rig_log_columns(data)
        for n in (tcol, xcol, vcol):
            if n not in cols:
                extra = " (x_fdbk needs the metadata disp_per_volt_mm)" if n == "x_fdbk" else ""
                raise InputError(f"{data}: no column {n!r} in this rig log{extra} (columns: {', '.join(cols)})")
        if args.x_unit not in (None, "m"):
            raise InputError(f"--x-unit {args.x_unit}: a rig log's displacements are converted to m on reading")
        t, x, v = cols[tcol], cols[xcol], cols[vcol]
    else:
        cols, units = read_columns(data, [tcol, xcol, vcol])
        t = cols[tcol] * (_factor(T_UNITS, units[tcol], "time", str(data)) if units.get(tcol) else 1.0)
        file_unit = units.get(xcol) or None
        if file_unit and args.x_unit and file_unit != args.x_unit:
            raise InputError(f"--x-unit {args.x_unit} contradicts the unit {file_unit!r} {data} gives column "
                             f"{xcol!r}")
        x = cols[xcol] * _factor(X_UNITS, args.x_unit or file_unit or "m", "displacement", str(data))
        v = cols[vcol]
    dt = sample_time(t, f"{args.data}, column {tcol!r}")
    # the stop-operator features: samples x neurons doubles, a few copies of them while fitting
    check_fits(4 * 8 * x.size * (args.neurons + 4), f"--neurons {args.neurons} on {x.size} samples (fewer "
               "neurons, or fewer samples)")
    if not np.any(x != 0):
        raise InputError(f"{args.data}, column {xcol!r}: displacement is identically zero")
    verbose = not args.quiet
    log(f"train: {x.size} samples, dt = {dt:g} s, kernel {args.kernel}, {args.neurons} stop operators"
        f"{', tuning' if args.tune else ''}", verbose)
    kwargs = dict(n_operators=args.neurons, kernel=args.kernel, tune=bool(args.tune), verbose=verbose)
    params = InverseHysteresisModel().get_params() if hasattr(InverseHysteresisModel, "get_params") else {}
    if "random_state" in params:
        kwargs["random_state"] = args.seed
    model = InverseHysteresisModel(**kwargs).fit(x, v, dt)
    log("train: fitted; evaluating on the training record", verbose)
    pred = model.predict(x, dt)
    rmse = float(np.sqrt(np.mean((pred - v) ** 2)))
    written = model.save(out)  # atomic (temporary file in the same folder, then rename)
    log(f"train: training RMSE {rmse:.4g} (v units), range of v {np.ptp(v):.4g}; wrote {out}", verbose)
    print(written)
    return 0
