"""Tracking metrics of the paper: normalized error (Eq. 7) and its steady-state maximum.

Eq. 7: NE_i = (X_REF,i - X_MODEL,i) / max|X_REF|. The paper reports the maximum of |NE| "in the steady state"
without defining it; here the steady state is every sample at or after ``skip_cycles`` periods of the
excitation (default 2 cycles), which removes the start-up transient of the plant and of the filters and is
reproducible from the protocol alone.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError


def normalized_error(x_ref, x_model) -> np.ndarray:
    """Eq. 7 as a fraction (multiply by 100 for %)."""
    x_ref = np.asarray(x_ref, dtype=float)
    x_model = np.asarray(x_model, dtype=float)
    if x_ref.shape != x_model.shape:
        raise InputError(f"x_ref has shape {x_ref.shape} but x_model has shape {x_model.shape}")
    peak = np.max(np.abs(x_ref)) if x_ref.size else 0.0
    if not np.isfinite(peak) or peak == 0.0:
        raise InputError("x_ref is all zero or not finite: the normalized error is undefined")
    return (x_ref - x_model) / peak


def steady_state_mask(t, period: float, skip_cycles: float = 2.0) -> np.ndarray:
    """Samples at or after ``skip_cycles`` periods from the first time stamp."""
    t = np.asarray(t, dtype=float)
    if period <= 0:
        raise InputError(f"period must be > 0, got {period}")
    mask = t >= t[0] + skip_cycles * period
    if not mask.any():
        raise InputError(f"the record ({t[-1] - t[0]:.3g} s) is shorter than {skip_cycles} cycles of {period:.3g} s")
    return mask


def max_steady_ne_pct(t, x_ref, x_model, period: float, skip_cycles: float = 2.0) -> float:
    """Maximum |normalized error| in % over the steady state."""
    return max_ne_pct_over(x_ref, x_model, steady_state_mask(t, period, skip_cycles))


def max_ne_pct_over(x_ref, x_model, mask) -> float:
    """Maximum |normalized error| in % over the samples ``mask`` selects (NE normalised by the whole record's
    max|x_ref|, as Eq. 7)."""
    mask = np.asarray(mask, dtype=bool)
    if not mask.any():
        raise InputError("the score window holds no sample")
    ne = normalized_error(x_ref, x_model)
    return float(100.0 * np.max(np.abs(ne[mask])))


def steady_drift_pct(t, x_ref, x_model, period: float, skip_cycles: float = 2.0) -> float:
    """How far the error's running mean wanders over the steady state, in % of max|x_ref|: the spread (max - min)
    of the one-period moving average of NE. A feed-forward that integrates a small command bias open loop shows it
    as a large value (the offset grows period by period); a zero-mean tracking error, however large, gives ~0."""
    t = np.asarray(t, dtype=float)
    ne = normalized_error(x_ref, x_model)[steady_state_mask(t, period, skip_cycles)]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    w = int(round(period / dt)) if dt > 0 else 0
    if w < 1 or ne.size < w:
        return float(100.0 * (np.max(ne) - np.min(ne))) if ne.size else 0.0
    c = np.concatenate(([0.0], np.cumsum(ne)))
    avg = (c[w:] - c[:-w]) / w
    return float(100.0 * (np.max(avg) - np.min(avg)))
