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
* edges: a record of whole cycles of the excitation (`whole_cycle_window` cuts one out of a log, after the start-up
  cycle) is extended *periodically*: each sinusoidal protocol is periodic in steady state, so the wrap-around is
  a seamless continuation for every channel at once and no edge transient remains (the drift between the two
  ends is taken out first as the straight line through the mean of the first and of the last cycle, which is
  zero for a periodic signal). Any other record is extended by odd (point) reflection (``30 fs / f_high`` and
  ``3 fs / f_low`` samples, capped by the record length), which is a smooth continuation only where the record
  ends near its mean; its ends then carry a transient of the size of the end offset.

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


def bandpass(x, fs: float, band_hz=BAND_HZ, orders=(ORDER_LOW_EDGE, ORDER_HIGH_EDGE),
             cycle_samples: float | None = None) -> np.ndarray:
    """Zero-phase Butterworth band-pass of ``x`` sampled at ``fs`` Hz (see the module docstring).

    ``cycle_samples`` (samples per cycle of the excitation) declares ``x`` a record of whole cycles: it is then
    extended periodically (after removing the straight line through its first- and last-cycle means, i.e. the
    drift between its ends), otherwise by odd reflection.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise InputError(f"bandpass expects a 1-D signal, got shape {x.shape}")
    if x.size < 3:
        raise InputError(f"signal of {x.size} samples is too short to filter")
    hp, lp = bandpass_sos(fs, band_hz, orders)
    if cycle_samples is None:
        y = signal.sosfiltfilt(lp, x, padtype="odd", padlen=int(min(np.ceil(30 * fs / band_hz[1]), x.size - 1)))
        return signal.sosfiltfilt(hp, y, padtype="odd", padlen=int(min(np.ceil(3 * fs / band_hz[0]), x.size - 1)))
    m = int(round(cycle_samples))
    if not 2 <= m <= x.size:
        raise InputError(f"cycle_samples = {cycle_samples} must be between 2 and the record length {x.size}")
    k = np.arange(x.size)
    c0, c1 = x[:m].mean(), x[-m:].mean()
    k0, k1 = 0.5 * (m - 1), x.size - 1 - 0.5 * (m - 1)
    line = c0 + (c1 - c0) * (k - k0) / (k1 - k0) if k1 > k0 else np.full(x.size, c0)
    pad = int(np.ceil(3 * fs / band_hz[0]))
    ext = np.pad(x - line, pad, mode="wrap")
    y = signal.sosfiltfilt(lp, ext, padtype=None)
    return signal.sosfiltfilt(hp, y, padtype=None)[pad:pad + x.size]


def whole_cycle_window(n: int, fs: float, frequency_hz: float, skip_cycles: float = 1.0) -> slice:
    """Samples of a record of ``n`` samples that form whole cycles of ``frequency_hz`` after ``skip_cycles``
    cycles of start-up: ``[start, start + L)``, L the length of the most cycles that fit, chosen (among the last
    20 % of candidates) so that L is closest to a whole number of samples. InputError if not even one cycle fits."""
    if not frequency_hz > 0 or not fs > 0:
        raise InputError(f"frequency and sample rate must be > 0, got {frequency_hz}, {fs}")
    per = fs / frequency_hz
    start = int(round(skip_cycles * per))
    k_max = int(np.floor((n - start) / per + 1e-9))
    if k_max < 1:
        raise InputError(f"record of {n / fs:.6g} s holds less than {skip_cycles + 1:g} cycles of {frequency_hz:g} Hz")
    cands = np.arange(max(1, int(np.ceil(0.8 * k_max))), k_max + 1)
    frac = np.abs(cands * per - np.round(cands * per))
    k = int(cands[np.flatnonzero(frac <= frac.min() + 1e-9)[-1]])
    return slice(start, start + int(round(k * per)))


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
