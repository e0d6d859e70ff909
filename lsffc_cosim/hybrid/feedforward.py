"""LS-SVM feed-forward for the hybrid loop: training on the rig, and the controller slaves.

Training (`train_feedforward`): the rig (benchmark2020 FMU behind the D/A and the sensors, through the master) is
driven open loop with a training excitation - band-limited noise or a chirp, never the test record - and the
inverse model (`lsffc_cosim.learning.inverse.InverseHysteresisModel`) is fitted from the measured displacement
x_m to the command u. Both are passed through the same zero-phase low-pass first (4th-order Butterworth,
``prefilter_hz``): it removes the sensor noise from the regressors (errors in variables would otherwise bias the
fit towards zero lead) and, applied to both sides, leaves the linear relation x -> u unchanged in the band.

The default model is linear-kernel LS-SVM (primal) on [x, filtered xdot, 40 lags of x]: the benchmark plant is
linear, so hysteresis features (stop operators) add nothing there; ``model_params`` overrides any of it (e.g. an
RBF kernel with stop operators for a nonlinear rig). Trained models are cached by content in ``cache_dir()``.

Controllers: the feed-forward alone, or plus `FeedbackCorrection`: u = u_ff + kp e + ki int(e), e = x_t - x_m (PI
by Tustin). The feed-forward runs as the native C FMU generated from the fitted model by
`lsffc_cosim.control.fmu_native` (``backend="fmu"``, default: bit-identical to the Python slave and about three
times cheaper per step) or as the Python `FeedForwardController` slave (``backend="slave"``).
"""
from __future__ import annotations

import hashlib
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..control.feedback_correction import FeedbackCorrection  # noqa: F401  (re-exported)
from ..errors import InputError
from ..paths import cache_dir, source_digest
from .excitation import band_limited_noise, chirp
from ..control.converters import ADC_QUANTUM, convert_array

DEFAULT_MODEL = {"n_operators": 0, "kernel": "linear", "derivative": "filtered", "derivative_cutoff_hz": 15.0,
                 "lags": 40, "tune": True, "clip_output": False, "random_state": 0}
EXCITATIONS = ("bln", "chirp")
#: default rms (m) of the training excitation (run_hybrid's training_rms "auto" takes the predicted target's)
TRAINING_RMS = 3e-3
TRAINING_BAND = (0.1, 20.0)   # Hz
#: rms (m) of the A/D quantisation error, uniform over one quantum: the level of the "-bl" variants' out-of-band noise
HF_NOISE_STD = ADC_QUANTUM / np.sqrt(12.0)
#: LS-SVM variants of the hybrid feed-forward; "auto" fits them all on the training run and keeps the one with the
#: lowest command error on a validation run of the rig (`select_feedforward`; never the test record).
#: Each entry: ``model`` (overrides of `DEFAULT_MODEL`) and ``train`` (`train_feedforward` options).
#: ``prefilter_x_hz=None`` fits on the raw measured x: the sensor noise above the training band then costs the fit
#: what a high gain there would cost in the loop (a frequency-weighted ridge); prefiltered regressors leave the
#: gain above ~50 Hz unconstrained (x1000 at 200 Hz), which a fast actuator turns into command noise.
FF_VARIANTS: dict[str, dict] = {
    "linear-lags40": {"model": {}, "train": {}},
    "linear-lags40-raw": {"model": {}, "train": {"prefilter_x_hz": None}},
    "paper": {"model": {"n_operators": 100, "kernel": "rbf", "lags": 0, "tune_max_samples": 1000,
                        "n_components": 1000}, "train": {}},
    "fig4-lags40-raw": {"model": {"n_operators": 50, "stop_inputs": ("x", "xdot")},
                        "train": {"prefilter_x_hz": None}},
    # band-limited: a 39 ms window (the rig delay is predicted from a longer past with less gain) and out-of-band
    # noise of the A/D quantum's rms on the regressor, which is what the loop feeds the model above the band
    "linear-lags160-bl": {"model": {"lags": 160}, "train": {"hf_noise_std": HF_NOISE_STD}},
    # the same plus stop operators of xdot: with the inner loop closed the valve's hysteresis is driven by its
    # command, i.e. by the velocity, so the hysteresis memory of the inverse sits on xdot
    "stopxdot10-lags160-bl": {"model": {"lags": 160, "n_operators": 10, "stop_inputs": ("xdot",)},
                              "train": {"hf_noise_std": HF_NOISE_STD}},
    # finer thresholds (Eq. 6: r_i = i/(n+1) max|xdot_train|): the valve's play (half-width valve_hysteresis/2 of
    # the rated command, ~2 mm/s of no-load speed on lab25kn) makes the command jump at every reversal of the
    # velocity trend, which only a threshold at or below that half-width reproduces; stopxdot10's smallest is
    # max|xdot_train|/11 (11 mm/s on lab25kn under El Centro x 0.4, training auto), 30 and 50 operators put it at
    # 3.9 and 2.4 mm/s
    "stopxdot30-lags160-bl": {"model": {"lags": 160, "n_operators": 30, "stop_inputs": ("xdot",)},
                              "train": {"hf_noise_std": HF_NOISE_STD}},
    "stopxdot50-lags160-bl": {"model": {"lags": 160, "n_operators": 50, "stop_inputs": ("xdot",)},
                              "train": {"hf_noise_std": HF_NOISE_STD}},
    # 10 operators (one ridge over few features) squeezed to the play's scale by ``stop_range``: r_i = i/11 * 0.2
    # max|xdot_train|, the smallest at the play's half-width (2.2 mm/s on lab25kn), the largest at 22 mm/s
    "stopxdot10-range0.2-lags160-bl": {"model": {"lags": 160, "n_operators": 10, "stop_inputs": ("xdot",),
                                                 "stop_range": 0.2}, "train": {"hf_noise_std": HF_NOISE_STD}},
    # the paper's Fig. 4 layout (stop operators of x and of xdot) band-limited: the stops of x hold the direction
    # of the last movement, which the seal friction's sign follows (a Dahl-like memory of x)
    "fig4-50-lags160-bl": {"model": {"lags": 160, "n_operators": 50, "stop_inputs": ("x", "xdot")},
                           "train": {"hf_noise_std": HF_NOISE_STD}},
}
FF_DEFAULT = "linear-lags40"


