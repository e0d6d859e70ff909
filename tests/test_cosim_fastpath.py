"""The compiled fast path gives the Python path's results bit for bit, and fails the same way."""

import numpy as np
import pytest

from lsffc_cosim.cosim.fmu_slave import FMUSlave
from lsffc_cosim.cosim.linear import DiscreteLinearSlave
from lsffc_cosim.cosim.master import Master
from lsffc_cosim.cosim.results import read_results_csv
from lsffc_cosim.errors import InputError, RunError

from dlti_systems import CONN, CTRL, H

REC = ["plant.y0", "ctrl.y0", "ctrl.u0"]


def run(dlti_fmus, fast, params=None, **kw):
    slaves = {c: FMUSlave(p, c, (params or {}).get(c)) for c, p in dlti_fmus.items()}
    stop = kw.pop("stop", 2.0)
    writer = kw.pop("writer", None)
    return Master(slaves, CONN, H, fastpath=fast, **kw).run(stop, record=REC, writer=writer)


@pytest.mark.parametrize("kw", [{}, {"algorithm": "jacobi"}, {"rates": {"ctrl": 3}},
                                {"bounds": {"plant.y0": (-5.0, 5.0)}}])
def test_fast_path_is_bit_identical(dlti_fmus, kw):
    a = run(dlti_fmus, False, **kw)
    b = run(dlti_fmus, True, **kw)
    assert b.stats["fastpath"] and not a.stats["fastpath"]
    assert np.array_equal(a.data, b.data) and np.array_equal(a.time, b.time)
    assert np.ptp(a["plant.y0"]) > 0.05


def test_fast_path_failure_matches_python_path(dlti_fmus, tmp_path):
    params = {"plant": {"fail_time": 0.5, "fail_status": 3}}
    msgs = []
    for fast in (False, True):
        out = tmp_path / f"r{fast}.csv"
        with pytest.raises(RunError) as info:
            run(dlti_fmus, fast, params, writer=out)
        msgs.append(str(info.value))
        back = read_results_csv(out)
        assert back.time[-1] == pytest.approx(0.5) and len(back) == 501
    assert msgs[0] == msgs[1] and "component 'plant' failed at t=0.5 s" in msgs[0] and "fmi2Error" in msgs[0]


def test_fast_path_divergence_guard(dlti_fmus):
    # Jacobi with this gain is unstable: both paths stop at the same step with the same message
    msgs = []
    for fast in (False, True):
        with pytest.raises(RunError, match="diverged") as info:
            run(dlti_fmus, fast, stop=20.0, algorithm="jacobi", params={"ctrl": {"C_0_0": 400.0, "D_0_0": 40.0,
                                                                            "D_0_1": -40.0}})
        msgs.append(str(info.value))
    assert msgs[0] == msgs[1]


def test_fast_path_refused_or_skipped_for_python_slaves(dlti_fmus):
    slaves = {c: FMUSlave(p, c) for c, p in dlti_fmus.items()}
    slaves["ctrl"] = DiscreteLinearSlave("ctrl", *CTRL)
    msg = r"fast path not possible: component 'ctrl' is a Python slave \(DiscreteLinearSlave\) without a C form"
    with pytest.raises(InputError, match=msg):
        Master(slaves, CONN, H, fastpath=True).run(0.1)
    res = Master(slaves, CONN, H, fastpath="auto").run(0.1)
    assert res.stats["fastpath"] is False


