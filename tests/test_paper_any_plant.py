"""The studies on any plant: protocol scaling, the drift metric, feed-forward + P loop, the rig's 2-DOF mode,
perturbations of another set, and the `--plant`/`--variant`/`--ff-variant` options' bad input."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from lsffc_cosim.errors import InputError
from lsffc_cosim.paper.metrics import steady_drift_pct
from lsffc_cosim.paper.protocols import TABLE1


def test_drift_is_the_spread_of_the_one_period_mean_error():
    # error = a ramp offset d*t/T_end plus a zero-mean sine of one period: the moving mean over a period removes
    # the sine exactly and keeps the ramp, whose spread over the steady window is known in closed form
    dt, period, n_per = 1e-3, 1.0, 1000
    t = np.arange(10 * n_per + 1) * dt
    x_ref = np.sin(2 * np.pi * t / period)
    ramp = 0.05 * t / t[-1]
    x = x_ref - (ramp + 0.2 * np.sin(2 * np.pi * t / period))
    d = steady_drift_pct(t, x_ref, x, period, skip_cycles=2.0)
    steady = t >= 2.0
    ts = t[steady]
    # moving mean of the ramp over one period: ramp at the window centre; spread = slope * (span - period)
    expected = 100 * 0.05 / t[-1] * ((ts[-1] - ts[0]) - (period - dt))
    assert d == pytest.approx(expected, rel=1e-6)
    # a zero-mean error, however large, does not drift
    assert steady_drift_pct(t, x_ref, x_ref + 0.3 * np.sin(2 * np.pi * t / period), period) < 1e-9


@pytest.mark.slow
def test_auto_voltage_scale_puts_the_fmu_peak_at_the_working_range_fraction(tmp_path):
    """The factor comes from the set's linear model (scipy); the open-loop FMU run through the master is the
    independent check of the peak it promises."""
    from lsffc_cosim.paper.numerical import RANGE_FRACTION, Runner, working_range_m, working_range_scale
    from lsffc_cosim.plant.build import build_actuator_fmu
    from lsffc_cosim.plant.params import load_params

    params = load_params("hifij")
    protos = [TABLE1[n].shortened(6.0) for n in (1, 7, 11)]
    factor, details = working_range_scale(params, protos, 1e-3)
    assert details["working_range_m"] == working_range_m(params) == pytest.approx(0.15)
    assert details["linear_peak_m_unscaled"] > RANGE_FRACTION * 0.15 and factor < 1  # so the rule scales here
    runner = Runner(build_actuator_fmu("hifij", fmi=2, variant="linear"), 1e-3)
    peak = max(float(np.max(np.abs(runner.open_loop(p.scaled(factor))[2]))) for p in protos)
    # the factor is rounded to 3 significant digits
    assert peak == pytest.approx(RANGE_FRACTION * 0.15, rel=5e-3)


@pytest.mark.slow
def test_feedforward_with_a_zero_gain_p_loop_is_the_open_loop_run():
    from lsffc_cosim.learning.inverse import InverseHysteresisModel
    from lsffc_cosim.paper.numerical import Runner
    from lsffc_cosim.plant.build import build_actuator_fmu

    dt = 1e-3
    p = TABLE1[7].shortened(2.0)
    runner = Runner(build_actuator_fmu("sharghi2020", fmi=2), dt)
    t, v, x = runner.open_loop(p)
    model = InverseHysteresisModel(n_operators=5, kernel="linear", tune=False, gamma=1e4, lags=2).fit(x, v, dt)
    x_open, u_open, _ = runner.feedforward(model, t, x)
    x_p0, u_p0, _ = runner.feedforward(model, t, x, kp=0.0)
    np.testing.assert_array_equal(x_open, x_p0)
    np.testing.assert_array_equal(u_open, u_p0)
    # with a gain the loop adds kp (x_ref - x) to the model's command, sample by sample
    kp = 50.0
    x_p, u_p, _ = runner.feedforward(model, t, x, kp=kp)
    model.reset()
    u_model = np.array([model.step(float(xk)) for xk in x])
    np.testing.assert_allclose(u_p, u_model + kp * (x - x_p), rtol=0, atol=1e-12)


@pytest.mark.slow
def test_rig_feedforward_plus_p_loop_commands_the_sum_quantized():
    from lsffc_cosim.paper.rig import DT, P_GAIN, quantize, rig_fmu, run_rig

    duration = 1.0
    n = int(round(duration / DT))
    v_ff = 0.3 * np.sin(2 * np.pi * 1.0 * np.arange(n + 1) * DT)
    run = run_rig(20.0, 1.0, duration, seed=3, v_ff=v_ff, fmu=rig_fmu(), with_p_loop=True)
    lg = run.log
    expected = quantize(v_ff + P_GAIN * (lg.v_ref - lg.v_fdbk))
    np.testing.assert_allclose(lg.v_cmd, expected, rtol=0, atol=1e-12)
    assert lg.meta["mode"] == "feedforward+p"


@pytest.mark.slow
def test_rig_stroke_scales_the_channels():
    from lsffc_cosim.paper.rig import rig_fmu, run_rig

    a = run_rig(10.0, 1.0, 0.5, seed=1, fmu=rig_fmu(), sensor={"noise_std_v": 0.0, "hum_amp_v": 0.0,
                                                                 "drift_std_v": 0.0})
    b = run_rig(10.0, 1.0, 0.5, seed=1, fmu=rig_fmu(), stroke_m=0.075, sensor={"noise_std_v": 0.0, "hum_amp_v": 0.0,
                                                                                  "drift_std_v": 0.0})
    assert b.log.meta["disp_per_volt_mm"] == pytest.approx(7.5)
    # the same millimetres read as twice the volts (to the 16-bit quantum)
    np.testing.assert_allclose(b.log.v_ref, 2 * a.log.v_ref, atol=2 * 20 / 2 ** 16)


def test_perturbation_of_another_set_is_the_same_relative_change():
    from lsffc_cosim.hybrid.rig import NOMINAL, lumped, plant_parameters
    from lsffc_cosim.plant.params import load_params

    pert = {"beta1": 430.0, "beta2": 1.02e5, "a3": 4.0, "k_e": 1.15e6}
    # benchmark2020: the perturbed values are absolute
    base = load_params("benchmark2020")
    got = lumped({**base, **plant_parameters(pert, "benchmark2020")})
    for k, v in pert.items():
        assert got[k] == pytest.approx(v, rel=1e-12)
    # another set: each lumped value moves by the same ratio as the benchmark's would
    other = load_params("sharghi2020")
    nom = lumped(other)
    got = lumped({**other, **plant_parameters(pert, "sharghi2020")})
    for k, v in pert.items():
        want = v if nom[k] == NOMINAL[k] else nom[k] * v / NOMINAL[k]
        assert got[k] == pytest.approx(want, rel=1e-12)
    assert not math.isclose(got["k_e"], pert["k_e"])


@pytest.mark.slow
@pytest.mark.parametrize("argv, needle", [
    (["paper", "numerical", "--variant", "bogus"], "--variant"),
    (["paper", "numerical", "--plant", "no-such-set"], "no-such-set"),
    (["paper", "numerical", "--voltage-scale", "-2"], "voltage_scale"),
    (["paper", "experimental", "--variant", "bogus"], "--variant"),
    (["paper", "experimental", "--plant", "no-such-set"], "no-such-set"),
    (["paper", "experimental", "--selection", "loo"], "--selection"),
    (["hybrid", "--plant", "no-such-set"], "no-such-set"),
    (["hybrid", "--variant", "bogus"], "--variant"),
    (["hybrid", "--ff-variant", "bogus"], "--ff-variant"),
])
def test_bad_plant_options_exit_2_naming_the_option(tmp_path, argv, needle):
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "lsffc_cosim.cli.main", *argv, "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert needle in r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists() or not any(out.iterdir())


def test_experimental_refuses_plant_with_lab_logs(tmp_path):
    from lsffc_cosim.paper.experimental import run_experimental_study

    with pytest.raises(InputError, match="--plant"):
        run_experimental_study(tmp_path / "o", log_dir=tmp_path, plant="hifij", progress=False)


@pytest.mark.slow
def test_rig_pidf_with_the_p_gain_alone_is_the_rigs_own_p_loop():
    from lsffc_cosim.paper.rig import P_GAIN, rig_fmu, run_rig

    quiet = {"noise_std_v": 0.0, "hum_amp_v": 0.0, "drift_std_v": 0.0}
    p = run_rig(20.0, 1.0, 1.0, seed=2, fmu=rig_fmu(), sensor=quiet)
    q = run_rig(20.0, 1.0, 1.0, seed=2, fmu=rig_fmu(), sensor=quiet, pidf={"kp": P_GAIN})
    assert q.log.meta["mode"] == "feedforward"
    np.testing.assert_allclose(q.log.v_cmd, p.log.v_cmd, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q.x_true_m, p.x_true_m, rtol=0, atol=1e-12)
