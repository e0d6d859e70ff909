"""Master semantics against exact numpy references of the same discrete loops (Python slaves only)."""
import math
import time

import numpy as np
import pytest

from lsffc_cosim.cosim.linear import DiscreteLinearSlave, linear_loop_reference as reference
from lsffc_cosim.cosim.master import Master
from lsffc_cosim.cosim.results import read_results_csv
from lsffc_cosim.cosim.slave import Slave
from lsffc_cosim.errors import InputError, RunError

H = 1e-3


PLANT = ([[0.95, 0.04], [-0.3, 0.85]], [[0.0], [0.1]], [[1.0, 0.0]], [[0.0]])
CTRL = ([[1.0]], [[H, -H]], [[30.0]], [[8.0, -8.0]])  # PI on e = r - y, direct feedthrough
CONN = [("plant.y0", "ctrl.u1"), ("ctrl.y0", "plant.u0")]


def make(systems, order=None):
    order = order or list(systems)
    return {c: DiscreteLinearSlave(c, *systems[c]) for c in order}


@pytest.mark.parametrize("algorithm", ["sampled-data", "jacobi"])
@pytest.mark.parametrize("order", [("plant", "ctrl"), ("ctrl", "plant")])
def test_closed_loop_equals_exact_reference(algorithm, order):
    systems = {"plant": PLANT, "ctrl": CTRL}
    n = 1500
    r = np.sin(2 * np.pi * 3 * H * np.arange(n + 1)) + 0.3
    m = Master(make(systems, order), CONN, H, algorithm=algorithm)
    res = m.run(n * H, inputs={"ctrl.u0": r}, record=["plant.y0", "ctrl.y0", "plant.u0"])
    ref = reference(systems, CONN, {"ctrl.u0": r}, n, algorithm)
    assert np.allclose(res.time, H * np.arange(n + 1), rtol=0, atol=1e-15)
    for name in ("plant.y0", "ctrl.y0", "plant.u0"):
        assert np.max(np.abs(res[name] - ref[name])) <= 1e-12, name
    assert np.max(np.abs(ref["plant.y0"])) > 0.1  # the loop actually moves


def test_gauss_seidel_and_jacobi_differ_by_the_feedthrough_lag():
    systems = {"plant": PLANT, "ctrl": CTRL}
    r = np.ones(301)
    a = Master(make(systems), CONN, H).run(0.3, inputs={"ctrl.u0": r}, record=["plant.y0"])
    b = Master(make(systems), CONN, H, algorithm="jacobi").run(0.3, inputs={"ctrl.u0": r}, record=["plant.y0"])
    assert np.max(np.abs(a["plant.y0"] - b["plant.y0"])) > 1e-4


def test_chain_of_feedthrough_is_ordered_from_the_graph():
    # src (state output) -> g1 (static gain) -> g2 (static gain) -> integrator; listed in the worst order
    systems = {"integ": ([[1.0]], [[H]], [[1.0]], [[0.0]]),
               "g2": ([[0.0]], [[0.0]], [[0.0]], [[3.0]]),
               "g1": ([[0.0]], [[0.0]], [[0.0]], [[2.0]])}
    conn = [("g1.y0", "g2.u0"), ("g2.y0", "integ.u0")]
    n = 200
    r = np.cos(np.arange(n + 1) * H * 20)
    res = Master(make(systems), conn, H).run(n * H, inputs={"g1.u0": r}, record=["integ.y0", "g2.y0"])
    ref = reference(systems, conn, {"g1.u0": r}, n, "sampled-data")
    assert np.max(np.abs(res["integ.y0"] - ref["integ.y0"])) <= 1e-12
    assert np.max(np.abs(res["g2.y0"] - 6 * r)) <= 1e-12


