"""Rig identification for the hybrid controllers: the delay of poly ("auto"), the training level ("auto"),
the out-of-band regularisation of the feed-forward fit."""
import json

import numpy as np
import pytest

from lsffc_cosim.cli.main import main
from lsffc_cosim.errors import InputError
from lsffc_cosim.hybrid.feedforward import (HF_NOISE_STD, delay_from_response, identify_delay, phase_delay,
                                            train_feedforward, training_signal)
from lsffc_cosim.hybrid.scenario import HybridSetup, predicted_target, simulate

FS = 4096.0


@pytest.mark.parametrize("lag", [0, 1, 37, 98])
def test_delay_of_a_delayed_copy_is_its_lag(lag):
    u = training_signal("bln", 1e-3, (0.1, 20.0), 10.0, FS, seed=3)
    x = 0.9 * np.r_[np.zeros(lag), u[:u.size - lag]]
    assert delay_from_response(u, x, FS) == pytest.approx(lag / FS, abs=0.05 / FS)


def test_delay_of_a_fractional_lag_is_between_the_samples():
    # a half-sample delay (the mean of two neighbours) peaks between them
    u = training_signal("bln", 1e-3, (0.1, 20.0), 10.0, FS, seed=3)
    x = np.r_[np.zeros(12), u[:-12]]
    x = 0.5 * (x + np.r_[0.0, x[:-1]])
    assert delay_from_response(u, x, FS) == pytest.approx(12.5 / FS, abs=0.1 / FS)


def test_phase_delay_of_a_pure_delay_and_of_a_first_order_lag():
    import scipy.signal

    u = training_signal("bln", 1e-3, (0.1, 20.0), 60.0, FS, seed=3)
    t = np.arange(u.size) / FS
    # a pure 37-sample delay: the same at every frequency, whatever the target
    x = np.r_[np.zeros(37), u[:-37]]
    for f0 in (1.0, 3.6, 12.0):
        assert phase_delay(u, x, np.sin(2 * np.pi * f0 * t), FS, (0.1, 20.0)) == pytest.approx(37 / FS, rel=0.01)
    # a first-order lag 1/(1 + s T): phase delay atan(2 pi f T) / (2 pi f) at the target's frequency
    T = 0.01
    b, a = scipy.signal.bilinear([1.0], [T, 1.0], FS)
    x = scipy.signal.lfilter(b, a, u)
    for f0 in (2.0, 8.0):
        want = np.arctan(2 * np.pi * f0 * T) / (2 * np.pi * f0)
        assert phase_delay(u, x, np.sin(2 * np.pi * f0 * t), FS, (0.1, 20.0)) == pytest.approx(want, rel=0.02)
    with pytest.raises(InputError, match="outside the training band"):
        phase_delay(u, x, np.sin(2 * np.pi * 100.0 * t), FS, (0.1, 20.0))


def test_delay_needs_enough_samples():
    with pytest.raises(InputError, match="samples"):
        delay_from_response(np.ones(100), np.ones(100), FS)


@pytest.mark.slow
def test_identified_benchmark_delay_matches_its_transfer_function(tmp_path, monkeypatch):
    # the benchmark plant's delay from its transfer function: 25.0 ms at 1 Hz, 19 ms at 10 Hz
    # (hybrid-simulation reference); a 0.1-20 Hz noise weighs the band, so the peak lies between them
    monkeypatch.setenv("LSFFC_COSIM_CACHE", str(tmp_path))
    d = identify_delay(duration=20.0)
    assert 0.015 < d < 0.025
    assert identify_delay(duration=20.0) == d   # cached, same value


def test_predicted_target_is_the_runs_reference():
    setup = HybridSetup(controller="sample", duration=3.0)
    x = predicted_target(setup)
    run = simulate(setup)
    assert np.array_equal(x, run.x_ref[0])


