"""Excitations (records, formats, signals), J1-J9 on hand-computed cases, converters and sensors."""
import numpy as np
import pytest
import scipy.io

from lsffc_cosim.errors import InputError
from lsffc_cosim.hybrid.criteria import delay_ms, evaluate
from lsffc_cosim.hybrid.excitation import G, band_limited_noise, chirp, load_record, sine
from lsffc_cosim.hybrid.physical import Converter, Sensors, convert


def test_builtin_records_match_the_benchmark():
    el, kb = load_record("elcentro"), load_record("kobe")
    assert el.t[1] - el.t[0] == pytest.approx(0.02) and el.pga == pytest.approx(3.135, abs=1e-3)
    assert kb.t[1] - kb.t[0] == pytest.approx(0.01) and kb.pga == pytest.approx(6.330, abs=1e-3)
    assert np.all(el.ag[el.t < 4.9] == 0)  # 5 s of zeros before the record
    assert load_record("elcentro", scale=0.4).pga == pytest.approx(0.4 * el.pga)


def test_formats_agree(tmp_path):
    t = np.arange(6) * 0.01
    a = np.array([0.0, 0.1, -0.2, 0.3, 0.0, -0.1])
    (tmp_path / "r.csv").write_text("time_s,acc\n" + "\n".join(f"{x},{y}" for x, y in zip(t, a)))
    scipy.io.savemat(tmp_path / "r.mat", {"acc": np.vstack([t, a])})
    at2 = "PEER\nquake\nACCELERATION TIME SERIES IN UNITS OF G\nNPTS=    6, DT=   .0100 SEC\n"
    at2 += "  ".join(f"{v / G:.10E}" for v in a[:4]) + "\n" + "  ".join(f"{v / G:.10E}" for v in a[4:]) + "\n"
    (tmp_path / "r.AT2").write_text(at2)
    for name in ("r.csv", "r.mat", "r.AT2"):
        gm = load_record(tmp_path / name)
        assert np.allclose(gm.t, t) and np.allclose(gm.ag, a, atol=1e-9), name
    gm = load_record(tmp_path / "r.csv")
    assert np.allclose(gm.sample(200.0)[:3], [0.0, 0.05, 0.1])