def test_algebraic_loop_is_refused_with_its_path_and_can_be_iterated():
    # y1 = a (r + y2), y2 = b y1 (both static): y1 = a r / (1 - a b)
    a, b = 0.5, -0.8
    systems = {"p": ([[0.0]], [[0.0, 0.0]], [[0.0]], [[a, a]]), "q": ([[0.0]], [[0.0]], [[0.0]], [[b]])}
    conn = [("p.y0", "q.u0"), ("q.y0", "p.u1")]
    with pytest.raises(InputError, match=r"algebraic loop: .*p\.y0 -> q\.u0 -> q\.y0 -> p\.u1 -> p\.y0"):
        Master(make(systems), conn, H)
    m = Master(make(systems), conn, H, loops="iterate", loop_tolerance=1e-15)
    r = np.linspace(0, 1, 11)
    res = m.run(10 * H, inputs={"p.u0": r}, record=["p.y0", "q.y0"])
    assert np.max(np.abs(res["p.y0"] - a * r / (1 - a * b))) <= 1e-13
    assert res.stats["loop_iterations_max"] > 2
    # jacobi has no algebraic loop: it lags instead
    Master(make(systems), conn, H, algorithm="jacobi")


class Counter(Slave):
    """Output = number of steps taken (state output); records the step sizes it saw."""
    inputs = {"u": 0.0}
    outputs = {"k": 0.0, "u_seen": 0.0}

    def _setup(self, t0):
        self.n, self.hs = 0, []

    def _outputs(self):
        self.values["k"] = float(self.n)

    def _do_step(self, t, h):
        self.n += 1
        self.hs.append(round(h / H))
        self.values["u_seen"] = self.values["u"]


def test_multirate_steps_and_holds():
    slow, fast = Counter("slow"), Counter("fast")
    m = Master({"slow": slow, "fast": fast}, [("slow.k", "fast.u")], H, rates={"slow": 4})
    res = m.run(10 * H, record=["slow.k", "fast.u"])
    assert slow.hs == [4, 4, 2]  # the last step is cut at stop
    assert fast.hs == [1] * 10
    # slow publishes at the end of its step, so the fast one sees 0,0,0,0,1,1,1,1,2,2,3
    assert res["fast.u"].tolist() == [0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 3]


def test_polynomial_extrapolation_recovers_a_ramp_across_a_slow_hold():
    # slow integrator of a constant -> a ramp sampled every 5 steps; order-1 extrapolation is exact for a ramp
    systems = {"ramp": ([[1.0]], [[5 * H]], [[1.0]], [[0.0]]), "gain": ([[0.0]], [[0.0]], [[0.0]], [[1.0]])}
    conn = [("ramp.y0", "gain.u0")]
    n = 40
    held = Master(make(systems), conn, H, rates={"ramp": 5}).run(
        n * H, inputs={"ramp.u0": np.ones(n + 1)}, record=["gain.y0"])
    ex = Master(make(systems), conn, H, rates={"ramp": 5}, extrapolation=1).run(
        n * H, inputs={"ramp.u0": np.ones(n + 1)}, record=["gain.y0"])
    t = H * np.arange(n + 1)
    assert np.max(np.abs(held["gain.y0"] - t)) > 3 * H  # the hold lags
    late = t >= 10 * H  # once two slow samples exist
    assert np.max(np.abs(ex["gain.y0"][late] - t[late])) <= 1e-12


def test_divergence_guard_names_variable_and_time(tmp_path):
    systems = {"u": ([[1.5]], [[0.0]], [[1.0]], [[0.0]])}
    s = DiscreteLinearSlave("u", *systems["u"], x0=[1.0])
    with pytest.raises(RunError, match=r"diverged at t=.*u\.y0 = inf"):
        Master({"u": s}, [], H).run(3.0, record=["u.y0"], writer=tmp_path / "r.csv")
    back = read_results_csv(tmp_path / "r.csv")
    assert len(back) > 1000 and np.all(np.isfinite(back["u.y0"]))
    s = DiscreteLinearSlave("u", *systems["u"], x0=[1.0])
    with pytest.raises(RunError, match=r"u\.y0 left its bounds \[-10, 10\]"):
        Master({"u": s}, [], H, bounds={"u.y0": (-10, 10)}).run(1.0, record=["u.y0"])


