"""CasADi building blocks of the native controllers against the numpy implementations they re-express."""
import casadi as ca
import numpy as np
import pytest

from lsffc_cosim.control import native
from lsffc_cosim.errors import InputError
from lsffc_cosim.learning.hysteresis import StopOperatorBank, stop_operator
from lsffc_cosim.learning.kernels import kernel_matrix


def _signal(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    return 0.02 * np.sin(2 * np.pi * 1.3 * t) * np.sin(2 * np.pi * 0.21 * t) + 1e-3 * rng.standard_normal(n)


def test_play_update_streams_the_stop_operator_bank_bit_for_bit():
    x = _signal(3000)
    bank = StopOperatorBank(25).fit(x)
    r = bank.thresholds_
    xs, ps = ca.SX.sym("x"), ca.SX.sym("p", r.size)
    p_next = native.play_update(xs, ps, ca.DM(r))
    f = ca.Function("f", [xs, ps], [p_next, native.stop_from_play(xs, p_next, ca.DM(r))])
    p = np.zeros(r.size)
    bank.reset()
    worst = 0.0
    for xk in x:
        p, s = (np.asarray(v).ravel() for v in f(xk, p))
        worst = max(worst, np.max(np.abs(s - bank.step(xk))), np.max(np.abs(p - bank.get_state())))
    assert worst == 0.0


def test_textbook_stop_update_equals_batch_stop_operator():
    x = _signal(2000, seed=1)
    r = np.array([0.001, 0.004, 0.01, 0.03])
    ref = stop_operator(x, r)                     # (n_r, n), virgin state: x_{-1} = 0, s_{-1} = 0
    xs, xp, ss = ca.SX.sym("x"), ca.SX.sym("xp"), ca.SX.sym("s", r.size)
    f = ca.Function("f", [xs, xp, ss], [native.stop_update(xs, xp, ss, ca.DM(r))])
    s, x_prev, out = np.zeros(r.size), 0.0, []
    for xk in x:
        s = np.asarray(f(xk, x_prev, s)).ravel()
        x_prev = xk
        out.append(s)
    np.testing.assert_allclose(np.array(out).T, ref, rtol=0, atol=1e-15)
    assert np.all(np.abs(np.array(out)) <= r + 1e-15)


@pytest.mark.parametrize("kernel,kw", [("linear", {}), ("rbf", {"sigma2": 0.7}), ("poly", {"degree": 2, "coef0": 0.5})])
def test_kernel_expansion_matches_kernel_matrix(kernel, kw):
    rng = np.random.default_rng(2)
    sv, coef, b = rng.standard_normal((40, 6)), rng.standard_normal(40), 0.37
    Z = rng.standard_normal((25, 6))
    zs = ca.SX.sym("z", 6)
    f = ca.Function("f", [zs], [native.kernel_expansion(zs, sv, coef, b, kernel, **kw)])
    got = np.array([float(f(z)) for z in Z])
    ref = kernel_matrix(Z, sv, kernel, **kw) @ coef + b
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


def test_kernel_expansion_rejects_bad_shapes_and_widths():
    zs = ca.SX.sym("z", 3)
    with pytest.raises(InputError, match="coefficients"):
        native.kernel_expansion(zs, np.zeros((4, 3)), np.zeros(5), 0.0, "rbf", sigma2=1.0)
    with pytest.raises(InputError, match="features"):
        native.kernel_expansion(zs, np.zeros((4, 2)), np.zeros(4), 0.0, "linear")
    with pytest.raises(InputError, match="sigma2"):
        native.kernel_expansion(zs, np.zeros((4, 3)), np.zeros(4), 0.0, "rbf", sigma2=0.0)
    with pytest.raises(InputError, match="unknown kernel"):
        native.kernel_expansion(zs, np.zeros((4, 3)), np.zeros(4), 0.0, "sigmoid")


def test_standardize_backward_difference_and_saturation():
    rng = np.random.default_rng(3)
    f, mean, scale = rng.standard_normal(5), rng.standard_normal(5), rng.uniform(0.5, 2, 5)
    fs = ca.SX.sym("f", 5)
    g = ca.Function("g", [fs], [native.standardize(fs, mean, scale)])
    np.testing.assert_array_equal(np.asarray(g(f)).ravel(), (f - mean) / scale)
    assert float(native.unstandardize(ca.DM(0.25), 1.5, 4.0)) == 0.25 * 4.0 + 1.5
    assert float(native.backward_difference(ca.DM(0.3), ca.DM(0.1), ca.DM(0.5))) == (0.3 - 0.1) / 0.5
    u = np.linspace(-3, 3, 13)
    np.testing.assert_array_equal(np.asarray(native.saturate(ca.DM(u), -1.0, 2.0)).ravel(), np.clip(u, -1, 2))
    assert float(native.saturate(ca.DM(5.0), -np.inf, np.inf)) == 5.0


def test_native_pidf_equals_the_pidf_slave_with_saturation():
    from lsffc_cosim.control.pidf import PIDF

    par = dict(kp=2.0, ki=30.0, kd=0.01, tf=0.005, kf=0.1, kr=0.5, u_min=-0.3, u_max=0.3)
    ctrl = native.pidf_controller(parameters=par)
    n, h = 4000, 1e-3
    t = np.arange(n) * h
    rng = np.random.default_rng(4)
    U = np.c_[0.1 * np.sin(20 * t), 0.08 * np.sin(20 * t - 0.3) + 0.01 * rng.standard_normal(n)]
    y = native.evaluate(ctrl, U, h)[:, 0]
    s = PIDF(parameters=par)
    s.setup(0.0)
    ref = []
    for k in range(n):
        s.set(["x_ref", "x"], U[k])
        ref.append(s.get(["u"])[0])
        s.step(k * h, h)
    ref = np.array(ref)
    assert np.mean(np.abs(ref) >= 0.3) > 0.02          # the limits and the anti-windup branch are exercised
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12)


