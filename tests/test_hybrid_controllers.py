"""Benchmark PI + lead controller and polynomial extrapolation against scipy's Tustin and polyfit."""
import numpy as np
import pytest
import scipy.signal

from lsffc_cosim.control.vrths_sample import (LEAD_A0, LEAD_B0, LEAD_B1, PILeadController, PolyExtrapolation,
                                           extrapolation_weights)

DT = 1 / 4096


def drive(slave, inputs: dict, n):
    slave.setup(0.0)
    names = list(inputs)
    out = []
    for k in range(n):
        slave.set(names, [inputs[nm][k] for nm in names])
        out.append(slave.get(["u"])[0])
        slave.step(k * DT, DT)
    return np.array(out)


def test_pi_lead_equals_scipy_bilinear_cascade():
    n = 3000
    rng = np.random.default_rng(0)
    x_t = np.cumsum(rng.standard_normal(n)) * 1e-4
    x_m = 0.9 * np.roll(x_t, 40)
    lead = scipy.signal.cont2discrete(([LEAD_B1, LEAD_B0], [1, LEAD_A0]), DT, method="bilinear")
    pi = scipy.signal.cont2discrete(([2.0, 95.0], [1, 0]), DT, method="bilinear")
    y_p = scipy.signal.lfilter(lead[0].ravel(), lead[1], x_t)
    u_ref = scipy.signal.lfilter(pi[0].ravel(), pi[1], y_p - x_m)
    u = drive(PILeadController("c", parameters={"quantize": 0}), {"x_t": x_t, "x_m": x_m}, n)
    assert np.allclose(u, u_ref, rtol=1e-9, atol=1e-15)
    # with the internal converters the difference is bounded by the quantization step times the loop gains
    uq = drive(PILeadController("c"), {"x_t": x_t, "x_m": x_m}, n)
    assert 0 < np.max(np.abs(uq - u)) < 1e-3 * np.max(np.abs(u))


def test_lead_dc_gain_and_high_frequency_gain():
    # G_T(s) = (50.8316 s + 8570.4)/(s + 8570.4): G_T(0) = 1 and G_T(inf) = 50.8316 (the benchmark's numbers).
    # With kp = 1, ki = 0 the PI is a unit gain, so u is the lead's output. Tustin maps s = 0 to z = 1 and
    # s = inf to z = -1 exactly: a constant passes with gain 1, the Nyquist-rate alternation (-1)^k with 50.8316.
    n = 4096
    params = {"quantize": 0, "ki": 0.0, "kp": 1.0}
    x_t = np.full(n, 1e-3)
    u = drive(PILeadController("c", parameters=params), {"x_t": x_t, "x_m": np.zeros(n)}, n)
    assert u[-1] == pytest.approx(1e-3, rel=1e-9)
    x_alt = 1e-3 * (-1.0) ** np.arange(n)
    u = drive(PILeadController("c", parameters=params), {"x_t": x_alt, "x_m": np.zeros(n)}, n)
    assert u[-1] / x_alt[-1] == pytest.approx(50.831633602736, rel=1e-9)


def test_extrapolation_weights_match_the_textbook_formulas():
    assert np.allclose(extrapolation_weights(3, 1.0), [4, -6, 4, -1])
    assert np.allclose(extrapolation_weights(1, 0.5), [1.5, -0.5])
    x = 0.37
    p2 = [(1 + x) * (2 + x) / 2, -x * (2 + x), x * (1 + x) / 2]
    assert np.allclose(extrapolation_weights(2, x), p2)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_poly_extrapolation_predicts_polynomials_exactly(order):
    tau = 0.024
    t = np.arange(200) * DT
    coef = np.random.default_rng(order).standard_normal(order + 1)
    x = np.polyval(coef, t)
    u = drive(PolyExtrapolation("p", parameters={"order": order, "tau": tau}), {"x_t": x}, t.size)
    assert np.allclose(u[order:], np.polyval(coef, t[order:] + tau), rtol=1e-9, atol=1e-12)
    # and equals a least-squares fit through the last order+1 samples on a random signal
    y = np.random.default_rng(9).standard_normal(t.size)
    u = drive(PolyExtrapolation("p", parameters={"order": order, "tau": tau}), {"x_t": y}, t.size)
    k = 50
    fit = np.polyfit(t[k - order:k + 1], y[k - order:k + 1], order)
    assert u[k] == pytest.approx(np.polyval(fit, t[k] + tau), rel=1e-6)


def test_poly_rejects_bad_order():
    p = PolyExtrapolation("p", parameters={"order": 5})
    with pytest.raises(ValueError, match="order"):
        p.setup(0.0)


@pytest.mark.parametrize("order,spacing", [(1, 7), (2, 16), (3, 20)])
def test_spaced_poly_extrapolation_predicts_polynomials_exactly(order, spacing):
    # nodes `spacing` samples apart: still exact on a polynomial of the order, once the history is filled
    tau = 0.0149
    t = np.arange(400) * DT
    coef = np.random.default_rng(order).standard_normal(order + 1)
    x = np.polyval(coef, t)
    p = PolyExtrapolation("p", parameters={"order": order, "tau": tau, "spacing": spacing})
    u = drive(p, {"x_t": x}, t.size)
    k0 = order * spacing
    assert np.allclose(u[k0:], np.polyval(coef, t[k0:] + tau), rtol=1e-9, atol=1e-12)
    # the nodes are x[k], x[k - m], ...: the same as the consecutive-sample polynomial of the decimated signal
    y = np.random.default_rng(9).standard_normal(t.size)
    u = drive(PolyExtrapolation("p", parameters={"order": order, "tau": tau, "spacing": spacing}), {"x_t": y}, t.size)
    k = 300
    nodes = np.arange(k - order * spacing, k + 1, spacing)
    fit = np.polyfit(t[nodes], y[nodes], order)
    assert u[k] == pytest.approx(np.polyval(fit, t[k] + tau), rel=1e-6)


def test_spaced_weights_shrink_the_noise_gain_and_spacing_one_is_the_old_polynomial():
    from lsffc_cosim.control.vrths_sample import spaced_weights

    x = 0.0149 / DT
    assert np.array_equal(spaced_weights(3, x, 1), extrapolation_weights(3, x))
    # white noise on the target reaches the command with gain sqrt(sum w^2): ~4e4 at 61 samples ahead, below 100
    # with nodes 20 samples apart
    assert np.linalg.norm(spaced_weights(3, x, 1)) > 1e4
    assert np.linalg.norm(spaced_weights(3, x, 20)) < 100
    with pytest.raises(ValueError, match="spacing"):
        spaced_weights(3, x, 0)
    with pytest.raises(ValueError, match="spacing"):
        PolyExtrapolation("p", parameters={"spacing": 2.5}).setup(0.0)
