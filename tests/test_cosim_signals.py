"""Built-in signals (as functions and as slaves), CSV tables, the slave registry, interruption handling."""
import json
import math

import numpy as np
import pytest

from lsffc_cosim.cosim import registry
from lsffc_cosim.cosim.master import Master
from lsffc_cosim.cosim.results import read_results_csv
from lsffc_cosim.cosim.runner import run_scenario
from lsffc_cosim.cosim.scenario import load_scenario
from lsffc_cosim.cosim.signals import SineSignal, load_table_csv, make_signal
from lsffc_cosim.cosim.slave import Slave
from lsffc_cosim.errors import InputError

T = np.linspace(0, 2, 2001)


def test_signals_match_their_formulas():
    assert np.allclose(make_signal("sine", amplitude=2, frequency=3, phase=0.5, offset=1)(T),
                       1 + 2 * np.sin(2 * np.pi * 3 * T + 0.5), rtol=0, atol=1e-14)
    st = make_signal("step", amplitude=2, t_step=0.5, offset=-1)(T)
    assert np.all(st[T < 0.5] == -1) and np.all(st[T >= 0.5] == 1)
    assert np.allclose(make_signal("ramp", slope=3, t_start=1)(T), 3 * np.maximum(T - 1, 0), atol=1e-15)
    ch = make_signal("chirp", amplitude=1, f0=1, f1=5, duration=1)(T)
    # instantaneous frequency f0 + (f1 - f0) t / duration: phase 2 pi (t + 2 t^2) on [0, 1], zero after
    assert np.allclose(ch[T <= 1], np.sin(2 * np.pi * (T[T <= 1] + 2 * T[T <= 1] ** 2)), atol=1e-12)
    assert np.all(ch[T > 1] == 0)
    lg = make_signal("chirp", amplitude=1, f0=1, f1=4, duration=2, method="logarithmic")
    k = 4 ** 0.5
    assert lg(1.0) == pytest.approx(math.sin(2 * math.pi * (k - 1) / math.log(k)), abs=1e-12)
    sq = make_signal("square", amplitude=1, frequency=1)(np.array([0.1, 0.6]))
    assert sq.tolist() == [1.0, -1.0]
    tb = make_signal("table", time=[0, 1, 1.5], value=[5, 6, 7])
    assert tb(np.array([-1, 0, 0.999, 1, 1.2, 1.5, 9])).tolist() == [5, 5, 5, 6, 6, 7, 7]
    assert isinstance(make_signal("constant", value=2)(0.3), float)


@pytest.mark.parametrize("kind,params,msg", [
    ("sinus", {}, "unknown signal 'sinus'"),
    ("sine", {"amplitude": 1}, "needs parameter 'frequency'"),
    ("sine", {"amplitude": 1, "frequency": "x"}, "'frequency' must be a finite number"),
    ("sine", {"amplitude": 1, "frequency": 1, "freq": 2}, "has no parameter 'freq'"),
    ("table", {"time": [0, 0], "value": [1, 2]}, "strictly increasing"),
    ("chirp", {"amplitude": 1, "f0": 0, "f1": 2, "duration": 1, "method": "logarithmic"}, "0 < f0"),
])
def test_bad_signal_parameters_are_named(kind, params, msg):
    with pytest.raises(InputError, match=msg):
        make_signal(kind, **params)


def test_csv_table_errors_name_file_and_row(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("time,x\n0,1\n0.5,abc\n")
    with pytest.raises(InputError, match=r"x\.csv: line 3 \(data row 2\), column 'x': 'abc' is not a number"):
        load_table_csv(p)
    p.write_text("time,x\n0,1\n0,2\n")
    with pytest.raises(InputError, match=r"line 3 \(data row 2\): time 0\.0 is not after"):
        load_table_csv(p)
    p.write_text("time,x\n0,1\n0.5,2\n")
    assert load_table_csv(p)(np.array([0.2, 0.7])).tolist() == [1, 2]


def test_signal_slave_drives_a_component():
    from lsffc_cosim.cosim.linear import DiscreteLinearSlave

    src = SineSignal("src", {"amplitude": 1.0, "frequency": 2.0})
    g = DiscreteLinearSlave("g", [[0.0]], [[0.0]], [[0.0]], [[3.0]])
    res = Master({"g": g, "src": src}, [("src.y", "g.u0")], 1e-3).run(0.5, record=["g.y0"])
    assert np.allclose(res["g.y0"], 3 * np.sin(2 * np.pi * 2 * res.time), atol=1e-14)


def test_registry_names_and_unknown_names():
    assert registry.BUILTIN_SLAVES["pidf"] == "lsffc_cosim.control.pidf:PIDF"
    for name in ("pidf", "lssvm-feedforward", "pi-lead", "poly-extrapolation", "structure", "sine", "chirp"):
        assert name in registry.BUILTIN_SLAVES
    s = registry.make_slave("sine", "s", {"amplitude": 1.0, "frequency": 1.0})
    assert "y" in s.outputs
    with pytest.raises(InputError, match="unknown slave 'pid'; built-in slaves: .*pidf"):
        registry.make_slave("pid", "c")
    from lsffc_cosim.control import pidf
    assert isinstance(registry.make_slave("pidf", "c", {"kp": 2.0}), pidf.PIDF)


class Interrupt(Slave):
    inputs = {}
    outputs = {"y": 0.0}

    def _do_step(self, t, h):
        if t >= 0.05:
            raise KeyboardInterrupt
        self.values["y"] = t + h


def test_ctrl_c_keeps_rows_and_closes(tmp_path, monkeypatch):
    from lsffc_cosim.cosim import registry as reg

    monkeypatch.setitem(reg.BUILTIN_SLAVES, "interrupt-test", f"{__name__}:Interrupt")
    scn = tmp_path / "s.toml"
    scn.write_text('[simulation]\nstep = 0.001\nstop = 1.0\n[components.a]\nslave = "interrupt-test"\n'
                   '[record]\nvariables = ["a.y"]\n')
    with pytest.raises(KeyboardInterrupt):
        run_scenario(load_scenario(scn), tmp_path / "out", progress=False)
    res = read_results_csv(tmp_path / "out" / "results.csv")
    assert res.time[-1] == pytest.approx(0.05) and np.allclose(res["a.y"], res.time)
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["status"] == "interrupted"
