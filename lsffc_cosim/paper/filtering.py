"""Filtering of rig logs before training (paper §4.3): Butterworth band-pass 0.1-10 Hz, zero phase; derivatives.

The paper filters "using a Butterworth band-pass filter with the frequency band of 0.1 to 10 Hz" without giving the
order or the phase handling. Here:

* design: a cascade of a Butterworth high-pass of order 2 at 0.1 Hz and a Butterworth low-pass of order 4 at 10 Hz
  (``scipy.signal.butter`` in second-order sections). The low edge is kept at order 2 because its ringing lasts
  for the length of a record (order 4 rings for ~15 s, order 2 for ~7 s, and the records are 8-16 s long); the
  high edge at order 4 removes the 50 Hz hum and the sensor noise above 10 Hz;
* zero phase: each part is applied forward and backward (``sosfiltfilt``), so the phase is exactly zero and the
  magnitude is ``|H_hp|^2 |H_lp|^2`` (-6 dB at 0.1 and 10 Hz; in the protocols' band 0.5-3 Hz the gain is 1
  within 2e-3);
* edges: odd (point) extension on each side (``30 fs / f_high`` and ``3 fs / f_low`` samples, capped by the record
  length). A point reflection about the end sample is a smooth continuation when the record ends near its mean,
  as a record of whole cycles does; it adds an offset otherwise. `whole_cycles` cuts a lab log to whole cycles
  (first to last upward mean crossing) before filtering; the rig's records are whole cycles from rest. What is
  left of the edge transient (0.2-0.5 % of the amplitude on whole cycles) is mostly inside the first two cycles,
  which `lsffc_cosim.paper.metrics.steady_state_mask` leaves out.

Drift below 0.1 Hz (the LVDT drift of the rig, the offset of a real sensor) and noise above 10 Hz are removed.

Derivatives: ``central`` (second-order accurate, ``numpy.gradient``) for offline records; ``backward`` (first
order, causal) is what a streaming controller can compute.
"""
from __future__ import annotations

import numpy as np
from scipy import signal

from ..errors import InputError

BAND_HZ = (0.1, 10.0)
ORDER_LOW_EDGE = 2   #: Butterworth order of the high-pass at 0.1 Hz
ORDER_HIGH_EDGE = 4  #: Butterworth order of the low-pass at 10 Hz


def bandpass_sos(fs: float, band_hz=BAND_HZ, orders=(ORDER_LOW_EDGE, ORDER_HIGH_EDGE)):
    """``(high-pass sos, low-pass sos)`` of the Butterworth band-pass at ``fs`` Hz."""
    low, high = float(band_hz[0]), float(band_hz[1])
    if not fs > 0:
        raise InputError(f"sample rate must be > 0, got {fs}")
    if not 0 < low < high < fs / 2:
        raise InputError(f"band {low}-{high} Hz must satisfy 0 < low < high < fs/2 = {fs / 2:g} Hz")
    hp = signal.butter(int(orders[0]), low, btype="highpass", fs=fs, output="sos")
    lp = signal.butter(int(orders[1]), high, btype="lowpass", fs=fs, output="sos")
    return hp, lp


def bandpass(x, fs: float, band_hz=BAND_HZ, orders=(ORDER_LOW_EDGE, ORDER_HIGH_EDGE)) -> np.ndarray:
    """Zero-phase Butterworth band-pass of ``x`` sampled at ``fs`` Hz (see the module docstring)."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise InputError(f"bandpass expects a 1-D signal, got shape {x.shape}")
    if x.size < 3:
        raise InputError(f"signal of {x.size} samples is too short to filter")
    hp, lp = bandpass_sos(fs, band_hz, orders)
    y = signal.sosfiltfilt(lp, x, padtype="odd", padlen=int(min(np.ceil(30 * fs / band_hz[1]), x.size - 1)))
    return signal.sosfiltfilt(hp, y, padtype="odd", padlen=int(min(np.ceil(3 * fs / band_hz[0]), x.size - 1)))


def whole_cycles(x, fs: float, frequency_hz: float) -> slice:
    """The slice of ``x`` from its first to its last upward mean crossing (after a 10 Hz low-pass): a record cut
    to whole cycles, which is what the odd extension at the ends needs (see the module docstring). Returns the
    full slice when fewer than two crossings are found."""
    x = np.asarray(x, dtype=float)
    if x.size < 3:
        return slice(0, x.size)
    _, lp = bandpass_sos(fs)
    y = signal.sosfiltfilt(lp, x - x.mean(), padtype="odd", padlen=int(min(3 * fs / 10.0, x.size - 1)))
    y = signal.detrend(y)
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0)) + 1
    period = int(round(fs / frequency_hz))
    if up.size < 2 or up[-1] - up[0] < period // 2:
        return slice(0, x.size)
    return slice(int(up[0]), int(up[-1]) + 1)


def derivative(x, dt: float, method: str = "central") -> np.ndarray:
    """Time derivative of a uniformly sampled signal: ``central`` (2nd order) or ``backward`` (1st order, causal;
    the first sample repeats the second)."""
    x = np.asarray(x, dtype=float)
    if not dt > 0:
        raise InputError(f"dt must be > 0, got {dt}")
    if method == "central":
        return np.gradient(x, dt)
    if method == "backward":
        d = np.empty_like(x)
        d[1:] = np.diff(x) / dt
        d[0] = d[1] if x.size > 1 else 0.0
        return d
    raise InputError(f"derivative method must be 'central' or 'backward', got {method!r}")
