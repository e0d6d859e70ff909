"""Stop/play operators: properties (hypothesis), an independent recursion reference, batch == streaming."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from lsffc_cosim.learning.hysteresis import StopOperatorBank, play_operator, stop_operator

finite = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_infinity=False)
series = st.lists(finite, min_size=1, max_size=60)
thresholds = st.lists(st.floats(min_value=0.0, max_value=5.0), min_size=1, max_size=6)


def stop_recursion(x, r, s0=0.0):
    """Textbook elastic-plastic recursion, x_{-1} = 0 (independent of the scan implementation)."""
    s, xp, out = s0, 0.0, []
    for v in x:
        s = min(r, max(-r, v - xp + s))
        xp = v
        out.append(s)
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(series, thresholds)
def test_stop_bounded_and_matches_recursion(x, rs):
    x = np.array(x)
    S = stop_operator(x, rs)
    for i, r in enumerate(rs):
        assert np.all(np.abs(S[i]) <= r)
        np.testing.assert_allclose(S[i], stop_recursion(x, r), rtol=0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(series, thresholds, st.floats(min_value=-1, max_value=1))
def test_play_plus_stop_is_identity(x, rs, frac):
    x = np.array(x)
    s0 = frac * np.array(rs)
    P = play_operator(x, rs, p0=-s0)
    S = stop_operator(x, rs, s0=s0)
    np.testing.assert_allclose(P + S, np.broadcast_to(x, P.shape), rtol=0, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(series, thresholds, st.lists(st.integers(0, 4), min_size=60, max_size=60))
def test_rate_independence(x, rs, inserts):
    """Inserting intermediate points on each monotone step (and repeated samples) leaves outputs unchanged."""
    x = np.array(x)
    dense, keep, prev = [], [], 0.0
    for k, v in enumerate(x):
        m = inserts[k]
        for j in range(1, m + 1):       # points strictly between prev and v (monotone), plus a repeat
            dense.append(prev + (v - prev) * j / (m + 1))
        dense.append(v)
        if m % 2:
            dense.append(v)
        keep.append(len(dense) - 1)
        prev = v
    S = stop_operator(x, rs)
    Sd = stop_operator(np.array(dense), rs)
    assert np.array_equal(S, Sd[:, keep])


@settings(max_examples=60, deadline=None)
@given(series, thresholds, st.lists(st.floats(0, 1), min_size=2, max_size=30), st.floats(0.01, 5.0))
def test_return_point_memory_nested_loops(history, rs, inner, width):
    """After ascending from m0 to M0, any excursion inside [m0, M0] (nested loops) that returns to M0 restores
    the state exactly (wiping-out property)."""
    m0 = history[-1]
    M0 = m0 + width
    # nested loops: alternately shrinking maxima / minima inside [m0, M0]
    lo, hi, path = m0, M0, []
    for j, u in enumerate(inner):
        if j % 2 == 0:
            lo = lo + u * (hi - lo)
            path.append(lo)
        else:
            hi = hi - u * (hi - lo)
            path.append(hi)
    x = np.array(history + [M0] + path + [M0])
    S = stop_operator(x, rs)
    i_first = len(history)
    np.testing.assert_allclose(S[:, -1], S[:, i_first], rtol=0, atol=1e-12)


def test_bank_thresholds_eq6_and_batch_equals_streaming():
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(size=5000)) * 1e-3
    bank = StopOperatorBank(100).fit(x)
    amax = np.max(np.abs(x))
    np.testing.assert_array_equal(bank.thresholds_, np.arange(1, 101) / 101 * amax)
    S = bank.transform(x)
    assert S.shape == (5000, 100)
    bank.reset()
    S2 = np.array([bank.step(v) for v in x])
    assert np.array_equal(S, S2)
    # state snapshot / restore continues identically
    bank.reset()
    for v in x[:2500]:
        bank.step(v)
    snap = bank.get_state()
    a = np.array([bank.step(v) for v in x[2500:]])
    bank.set_state(snap)
    b = np.array([bank.step(v) for v in x[2500:]])
    assert np.array_equal(a, b) and np.array_equal(a, S[2500:])
    # batch from a given state
    assert np.array_equal(bank.transform(x[2500:], initial_state=snap), S[2500:])


def test_block_boundaries_long_signal():
    """Signals longer than the scan block (2048) are exact across block boundaries."""
    rng = np.random.default_rng(2)
    x = np.cumsum(rng.normal(size=7000))
    r = 3.0
    np.testing.assert_allclose(stop_operator(x, r), stop_recursion(x, r), atol=1e-9, rtol=0)


def test_bad_input():
    with pytest.raises(ValueError, match="x contains NaN"):
        stop_operator([0.0, np.nan], 1.0)
    with pytest.raises(ValueError, match="r"):
        stop_operator([0.0, 1.0], -1.0)
    with pytest.raises(ValueError, match="n_operators"):
        StopOperatorBank(0).fit([1.0, 2.0])
    with pytest.raises(ValueError, match="identically zero"):
        StopOperatorBank(3).fit(np.zeros(5))
    with pytest.raises(ValueError, match="empty"):
        StopOperatorBank(3).fit(np.zeros(0))
    with pytest.raises(RuntimeError, match="not fitted"):
        StopOperatorBank(3).transform([1.0])


@settings(max_examples=40, deadline=None)
@given(st.lists(finite, min_size=1, max_size=1200), st.integers(1, 30))
def test_batch_equals_streaming_property(x, n):
    """Any signal (also longer than one scan block) and any bank size: batch bits == streaming bits."""
    x = np.array(x)
    if not np.any(x):
        x = x + 1.0
    bank = StopOperatorBank(n).fit(x)
    S = bank.transform(x)
    bank.reset()
    assert np.array_equal(S, np.array([bank.step(v) for v in x]))
    assert np.all(np.abs(S) <= bank.thresholds_)