@pytest.mark.slow
def test_hf_noise_bounds_the_feed_forward_gain_above_the_band():
    # the same fit with out-of-band noise on the regressor: less gain on content above the band, same in it
    kw = dict(duration=15.0, model_params={"tune": False, "gamma": 1e5}, cache=False)
    plain = train_feedforward(**kw)
    reg = train_feedforward(hf_noise_std=HF_NOISE_STD, **kw)
    t = np.arange(8192) / FS
    hf = 1e-5 * np.sin(2 * np.pi * 300 * t)
    lf = 1e-3 * np.sin(2 * np.pi * 2 * t)
    g = {name: [np.std(m.predict(s, 1 / FS)[4096:]) / np.std(s[4096:]) for s in (hf, lf)]
         for name, m in (("plain", plain), ("reg", reg))}
    assert g["reg"][0] < 0.2 * g["plain"][0]
    assert g["reg"][1] == pytest.approx(g["plain"][1], rel=0.05)
    with pytest.raises(InputError, match="hf_noise_std"):
        train_feedforward(hf_noise_std=-1.0, **kw)


@pytest.mark.parametrize("args,msg", [(["--poly-tau", "x"], "--poly-tau"),
                                      (["--poly-spacing", "2.5"], "--poly-spacing"),
                                      (["--training-rms", "-1"], "--training-rms")])
def test_cli_rejects_bad_identification_options(tmp_path, capsys, args, msg):
    with pytest.raises(SystemExit) as e:
        main(["hybrid", *args, "--out", str(tmp_path / "o"), "--quiet"])
    assert e.value.code == 2 and msg in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_run_hybrid_rejects_a_bad_training_rms(tmp_path):
    from lsffc_cosim.hybrid.run import run_hybrid

    with pytest.raises(InputError, match="training_rms"):
        run_hybrid(controller="lssvm", training_rms=0.0, out_dir=tmp_path / "o", progress=False)


