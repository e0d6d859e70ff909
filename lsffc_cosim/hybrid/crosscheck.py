"""An independent numpy/scipy rebuild of the vRTHS benchmark loop, used ONLY as the cross-check reference.

Tests and benchmarks compare the co-simulation scenarios (structure slave + rig slaves + controller + plant FMU
through the master, `hybrid.run`) against this plain loop. It shares nothing with them but the J1-J9 definitions:
the plant is the benchmark's transfer function written from its lumped coefficients (not the CasADi actuator
model), the substructure and the plant are discretised with scipy's ZOH, the controllers with scipy's bilinear
transform, and the noise comes from its own generator.

Timing per sample k (the same as the scenario's): x_t[k] and the plant output x[k] come from the states at k;
x_m = A/D(x + n); the controller maps (A/D(x_t), x_m) to u, D/A(u) drives the plant over [k, k+1]; the structure
steps with ag[k] and the force measured one sample earlier.
"""
from __future__ import annotations

import numpy as np
import scipy.signal

from .criteria import evaluate
from .excitation import load_record
from .model import load_structure

NOMINAL = {"gain": 1.0261, "a1b0": 2.1283e13, "a2": 4.2297e6, "beta1": 425.0, "beta2": 9.9976e4, "a3": 3.3,
           "m_e": 29.13, "k_e": 1.19e6, "zeta_e": 0.0097}
SIGMAS = {"beta1": 3.3, "beta2": 3.3e3, "a3": 1.3, "k_e": 5e4}


def plant_tf(p=None):
    """u -> [x, F] of the benchmark transfer system (e = gain u - x; valve; actuator with CSI; specimen)."""
    p = dict(NOMINAL, **(p or {}))
    c_e = 2 * p["zeta_e"] * np.sqrt(p["k_e"] * p["m_e"])
    spec = np.array([p["m_e"], c_e, p["k_e"]])
    valve = np.array([1.0, p["beta1"], p["beta2"]])
    inner = np.polyadd(np.polymul(spec, [1.0, p["a3"]]), [p["a2"], 0.0])
    den = np.polyadd(np.polymul(valve, inner), [p["a1b0"]])
    num_x = np.array([p["gain"] * p["a1b0"]])
    num_f = p["gain"] * p["a1b0"] * spec
    return num_x, num_f, den


def _plant_ss(dt, p=None):
    num_x, num_f, den = plant_tf(p)
    n = den.size
    num = np.vstack([np.pad(num_x, (n - num_x.size, 0)), np.pad(num_f, (n - num_f.size, 0))])
    import warnings

    with warnings.catch_warnings():   # the numerator's tiny leading coefficients are exact zeros, not noise
        warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
        A, B, C, D = scipy.signal.tf2ss(num, den)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), dt, method="zoh")
    return Ad, Bd[:, 0], Cd, Dd[:, 0]


def _q(x, quantum=2.0 ** -18, limit=3.8):
    return quantum * np.floor(min(max(x, -limit), limit) / quantum + 0.5)


def run_loop(structure="case1", record="elcentro", scale=0.4, controller="sample", fs=4096.0, duration=None,
             plant=None, noise=True, seed=0, tau=0.024, order=3):
    """Returns ``{"J": ..., "stable": bool, "x_m", "x_t", "x_ref", "x_num"}`` (arrays at fs)."""
    dt = 1.0 / fs
    s = load_structure(structure)
    gm = load_record(record, scale)
    ag = gm.sample(fs, duration)
    N = ag.size
    n = s.n_dof
    # numerical substructure: DOF 0 holds the nominal specimen
    m_e, k_e, z_e = NOMINAL["m_e"], NOMINAL["k_e"], NOMINAL["zeta_e"]
    E = np.zeros((n, n))
    E[0, 0] = 1.0
    MN, KN, CN = s.M - m_e * E, s.K - k_e * E, s.C - 2 * z_e * np.sqrt(k_e * m_e) * E
    Mi = np.linalg.inv(MN)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ KN, -Mi @ CN]])
    B = np.vstack([np.zeros((n, 2)), np.column_stack([-Mi @ s.M @ np.ones(n), -Mi[:, 0]])])
    Az, Bz, _, _, _ = scipy.signal.cont2discrete((A, B, np.eye(2 * n), np.zeros((2 * n, 2))), dt, "zoh")
    # reference: the full structure under the same sampled record
    Mf = np.linalg.inv(s.M)
    Ar = np.block([[np.zeros((n, n)), np.eye(n)], [-Mf @ s.K, -Mf @ s.C]])
    Br = np.vstack([np.zeros((n, 1)), -np.ones((n, 1))])
    sysr = scipy.signal.cont2discrete((Ar, Br, np.hstack([np.eye(n), np.zeros((n, n))]), np.zeros((n, 1))), dt, "zoh")
    _, x_ref, _ = scipy.signal.dlsim(sysr, ag)
    x_ref = x_ref.T

    Ap, Bp, Cp, _ = _plant_ss(dt, plant)
    lead = scipy.signal.cont2discrete(([50.831633602736, 8570.397339444286], [1, 8570.397339444286]), dt, "bilinear")
    pi = scipy.signal.cont2discrete(([2.0, 95.0], [1, 0]), dt, "bilinear")
    lb, la = lead[0].ravel(), lead[1]
    pb, pa = pi[0].ravel(), pi[1]
    w_poly = None
    if controller == "poly":
        xx = tau / dt
        nodes = -np.arange(order + 1)
        w_poly = np.array([np.prod([(xx - nodes[j]) / (nodes[i] - nodes[j]) for j in range(order + 1) if j != i])
                           for i in range(order + 1)])
    rng = np.random.default_rng(seed)
    sx = 1.6e-5 if noise else 0.0
    sf = np.sqrt(1.16e-3 * 4096) if noise else 0.0

    xp = np.zeros(Ap.shape[0])
    z = np.zeros(2 * n)
    hist = np.zeros(4)
    lx = ly = px = py = 0.0
    fe_prev = 0.0
    x_m = np.empty(N)
    x_t = np.empty(N)
    x_num = np.empty((n, N))
    stable = True
    for k in range(N):
        x_num[:, k] = z[:n]
        xt = z[0]
        x_t[k] = xt
        y = Cp @ xp
        nx, nf = (rng.standard_normal(2) * (sx, sf)) if noise else (0.0, 0.0)
        xm = _q(y[0] + nx)
        x_m[k] = xm
        xtq = _q(xt)
        if controller == "sample":
            yl = (lb[0] * xtq + lb[1] * lx - la[1] * ly) / la[0]
            e = _q(_q(yl) - xm)
            u = (pb[0] * e + pb[1] * px - pa[1] * py) / pa[0]
            lx, ly, px, py = xtq, yl, e, u
        elif controller == "poly":
            hist = np.roll(hist, 1)
            hist[0] = xtq
            u = float(w_poly @ hist[: order + 1])
        elif controller == "none":
            u = xtq
        else:
            raise ValueError(f"crosscheck knows controllers none, sample, poly; not {controller!r}")
        xp = Ap @ xp + Bp * _q(u)
        z = Az @ z + Bz @ np.array([ag[k], fe_prev])
        fe_prev = y[1] + nf
        if not np.isfinite(z[0]) or abs(z[0]) > 1.0:
            stable = False
            break
    out = {"stable": stable}
    if stable:
        out["J"] = evaluate(x_m, x_t, x_ref, x_num, dt)
        out.update(x_m=x_m, x_t=x_t, x_ref=x_ref, x_num=x_num)
    return out