def test_fast_path_actuator_with_native_pidf_fmu_equals_python_path_and_native_pidf(tmp_path):
    from lsffc_cosim.control import fmu_native
    from lsffc_cosim.control.pidf import PIDF
    from lsffc_cosim.plant import build

    gains = {"kp": 40.0, "ki": 300.0, "kd": 0.05, "tf": 0.005}
    plant = build.build_actuator_fmu("sharghi2020")
    pidf = fmu_native.build_pidf_native_fmu(gains, tmp_path / "pidf.fmu")
    conn = [("plant.x", "ctrl.x"), ("ctrl.u", "plant.u_valve")]
    xr = 0.01 * np.sin(2 * np.pi * 1.5 * H * np.arange(1001))

    def go(ctrl, fast):
        s = {"plant": FMUSlave(plant, "plant", {"inner_loop": False}), "ctrl": ctrl}
        return Master(s, conn, H, fastpath=fast).run(1.0, inputs={"ctrl.x_ref": xr}, record=["plant.x", "ctrl.u"])

    py = go(FMUSlave(pidf, "ctrl"), False)
    fast = go(FMUSlave(pidf, "ctrl"), True)
    native = go(PIDF("ctrl", gains), False)
    assert fast.stats["fastpath"] and np.array_equal(py.data, fast.data)
    # the FMI 3.0 build of the same controller, through the FMI 3 calls of the Python path
    pidf3 = fmu_native.build_pidf_native_fmu(gains, tmp_path / "pidf3.fmu", fmi=3)
    assert np.array_equal(go(FMUSlave(pidf3, "ctrl"), False).data, py.data)
    # the C PIDF and the Python PIDF implement the same difference equations
    assert np.max(np.abs(native["plant.x"] - py["plant.x"])) <= 1e-9 * np.max(np.abs(py["plant.x"]))
    assert np.max(np.abs(py["plant.x"])) > 1e-3


@pytest.mark.parametrize("scheme", ["sampled-data", "gauss-seidel", "jacobi"])
def test_fast_path_drives_fmi3_fmus_and_c_forms_bit_identically(scheme):
    """The FMI 3.0 actuator behind a D/A converter (a Python slave with a C form), in a loop with a PI+lead."""
    from lsffc_cosim.control.converters import Converter
    from lsffc_cosim.control.vrths_sample import PILeadController
    from lsffc_cosim.plant.build import build_actuator_fmu

    fmu = build_actuator_fmu("benchmark2020", fmi=3)
    h = 1 / 4096
    n = 4096
    r = 2e-3 * np.sin(2 * np.pi * 2 * h * np.arange(n + 1))
    out = []
    for fast in (False, True):
        slaves = {"ctrl": PILeadController("ctrl", parameters={"dt": h}), "dac": Converter("dac"),
                  "plant": FMUSlave(fmu, "plant", {"inner_loop": True})}
        assert slaves["plant"].fmi == 3
        conns = [("ctrl.u", "dac.in"), ("dac.out", "plant.x_ref"), ("plant.x", "ctrl.x_m")]
        res = Master(slaves, conns, h, algorithm=scheme, fastpath=fast).run(
            n * h, inputs={"ctrl.x_t": r}, record=["plant.x", "dac.out", "ctrl.x_m"])
        assert res.stats["fastpath"] is fast
        out.append(res)
    assert np.array_equal(out[0].data, out[1].data)
    assert np.ptp(out[0]["plant.x"]) > 1e-3


class _InterruptAfterFirstWrite:
    """A CSV writer hit by Ctrl-C just after its first chunk reached the file (the signal lands between the
    write and the loop's row count)."""

    def __init__(self, path):
        from lsffc_cosim.cosim.results import CSVWriter

        self.inner, self.calls = CSVWriter(path), 0

    rows = property(lambda self: self.inner.rows)

    def begin(self, names):
        self.inner.begin(names)

    def write(self, t, rows):
        self.inner.write(t, rows)
        self.calls += 1
        if self.calls == 1:
            raise KeyboardInterrupt

    def close(self):
        self.inner.close()


@pytest.mark.slow
def test_fast_path_interrupt_after_a_write_keeps_each_row_once(dlti_fmus, tmp_path):
    out = tmp_path / "r.csv"
    writer = _InterruptAfterFirstWrite(out)
    with pytest.raises(KeyboardInterrupt):
        run(dlti_fmus, True, stop=200.0, writer=writer)
    writer.close()
    back = read_results_csv(out)
    assert len(back) == writer.inner.rows > 0
    assert np.all(np.diff(back.time) > 0)        # no chunk written twice