def training_signal(kind: str = "bln", rms: float = TRAINING_RMS, band=TRAINING_BAND, duration: float = 60.0,
                    fs: float = 4096.0, seed: int = 1) -> np.ndarray:
    """Command for the training run (m): band-limited noise (``rms``) or a linear chirp (amplitude rms*sqrt 2)."""
    if kind == "bln":
        u = band_limited_noise(rms, band[0], band[1], duration, fs, seed=seed, ramp=1.0)
    elif kind == "chirp":
        u = chirp(rms * np.sqrt(2), band[0], band[1], duration, fs, ramp=1.0)
    else:
        raise InputError(f"training excitation must be one of {', '.join(EXCITATIONS)}, got {kind!r}")
    return convert_array(u)


def rig_response(u: np.ndarray, fs: float = 4096.0, seed: int = 0, perturbation=None, noise: bool = True,
                 plant=None, params="benchmark2020", variant: str = "linear") -> np.ndarray:
    """Measured displacement x_m of the rig driven open loop by the command ``u`` (through the master); the
    actuator is the FMU ``plant`` or the one built from the parameter set ``params`` and ``variant``."""
    from ..cosim.fmu_slave import FMUSlave
    from ..cosim.master import Master
    from ..control.converters import Converter
    from .physical import Sensors
    from .rig import plant_fmu, plant_parameters

    fmu = plant if plant is not None else plant_fmu(params, variant)
    daq = Sensors("daq", parameters={"seed": int(seed), **({} if noise else {"x_noise_std": 0.0,
                                                                           "f_noise_std": 0.0})})
    slaves = {"dac": Converter("dac"), "plant": FMUSlave(fmu, "plant", parameters={
        "inner_loop": True, **plant_parameters(perturbation, params)}), "daq": daq}
    conns = [("dac.out", "plant.x_ref"), ("plant.x", "daq.x"), ("plant.force", "daq.force")]
    m = Master(slaves, conns, step=1.0 / fs)
    res = m.run((u.size - 1) / fs, inputs={"dac.in": u}, record=["daq.x_m"])
    return res["daq.x_m"]


