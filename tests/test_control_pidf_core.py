"""PIDF slave and its tuning against independent references (scipy's ZOH discretisation, brute-force loops)."""
import math

import numpy as np
import pytest
from scipy import signal

from lsffc_cosim.control.pidf import PIDF, LinearLoop, itae, pidf_discrete, tune_pidf
from lsffc_cosim.errors import InputError

P = {"kp": 2.0, "ki": 15.0, "kd": 0.05, "tf": 0.004, "kf": 0.3, "kr": 0.7}


def _continuous_pidf(p):
    """Continuous PIDF, written independently: states [int e, filt e, filt r], inputs [r, x], output u."""
    tf = p["tf"]
    A = np.diag([0.0, -1 / tf, -1 / tf])
    B = np.array([[1.0, -1.0], [1 / tf, -1 / tf], [1 / tf, 0.0]])
    C = np.array([[p["ki"], -p["kd"] / tf, -p["kf"] / tf]])
    D = np.array([[p["kp"] + p["kd"] / tf + p["kf"] / tf + p["kr"], -p["kp"] - p["kd"] / tf]])
    return A, B, C, D


def _run_slave(params, r, x, h):
    c = PIDF("c", params)
    c.setup(0.0)
    u = np.empty(r.size)
    for k in range(r.size):
        c.set(["x_ref", "x"], [r[k], x[k]])
        u[k] = c.get(["u"])[0]
        c.step(k * h, h)
    return u


def test_slave_matches_scipy_zoh_discretisation():
    h = 1e-3
    rng = np.random.default_rng(1)
    n = 800
    r = np.cumsum(rng.normal(size=n)) * 1e-3
    x = r + rng.normal(size=n) * 1e-4
    u = _run_slave(P, r, x, h)
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete(_continuous_pidf(P), h, method="zoh")
    _, y, _ = signal.dlsim((Ad, Bd, Cd, Dd, h), np.column_stack([r, x]))
    assert np.max(np.abs(u - y[:, 0])) < 1e-10 * max(1.0, np.max(np.abs(y)))
    # and the exported discrete matrices are the same discretisation
    for a, b in zip(pidf_discrete(P, h), (Ad, Bd, Cd, Dd)):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_saturation_and_anti_windup():
    h = 1e-3
    p = dict(P, u_min=-1.0, u_max=1.0, kd=0.0, kf=0.0, kr=0.0)
    n = 2000
    r = np.where(np.arange(n) < 1000, 1.0, -1.0)  # big error that saturates, then flips sign
    x = np.zeros(n)
    u = _run_slave(p, r, x, h)
    assert np.all(u <= 1.0) and np.all(u >= -1.0)
    assert u[999] == 1.0
    # integral was frozen while saturated: right after the flip, q_i is the value reached when u first hit the
    # limit (here immediately: kp*1 = 2 > 1, so q_i stayed 0) and the output goes straight to the other limit
    assert u[1000] == -1.0
    c = PIDF("c", p)
    c.setup(0.0)
    for k in range(1000):
        c.set(["x_ref", "x"], [1.0, 0.0])
        c.step(k * h, h)
    assert c._q[0] == 0.0


def test_state_snapshot_reproduces_bits():
    h = 1e-3
    c = PIDF("c", P)
    c.setup(0.0)
    rng = np.random.default_rng(2)
    for k in range(50):
        c.set(["x_ref", "x"], list(rng.normal(size=2)))
        c.step(k * h, h)
    snap = c.get_state()
    ins = rng.normal(size=(30, 2))

    def go():
        out = []
        for k, (a, b) in enumerate(ins):
            c.set(["x_ref", "x"], [a, b])
            out.append(c.get(["u"])[0])
            c.step((50 + k) * h, h)
        return out

    first = go()
    c.set_state(snap)
    assert go() == first


def test_bad_parameter_is_named():
    c = PIDF("ctl", {"tf": 0.0})
    with pytest.raises(InputError, match="tf"):
        c.setup(0.0)
    with pytest.raises(InputError, match="nope"):
        PIDF("ctl", {"nope": 1.0})


