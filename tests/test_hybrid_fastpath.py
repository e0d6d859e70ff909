"""The whole vRTHS loop on the compiled fast path: bit-identical to the Python path for the same seed, under
every controller, with the native or the FMU structure, nominal or perturbed; refused with the reason otherwise."""
import json

import numpy as np
import pytest

from lsffc_cosim.cli.main import main
from lsffc_cosim.errors import InputError
from lsffc_cosim.hybrid.feedforward import train_feedforward
from lsffc_cosim.hybrid.physical import Sensors
from lsffc_cosim.hybrid.rig import perturbation
from lsffc_cosim.hybrid.scenario import HybridSetup, simulate


@pytest.fixture(scope="module")
def model():
    return train_feedforward(duration=15.0, model_params={"tune": False, "gamma": 1e5}, cache=False)


def both(**kw):
    a = simulate(HybridSetup(**kw))
    b = simulate(HybridSetup(fastpath=True, **kw))
    assert b.fastpath and not a.fastpath
    return a, b


def assert_identical(a, b):
    assert a.stable == b.stable
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k]), k
    for J, K in ((a.J, b.J), (a.J_actuator, b.J_actuator)):
        assert (J is None) == (K is None)
        if J is not None:
            assert J.keys() == K.keys()
            assert np.array_equal([J[k] for k in J], [K[k] for k in J], equal_nan=True)


@pytest.mark.parametrize("controller", ["none", "sample", "poly", "lssvm", "lssvm+fb"])
def test_fast_path_is_bit_identical(controller, model):
    a, b = both(controller=controller, duration=8.0, feedforward=model)
    assert_identical(a, b)
    if a.stable:
        assert np.isfinite(a.J["J2"])
    if a.stable:
        assert np.ptp(a.signals["x_m"]) > 1e-3  # the loop moves


def test_fast_path_is_bit_identical_with_spaced_poly_nodes():
    # the compiled poly_extrap is the slave's FIR (zeros between the nodes), so any spacing runs compiled
    a, b = both(controller="poly", duration=8.0, poly_tau=0.024, poly_spacing=2)
    assert_identical(a, b)
    assert a.stable and np.ptp(a.signals["x_m"]) > 1e-3


@pytest.mark.slow
def test_fast_path_with_the_structure_fmu_perturbed_plant_and_other_seed():
    p = perturbation(np.random.default_rng([3, 1]))
    a, b = both(controller="sample", duration=8.0, structure_fmu=True, perturbation=p, seed=12345)
    assert_identical(a, b)
    c = simulate(HybridSetup(controller="sample", duration=4.0, fastpath=True, perturbation=p, seed=12346))
    assert not np.array_equal(c.signals["x_m"], b.signals["x_m"])  # the seed matters (the noise is not frozen)


def test_divergence_guard_stops_both_paths_at_the_same_step():
    # a bound at half the reference peak: the guard of structure.x_t trips during the strong motion
    a, b = both(controller="sample", duration=8.0, divergence_factor=0.5)
    assert not a.stable and not b.stable
    assert a.message == b.message and "structure.x_t left its bounds" in a.message


def test_a_python_controller_is_refused_with_the_reason(model):
    with pytest.raises(InputError, match=r"fast path not possible: component 'ff' is a Python slave "
                                         r"\(FeedForwardController\) without a C form"):
        simulate(HybridSetup(controller="lssvm", duration=1.0, feedforward=model, feedforward_backend="slave",
                             fastpath=True))


def test_noise_ahead_is_the_stream_the_steps_draw():
    s = Sensors("daq", parameters={"seed": 5})
    s.setup(0.0)
    s.NOISE_BLOCK = 64  # several blocks in a short run
    ahead = s.noise_ahead(300)
    drawn = []
    for k in range(300):
        s.step(k * 1e-3, 1e-3)
        drawn.append((s._nx, s._nf))
    assert np.array_equal(ahead, np.array(drawn))


@pytest.mark.slow
def test_cli_fastpath_reports_the_path_and_gives_the_same_J(tmp_path, capsys):
    out = {}
    for fast in (False, True):
        d = tmp_path / f"fast{fast}"
        args = ["hybrid", "--controller", "sample", "--duration", "8", "--out", str(d), "--quiet"]
        assert main(args + (["--fastpath"] if fast else [])) == 0
        out[fast] = json.loads((d / "summary.json").read_text())
    assert out[True]["fastpath"] is True and out[False]["fastpath"] is False
    assert out[True]["J"] == out[False]["J"]


def test_cli_fastpath_says_why_it_cannot(tmp_path, capsys):
    rc = main(["hybrid", "--controller", "lsffc_cosim.control.pidf:PIDF", "--duration", "2", "--fastpath",
               "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "--fastpath not possible: component 'ctrl' is a Python slave (PIDF)" in err
