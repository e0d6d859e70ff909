"""Time integrators for the linear numerical substructure ``M a + C v + K u = f``.

``f`` is the total force on the numerical part over a step: the ground-motion load minus the force measured on the
physical specimen, held constant over the step (the co-simulation's zero-order hold). All schemes are explicit
in the displacement sent to the specimen; they differ in how they treat the specimen's unknown tangent:

* ``newmark``: explicit Newmark (gamma = 1/2, beta = 0); conditionally stable, omega dt <= 2.
* ``cr``: Chen-Ricles (2008), alpha1 = alpha2 = (4 M + 2 dt C0 + dt^2 K0)^-1 4 M with the initial stiffness K0
  and damping C0 of the whole structure (numerical part + the specimen estimate); unconditionally stable for
  linear and softening systems.
* ``alpha-os``: alpha operator splitting (Combescure & Pegon), alpha in [-1/3, 0], beta = (1 - alpha)^2 / 4,
  gamma = (1 - 2 alpha) / 2; the numerical stiffness is exact, the specimen's is corrected with its estimate.
* ``exact``: the exact zero-order-hold discretisation of the continuous state space (matrix exponential).

The step schemes are written once, symbolically in CasADi (`step_function`: state, force, step size -> next
state); the numeric `step`, the transition matrices and the structure FMU's discrete update are all generated from
it. Each scheme is linear in (state, f), so `transition_matrices` (its Jacobians) turns one step into
``s1 = Phi s + Gamma f``: a slave then steps with one matrix-vector product and no allocation.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.linalg

from ..errors import InputError

INTEGRATORS = ("exact", "newmark", "cr", "alpha-os")


class _Integrator:
    """Common parts: matrices, the state vector layout, initial equilibrium."""

    n_state_blocks = 3  # u, v, a

    def __init__(self, M, C, K, dt: float, K0_extra=None, C0_extra=None):
        self.M = np.asarray(M, dtype=float)
        self.C = np.asarray(C, dtype=float)
        self.K = np.asarray(K, dtype=float)
        n = self.M.shape[0]
        if not (dt > 0 and np.isfinite(dt)):
            raise InputError(f"integrator step dt must be > 0, got {dt}")
        self.dt = float(dt)
        self.n = n
        self.K0_extra = np.zeros((n, n)) if K0_extra is None else np.asarray(K0_extra, dtype=float)
        self.C0_extra = np.zeros((n, n)) if C0_extra is None else np.asarray(C0_extra, dtype=float)
        self._Minv = np.linalg.inv(self.M)
        self._prepare()
        self.initialize()

    def _prepare(self) -> None:
        pass

    def initialize(self, u0=None, v0=None, f0=None) -> None:
        n = self.n
        self.u = np.zeros(n) if u0 is None else np.array(u0, dtype=float)
        self.v = np.zeros(n) if v0 is None else np.array(v0, dtype=float)
        f0 = np.zeros(n) if f0 is None else np.asarray(f0, dtype=float)
        self.a = self._Minv @ (f0 - self.C @ self.v - self.K @ self.u)
        self._f_prev = f0.copy()

    # the state vector is what `transition_matrices` maps; subclasses with more state extend it
    def state_vector(self) -> np.ndarray:
        return np.concatenate([self.u, self.v, self.a])

    def set_state_vector(self, s) -> None:
        n = self.n
        self.u, self.v, self.a = (np.array(s[i * n:(i + 1) * n], dtype=float) for i in range(3))

    # -- the scheme, once, in CasADi ------------------------------------------------------------------------
    def _sym(self, s, f, h):
        """Next state (SX) from state ``s``, force ``f`` and step ``h`` (all symbolic)."""
        raise NotImplementedError

    def _blocks(self, s):
        n = self.n
        return [s[i * n:(i + 1) * n] for i in range(s.shape[0] // n)]

    def step_function(self) -> ca.Function:
        """``step(s, f, h) -> s_next`` as a CasADi function (what the structure FMU's discrete update uses)."""
        if getattr(self, "_fun", None) is None:
            ns = self.state_vector().size
            sx, fx, hx = ca.SX.sym("s", ns), ca.SX.sym("f", self.n), ca.SX.sym("h")
            self._fun = ca.Function(f"step_{self.name.replace('-', '_')}", [sx, fx, hx], [self._sym(sx, fx, hx)],
                                    ["s", "f", "h"], ["s_next"])
        return self._fun

    def step(self, f) -> None:
        s1 = self.step_function()(self.state_vector(), np.asarray(f, dtype=float), self.dt)
        self.set_state_vector(np.asarray(s1, dtype=float).ravel())


def _dm(a):
    return ca.DM(np.asarray(a, dtype=float))


class NewmarkExplicit(_Integrator):
    name = "newmark"

    def __init__(self, M, C, K, dt, gamma: float = 0.5, **kw):
        self.gamma = float(gamma)
        super().__init__(M, C, K, dt, **kw)

    def _sym(self, s, f, h):
        M, C, K, g = _dm(self.M), _dm(self.C), _dm(self.K), self.gamma
        u, v, a = self._blocks(s)
        u1 = u + h * v + 0.5 * h * h * a
        vt = v + (1 - g) * h * a
        a1 = ca.solve(M + g * h * C, f - K @ u1 - C @ vt)
        return ca.vertcat(u1, vt + g * h * a1, a1)


class ChenRicles(_Integrator):
    name = "cr"

    def _sym(self, s, f, h):
        M, C, K = _dm(self.M), _dm(self.C), _dm(self.K)
        K0, C0 = _dm(self.K + self.K0_extra), _dm(self.C + self.C0_extra)
        u, v, a = self._blocks(s)
        aa = ca.solve(4 * M + 2 * h * C0 + h * h * K0, 4 * (M @ a))     # alpha1 a = alpha2 a
        v1 = v + h * aa
        u1 = u + h * v + h * h * aa
        return ca.vertcat(u1, v1, ca.solve(M, f - C @ v1 - K @ u1))


class AlphaOS(_Integrator):
    name = "alpha-os"

    def __init__(self, M, C, K, dt, alpha: float = -0.05, **kw):
        if not -1.0 / 3.0 <= alpha <= 0.0:
            raise InputError(f"alpha-OS needs alpha in [-1/3, 0], got {alpha}")
        self.alpha = float(alpha)
        self.beta = (1 - alpha) ** 2 / 4
        self.gamma = (1 - 2 * alpha) / 2
        super().__init__(M, C, K, dt, **kw)

    def state_vector(self):
        return np.concatenate([self.u, self.v, self.a, self._f_prev])

    def set_state_vector(self, s):
        super().set_state_vector(s)
        n = self.n
        self._f_prev = np.array(s[3 * n:4 * n], dtype=float)

    def _sym(self, s, f, h):
        al, b, g = self.alpha, self.beta, self.gamma
        M, C, K, KE = _dm(self.M), _dm(self.C), _dm(self.K), _dm(self.K0_extra)
        u, v, a, f_prev = self._blocks(s)
        ut = u + h * v + 0.5 * h * h * (1 - 2 * b) * a
        vt = v + (1 - g) * h * a
        # previous corrected restoring force: numerical K u exactly, specimen correction K0_extra beta h^2 a
        r_prev = C @ v + K @ u + b * h * h * (KE @ a)
        rhs = (1 + al) * f - al * f_prev - (1 + al) * (C @ vt + K @ ut) + al * r_prev
        a1 = ca.solve(M + (1 + al) * g * h * C + (1 + al) * b * h * h * (K + KE), rhs)
        return ca.vertcat(ut + b * h * h * a1, vt + g * h * a1, a1, f)


class ExactZOH(_Integrator):
    """Exact for a force held constant over each step."""

    name = "exact"

    def _prepare(self):
        n, dt = self.n, self.dt
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-self._Minv @ self.K, -self._Minv @ self.C]])
        B = np.vstack([np.zeros((n, n)), self._Minv])
        aug = np.zeros((3 * n, 3 * n))
        aug[:2 * n, :2 * n] = A * dt
        aug[:2 * n, 2 * n:] = B * dt
        E = scipy.linalg.expm(aug)
        self._Ad, self._Bd = E[:2 * n, :2 * n], E[:2 * n, 2 * n:]

    def state_vector(self):
        return np.concatenate([self.u, self.v])

    def set_state_vector(self, s):
        n = self.n
        self.u, self.v = np.array(s[:n], dtype=float), np.array(s[n:2 * n], dtype=float)

    def step(self, f):
        f = np.asarray(f, dtype=float)
        z = self._Ad @ np.concatenate([self.u, self.v]) + self._Bd @ f
        n = self.n
        self.u, self.v = z[:n], z[n:]
        self.a = self._Minv @ (f - self.C @ self.v - self.K @ self.u)