class Exploding(Slave):
    inputs = {"u": 0.0}
    outputs = {"y": 0.0}

    def _do_step(self, t, h):
        if t >= 0.0205:
            raise ValueError("sensor unplugged")
        self.values["y"] = t


def test_native_failure_names_component_and_time_and_keeps_rows(tmp_path):
    path = tmp_path / "r.csv"
    with pytest.raises(RunError, match=r"component 'boom' failed at t=0\.021 s: ValueError: sensor unplugged"):
        Master({"boom": Exploding("boom")}, [], H, chunk=7).run(1.0, record=["boom.y"], writer=path)
    back = read_results_csv(path)
    assert back.time[-1] == pytest.approx(0.021) and len(back) == 22
    assert np.allclose(back["boom.y"][1:], back.time[:-1], atol=1e-15)


def test_csv_stream_equals_results(tmp_path):
    systems = {"plant": PLANT, "ctrl": CTRL}
    r = np.sin(np.arange(501) * 0.01)
    res = Master(make(systems), CONN, H, chunk=64).run(0.5, inputs={"ctrl.u0": r}, writer=tmp_path / "o.csv")
    back = read_results_csv(tmp_path / "o.csv")
    assert back.names == res.names
    assert np.array_equal(back.data, res.data) and np.array_equal(back.time, res.time)


def test_realtime_pacing_takes_wall_time_and_reports_overruns():
    systems = {"plant": PLANT, "ctrl": CTRL}
    t0 = time.perf_counter()
    res = Master(make(systems), CONN, 2e-3, realtime=1.0).run(0.1, inputs={"ctrl.u0": lambda t: 1.0 + 0 * t})
    assert time.perf_counter() - t0 >= 0.1
    assert res.stats["realtime_factor"] == 1.0

    class Slow(Slave):
        inputs = {}
        outputs = {"y": 0.0}

        def _do_step(self, t, h):
            time.sleep(0.004)  # a component slower than the 2 ms it has per step

    res = Master({"s": Slow("s")}, [], 2e-3, realtime=1.0).run(0.04)
    assert res.stats["overruns"] >= 15 and res.stats["max_lateness_s"] > 0.02


def test_bad_configurations_are_refused_before_running():
    systems = {"plant": PLANT, "ctrl": CTRL}
    with pytest.raises(InputError, match="unknown component 'ctr'"):
        Master(make(systems), [("plant.y0", "ctr.u1")], H)
    with pytest.raises(InputError, match=r"'plant' has no output 'u0' \('u0' is an input\)"):
        Master(make(systems), [("plant.u0", "ctrl.u1")], H)
    with pytest.raises(InputError, match="already driven"):
        Master(make(systems), CONN + [("ctrl.y0", "ctrl.u1")], H)
    m = Master(make(systems), CONN, H)
    with pytest.raises(InputError, match="already connected"):
        m.run(0.01, inputs={"plant.u0": np.zeros(11)})
    with pytest.raises(InputError, match="no variable 'zz'"):
        m.run(0.01, record=["plant.zz"])
    with pytest.raises(InputError, match="need 11"):
        m.run(0.01, inputs={"ctrl.u0": np.zeros(5)})
    with pytest.raises(InputError, match="whole number of steps"):
        m.run(0.0105)


def test_callable_inputs_sampled_at_communication_points():
    g = DiscreteLinearSlave("g", [[0.0]], [[0.0]], [[0.0]], [[1.0]])
    res = Master({"g": g}, [], H).run(0.01, inputs={"g.u0": lambda t: math.sin(40 * t)}, record=["g.y0"])
    assert np.allclose(res["g.y0"], np.sin(40 * res.time), rtol=0, atol=1e-15)


def test_failure_keeps_the_rows_in_memory_too():
    with pytest.raises(RunError) as info:
        Master({"boom": Exploding("boom")}, [], H, chunk=5).run(1.0, record=["boom.y"])
    part = info.value.results
    assert len(part) == 22 and part.time[-1] == pytest.approx(0.021)
    assert np.allclose(part["boom.y"][1:], part.time[:-1], atol=1e-15)