def test_native_pidf_rejects_unknown_or_bad_parameters():
    with pytest.raises(InputError, match="unknown parameter"):
        native.pidf_controller(parameters={"kq": 1.0})
    with pytest.raises(InputError, match="tf"):
        native.pidf_controller(parameters={"tf": 0.0})


@pytest.mark.filterwarnings("ignore::lsffc_cosim.learning.inverse.OutOfRangeWarning")
@pytest.mark.parametrize("kw", [dict(kernel="rbf", solver="nystrom", n_components=40, sigma2=3.0),
                                dict(kernel="poly", degree=2, coef0=1.0, gamma=10.0),
                                dict(kernel="linear", solver="dual", lags=3)])
def test_native_feedforward_equals_the_slave_for_every_solver(kw):
    from lsffc_cosim.control.feedforward import FeedForwardController
    from lsffc_cosim.learning.inverse import InverseHysteresisModel

    x = _signal(600, seed=5)
    v = 30 * x + 10 * stop_operator(x, 0.004)
    model = InverseHysteresisModel(n_operators=8, tune=False, **kw).fit(x, v, 1e-3)
    assert model.solver_ == kw.get("solver", "dual")
    x_test = 1.1 * _signal(800, seed=6)                   # partly outside the training range
    for clamp in (0.0, 1.0):
        ctrl = native.inverse_model_controller(model)
        y = native.evaluate(ctrl, x_test, 1e-3, {"clamp": clamp})
        s = FeedForwardController(model, parameters={"clamp": bool(clamp)})
        s.on_warning = lambda msg: None
        s.setup(0.0)
        ref = []
        for k, xk in enumerate(x_test):
            s.set(["x_des"], [xk])
            ref.append(s.get(["u", "x_des_out_of_range"]))
            s.step(k * 1e-3, 1e-3)
        ref = np.array(ref)
        assert ref[:, 1].any()
        np.testing.assert_allclose(y, ref, rtol=0, atol=1e-9)
