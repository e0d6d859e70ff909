"""Structure loading, partitioning and the integrators against exact solutions and scipy."""
import json

import numpy as np
import pytest
import scipy.signal

from lsffc_cosim.errors import InputError
from lsffc_cosim.hybrid.integrators import INTEGRATORS, make_integrator, transition_matrices
from lsffc_cosim.hybrid.model import load_structure
from lsffc_cosim.hybrid.partition import Specimen, partition
from lsffc_cosim.hybrid.structure import StructureSlave, simulate_structure


def sdof_step_exact(t, m, c, k, f):
    wn = np.sqrt(k / m)
    z = c / (2 * np.sqrt(k * m))
    wd = wn * np.sqrt(1 - z * z)
    return f / k * (1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z / np.sqrt(1 - z * z) * np.sin(wd * t)))


def run(integ, f, steps):
    out = []
    for _ in range(steps):
        integ.step(f)
        out.append(integ.u.copy())
    return np.array(out)


def test_builtin_cases_have_benchmark_frequencies():
    assert np.allclose(load_structure("case1").natural_frequencies_hz(), [3.61, 16.00, 38.09], atol=0.01)
    assert np.allclose(load_structure("case2").natural_frequencies_hz(), [3.44, 15.25, 36.31], atol=0.01)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_sdof_step_response_converges_to_exact(integrator):
    m, k = 2.0, 2.0 * (2 * np.pi * 3.0) ** 2
    c = 2 * 0.05 * np.sqrt(k * m)
    errs = []
    for dt in (2e-3, 1e-3):
        integ = make_integrator(integrator, [[m]], [[c]], [[k]], dt)
        integ.initialize(f0=[1.0])  # the step load acts from t = 0+: start from its initial acceleration
        n = int(round(0.5 / dt))
        u = run(integ, [1.0], n)[:, 0]
        t = dt * np.arange(1, n + 1)
        errs.append(np.max(np.abs(u - sdof_step_exact(t, m, c, k, 1.0))) / (1.0 / k))
    if integrator == "exact":
        assert errs[1] < 1e-10
    elif integrator == "cr":
        # CR's recurrence has the trapezoidal rule's poles, but its explicit start from (u0, v0, a0) carries an
        # O(dt) phase offset (u1 uses dt^2 alpha a0, not dt^2 a0 / 2): first-order convergence of the response
        assert errs[1] < 2e-2
        assert 1.8 < errs[0] / errs[1] < 2.2
    else:
        assert errs[1] < 2e-2
        assert 3.0 < errs[0] / errs[1] < 5.0  # second order


def test_cr_has_the_poles_of_the_trapezoidal_rule():
    m, k, dt = 1.0, (2 * np.pi * 40.0) ** 2, 1 / 1000
    integ = make_integrator("cr", [[m]], [[0.0]], [[k]], dt)
    Phi, _ = transition_matrices(integ)
    lam = np.linalg.eigvals(Phi)
    lam = lam[np.abs(lam) > 1e-12]
    W = k * dt * dt / 4
    trap = np.roots([1 + W, -2 * (1 - W), 1 + W])
    assert np.allclose(np.sort_complex(lam), np.sort_complex(trap), atol=1e-12)


def test_alpha_os_with_alpha_zero_is_the_trapezoidal_rule():
    s = load_structure("case1")
    dt = 1e-3
    integ = make_integrator("alpha-os", s.M, s.C, s.K, dt, alpha=0.0)
    rng = np.random.default_rng(1)
    F = rng.standard_normal((50, 3)) * 1e3
    # implicit Newmark beta=1/4, gamma=1/2 written independently in effective-stiffness form
    Keff = s.K + 2 / dt * s.C + 4 / dt ** 2 * s.M
    u = v = a = np.zeros(3)
    for f in F:
        integ.step(f)
        rhs = f + s.M @ (4 / dt ** 2 * u + 4 / dt * v + a) + s.C @ (2 / dt * u + v)
        u1 = np.linalg.solve(Keff, rhs)
        v1 = 2 / dt * (u1 - u) - v
        a = 4 / dt ** 2 * (u1 - u) - 4 / dt * v - a
        u, v = u1, v1
        assert np.allclose(integ.u, u, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_three_dof_against_scipy_zoh(integrator):
    s = load_structure("case1")
    dt = 1 / 4096
    n = 4096
    t = np.arange(n) * dt
    ag = 2.0 * np.sin(2 * np.pi * 3.0 * t) * np.minimum(t / 0.2, 1)
    Minv = np.linalg.inv(s.M)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-Minv @ s.K, -Minv @ s.C]])
    B = np.vstack([np.zeros((3, 1)), -np.ones((3, 1))])
    sysd = scipy.signal.cont2discrete((A, B, np.hstack([np.eye(3), np.zeros((3, 3))]), np.zeros((3, 1))), dt, "zoh")
    _, y, _ = scipy.signal.dlsim(sysd, ag, t=t)
    x = simulate_structure("case1", ag, dt, integrator=integrator, specimen=None)
    err = np.max(np.abs(x.T - y)) / np.max(np.abs(y))
    # the step schemes apply the held load as F_{n+1}, half a sample later than a ZOH: omega dt / 2 = 2.3e-3 here
    assert err < (1e-9 if integrator == "exact" else 3e-3), err


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_transition_matrix_reproduces_stepping(integrator):
    s = load_structure("case2")
    integ = make_integrator(integrator, s.M, s.C, s.K, 1 / 4096, K0_extra=np.diag([1e6, 0, 0]))
    Phi, Gamma = transition_matrices(integ)
    rng = np.random.default_rng(0)
    st = integ.state_vector()
    for _ in range(20):
        f = rng.standard_normal(3)
        integ.step(f)
        st = Phi @ st + Gamma @ f
    assert np.allclose(integ.state_vector(), st, rtol=1e-10, atol=1e-14)


