"""The vRTHS benchmark's sample controller (PI + phase lead, Tustin) and polynomial-extrapolation delay compensation.

Sample controller (Silva et al. 2020, the vRTHS benchmark's MATLAB/Simulink sample controller):
x_t -> A/D -> G_T (phase lead) -> D/A -> y_p; e = y_p - x_m -> A/D -> PI -> D/A -> u, with PI C(s) = 2 + 95/s and
G_T(s) = (50.831633602736 s + 8570.397339444286) / (s + 8570.397339444286), both discretised with Tustin.
The A/D on x_t, x_m and the D/A on u belong to the rig (`hybrid.physical`); the converter between the lead and the
PI sits inside this slave (``quantize=1``, `converters.convert`). Nothing here imports `lsffc_cosim.hybrid`, so a
Python FMU of these slaves runs in a host that has only the bundled sources.

Polynomial extrapolation (Horiuchi): the command is the n-th order Lagrange polynomial through the last n+1 targets
evaluated tau ahead (n = 1..3), the same polynomial as OpenFresco's predictP1..3. ``spacing`` = m puts the nodes m
samples apart (the targets at k, k-m, ..., k-n m; m = 1: consecutive samples, as OpenFresco at its own step): at
4096 Hz and tau = 24 ms the weights of consecutive nodes are ~3e4, so the A/D quantum of x_t (3.8 um) reaches the
command as millimetres of broadband noise, which a plant with flow saturation or a dead band rectifies; nodes m
samples apart shrink the weights by about m^n.
"""
from __future__ import annotations

import numpy as np

from ..cosim.slave import Slave
from ..errors import InputError
from .converters import ADC_LIMIT, ADC_QUANTUM, convert

LEAD_B1 = 50.831633602736
LEAD_B0 = 8570.397339444286
LEAD_A0 = 8570.397339444286


def tustin_first_order(b1: float, b0: float, a1: float, a0: float, dt: float) -> tuple[float, float, float]:
    """(b1 s + b0)/(a1 s + a0) with s = (2/dt)(z - 1)/(z + 1): returns (c0, c1, d1) of
    y[k] = c0 x[k] + c1 x[k-1] - d1 y[k-1]."""
    K = 2.0 / dt
    n0, n1 = b1 * K + b0, b0 - b1 * K
    d0, d1 = a1 * K + a0, a0 - a1 * K
    if d0 == 0:
        raise InputError("Tustin: the transfer function's denominator vanishes at s = 2/dt")
    return n0 / d0, n1 / d0, d1 / d0


class PILeadController(Slave):
    """Inputs ``x_t`` (target), ``x_m`` (measured); output ``u`` (command, m). Parameters ``kp``, ``ki``,
    lead ``lead_b1, lead_b0, lead_a0`` (G_T = (b1 s + b0)/(s + a0)), ``dt``, ``quantize`` (0/1), ``quantum``,
    ``limit``."""

    inputs = {"x_t": 0.0, "x_m": 0.0}
    outputs = {"u": 0.0, "y_p": 0.0}
    parameters = {"kp": 2.0, "ki": 95.0, "lead_b1": LEAD_B1, "lead_b0": LEAD_B0, "lead_a0": LEAD_A0,
                  "dt": 1.0 / 4096.0, "quantize": 1, "quantum": ADC_QUANTUM, "limit": ADC_LIMIT}
    feedthrough = {"u": {"x_t", "x_m"}, "y_p": {"x_t"}}

    def _setup(self, t0):
        v = self.values
        if not v["dt"] > 0:
            raise InputError(f"{self.name}: dt must be > 0, got {v['dt']}")
        self._lead = tustin_first_order(v["lead_b1"], v["lead_b0"], 1.0, v["lead_a0"], v["dt"])
        self._pi = tustin_first_order(v["kp"], v["ki"], 1.0, 0.0, v["dt"])
        self._q = (v["quantum"], v["limit"]) if v["quantize"] else (0.0, 0.0)
        # filter memories: lead input/output, PI input/output at the previous sample
        self._mem = [0.0, 0.0, 0.0, 0.0]
        self._cur = [0.0, 0.0, 0.0, 0.0]
        self._dt = v["dt"]

    def _outputs(self):
        v = self.values
        xl, yl, xe, ye = self._mem
        c0, c1, d1 = self._lead
        x_t = v["x_t"]
        y_lead = c0 * x_t + c1 * xl - d1 * yl
        q, lim = self._q
        y_p = convert(y_lead, q, lim)
        e = convert(y_p - v["x_m"], q, lim)
        p0, p1, e1 = self._pi
        u = p0 * e + p1 * xe - e1 * ye
        self._cur[0], self._cur[1], self._cur[2], self._cur[3] = x_t, y_lead, e, u
        v["y_p"] = y_p
        v["u"] = u

    def _do_step(self, t, h):
        if abs(h - self._dt) > 1e-12 * self._dt:
            from ..errors import RunError
            raise RunError(f"{self.name}: discretised for dt = {self._dt} s but stepped with {h} s")
        self._mem[:] = self._cur

    def _get_internal(self):
        return (list(self._mem), list(self._cur))

    c_kind = "pi_lead"

    def c_form_check(self, step: float) -> str | None:
        dt = self.values["dt"]
        return None if abs(step - dt) <= 1e-12 * dt else f"discretised for dt = {dt} s, stepped with {step} s"

    def c_form(self, n: int):
        """The compiled loop's form (``fmu/fastpath/native_ops.c``, kind ``pi_lead``), from the current state."""
        from ..cosim.cform import CForm

        v = self.values
        return CForm("pi_lead", ["x_t", "x_m", "u", "y_p"],
                     [v["x_t"], v["x_m"], v["u"], v["y_p"], *self._lead, *self._pi, *self._q, *self._mem,
                      *self._cur])

    def _set_internal(self, internal):
        self._mem, self._cur = list(internal[0]), list(internal[1])


