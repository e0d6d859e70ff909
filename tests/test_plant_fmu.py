"""Actuator FMU (FMI 2.0 CS) against the exact zero-order-hold solution of the same linear equations."""
import numpy as np
import pytest
import scipy.linalg as sl
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from lsffc_cosim.plant.build import build_actuator_fmu
from lsffc_cosim.plant.model import closed_loop_formula, linear_state_space


@pytest.fixture(scope="module", params=["benchmark2020", "sharghi2020", "hifij"])
def fmu(request, tmp_path_factory):
    path = build_actuator_fmu(request.param)
    md = read_model_description(str(path))
    return request.param, path, md, extract(str(path), str(tmp_path_factory.mktemp("fmu")))


def _slave(md, unzip, **start):
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="plant")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    for k, v in start.items():
        if isinstance(v, bool):
            s.setBoolean([vr[k]], [v])
        else:
            s.setReal([vr[k]], [v])
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, vr


def _zoh(A, B, h):
    n, m = B.shape
    M = sl.expm(np.block([[A, B], [np.zeros((m, n + m))]]) * h)
    return M[:n, :n], M[:n, n:]


def test_validates(fmu):
    assert validate_fmu(str(fmu[1])) == []


@pytest.mark.parametrize("variant", ["linear", "nonlinear"])
def test_fmi3_validates(variant):
    assert validate_fmu(str(build_actuator_fmu("benchmark2020", fmi=3, variant=variant))) == []
    assert validate_fmu(str(build_actuator_fmu("hifij", fmi=2, variant=variant))) == []


@pytest.mark.parametrize("h", [1e-3, 1 / 4096])
@pytest.mark.parametrize("signal", ["step", "chirp"])
@pytest.mark.parametrize("exact", [True, False], ids=["expm", "rk4"])
def test_cs_matches_exact_zoh(fmu, h, signal, exact):
    """Both one-step maps of the linear FMU: the in-FMU matrix exponential and the RK4 substeps."""
    name, _, md, unzip = fmu
    inner = name != "sharghi2020"
    col, amp = (0, 0.01) if inner else (1, 1.0)
    t = np.arange(0.0, 1.0, h)
    u = amp * (np.ones_like(t) if signal == "step" else np.sin(2 * np.pi * (0.1 * t + (20 - 0.1) / 2 * t**2)))
    s, vr = _slave(md, unzip, cs_exact_zoh=exact)
    inp = vr[["x_ref", "u_valve"][col]]
    outs = [vr[n] for n in ("x", "xdot", "force", "p_load", "spool")]
    y = np.empty((len(t), 5))
    for k, tk in enumerate(t):
        s.setReal([inp], [u[k]])
        y[k] = s.getReal(outs)
        s.doStep(tk, h)
    s.terminate()
    s.freeInstance()
    A, B, C, D = linear_state_space(name, inner)
    P, G = _zoh(A, B[:, [col]], h)
    x = np.zeros(A.shape[0])
    ye = np.empty_like(y)
    for k in range(len(t)):
        ye[k] = C @ x + D[:, col] * u[k]
        x = P @ x + G[:, 0] * u[k]
    err = np.max(np.abs(y - ye), axis=0) / np.max(np.abs(ye), axis=0)
    assert np.all(err < 1e-6), err


def benchmark_tf(s):
    """The vRTHS benchmark's nominal transfer system from its published lumped coefficients (not our params)."""
    gain, a1b0, a2, beta1, beta2, a3 = 1.0261, 2.1283e13, 4.2297e6, 425.0, 9.9976e4, 3.3
    m_e, k_e = 29.13, 1.19e6
    c_e = 2 * 0.0097 * np.sqrt(k_e * m_e)
    return gain * a1b0 / ((s**2 + beta1 * s + beta2) * ((s + a3) * (m_e * s**2 + c_e * s + k_e) + a2 * s) + a1b0)


def test_closed_form_helper_matches_published_coefficients():
    s = 2j * np.pi * np.array([0.5, 1, 5, 10, 20, 50])
    assert np.allclose(closed_loop_formula("benchmark2020", s), benchmark_tf(s), rtol=1e-12)