def test_partition_matches_benchmark_and_validates():
    p = partition("case1")
    assert p.KN[0, 0] == pytest.approx(load_structure("case1").K[0, 0] - 1.19e6)
    assert p.CE[0, 0] == pytest.approx(114.2, abs=0.1)
    assert np.allclose(p.MN + p.ME, p.full.M)
    with pytest.raises(InputError, match="m_e"):
        partition("case1", Specimen(m_e=2000.0))
    with pytest.raises(InputError, match="dof"):
        partition("case1", Specimen(dof=5))


def test_load_structure_rejects_bad_files(tmp_path):
    f = tmp_path / "s.json"
    f.write_text(json.dumps({"M": [[1, 0], [0, 1]], "K": [[2, -1], [-1, 2]]}))
    with pytest.raises(InputError, match="'C'"):
        load_structure(f)
    f.write_text(json.dumps({"M": [[1, 0], [0, -1]], "K": [[2, -1], [-1, 2]], "C": [[0, 0], [0, 0]]}))
    with pytest.raises(InputError, match="M is not positive definite"):
        load_structure(f)
    with pytest.raises(FileNotFoundError, match="case9"):
        load_structure("case9")


@pytest.mark.parametrize("integrator", ["exact", "cr", "alpha-os"])
def test_partitioned_slave_with_ideal_specimen_reproduces_full_structure(integrator):
    """Numerical part + an ideal physical specimen (force from its exact dynamics) == the whole structure."""
    spec = Specimen()
    dt = 1 / 4096
    n = 2 * 4096
    t = np.arange(n) * dt
    ag = 1.5 * np.sin(2 * np.pi * 2.0 * t) * np.minimum(t / 0.3, 1)
    ref = simulate_structure("case1", ag, dt, specimen=None)
    sl = StructureSlave(structure="case1", specimen=spec, integrator=integrator, dt=dt)
    sl.setup(0.0)
    x_prev = v_prev = 0.0
    xs = np.empty((3, n))
    for k in range(n):
        x = sl.get(["x_t"])[0]
        xs[:, k] = sl.get(["x1", "x2", "x3"])
        v = (x - x_prev) / dt
        a = (v - v_prev) / dt
        sl.set(["ag", "f_e"], [ag[k], spec.k_e * x + spec.c_e * v + spec.m_e * a])
        sl.step(k * dt, dt)
        x_prev, v_prev = x, v
    err = np.std(xs - ref, axis=1) / np.std(ref, axis=1)
    assert np.all(err < 0.01), err


def test_slave_state_roundtrip_is_bit_identical():
    sl = StructureSlave(integrator="alpha-os")
    sl.setup(0.0)
    for k in range(10):
        sl.set(["ag", "f_e"], [1.0, 10.0 * k])
        sl.step(k / 4096, 1 / 4096)
    st = sl.get_state()
    outs = []
    for rep in range(2):
        sl.set_state(st)
        for k in range(10, 20):
            sl.set(["ag", "f_e"], [np.sin(k), 5.0])
            sl.step(k / 4096, 1 / 4096)
        outs.append(sl.get(["x1", "x2", "x3"]))
    assert outs[0] == outs[1]


def test_unknown_integrator_is_named():
    with pytest.raises(InputError, match="rk4"):
        StructureSlave(integrator="rk4")


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_casadi_structure_fmu_equals_the_native_slave(integrator):
    from lsffc_cosim.cosim.fmu_slave import FMUSlave
    from lsffc_cosim.hybrid.structure_fmu import build_structure_fmu

    fmu = FMUSlave(build_structure_fmu("case2", integrator=integrator), "s")
    nat = StructureSlave("n", "case2", integrator=integrator)
    rng = np.random.default_rng(2)
    fmu.setup(0.0)
    nat.setup(0.0)
    dt = 1 / 4096
    try:
        for k in range(500):
            u = [float(rng.standard_normal()), float(1e3 * rng.standard_normal())]
            fmu.set(["ag", "f_e"], u)
            nat.set(["ag", "f_e"], u)
            fmu.step(k * dt, dt)
            nat.step(k * dt, dt)
        a, b = fmu.get(["x_t", "x1", "x2", "x3"]), nat.get(["x_t", "x1", "x2", "x3"])
        assert np.allclose(a, b, rtol=1e-9, atol=1e-15)
    finally:
        fmu.close()


def test_registry_builds_the_structure_slave():
    from lsffc_cosim.cosim.registry import make_slave

    s = make_slave("structure", "st", {"structure": "case2", "integrator": "alpha-os", "alpha": -0.1})
    assert isinstance(s, StructureSlave) and s.integrator == "alpha-os"
    with pytest.raises(InputError, match="bogus"):
        make_slave("structure", "st", {"bogus": 1})