def _high_pass_noise(n: int, fs: float, fc: float, seed: int) -> np.ndarray:
    """Unit-rms white noise with its content below ``fc`` removed (zero-phase 4th-order Butterworth)."""
    import scipy.signal

    w = np.random.default_rng(seed).standard_normal(n)
    w = scipy.signal.sosfiltfilt(scipy.signal.butter(4, fc, fs=fs, btype="high", output="sos"), w)
    return w / np.std(w)


#: longest rig delay `identify_delay` looks for (s)
DELAY_MAX = 0.1


def identify_delay(excitation: str = "bln", rms: float = TRAINING_RMS, band=TRAINING_BAND, duration: float = 60.0,
                   fs: float = 4096.0, seed: int = 1, params="benchmark2020", variant: str = "linear",
                   plant=None, cache: bool = True, progress: bool = False, target=None) -> float:
    """The rig's delay (s) from command to measured displacement, identified on a training run (the excitation of
    `train_feedforward`, the same seeds; never the test record). With ``target`` (a predicted target signal at
    ``fs``): its power-weighted phase delay of the rig's frequency response over the training band
    (`phase_delay`), the delay where the test needs it (a plant whose delay falls with frequency, as the
    benchmark's 25 ms at 1 Hz and 19 ms at 10 Hz, is judged at the target's frequencies); without: the lag of the
    command/measurement cross-correlation peak (`delay_from_response`, the benchmark's J1)."""
    from ..progress import log

    key = {"what": "delay-response", "excitation": excitation, "rms": rms, "band": list(band),
           "duration": duration, "fs": fs, "seed": seed, "actuator": _actuator_key(params), "variant": variant,
           "version": 1, "code": source_digest("lsffc_cosim/hybrid", "lsffc_cosim/plant", "lsffc_cosim/cosim", "fmu")}
    digest = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:16]
    path = cache_dir() / "hybrid" / f"rig-response-{digest}.npy"
    u = training_signal(excitation, rms, band, duration, fs, seed)
    x = None
    if cache and plant is None and path.is_file():
        try:
            x = np.load(path, allow_pickle=False)
        except (ValueError, OSError):
            x = None
    if x is None or x.shape != u.shape:
        log(f"[hybrid] identifying the rig delay: {excitation} {band[0]:g}-{band[1]:g} Hz, {duration:g} s", progress)
        x = rig_response(u, fs, seed=seed + 1000, plant=plant, params=params, variant=variant)
        if cache and plant is None:
            path.parent.mkdir(parents=True, exist_ok=True)
            from ..atomic import replacing
            with replacing(path) as tmp, open(tmp, "wb") as fh:
                np.save(fh, x, allow_pickle=False)
    if target is None:
        return delay_from_response(u, x, fs)
    return phase_delay(u, x, np.asarray(target, float), fs, band)