def test_benchmark_frequency_response():
    """Steady-state sine response of the FMU vs the benchmark's closed-form transfer function."""
    path = build_actuator_fmu("benchmark2020")
    md = read_model_description(str(path))
    unzip = extract(str(path))
    h = 1 / 4096
    for f in (1.0, 5.0, 10.0, 20.0):
        s, vr = _slave(md, unzip)
        # settle 1.5 s (slowest pole 48 1/s decays by e^-72), then fit one integer number of periods
        n_settle, n_fit = int(1.5 / h), int(round(np.ceil(0.5 * f) / f / h))
        t = np.arange(n_settle + n_fit) * h
        y = np.empty(len(t))
        for k, tk in enumerate(t):
            s.setReal([vr["x_ref"]], [np.sin(2 * np.pi * f * tk)])
            s.doStep(tk, h)
            y[k] = s.getReal([vr["x"]])[0]
        s.freeInstance()
        tt, yy = t[n_settle:] + h, y[n_settle:]
        w = 2 * np.pi * f
        a, b = np.linalg.lstsq(np.column_stack([np.sin(w * tt), np.cos(w * tt)]), yy, rcond=None)[0]
        H_fmu = a + 1j * b  # a sin + b cos = Im((a + jb) e^{jwt})
        # the held input's fundamental is the sine times the ZOH response (1 - e^{-jwh})/(jwh)
        zoh = (1 - np.exp(-1j * w * h)) / (1j * w * h)
        H = benchmark_tf(1j * w) * zoh
        assert abs(H_fmu / H - 1) < 1e-3, (f, H_fmu, H)


@pytest.mark.parametrize("fmi", [2, 3])
def test_model_exchange_matches_exact_solution(fmi):
    """ME through fmpy's CVode: a held x_ref step is a constant input, so the exact solution is expm-based."""
    from fmpy import simulate_fmu

    path = build_actuator_fmu("benchmark2020", fmi=fmi)
    sig = np.array([(0.0, 0.01), (1.0, 0.01)], dtype=[("time", float), ("x_ref", float)])
    r = simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=0.3, output_interval=1e-3, input=sig,
                     output=["x", "force"], solver="CVode", relative_tolerance=1e-10)
    A, B, C, D = linear_state_space("benchmark2020", True)
    P, G = _zoh(A, B[:, [0]], 1e-3)
    x, ref = np.zeros(5), [0.0]
    for _ in range(len(r) - 1):
        x = P @ x + G[:, 0] * 0.01
        ref.append(C[0] @ x)
    assert np.max(np.abs(r["x"] - ref)) < 1e-6 * 0.01


def test_model_structure_dependencies_match_the_jacobians():
    """Outputs/derivatives list exactly the states and inputs their Jacobian rows touch (inner loop on or off)."""
    path = build_actuator_fmu("benchmark2020")
    md = read_model_description(str(path))
    states = [v.name for v in md.modelVariables if v.name.startswith("state_")]
    knowns = states + ["x_ref", "u_valve"]
    pattern = None
    for inner in (True, False):
        A, B, C, D = linear_state_space("benchmark2020", inner)
        nz = (np.hstack([np.vstack([A, C]), np.vstack([B, D])]) != 0)
        pattern = nz if pattern is None else pattern | nz
    expect = {}
    for i, n in enumerate([f"der({s})" for s in states] + ["x", "xdot", "force", "p_load", "spool"]):
        expect[n] = {knowns[j] for j in np.flatnonzero(pattern[i])}
    got = {u.variable.name: {d.name for d in u.dependencies} for u in md.derivatives + md.outputs}
    assert got == expect
    assert all(not ({"x_ref", "u_valve"} & got[o]) for o in ("x", "xdot", "force", "p_load", "spool"))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_physical_parameter_is_tunable_by_name(seed):
    """Scale every parameter by a random factor, set them by name in the C host, compare with the exact ZOH
    solution of `linear_state_space` for the same values: checks name -> value reference -> CasADi order."""
    from lsffc_cosim.fmi.chost import run_fmu
    from lsffc_cosim.plant.model import PHYSICAL
    from lsffc_cosim.plant.params import load_params

    rng = np.random.default_rng(seed)
    p = dict(load_params("benchmark2020"))
    for k in PHYSICAL:
        p[k] *= rng.uniform(0.7, 1.4)
    inner = bool(seed % 2 == 0)
    p["inner_loop"] = float(inner)
    A, B, C, D = linear_state_space(p, inner)
    col = 0 if inner else 1
    h, n = 1e-3, 300
    u = 0.002 * np.sin(2 * np.pi * 3 * np.arange(n) * h)
    res = run_fmu(build_actuator_fmu("benchmark2020"), {["x_ref", "u_valve"][col]: u}, ["x", "force", "spool"],
                  h=h, parameters={**{k: p[k] for k in PHYSICAL}, "inner_loop": inner})
    P, G = _zoh(A, B[:, [col]], h)
    x, ref = np.zeros(5), []
    for uk in u:
        x = P @ x + G[:, 0] * uk
        ref.append(C[[0, 2, 4]] @ x)
    ref = np.array(ref)
    assert np.all(np.max(np.abs(res.y - ref), axis=0) < 1e-9 * np.max(np.abs(ref), axis=0))