def _plant():
    # spring-loaded mass driven through a first-order actuator lag: u -> F -> x (type 0, DC gain 1e-3 m/u)
    m, c, k, tau = 10.0, 400.0, 1.0e4, 0.02
    A = np.array([[0, 1, 0], [-k / m, -c / m, 1 / m], [0, 0, -1 / tau]])
    B = np.array([[0.0], [0.0], [10.0 / tau]])
    C = np.array([[1.0, 0.0, 0.0]])
    return A, B, C, np.zeros((1, 1))


def test_linear_loop_matches_brute_force_cosimulation_order():
    h = 1e-3
    A, B, C, D = _plant()
    Ap, Bp, Cp, _, _ = signal.cont2discrete((A, B, C, D), h, method="zoh")
    n = 1500
    r = 1e-3 * np.sin(2 * np.pi * 1.5 * np.arange(n) * h)
    ctl = PIDF("c", P)
    ctl.setup(0.0)
    z = np.zeros(3)
    xs = np.empty(n)
    for k in range(n):  # Gauss-Seidel: read x[k], controller output u[k], hold u over the plant step
        xs[k] = (Cp @ z)[0]
        ctl.set(["x_ref", "x"], [r[k], xs[k]])
        u = ctl.get(["u"])[0]
        ctl.step(k * h, h)
        z = Ap @ z + Bp[:, 0] * u
    loop = LinearLoop.from_continuous(A, B, C, D, h)
    x = loop.simulate(P, r)
    assert x is not None
    assert np.max(np.abs(x - xs)) < 1e-9 * np.max(np.abs(xs))


def test_tuning_reduces_itae_and_is_deterministic():
    h = 1e-3
    t = np.arange(3000) * h
    train = [1e-3 * t / t[-1] * np.sin(2 * np.pi * 1.0 * t), 2e-3 * np.sin(2 * np.pi * 2.0 * t)]
    plant = _plant()
    res = tune_pidf(plant, train, h, max_evaluations=600)
    assert tune_pidf(plant, train, h, max_evaluations=40).parameters == \
        tune_pidf(plant, train, h, max_evaluations=40).parameters
    loop = LinearLoop.from_continuous(*plant, h)
    # the tuned loop is stable and beats a plain proportional controller at the plant's inverse DC gain
    cost = sum(itae(t, r - loop.simulate(res.parameters, r)) / itae(t, r) for r in train)
    assert math.isclose(cost, res.cost, rel_tol=1e-9)
    assert loop.max_sensitivity(res.parameters) <= 2.0
    p_only = {"kp": 1000.0, "tf": 0.01}
    cost_p = sum(itae(t, r - loop.simulate(p_only, r)) / itae(t, r) for r in train)
    assert res.cost < 0.2 * cost_p
    # honest check on a signal it was not tuned on: still tracks within 10 % of the peak
    r_test = 1.5e-3 * np.sin(2 * np.pi * 1.5 * t)
    x = loop.simulate(res.parameters, r_test)
    assert np.max(np.abs(r_test - x)[t > 1.0]) < 0.1 * 1.5e-3


def test_unstable_gain_is_rejected():
    loop = LinearLoop.from_continuous(*_plant(), 1e-3)
    assert loop.simulate({"kp": 1e7, "tf": 0.01}, np.ones(100)) is None


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")
def test_max_sensitivity_matches_scipy_frequency_response():
    h = 1e-3
    A, B, C, D = _plant()
    loop = LinearLoop.from_continuous(A, B, C, D, h)
    Ap, Bp, Cp, Dp, _ = signal.cont2discrete((A, B, C, D), h, method="zoh")
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete(_continuous_pidf(P), h, method="zoh")
    w = np.logspace(-3, np.log10(np.pi / h), 400)
    _, Pz = signal.dfreqresp((Ap, Bp, Cp, Dp, h), w * h)
    _, Kz = signal.dfreqresp((Ad, Bd[:, 1:2], Cd, Dd[:, 1:2], h), w * h)  # x -> u
    ms = np.max(np.abs(1 / (1 - Kz * Pz)))
    assert math.isclose(loop.max_sensitivity(P), ms, rel_tol=1e-9)
