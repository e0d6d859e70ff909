"""Excitations: ground-motion records (CSV, PEER AT2, benchmark .mat; El Centro and Kobe shipped) and test signals.

A `GroundMotion` holds time (s) and ground acceleration (m/s^2) as read; `sample(fs)` gives the ZOH input at the
co-simulation rate (linear interpolation of the record onto the sample grid). Signals (`chirp`, `band_limited_noise`,
`sine`) return arrays at a sample rate; they serve as training excitations for the feed-forward controller and as
synthetic test inputs. Every random choice takes a seed.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import csvtable
from ..errors import InputError
from ..paths import MODELS_DIR

G = 9.80665
GROUND_MOTIONS_DIR = MODELS_DIR / "ground_motions"
BUILTIN_RECORDS = {"elcentro": "elcentro_benchmark.csv", "kobe": "kobe_benchmark.csv"}


@dataclass(frozen=True)
class GroundMotion:
    t: np.ndarray       # s, strictly increasing
    ag: np.ndarray      # m/s^2
    name: str = "record"

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def pga(self) -> float:
        return float(np.max(np.abs(self.ag)))

    def scaled(self, factor: float) -> "GroundMotion":
        if not np.isfinite(factor):
            raise InputError(f"scale factor must be finite, got {factor}")
        return GroundMotion(self.t, self.ag * float(factor), f"{self.name}x{factor:g}")

    def truncated(self, duration: float) -> "GroundMotion":
        keep = self.t <= self.t[0] + duration + 1e-12
        return GroundMotion(self.t[keep], self.ag[keep], self.name)

    def sample(self, fs: float, duration: float | None = None) -> np.ndarray:
        """Acceleration on the grid ``k / fs`` (k = 0 .. floor(duration fs)), linearly interpolated."""
        dur = self.duration if duration is None else float(duration)
        n = int(np.floor(dur * fs + 1e-9)) + 1
        tk = self.t[0] + np.arange(n) / fs
        return np.interp(tk, self.t, self.ag, left=0.0, right=0.0)


def _check(t, a, source, rows=None) -> GroundMotion:
    """``rows``: the file line of each sample, for messages (default: data row numbers from 1)."""
    t = np.asarray(t, dtype=float)
    a = np.asarray(a, dtype=float)
    if t.size < 2:
        raise InputError(f"{source}: a ground motion needs at least 2 samples, got {t.size}")
    where = (lambda i: f"line {rows[i]} (data row {i + 1})") if rows is not None else (lambda i: f"data row {i + 1}")
    bad = np.flatnonzero(~np.isfinite(t) | ~np.isfinite(a))
    if bad.size:
        raise InputError(f"{source}: non-finite value at {where(bad[0])}")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise InputError(f"{source}: time is not strictly increasing at {where(np.flatnonzero(dt <= 0)[0] + 1)}")
    return GroundMotion(t, a, Path(source).stem.removesuffix("_benchmark"))


def read_csv(path) -> GroundMotion:
    """CSV with a header row (e.g. ``time_s,ground_accel_m_per_s2``); column 1 time in s, column 2 acceleration in
    m/s^2."""
    table = csvtable.read_csv(path, what="ground motion", named=True, min_columns=2)
    ta = table.numbers([0, 1], finite=False)  # non-finite values: _check names them, as for every record format
    return _check(ta[:, 0], ta[:, 1], str(table.path), table.lines)


_AT2_DT = re.compile(r"NPTS\s*=\s*(\d+)\s*,?\s*DT\s*=\s*([0-9.Ee+-]+)", re.IGNORECASE)


def read_at2(path) -> GroundMotion:
    """PEER NGA ``.AT2``: four header lines (the 4th holds ``NPTS= n, DT= dt SEC``), then values in g."""
    path = Path(path)
    lines = path.read_text(errors="replace").splitlines()
    if len(lines) < 5:
        raise InputError(f"{path}: too short for a PEER AT2 file (4 header lines + data)")
    m = _AT2_DT.search(lines[3])
    if not m:
        raise InputError(f"{path}: line 4 does not give 'NPTS= n, DT= dt' as a PEER AT2 header does")
    npts, dt = int(m.group(1)), float(m.group(2))
    values = []
    for i, line in enumerate(lines[4:], start=5):
        for tok in line.split():
            try:
                values.append(float(tok))
            except ValueError:
                raise InputError(f"{path}: line {i}: not a number: {tok!r}") from None
    if len(values) < npts:
        raise InputError(f"{path}: header says NPTS={npts} but only {len(values)} values follow")
    if dt <= 0:
        raise InputError(f"{path}: DT must be > 0, got {dt}")
    a = np.asarray(values[:npts]) * G
    return _check(np.arange(npts) * dt, a, str(path))


def read_mat(path) -> GroundMotion:
    """Benchmark ``.mat`` (e.g. ``ElCentroAccelNoScaling.mat``): one 2 x N array ``[t; a]`` in m/s^2."""
    import scipy.io

    path = Path(path)
    try:
        data = scipy.io.loadmat(path)
    except Exception as exc:  # scipy raises several types for a bad file
        raise InputError(f"{path}: not a readable MATLAB .mat file ({exc})") from None
    arrays = {k: v for k, v in data.items() if not k.startswith("__") and isinstance(v, np.ndarray)
              and v.ndim == 2 and 2 in v.shape and v.size > 4 and np.issubdtype(v.dtype, np.number)}
    if len(arrays) != 1:
        raise InputError(f"{path}: expected exactly one 2 x N numeric array [t; a], found {sorted(arrays) or 'none'}")
    (key, arr), = arrays.items()
    arr = np.asarray(arr, dtype=float)
    if arr.shape[0] != 2:
        arr = arr.T
    return _check(arr[0], arr[1], str(path))


def load_record(name_or_path, scale: float = 1.0) -> GroundMotion:
    """``"elcentro"``, ``"kobe"`` (shipped benchmark records) or a ``.csv``/``.at2``/``.mat`` file; times ``scale``."""
    if isinstance(name_or_path, GroundMotion):
        gm = name_or_path
    else:
        text = str(name_or_path)
        if text.lower() in BUILTIN_RECORDS:
            gm = read_csv(GROUND_MOTIONS_DIR / BUILTIN_RECORDS[text.lower()])
            gm = GroundMotion(gm.t, gm.ag, text.lower())
        else:
            path = Path(text)
            if not path.is_file():
                raise FileNotFoundError(f"record {text!r}: not a built-in record ({', '.join(BUILTIN_RECORDS)}) "
                                        "and no such file")
            suffix = path.suffix.lower()
            readers = {".csv": read_csv, ".at2": read_at2, ".mat": read_mat}
            if suffix not in readers:
                raise InputError(f"record {path}: unknown format {suffix!r}; use .csv, .at2 or .mat")
            gm = readers[suffix](path)
    return gm if scale == 1.0 else gm.scaled(scale)


# -- signals -------------------------------------------------------------------------------------------

def _n(duration: float, fs: float) -> int:
    if not (duration > 0 and fs > 0):
        raise InputError(f"duration and fs must be > 0, got {duration}, {fs}")
    return int(np.floor(duration * fs + 1e-9)) + 1


def sine(amplitude: float, freq: float, duration: float, fs: float, phase: float = 0.0) -> np.ndarray:
    t = np.arange(_n(duration, fs)) / fs
    return amplitude * np.sin(2 * np.pi * freq * t + phase)


def chirp(amplitude: float, f0: float, f1: float, duration: float, fs: float, method: str = "linear",
          ramp: float = 0.0) -> np.ndarray:
    """Sine sweep f0 -> f1 (Hz) over ``duration`` (``method`` linear|logarithmic; `cosim.signals.chirp_phase`),
    optional cosine ramp in/out (s)."""
    from ..cosim.signals import chirp_phase

    if f0 <= 0 or f1 <= 0:
        raise InputError(f"chirp frequencies must be > 0, got {f0}, {f1}")
    if method not in ("linear", "logarithmic"):
        raise InputError(f"chirp method must be 'linear' or 'logarithmic', got {method!r}")
    t = np.arange(_n(duration, fs)) / fs
    x = amplitude * np.sin(chirp_phase(t, 2 * np.pi * f0, 2 * np.pi * f1, duration, method))
    return x * _ramp(t, duration, ramp)


def band_limited_noise(rms: float, f_lo: float, f_hi: float, duration: float, fs: float, seed: int = 0,
                       ramp: float = 0.0) -> np.ndarray:
    """Gaussian noise with a flat spectrum between ``f_lo`` and ``f_hi`` (Hz), scaled to ``rms``; seeded."""
    if not 0 <= f_lo < f_hi <= fs / 2:
        raise InputError(f"band [{f_lo}, {f_hi}] Hz must lie inside [0, fs/2 = {fs / 2}]")
    n = _n(duration, fs)
    rng = np.random.default_rng(seed)
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n, 1 / fs)
    spec[(f < f_lo) | (f > f_hi)] = 0.0
    x = np.fft.irfft(spec, n)
    x = x * _ramp(np.arange(n) / fs, duration, ramp)
    return x * (rms / np.sqrt(np.mean(x ** 2)))


def _ramp(t, duration, ramp) -> np.ndarray:
    if ramp <= 0:
        return np.ones_like(t)
    w = np.ones_like(t)
    up = t < ramp
    w[up] = 0.5 - 0.5 * np.cos(np.pi * t[up] / ramp)
    down = t > duration - ramp
    w[down] = 0.5 - 0.5 * np.cos(np.pi * (duration - t[down]) / ramp)
    return w