def extrapolation_weights(order: int, x: float) -> np.ndarray:
    """Lagrange weights of the samples s1 (newest), s2, ... s_{order+1} at ``x`` steps ahead of s1."""
    if order not in (1, 2, 3):
        raise InputError(f"polynomial extrapolation order must be 1, 2 or 3, got {order}")
    nodes = -np.arange(order + 1, dtype=float)
    w = np.ones(order + 1)
    for i in range(order + 1):
        for j in range(order + 1):
            if j != i:
                w[i] *= (x - nodes[j]) / (nodes[i] - nodes[j])
    return w


def spaced_weights(order: int, x: float, spacing: int = 1) -> np.ndarray:
    """FIR weights on s1 (newest), s2, ... s_{order*spacing+1} of the polynomial through every ``spacing``-th
    sample, evaluated ``x`` samples ahead of s1 (zeros between the nodes)."""
    if isinstance(spacing, bool) or int(spacing) != spacing or spacing < 1:
        raise InputError(f"polynomial extrapolation spacing must be an integer >= 1 sample, got {spacing}")
    spacing = int(spacing)
    w = np.zeros(order * spacing + 1)
    w[::spacing] = extrapolation_weights(order, x / spacing)
    return w


class PolyExtrapolation(Slave):
    """Input ``x_t``, output ``u`` = x_t predicted ``tau`` seconds ahead (order 1-3 polynomial through every
    ``spacing``-th sample, sample time ``dt``)."""

    inputs = {"x_t": 0.0}
    outputs = {"u": 0.0}
    parameters = {"order": 3, "tau": 0.024, "dt": 1.0 / 4096.0, "spacing": 1}
    feedthrough = {"u": {"x_t"}}

    def _setup(self, t0):
        v = self.values
        if not (v["tau"] >= 0 and v["dt"] > 0):
            raise InputError(f"{self.name}: tau must be >= 0 and dt > 0, got tau={v['tau']}, dt={v['dt']}")
        order = int(v["order"]) if float(v["order"]).is_integer() else v["order"]
        extrapolation_weights(order, 0.0)   # checks the order
        self._w = [float(c) for c in spaced_weights(order, v["tau"] / v["dt"], v["spacing"])]
        self._hist = [v["x_t"]] * (len(self._w) - 1)   # s2 ..: previous targets, newest first

    def _outputs(self):
        v = self.values
        w = self._w
        u = w[0] * v["x_t"]
        for i, s in enumerate(self._hist):
            u += w[i + 1] * s
        v["u"] = u

    def _do_step(self, t, h):
        self._hist.insert(0, self.values["x_t"])
        self._hist.pop()

    def _get_internal(self):
        return list(self._hist)

    c_kind = "poly_extrap"

    def c_form(self, n: int):
        """The compiled loop's form (``fmu/fastpath/native_ops.c``, kind ``poly_extrap``)."""
        from ..cosim.cform import CForm

        v = self.values
        return CForm("poly_extrap", ["x_t", "u"], [v["x_t"], v["u"], *self._w, *self._hist], n=len(self._hist))

    def _set_internal(self, internal):
        self._hist = list(internal)


__all__ = ["PILeadController", "PolyExtrapolation", "tustin_first_order", "extrapolation_weights", "spaced_weights"]