def phase_delay(u: np.ndarray, x: np.ndarray, target: np.ndarray, fs: float, band) -> float:
    """Phase delay -angle(H(f)) / (2 pi f) of the response ``x`` to ``u`` (Welch estimate H = S_ux / S_uu,
    4-second segments), averaged over the band with the power spectrum of ``target`` as weights."""
    import scipy.signal

    nper = int(min(4 * fs, u.size // 4))
    f, s_uu = scipy.signal.welch(u, fs, nperseg=nper)
    _, s_ux = scipy.signal.csd(u, x, fs, nperseg=nper)
    _, p_t = scipy.signal.welch(target - np.mean(target), fs, nperseg=int(min(nper, target.size)))
    p_t = np.interp(f, np.fft.rfftfreq(int(min(nper, target.size)), 1 / fs), p_t)
    k = (f >= band[0]) & (f <= band[1]) & (f > 0)
    if not k.any() or not np.sum(p_t[k]) > 0.5 * np.sum(p_t):
        raise InputError("delay identification: the target has most of its power outside the training band "
                         f"{band[0]:g}-{band[1]:g} Hz (widen the band)")
    phase = np.unwrap(np.angle(s_ux[k] / s_uu[k]))
    return float(np.sum(p_t[k] * (-phase / (2 * np.pi * f[k]))) / np.sum(p_t[k]))


def delay_from_response(u: np.ndarray, x: np.ndarray, fs: float, max_delay: float = DELAY_MAX) -> float:
    """Lag (s) of ``x`` behind ``u`` at the peak of their cross-correlation (0 .. ``max_delay``)."""
    n = int(round(max_delay * fs))
    if u.size <= 2 * n:
        raise InputError(f"delay identification needs more than {2 * n} samples, got {u.size}")
    m = u.size - n
    c = np.array([np.dot(x[j:j + m], u[:m]) for j in range(n + 1)])
    j = int(np.argmax(c))
    frac = 0.0
    if 0 < j < n:
        a, b, d = c[j - 1], c[j], c[j + 1]
        den = a - 2 * b + d
        frac = 0.5 * (a - d) / den if den < 0 else 0.0
    return float((j + frac) / fs)


def _zero_phase(x, fs, fc):
    import scipy.signal

    sos = scipy.signal.butter(4, fc, fs=fs, output="sos")
    return scipy.signal.sosfiltfilt(sos, x)


def train_feedforward(excitation: str = "bln", rms: float = TRAINING_RMS, band=TRAINING_BAND, duration: float = 60.0,
                      fs: float = 4096.0, seed: int = 1, prefilter_hz: float = 50.0, model_params: dict | None = None,
                      prefilter_x_hz: float | None | str = "same", hf_noise_std: float = 0.0,
                      hf_noise_hz: float | None = None, perturbation=None, plant=None, cache: bool = True,
                      progress: bool = False, params="benchmark2020", variant: str = "linear"):
    """Fit the inverse model on the rig's response to a training excitation; returns the fitted model.
    ``params``/``variant``: the rig's actuator (parameter set and model variant; ``plant``, an FMU, overrides).
    ``hf_noise_std`` > 0 (m) adds seeded white noise high-passed at ``hf_noise_hz`` (default ``prefilter_hz``) to the
    regressor x (the command u is left as it is): the fit then pays for any gain above that frequency, where the
    loop feeds the model nothing but A/D quantum and noise, and not for gain inside the band (a frequency-weighted
    ridge; raw training data penalise the gain at every frequency, which biases the in-band fit)."""
    from ..learning.inverse import InverseHysteresisModel
    from ..progress import log

    model = {**DEFAULT_MODEL, **(model_params or {})}
    key = {"excitation": excitation, "rms": rms, "band": list(band), "duration": duration, "fs": fs,
           "seed": seed, "prefilter_hz": prefilter_hz, "params": model, "perturbation": perturbation,
           **({} if prefilter_x_hz == "same" else {"prefilter_x_hz": prefilter_x_hz}),
           **({"hf_noise_std": hf_noise_std, "hf_noise_hz": hf_noise_hz} if hf_noise_std else {}),
           "version": 1, "actuator": _actuator_key(params), "variant": variant,
           "code": source_digest("lsffc_cosim/learning", "lsffc_cosim/hybrid", "lsffc_cosim/plant",
                                 "lsffc_cosim/fmi", "lsffc_cosim/cosim", "fmu")}
    digest = hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:16]
    path = cache_dir() / "hybrid" / f"feedforward-{digest}.json"
    if cache and plant is None and path.is_file():
        try:
            return InverseHysteresisModel.load(path)
        except (ValueError, OSError, KeyError):
            pass  # a stale or damaged cache entry: retrain
    u = training_signal(excitation, rms, band, duration, fs, seed)
    log(f"[hybrid] training the feed-forward model: {excitation} {band[0]:g}-{band[1]:g} Hz, {duration:g} s "
        "on the rig", progress)
    x_m = rig_response(u, fs, seed=seed + 1000, perturbation=perturbation, plant=plant, params=params,
                       variant=variant)
    px = prefilter_hz if prefilter_x_hz == "same" else prefilter_x_hz
    xf = x_m if px is None else _zero_phase(x_m, fs, px)
    if hf_noise_std:
        if not (hf_noise_std > 0 and np.isfinite(hf_noise_std)):
            raise InputError(f"hf_noise_std must be a number >= 0 (m), got {hf_noise_std!r}")
        xf = xf + hf_noise_std * _high_pass_noise(xf.size, fs, hf_noise_hz or prefilter_hz, seed + 3000)
    uf = _zero_phase(u, fs, prefilter_hz)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=RuntimeWarning)
        fitted = InverseHysteresisModel(**model).fit(xf, uf, 1.0 / fs)
    if cache and plant is None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fitted.save(path)
    return fitted


