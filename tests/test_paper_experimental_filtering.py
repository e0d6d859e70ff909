"""Band-pass filter and derivatives against analytic references (pure sinusoids, drift, out-of-band tones)."""
import numpy as np
import pytest

from lsffc_cosim.errors import InputError
from lsffc_cosim.paper.filtering import bandpass, derivative, whole_cycle_window

FS = 1000.0


def _fit_sine(t, y, f):
    """Least-squares amplitude and phase of the component at f (independent of the filter's own code)."""
    a = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    (s, c), *_ = np.linalg.lstsq(a, y, rcond=None)
    return np.hypot(s, c), np.arctan2(c, s)


@pytest.mark.parametrize("f", [0.5, 1.0, 2.0, 3.0])
def test_in_band_sinusoid_passes_with_unit_gain_and_zero_phase(f):
    t = np.arange(0, 12, 1 / FS)
    x = 2.0 * np.sin(2 * np.pi * f * t)  # whole cycles from rest, like the rig's records
    y = bandpass(x, FS)
    mid = (t > 2 / f) & (t < t[-1] - 1 / f)
    amp, ph = _fit_sine(t[mid], y[mid], f)
    # |H_hp|^2 of the order-2 high-pass at 0.1 Hz: 1 / (1 + (0.1/f)^4), the low-pass is 1 within 1e-6 here
    assert amp == pytest.approx(2.0 / (1 + (0.1 / f) ** 4), rel=1e-3)
    assert ph == pytest.approx(0.0, abs=2e-3)


def test_drift_hum_and_noise_are_removed():
    rng = np.random.default_rng(1)
    t = np.arange(0, 20 + 1e-9, 1 / FS)
    sig = np.sin(2 * np.pi * 1.0 * t)
    x = sig + 0.02 + 0.01 * np.sin(2 * np.pi * 0.02 * t) + 0.05 * np.sin(2 * np.pi * 50 * t + 0.4) \
        + 0.01 * rng.standard_normal(t.size)
    y = bandpass(x, FS)
    mid = (t > 2) & (t < 19)  # the study drops the first two cycles and the last second (filter edges)
    # what may remain: noise inside 0.1-10 Hz, 0.01 * sqrt(2 * 10 / 1000) = 1.4e-3 rms, plus edge leakage
    assert np.sqrt(np.mean((y - sig)[mid] ** 2)) < 3e-3
    assert np.max(np.abs(y - sig)[mid]) < 0.012
    assert np.max(np.abs(bandpass(np.full(t.size, 3.0), FS))) < 1e-9


def test_derivatives_against_analytic():
    t = np.arange(0, 2, 1 / FS)
    w = 2 * np.pi * 3
    x = np.sin(w * t)
    dx = w * np.cos(w * t)
    assert np.max(np.abs(derivative(x, 1 / FS)[1:-1] - dx[1:-1])) < 1e-4 * w   # central: O(dt^2)
    back = derivative(x, 1 / FS, "backward")
    # backward difference equals the central derivative half a step earlier to O(dt^2)
    assert np.max(np.abs(back[1:] - w * np.cos(w * (t[1:] - 0.5 / FS)))) < 1e-4 * w
    with pytest.raises(InputError):
        derivative(x, 0.0)
    with pytest.raises(InputError):
        derivative(x, 1e-3, "forward")


def test_bad_band():
    with pytest.raises(InputError, match="fs/2"):
        bandpass(np.zeros(100), 15.0)


def _gain(f):
    # |H_hp|^2 |H_lp|^2 of the zero-phase cascade: Butterworth orders 2 (0.1 Hz) and 4 (10 Hz)
    return 1 / (1 + (0.1 / f) ** 4) / (1 + (f / 10.0) ** 8)


@pytest.mark.parametrize("f", [0.5, 1.0, 3.0])
def test_whole_cycles_filter_exactly_with_periodic_extension(f):
    """A record that starts anywhere (phase 0.7) and is cut to whole cycles after the first one is filtered with
    the analytic gain and zero phase up to its very ends; drift between the ends is removed too."""
    t = np.arange(0, 10.3, 1 / FS)
    x = np.sin(2 * np.pi * f * t + 0.7)
    w = whole_cycle_window(t.size, FS, f, skip_cycles=1.0)
    assert w.start == round(FS / f)
    n_cycles = (w.stop - w.start) * f / FS
    assert abs(n_cycles - round(n_cycles)) < 1e-9  # whole cycles in whole samples (3 Hz: multiples of 3 cycles)
    drift = 0.05 + 0.004 * t[w]
    y = bandpass(x[w] + drift, FS, cycle_samples=FS / f)
    np.testing.assert_allclose(y, _gain(f) * x[w], atol=2e-4)
    # the same record filtered without the periodic extension has edge transients far above that
    y_odd = bandpass(x[w] + drift, FS)
    assert np.max(np.abs(y_odd - _gain(f) * x[w])) > 10 * 2e-4


def test_whole_cycle_window_errors():
    with pytest.raises(InputError, match="less than 2 cycles"):
        whole_cycle_window(1500, FS, 1.0)
    with pytest.raises(InputError):
        bandpass(np.zeros(100), FS, cycle_samples=500)