@pytest.mark.slow
def test_cli_poly_auto_records_the_identified_settings(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("LSFFC_COSIM_CACHE", str(tmp_path / "cache"))
    rc = main(["hybrid", "--controller", "poly", "--poly-tau", "auto", "--poly-spacing", "auto", "--duration", "15",
               "--training-rms", "auto", "--out", str(tmp_path / "o"), "--quiet"])
    assert rc == 0
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    poly = s["setup"]["poly"]
    # the benchmark plant's phase delay at the first mode of case 1 (3.6 Hz) is 23.7 ms (its transfer function)
    assert 0.020 < poly["tau_s"] < 0.026
    costs = {k: v for k, v in poly["validation_J_actuator_J2"].items() if v is not None}   # null: diverged
    assert poly["spacing"] == int(min(costs, key=costs.get))
    assert "tau" in poly["rule"] and "kobe" in poly["rule"]["spacing"]


def test_auto_training_level_covers_the_predicted_target():
    from lsffc_cosim.hybrid.run import BAND_POWER, _training_level

    setup = HybridSetup(duration=20.0)
    x = predicted_target(setup)
    rms, (lo, hi) = _training_level(setup, "auto", "auto")
    # the excitation's peak is the target's peak (3 significant digits)
    u = training_signal("bln", rms, (lo, hi), fs=FS)
    assert np.max(np.abs(u)) == pytest.approx(np.max(np.abs(x)), rel=2e-3)
    # the band holds BAND_POWER of the target's power, with margin
    p = np.abs(np.fft.rfft(x - x.mean())) ** 2
    f = np.fft.rfftfreq(x.size, 1 / FS)
    assert p[f <= hi].sum() / p.sum() >= BAND_POWER
    assert p[f <= 0.7 * hi].sum() / p.sum() < BAND_POWER + 1e-4
    # given values pass through, defaults are the benchmark's
    assert _training_level(setup, None, None) == (3e-3, (0.1, 20.0))
    assert _training_level(setup, 1e-3, 12.0) == (1e-3, (0.1, 12.0))
    with pytest.raises(InputError, match="training_band"):
        _training_level(setup, None, 5000.0)


def test_cli_fb_gains_reach_the_setup(tmp_path, monkeypatch):
    import lsffc_cosim.hybrid.run as run

    seen = {}

    def fake(**kw):
        seen.update(kw)
        raise InputError("stop here")
    monkeypatch.setattr(run, "run_hybrid", fake)
    rc = main(["hybrid", "--controller", "lssvm+fb", "--fb-kp", "1.5", "--fb-ki", "30", "--out", str(tmp_path / "o"),
               "--quiet"])
    assert rc == 2 and seen["fb_kp"] == 1.5 and seen["fb_ki"] == 30.0
    seen.clear()   # not given: not passed, so the HybridSetup defaults hold
    main(["hybrid", "--out", str(tmp_path / "q"), "--quiet"])
    assert "fb_kp" not in seen and seen["poly_tau"] is None and seen["training_rms"] is None
    with pytest.raises(SystemExit):
        main(["hybrid", "--fb-ki", "auto", "--out", str(tmp_path / "r"), "--quiet"])


@pytest.mark.slow
def test_fb_gains_auto_picks_the_lowest_validation_cost_on_another_record(tmp_path):
    from lsffc_cosim.hybrid.run import FB_GRID, run_hybrid

    model = train_feedforward(duration=15.0, model_params={"tune": False, "gamma": 1e5}, cache=False)
    s = run_hybrid(controller="lssvm+fb", feedforward=model, fb_gains="auto", duration=6.0,
                   out_dir=tmp_path / "o", progress=False)
    fb = s["setup"]["fb"]
    sel = fb["selection"]
    costs = sel["validation_J_actuator_J2"]
    assert sel["validation_record"] == "kobe" and len(costs) == len(FB_GRID)
    assert costs[f"kp={fb['kp']:g},ki={fb['ki']:g}"] == min(costs.values())
    # the recorded cost is that of the validation run, recomputed here
    again = simulate(HybridSetup(controller="lssvm+fb", record="kobe", duration=6.0, feedforward=model,
                                 fb_kp=fb["kp"], fb_ki=fb["ki"]))
    assert again.J_actuator["J2"] == pytest.approx(min(costs.values()), rel=1e-12)


def test_cli_fb_ki_with_fb_kp_auto_is_refused(tmp_path, capsys):
    rc = main(["hybrid", "--controller", "lssvm+fb", "--fb-kp", "auto", "--fb-ki", "5", "--out", str(tmp_path / "o"),
               "--quiet"])
    assert rc == 2 and "--fb-ki" in capsys.readouterr().err


@pytest.mark.slow
def test_auto_loop_keeps_the_variant_with_the_lowest_validation_loop_cost(tmp_path, monkeypatch):
    import lsffc_cosim.hybrid.feedforward as ff
    from lsffc_cosim.hybrid.run import run_hybrid

    monkeypatch.setenv("LSFFC_COSIM_CACHE", str(tmp_path / "cache"))
    cheap = {"tune": False, "gamma": 1e5}
    monkeypatch.setattr(ff, "FF_VARIANTS", {"a": {"model": {**cheap, "lags": 5}, "train": {"duration": 15.0}},
                                            "b": {"model": {**cheap, "lags": 40}, "train": {"duration": 15.0}}})
    s = run_hybrid(controller="lssvm", ff_variant="auto-loop", duration=6.0, out_dir=tmp_path / "o", progress=False)
    sel = s["setup"]["feedforward_variant"]
    costs = sel["validation_J_actuator_J2"]
    assert set(costs) == {"a", "b"} and sel["chosen"] == min(costs, key=costs.get)
    model = ff.train_feedforward(model_params={**ff.DEFAULT_MODEL, **ff.FF_VARIANTS[sel["chosen"]]["model"]},
                                 duration=15.0)
    again = simulate(HybridSetup(controller="lssvm", record="kobe", duration=6.0, feedforward=model))
    assert again.J_actuator["J2"] == pytest.approx(costs[sel["chosen"]], rel=1e-12)


# the valve's play (half-width valve_hysteresis/2 of the rated command) needs stop operators of xdot with
# thresholds at or below its half-width in velocity units; Eq. 6 spaces them by max|xdot_train|/(n+1)
PLAY_VARIANTS = {"stopxdot30-lags160-bl": (30, ("xdot",), 1.0), "stopxdot50-lags160-bl": (50, ("xdot",), 1.0),
                 "fig4-50-lags160-bl": (50, ("x", "xdot"), 1.0), "stopxdot10-range0.2-lags160-bl": (10, ("xdot",), 0.2)}


@pytest.mark.parametrize("name", ["stopxdot30-lags160-bl", "stopxdot50-lags160-bl", "stopxdot10-range0.2-lags160-bl",
                                  pytest.param("fig4-50-lags160-bl", marks=pytest.mark.slow)])
def test_play_resolving_variants_have_their_feature_layout_and_eq6_thresholds(name):
    from lsffc_cosim.hybrid.feedforward import DEFAULT_MODEL, FF_VARIANTS, HF_NOISE_STD
    from lsffc_cosim.learning.inverse import InverseHysteresisModel

    n, stops, scale = PLAY_VARIANTS[name]
    spec = FF_VARIANTS[name]
    assert spec["train"] == {"hf_noise_std": HF_NOISE_STD}   # band-limited training, as the other -bl variants
    params = {**DEFAULT_MODEL, **spec["model"], "tune": False, "gamma": 1e3}
    t = np.arange(int(2 * FS)) / FS
    x = 1e-3 * np.sin(2 * np.pi * 1.3 * t) + 3e-4 * np.sin(2 * np.pi * 7.1 * t + 0.4)
    m = InverseHysteresisModel(**params).fit(x, np.gradient(x, 1 / FS), 1 / FS)
    want = ["x", "xdot", *(f"stop_{s}_{i}" for s in stops for i in range(1, n + 1)),
            *(f"x_lag{j}" for j in range(1, 161))]
    assert m.feature_names_ == want
    # the filtered derivative of the feature builder, written out: backward difference through a first-order
    # low-pass at derivative_cutoff_hz, y_-1 = 0
    a = np.exp(-2 * np.pi * DEFAULT_MODEL["derivative_cutoff_hz"] / FS)
    d = np.r_[0.0, np.diff(x) * FS]
    y, v = 0.0, np.empty_like(d)
    for k, dk in enumerate(d):
        y = a * y + (1 - a) * dk
        v[k] = y
    banks = m.features_.banks_
    assert np.allclose(banks["xdot"].thresholds_, np.arange(1, n + 1) / (n + 1) * scale * np.max(np.abs(v)),
                       rtol=1e-12)
    if "x" in stops:
        assert np.allclose(banks["x"].thresholds_, np.arange(1, n + 1) / (n + 1) * scale * np.max(np.abs(x)),
                           rtol=1e-12)


@pytest.mark.slow
def test_lab25kn_play_half_width_lies_between_the_smallest_thresholds_of_10_and_50_operators():
    # lab25kn's valve play in velocity units (no-load speed k_q / A per rated command) against Eq. 6's smallest
    # threshold on the hybrid training record of El Centro x 0.4 (training auto). The bound is taken on the
    # excitation x_ref (peak velocity 0.148 m/s); the rig's measured response, whose derivative the model's
    # thresholds are fitted on, peaks at 0.122 m/s (lags behind, and so rounds off, the excitation's peaks)
    from lsffc_cosim.hybrid.run import _training_level
    from lsffc_cosim.plant.params import load_params

    p = load_params("lab25kn")
    half_width = p["valve_hysteresis"] / 2 * p["k_q"] / p["A"]
    assert half_width == pytest.approx(2.14e-3, rel=0.01)
    setup = HybridSetup(controller="lssvm", plant="lab25kn", plant_variant="hysteretic")
    rms, band = _training_level(setup, "auto", "auto")
    vmax = np.max(np.abs(np.gradient(training_signal("bln", rms, band, fs=FS), 1 / FS)))
    assert vmax / 11 > 2 * half_width          # stopxdot10: coarser than the play
    assert vmax / 51 < 1.5 * half_width        # stopxdot50: at the play's scale
    assert 0.2 * vmax / 11 < 1.5 * half_width  # stopxdot10-range0.2: the same with 10 operators


def test_feed_forward_selections_see_every_variant(monkeypatch):
    # "auto-loop" runs every FF_VARIANTS entry (the play-resolving ones included) in the validation loop
    import lsffc_cosim.hybrid.feedforward as ff
    import lsffc_cosim.hybrid.run as run

    trained, judged = [], {}
    monkeypatch.setattr(ff, "select_feedforward", lambda name, **kw: (trained.append(name) or f"model-{name}",
                                                                       name, {}))
    def costs(setup, candidates, what, progress):
        judged.update(candidates)
        return list(candidates)[-1], {k: 1.0 for k in candidates}
    monkeypatch.setattr(run, "_validation_costs", costs)
    model, best, _ = run._select_in_loop(HybridSetup(controller="lssvm"), False)
    assert trained == list(ff.FF_VARIANTS) and set(PLAY_VARIANTS) <= set(trained)
    assert {k: v["feedforward"] for k, v in judged.items()} == {n: f"model-{n}" for n in ff.FF_VARIANTS}
    assert best == list(ff.FF_VARIANTS)[-1] and model == f"model-{best}"