def make_integrator(name: str, M, C, K, dt: float, **kw) -> _Integrator:
    """``name`` in `INTEGRATORS`; ``alpha`` (alpha-OS), ``gamma`` (Newmark), ``K0_extra``/``C0_extra``."""
    key = str(name).lower().replace("_", "-")
    if key in ("alphaos", "alpha-os", "aos"):
        key = "alpha-os"
    cls = {"exact": ExactZOH, "newmark": NewmarkExplicit, "cr": ChenRicles, "alpha-os": AlphaOS}.get(key)
    if cls is None:
        raise InputError(f"unknown integrator {name!r}; choose one of {', '.join(INTEGRATORS)}")
    allowed = {"K0_extra", "C0_extra"} | ({"alpha"} if cls is AlphaOS else set()) | (
        {"gamma"} if cls is NewmarkExplicit else set())
    bad = set(kw) - allowed
    if bad:
        raise InputError(f"integrator {key!r} has no parameter(s) {', '.join(sorted(bad))}")
    return cls(M, C, K, dt, **kw)


def transition_matrices(integ: _Integrator) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gamma)`` with ``s1 = Phi s + Gamma f`` for one step of ``integ.dt`` (the schemes are linear)."""
    if isinstance(integ, ExactZOH):
        return integ._Ad.copy(), integ._Bd.copy()
    fun = integ.step_function()
    ns = integ.state_vector().size
    s, f = ca.SX.sym("s", ns), ca.SX.sym("f", integ.n)
    out = fun(s, f, integ.dt)
    J = ca.Function("J", [s, f], [ca.jacobian(out, s), ca.jacobian(out, f)])
    Phi, Gamma = J(np.zeros(ns), np.zeros(integ.n))
    return np.array(Phi, dtype=float), np.array(Gamma, dtype=float)