def test_bad_records_name_the_problem(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("0,1\n1,2\n")
    with pytest.raises(InputError, match="header"):
        load_record(f)
    f.write_text("t,a\n0,1\n0.1,x\n")
    with pytest.raises(InputError, match=r"line 3 \(data row 2\), column 'a': 'x' is not a number"):
        load_record(f)
    f.write_text("t,a\n0,1\n0.1,2\n0.1,3\n")
    with pytest.raises(InputError, match=r"not strictly increasing at line 4 \(data row 3\)"):
        load_record(f)
    with pytest.raises(FileNotFoundError, match="nosuch"):
        load_record("nosuch")
    (tmp_path / "r.txt").write_text("1")
    with pytest.raises(InputError, match="format"):
        load_record(tmp_path / "r.txt")


def test_signals():
    fs = 1000.0
    x = chirp(1.0, 1.0, 20.0, 10.0, fs)
    # instantaneous frequency from zero crossings near the end ~ f1
    zc = np.flatnonzero(np.diff(np.signbit(x[-200:])))
    assert len(zc) / (2 * 0.2) == pytest.approx(20.0, rel=0.15)
    n = band_limited_noise(0.002, 0.5, 20.0, 30.0, fs, seed=3)
    assert np.sqrt(np.mean(n ** 2)) == pytest.approx(0.002)
    spec = np.abs(np.fft.rfft(n)) ** 2
    f = np.fft.rfftfreq(n.size, 1 / fs)
    assert spec[(f > 21)].sum() < 1e-20 * spec.sum() and spec[f < 0.49].sum() < 1e-20 * spec.sum()
    assert np.array_equal(n, band_limited_noise(0.002, 0.5, 20.0, 30.0, fs, seed=3))
    assert not np.array_equal(n, band_limited_noise(0.002, 0.5, 20.0, 30.0, fs, seed=4))
    s = sine(2.0, 1.0, 1.0, fs)
    assert s.size == 1001 and s[250] == pytest.approx(2.0)


def test_j1_finds_a_known_delay():
    dt = 1e-3
    t = np.arange(5000) * dt
    x_t = np.sin(2 * np.pi * 1.3 * t) + 0.3 * np.sin(2 * np.pi * 4.1 * t)
    for lag in (0, 3, 17):
        x_m = np.concatenate([np.zeros(lag), x_t[: x_t.size - lag]])
        assert delay_ms(x_m, x_t, dt) == pytest.approx(lag * dt * 1000)


def test_j1_matches_a_direct_pearson_search():
    rng = np.random.default_rng(5)
    x_t = np.cumsum(rng.standard_normal(3000))
    x_m = np.roll(x_t, 11) + 0.5 * rng.standard_normal(3000)
    corr = [np.corrcoef(x_m[j:], x_t[: 3000 - j])[0, 1] for j in range(50)]
    assert delay_ms(x_m, x_t, 0.001) == pytest.approx(np.argmax(corr) * 1.0)


def test_j2_to_j9_hand_cases():
    n = 1000
    t = np.arange(n) / 100.0
    x_t = np.sin(t)
    ref = np.vstack([np.sin(t), 2 * np.sin(t), 3 * np.sin(t)])
    x_m = 1.1 * x_t                                    # 10 % amplitude error
    num = ref * np.array([[1.0], [0.95], [1.2]])       # floor 2: -5 %, floor 3: +20 %
    J = evaluate(x_m, x_t, ref, num, 0.01)
    assert J["J1"] == 0.0
    for key, val in (("J2", 10), ("J3", 10), ("J4", 10), ("J5", 10), ("J6", 5), ("J7", 20), ("J8", 5), ("J9", 20)):
        assert J[key] == pytest.approx(val, rel=1e-9), key
    # std-based, not rms: a constant offset does not count in J2 but does in J3
    J = evaluate(x_t + 0.5, x_t, ref, num, 0.01)
    assert J["J2"] == pytest.approx(0.0, abs=1e-9) and J["J3"] == pytest.approx(50.0)


def test_evaluate_rejects_unstable_runs():
    x = np.ones(100)
    with pytest.raises(InputError, match="unstable"):
        evaluate(np.full(100, np.nan), x, np.ones((3, 100)), np.ones((3, 100)), 0.01)


def test_converter_quantizes_and_saturates():
    q = 2.0 ** -18
    # saturated at the 3.8 limit, then rounded to the nearest LSB: 3.8 * 2**18 = 996147.2 -> 996147 LSB
    assert convert(5.0) == 996147 * q
    assert convert(-5.0) == -convert(5.0)
    assert convert(1.3 * q) == q and convert(1.6 * q) == 2 * q
    c = Converter("dac")
    c.setup(0.0)
    c.set(["in"], [0.7 * q])
    assert c.get(["out"]) == [q]


def test_sensors_delay_noise_and_reproducibility():
    def run(seed, delay=1, n=4000):
        s = Sensors("daq", parameters={"seed": seed, "force_delay": delay})
        s.setup(0.0)
        xm, fe = [], []
        for k in range(n):
            s.set(["x", "force", "x_t"], [1e-3, float(k), 0.0])
            xm.append(s.get(["x_m"])[0])
            fe.append(s.get(["f_e"])[0])
            s.step(k / 4096, 1 / 4096)
        return np.array(xm), np.array(fe)

    xm, fe = run(1)
    assert np.std(xm - 1e-3) == pytest.approx(1.6e-5, rel=0.05)
    # f_e at sample k is force[k-1] + noise
    assert np.std(fe[1:] - np.arange(len(fe) - 1)) == pytest.approx(2.18, rel=0.05)
    assert abs(np.mean(fe[1:] - np.arange(len(fe) - 1))) < 0.2
    xm2, fe2 = run(1)
    assert np.array_equal(xm, xm2) and np.array_equal(fe, fe2)
    assert not np.array_equal(xm, run(2)[0])
    with pytest.raises(InputError, match="force_delay"):
        s = Sensors("daq", parameters={"force_delay": -1})
        s.setup(0.0)
