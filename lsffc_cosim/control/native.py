"""CasADi re-expression of the controllers as discrete-time step functions (for generated C, no Python at run time).

A controller here is a `DiscreteController`: states ``z``, inputs ``u``, real parameters ``p`` and two CasADi
functions written once, symbolically:

* ``output(z, u, p, h) -> y``: the outputs at the current communication point (direct feedthrough allowed),
* ``update(z, u, p, h) -> z_next``: the state after a step of size ``h`` with the inputs held.

``h`` is the size of the *coming* step in ``update``; ``output`` receives the size of the *last* completed step
(the wrapper keeps it as a state; see `backward_difference`). Everything else (generated C, the FMI wrapper,
reference evaluation in Python) is produced from these two functions.

Building blocks, each mirroring a numpy implementation in `lsffc_cosim.learning` / `lsffc_cosim.control.pidf`:

* `stop_update`: the streaming stop operator ``s_k = min(r, max(-r, x_k - x_{k-1} + s_{k-1}))``,
* `backward_difference`: ``(x_k - x_{k-1}) / h``,
* `standardize` / `unstandardize`: per-column affine scaling,
* `kernel_expansion`: ``sum_i c_i K(z, sv_i) + b`` for the RBF kernel, or primal weights ``w.z + b`` for the linear
  kernel (``w = SV^T c`` folded at build time),
* `saturate`: output clipping.

`inverse_model_controller(model)` assembles them for a fitted `InverseHysteresisModel`, `pidf_controller(pidf)`
for a `PIDF`; `evaluate` runs a DiscreteController in Python (CasADi VM) so tests can compare it with the
in-process Slave before any C is compiled.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import casadi as ca
import numpy as np

from ..errors import InputError


# -- building blocks ----------------------------------------------------------------------------------------
def play_update(x, p_prev, r):
    """One step of a bank of play operators, ``p_k = min(max(p_{k-1}, x_k - r), x_k + r)`` (vectorized over r).

    The stop outputs are ``x_k - p_k``; this is the exact float sequence of
    `lsffc_cosim.learning.hysteresis.StopOperatorBank.step` (whose streaming state is the play vector).
    """
    return ca.fmin(ca.fmax(p_prev, x - r), x + r)


def stop_update(x, x_prev, s_prev, r):
    """One step of a bank of stop operators in the textbook form ``min(r, max(-r, x_k - x_{k-1} + s_{k-1}))``
    (mathematically ``x_k - play_update(x_k, x_{k-1} - s_{k-1}, r)``; kept for reference and tests)."""
    return ca.fmin(r, ca.fmax(-r, x - x_prev + s_prev))


def backward_difference(x, x_prev, h):
    """Backward-difference derivative over the last step ``h``."""
    return (x - x_prev) / h


def standardize(f, mean, scale):
    """``(f - mean) / scale`` column-wise (``mean``/``scale`` numbers or numpy vectors)."""
    return (f - ca.DM(np.asarray(mean, float))) / ca.DM(np.asarray(scale, float))


def unstandardize(y, mean, scale):
    """Inverse of `standardize` for the (scalar) output."""
    return y * float(scale) + float(mean)


def saturate(u, lo, hi):
    """Clip to ``[lo, hi]`` as ``min(max(u, lo), hi)`` (symbolic bounds allowed; +-inf means no bound)."""
    return ca.fmin(ca.fmax(u, lo), hi)


def kernel_expansion(z, support, coef, bias, kernel: str, sigma2: float | None = None, degree: int = 3,
                     coef0: float = 1.0):
    """``f(z) = sum_i coef_i K(z, support_i) + bias`` with the kernels of `lsffc_cosim.learning.kernels`.

    ``"linear"`` (``K = a.b``) is evaluated in primal form ``w.z + b`` with ``w = support^T coef`` folded at build
    time (cost O(d) instead of O(n d)); ``"rbf"`` is ``exp(-||a - b||^2 / (2 sigma2))``; ``"poly"`` is
    ``(a.b + coef0) ** degree``. RBF distances are formed as ``sum((z - sv)^2)`` (no cancellation).
    """
    support = np.atleast_2d(np.asarray(support, float))
    coef = np.asarray(coef, float).ravel()
    if support.shape[0] != coef.size:
        raise InputError(f"kernel expansion: {support.shape[0]} support vectors but {coef.size} coefficients")
    if support.shape[1] != z.numel():
        raise InputError(f"kernel expansion: support vectors have {support.shape[1]} features, input has "
                         f"{z.numel()}")
    if kernel == "linear":
        return ca.dot(ca.DM(support.T @ coef), z) + float(bias)
    n = support.shape[0]
    if kernel == "rbf":
        if sigma2 is None or not float(sigma2) > 0:
            raise InputError(f"kernel expansion: RBF sigma2 must be > 0, got {sigma2!r}")
        diff = ca.repmat(z.T, n, 1) - ca.DM(support)          # n x d
        d2 = ca.sum2(diff * diff)                              # n x 1
        return ca.dot(ca.DM(coef), ca.exp(d2 * (-0.5 / float(sigma2)))) + float(bias)
    if kernel == "poly":
        k = ca.mtimes(ca.DM(support), z) + float(coef0)
        return ca.dot(ca.DM(coef), k ** int(degree)) + float(bias)
    raise InputError(f"kernel expansion: unknown kernel {kernel!r} (expected 'linear', 'rbf' or 'poly')")


# -- the discrete-time controller description --------------------------------------------------------------
@dataclass
class DiscreteController:
    """A discrete-time controller: named states/inputs/outputs/parameters + ``output`` and ``update``.

    ``output(z, u, p) -> y`` gives the outputs at a communication point (direct feedthrough of ``u`` allowed);
    ``update(z, u, p, h) -> z_next`` advances over a step of size ``h`` with ``u`` held (zero-order hold).
    ``states``, ``inputs``, ``parameters``: ordered ``name -> start value``; ``outputs``: ordered
    ``name -> description``; ``feedthrough``: ``{output: inputs it depends on directly}``.
    ``warnings``: ``[(output name, message)]`` -- a host wrapper logs ``message`` through the FMI logger (warning
    status) when that output turns non-zero; used for "input outside the training range".
    """

    name: str
    states: dict[str, float]
    inputs: dict[str, float]
    outputs: dict[str, str]
    parameters: dict[str, float]
    output: ca.Function
    update: ca.Function
    feedthrough: dict[str, set[str]] = field(default_factory=dict)
    parameter_descriptions: dict[str, str] = field(default_factory=dict)
    warnings: list[tuple[str, str]] = field(default_factory=list)
    description: str = ""

    def functions(self) -> list[ca.Function]:
        return [self.output, self.update]


def _functions(name, z, u, p, h, y, z_next):
    output = ca.Function(f"{name}_output", [z, u, p], [y], ["z", "u", "p"], ["y"])
    update = ca.Function(f"{name}_update", [z, u, p, h], [z_next], ["z", "u", "p", "h"], ["z_next"])
    return output, update


def evaluate(ctrl: DiscreteController, inputs, h: float, parameters: dict[str, float] | None = None) -> np.ndarray:
    """Run ``ctrl`` in Python (CasADi VM) over input rows ``inputs[k]`` with a fixed step ``h``: at point k
    ``y_k = output(z_k, u_k, p)`` then ``z_{k+1} = update(z_k, u_k, p, h)``. Returns (n, n_outputs)."""
    u = np.asarray(inputs, float).reshape(-1, len(ctrl.inputs))
    p = dict(ctrl.parameters)
    p.update(parameters or {})
    pv = np.array([float(p[k]) for k in ctrl.parameters])
    z = np.array(list(ctrl.states.values()), float)
    y = np.empty((u.shape[0], len(ctrl.outputs)))
    for k in range(u.shape[0]):
        y[k] = np.asarray(ctrl.output(z, u[k], pv)).ravel()
        z = np.asarray(ctrl.update(z, u[k], pv, h)).ravel()
    return y


# -- PIDF -----------------------------------------------------------------------------------------------------
def pidf_controller(pidf=None, parameters: dict | None = None, name: str = "pidf") -> DiscreteController:
    """The `lsffc_cosim.control.pidf.PIDF` difference equations (see its module docstring) as a
    DiscreteController: states ``q_i, q_e, q_r``, inputs ``x_ref, x``, output ``u``; every gain and limit stays a
    run-time parameter (start values from ``pidf.values`` / ``parameters``)."""
    from .pidf import PIDF

    names = list(PIDF.parameters)
    values = dict(PIDF.parameters)
    if pidf is not None:
        values.update({k: pidf.values[k] for k in names})
    for k, v in (parameters or {}).items():
        if k not in values:
            raise InputError(f"PIDF: unknown parameter {k!r} (known: {', '.join(names)})")
        values[k] = v
    values = {k: float(v) for k, v in values.items()}
    if not values["tf"] > 0:
        raise InputError(f"PIDF: parameter 'tf' must be > 0, got {values['tf']}")
    z = ca.SX.sym("z", 3)
    u = ca.SX.sym("u", 2)
    p = ca.SX.sym("p", len(names))
    h = ca.SX.sym("h")
    P = dict(zip(names, ca.vertsplit(p)))
    qi, qe, qr = ca.vertsplit(z)
    r, x = ca.vertsplit(u)
    e = r - x
    u_unc = (P["kp"] * e + P["ki"] * qi + P["kd"] * (e - qe) / P["tf"]
             + P["kf"] * (r - qr) / P["tf"] + P["kr"] * r)
    y = saturate(u_unc, P["u_min"], P["u_max"])
    a = ca.exp(-h / P["tf"])
    saturated_further = ca.logic_or(ca.logic_and(u_unc > P["u_max"], e > 0),
                                    ca.logic_and(u_unc < P["u_min"], e < 0))
    z_next = ca.vertcat(ca.if_else(saturated_further, qi, qi + h * e), a * qe + (1.0 - a) * e,
                        a * qr + (1.0 - a) * r)
    output, update = _functions(name, z, u, p, h, y, z_next)
    return DiscreteController(
        name=name, states={"q_i": 0.0, "q_e": 0.0, "q_r": 0.0}, inputs={"x_ref": 0.0, "x": 0.0},
        outputs={"u": "controller output (plant input unit)"}, parameters=values, output=output, update=update,
        feedthrough={"u": {"x_ref", "x"}},
        parameter_descriptions={"kp": "proportional gain [u/m]", "ki": "integral gain [u/(m s)]",
                                "kd": "derivative gain [u s/m]", "tf": "filter time constant [s]",
                                "kf": "velocity feed-forward gain [u s/m]", "kr": "static feed-forward gain [u/m]",
                                "u_min": "output lower limit [u]", "u_max": "output upper limit [u]"},
        description="PIDF controller (lsffc-cosim): parallel PID with filtered derivative and feed-forward")
