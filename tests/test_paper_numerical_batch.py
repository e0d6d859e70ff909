"""The numerical study's batch feed-forward (command computed up front, played into the plant through the master)
equals the streaming `FeedForwardController` slave stepped by the master, open loop and with the P loop; and the
closed-loop (P loop) runs equal the loop written out by hand."""
import warnings

import numpy as np
import pytest

from lsffc_cosim.control.feedforward import FeedForwardController, planned_command
from lsffc_cosim.learning.inverse import InverseHysteresisModel
from lsffc_cosim.paper.numerical import Runner

DT = 1e-3


def _record(n=1500, amp=0.02, seed=0):
    t = DT * np.arange(n)
    x = amp * np.sin(2.0 * t) * (0.3 + 0.7 * t / t[-1]) + 0.002 * np.sin(13.0 * t + seed)
    v = np.gradient(x, DT) + 3.0 * x          # any smooth map: the test is batch vs streaming, not accuracy
    return t, x, v


@pytest.fixture(scope="module")
def models():
    t, x, v = _record()
    rbf = InverseHysteresisModel(n_operators=8, kernel="rbf", tune=False, gamma=50.0, sigma2=5.0,
                                 max_train_samples=400, random_state=0).fit(x, v, DT)
    lin = InverseHysteresisModel(n_operators=8, kernel="linear", lags=3, tune=False, gamma=1e3).fit(x, v, DT)
    return {"rbf": rbf, "linear": lin}


@pytest.mark.parametrize("kind", ["rbf", "linear"])
def test_planned_command_is_the_streaming_controller_bit_for_bit(models, kind):
    model = models[kind]
    t, x, _ = _record(n=900, amp=0.03, seed=1)           # larger: leaves the training range twice
    ctl = FeedForwardController(model, name="ff")
    notes = []
    ctl.on_warning = notes.append
    ctl.setup(0.0)
    u_stream = np.empty(t.size)
    for k in range(t.size):
        ctl.set(["x_des"], [x[k]])
        u_stream[k] = ctl.get(["u"])[0]
        ctl.step(t[k], DT)
    u, planned_notes = planned_command(model, x, DT, t=t, name="ff")
    np.testing.assert_array_equal(u, u_stream)
    assert planned_notes == notes and len(notes) >= 1
    # clamp and output limits as the controller applies them
    ctl = FeedForwardController(model, name="ff", parameters={"clamp": True, "u_min": -0.05, "u_max": 0.04})
    ctl.on_warning = lambda m: None
    ctl.setup(0.0)
    for k in range(t.size):
        ctl.set(["x_des"], [x[k]])
        u_stream[k] = ctl.get(["u"])[0]
        ctl.step(t[k], DT)
    u, _ = planned_command(model, x, DT, t=t, clamp=True, u_min=-0.05, u_max=0.04, name="ff")
    np.testing.assert_array_equal(u, u_stream)


@pytest.fixture(scope="module")
def fmu():
    from lsffc_cosim.plant.build import build_actuator_fmu

    return build_actuator_fmu("sharghi2020", fmi=2, variant="linear")


@pytest.mark.parametrize("kp", [None, 1000.0])
def test_batch_runs_equal_streaming_runs_through_the_master(models, fmu, kp):
    t, x, _ = _record(n=1200, amp=0.01, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        x_s, u_s, n_s = Runner(fmu, DT, streaming=True).feedforward(models["rbf"], t, x, kp=kp)
        x_b, u_b, n_b = Runner(fmu, DT).feedforward(models["rbf"], t, x, kp=kp)
        x_e, u_e, _ = Runner(fmu, DT, exact=True).feedforward(models["rbf"], t, x, kp=kp)
    assert n_s == n_b
    np.testing.assert_allclose(u_b, u_s, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(x_b, x_s, rtol=1e-12, atol=1e-15 * np.max(np.abs(x_s)))
    assert np.max(np.abs(x_b)) > 1e-4                    # the plant moved
    # row by row: the streaming run bit for bit (master fast path and Python loop alike)
    np.testing.assert_array_equal(u_e, u_s)
    np.testing.assert_array_equal(x_e, x_s)


def test_p_loop_is_the_proportional_loop_written_out(fmu):
    """x[k+1] = plant(x[k], u[k]) with u[k] = kp (r[k] - x[k]): the same plant FMU stepped by hand."""
    from lsffc_cosim.cosim.fmu_slave import FMUSlave

    t, r, _ = _record(n=800, amp=0.01, seed=3)
    kp = 1000.0
    x_run, u_run = Runner(fmu, DT).p_loop(t, r, kp)
    plant = FMUSlave(fmu, "plant", parameters={"inner_loop": False})
    plant.setup(0.0)
    x = np.empty(t.size)
    for k in range(t.size):
        x[k] = plant.get(["x"])[0]
        plant.set(["u_valve"], [kp * (r[k] - x[k])])
        plant.step(t[k], DT)
    plant.close()
    np.testing.assert_allclose(x_run, x, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(u_run, kp * (r - x), rtol=1e-12, atol=1e-12)


def test_closed_loop_feedforward_batch_equals_streaming(models, fmu):
    """r = model(x_des) into u = kp (r - x): batch reference vs the controller slave wired to the loop's x_t."""
    t, x, _ = _record(n=1000, amp=0.01, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        x_s, r_s, n_s = Runner(fmu, DT, streaming=True).feedforward_on_closed_loop(models["linear"], t, x, 1000.0)
        x_b, r_b, n_b = Runner(fmu, DT).feedforward_on_closed_loop(models["linear"], t, x, 1000.0)
    assert n_s == n_b
    np.testing.assert_allclose(r_b, r_s, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(x_b, x_s, rtol=1e-12, atol=1e-15 * np.max(np.abs(x_s)))
    # and the loop really ran on r: the P loop alone on the same r gives the same x
    np.testing.assert_array_equal(Runner(fmu, DT).p_loop(t, r_b, 1000.0)[0], x_b)
