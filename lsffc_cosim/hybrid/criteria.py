"""vRTHS benchmark evaluation criteria J1-J9 (F4_evaluation.m), std-based; J1 in ms, J2-J9 in %.

``x_m`` measured actuator displacement, ``x_t`` target (numerical displacement at the specimen DOF), ``x_ref``
the reference structure's floors (rows), ``x_num`` the numerical substructure's floors (rows):

* J1 = (j* - 1) dt with j* in 1..50 maximising corr(x_m(j:end), x_t(1:end-j+1)) (Pearson correlation);
* J2 = 100 std(x_m - x_t) / std(x_t),       J3 = 100 max|x_m - x_t| / max|x_t|;
* J4 = 100 std(x_m - x_r1) / std(x_r1),     J5 = 100 max|x_m - x_r1| / max|x_r1|;
* J6, J7 = 100 std(x_n,i - x_r,i) / std(x_r,i) for floors 2, 3;  J8, J9 = the matching peak ratios.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

J_UNITS = {"J1": "ms", **{f"J{i}": "%" for i in range(2, 10)}}
MAX_LAG = 50


def delay_ms(x_m, x_t, dt: float, max_lag: int = MAX_LAG) -> float:
    """J1: the lag (0 .. max_lag-1 samples) that maximises the correlation of x_m against x_t, in ms."""
    x_m = np.asarray(x_m, dtype=float)
    x_t = np.asarray(x_t, dtype=float)
    n = x_m.size
    if n <= max_lag:
        raise InputError(f"J1 needs more than {max_lag} samples, got {n}")
    # Pearson correlation of x_m[L:] with x_t[:n-L] for every lag from running sums (one pass per lag for the
    # cross term only)
    c1m = np.concatenate([[0.0], np.cumsum(x_m)])
    c2m = np.concatenate([[0.0], np.cumsum(x_m * x_m)])
    c1t = np.concatenate([[0.0], np.cumsum(x_t)])
    c2t = np.concatenate([[0.0], np.cumsum(x_t * x_t)])
    best, best_lag = -np.inf, 0
    for lag in range(max_lag):
        m = n - lag
        sm, sm2 = c1m[n] - c1m[lag], c2m[n] - c2m[lag]
        st, st2 = c1t[m], c2t[m]
        cov = float(np.add.reduce(x_m[lag:] * x_t[:m])) - sm * st / m  # not BLAS: its threads stall under load
        var = (sm2 - sm * sm / m) * (st2 - st * st / m)
        c = cov / np.sqrt(var) if var > 0 else -np.inf
        if c > best:  # the first maximum wins, as MATLAB's max does
            best, best_lag = c, lag
    return 1000.0 * best_lag * dt


def _std_ratio(err, ref) -> float:
    s = np.std(ref)
    return float(100.0 * np.std(err) / s) if s > 0 else float("nan")


def _peak_ratio(err, ref) -> float:
    p = np.max(np.abs(ref))
    return float(100.0 * np.max(np.abs(err)) / p) if p > 0 else float("nan")


def evaluate(x_m, x_t, x_ref, x_num, dt: float) -> dict[str, float]:
    """J1..J9 (benchmark definitions); ``x_ref``, ``x_num`` have shape (n_floors >= 3, N)."""
    x_m = np.asarray(x_m, dtype=float)
    x_t = np.asarray(x_t, dtype=float)
    x_ref = np.atleast_2d(np.asarray(x_ref, dtype=float))
    x_num = np.atleast_2d(np.asarray(x_num, dtype=float))
    n = x_m.size
    if x_t.shape != (n,):
        raise InputError(f"x_t has shape {x_t.shape}, x_m has {(n,)}")
    for name, a in (("x_ref", x_ref), ("x_num", x_num)):
        if a.shape[1] != n or a.shape[0] < 3:
            raise InputError(f"{name} must have shape (>=3, {n}), got {a.shape}")
    if not (np.all(np.isfinite(x_m)) and np.all(np.isfinite(x_t)) and np.all(np.isfinite(x_num))):
        raise InputError("non-finite responses: the run is unstable, J is undefined")
    J = {"J1": delay_ms(x_m, x_t, dt),
         "J2": _std_ratio(x_m - x_t, x_t), "J3": _peak_ratio(x_m - x_t, x_t),
         "J4": _std_ratio(x_m - x_ref[0], x_ref[0]), "J5": _peak_ratio(x_m - x_ref[0], x_ref[0]),
         "J6": _std_ratio(x_num[1] - x_ref[1], x_ref[1]), "J7": _std_ratio(x_num[2] - x_ref[2], x_ref[2]),
         "J8": _peak_ratio(x_num[1] - x_ref[1], x_ref[1]), "J9": _peak_ratio(x_num[2] - x_ref[2], x_ref[2])}
    return J