def _actuator_key(params):
    """The parameter set's values in the cache key (a built-in name stays a name: its file is in the code digest)."""
    from ..plant.params import BUILTIN, load_params

    if isinstance(params, str) and params in BUILTIN:
        return params
    return dict(load_params(params))


#: "auto" criterion: the command error on a validation run of the rig (a second excitation of the training kind,
#: its own seed; never the test record), each model fed the *raw* measured displacement as it is in the loop
VALIDATION = {"seed_offset": 7, "duration": 20.0}


def select_feedforward(ff_variant: str = FF_DEFAULT, progress: bool = False, **train_kwargs):
    """(fitted model, name, {name: criterion}) of one `FF_VARIANTS` entry, or of the best one for "auto".

    The "auto" criterion is the RMS command error relative to the command's RMS on a validation run of the rig
    (`VALIDATION`), each model fed the raw measured displacement: unlike each variant's own CV cost (on the
    pre-filtered training rows) it charges a model for the gain it puts on the sensor noise above the training band,
    which is what the closed hybrid loop feeds it. ``train_kwargs`` go to `train_feedforward`."""
    from ..progress import log

    if ff_variant != "auto" and ff_variant not in FF_VARIANTS:
        raise InputError(f"feed-forward variant must be 'auto' or one of {', '.join(FF_VARIANTS)}, "
                         f"got {ff_variant!r}")
    names = list(FF_VARIANTS) if ff_variant == "auto" else [ff_variant]
    base = train_kwargs.pop("model_params", None) or {}
    fitted, crit = {}, {}
    for name in names:
        log(f"[hybrid] feed-forward variant {name}", progress and len(names) > 1)
        spec = FF_VARIANTS[name]
        fitted[name] = train_feedforward(model_params={**base, **spec["model"]}, progress=progress,
                                         **{**train_kwargs, **spec["train"]})
    if len(names) > 1:
        keep = ("excitation", "rms", "band", "fs", "perturbation", "plant", "params", "variant")
        kw = {k: v for k, v in train_kwargs.items() if k in keep}
        fs = kw.get("fs", 4096.0)
        u = training_signal(kw.get("excitation", "bln"), kw.get("rms", TRAINING_RMS), kw.get("band", TRAINING_BAND),
                            VALIDATION["duration"], fs, train_kwargs.get("seed", 1) + VALIDATION["seed_offset"])
        x = rig_response(u, fs, seed=train_kwargs.get("seed", 1) + 2000, perturbation=kw.get("perturbation"),
                         plant=kw.get("plant"), params=kw.get("params", "benchmark2020"),
                         variant=kw.get("variant", "linear"))
        for name, model in fitted.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                e = float(np.std(np.asarray(model.predict(x, 1.0 / fs)) - u) / np.std(u))
            crit[name] = e if np.isfinite(e) else float("inf")
    best = min(crit, key=crit.get) if crit else names[0]
    return fitted[best], best, crit


def load_feedforward(model: Any):
    """A fitted model, or a model file path (checked)."""
    if isinstance(model, (str, Path)):
        from ..control.feedforward import check_model_file
        return check_model_file(model)
    return model


BACKENDS = ("fmu", "slave")


def controller_components(model: Any, dt: float, feedback: bool, kp: float, ki: float, backend: str = "fmu"):
    """(slaves, connections, target inputs, measured inputs, command output) of lssvm / lssvm+fb."""
    if backend == "fmu":
        from ..control.fmu_native import build_feedforward_native_fmu
        from ..cosim.fmu_slave import FMUSlave

        ff = FMUSlave(build_feedforward_native_fmu(load_feedforward(model)), "ff")
    elif backend == "slave":
        from ..control.feedforward import FeedForwardController

        ff = FeedForwardController(load_feedforward(model), "ff")
    else:
        raise InputError(f"feed-forward backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if not feedback:
        return {"ff": ff}, [], ["ff.x_des"], [], "ff.u"
    fb = FeedbackCorrection("fb", parameters={"kp": kp, "ki": ki, "dt": dt})
    return {"ff": ff, "fb": fb}, [("ff.u", "fb.u_ff")], ["ff.x_des", "fb.x_t"], ["fb.x_m"], "fb.u"
