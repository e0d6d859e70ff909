"""Coupled Simulated Annealing (Xavier-de-Souza, Suykens, Vandewalle, Bolle, IEEE TSMC-B 40(2), 2010).

CSA-M with variance control of the acceptance temperature, with LS-SVMlab 1.8 ``csa.m`` constants as defaults:
m = 5 coupled walkers, T0 = Tac0 = 1, FEmax = 40, FTsteps = 20 (so ceil(40/20/5) = 1 cooling cycle of 20 steps:
5 + 20*5 = 105 evaluations), CR = 0.1, target variance 0.995 (m-1)/m^2, etol = 1e-45, Cauchy probes
x + T tan(pi (u - 1/2)) with coordinates beyond +-10 redrawn, and redrawn again while beyond +-15.
Generation temperature T = T0 / k in cooling cycle k. Unlike LS-SVMlab (clock-seeded), every random draw comes
from ``random_state``, so equal seeds give equal bits.

Acceptance of an uphill probe for walker i: probability A_i = exp((E_i - max E)/Tac) / sum_j exp((E_j - max E)/Tac)
over the current energies E (the coupling). Variance control: if var(A) < target, Tac <- Tac (1 - CR), else
Tac <- Tac (1 + CR).
"""
from __future__ import annotations

import math

import numpy as np


def csa(func, dim: int, x0=None, n_particles: int = 5, T0: float = 1.0, Tac0: float = 1.0, fe_max: int = 40,
        ft_steps: int = 20, cr: float = 0.1, pvar_est: float = 0.995, etol: float = 1e-45,
        redraw: tuple[float, float] = (10.0, 15.0), random_state=None):
    """Minimise ``func(x) -> float`` over R^dim. Returns ``(x_best, f_best, history)``.

    ``x0``: (n_particles, dim) start states; default U(0, 1) like LS-SVMlab's ``rand(dim, 5)``.
    ``history``: list of (x, f) in evaluation order.
    """
    rng = np.random.default_rng(random_state)
    m = int(n_particles)
    if x0 is None:
        x = rng.random((m, dim))
    else:
        x = np.array(x0, dtype=float).reshape(m, dim)
    history = []

    def evaluate(p):
        f = float(func(p.copy()))
        if math.isnan(f):
            f = math.inf
        history.append((p.copy(), f))
        return f

    E = np.array([evaluate(x[i]) for i in range(m)])
    ib = int(np.argmin(E))
    best_x, best_f = x[ib].copy(), float(E[ib])
    Tac = Tac0
    n_cycles = max(1, math.ceil(fe_max / ft_steps / m))
    target = pvar_est * (m - 1) / m ** 2
    for k in range(1, n_cycles + 1):
        T = T0 / k
        for _ in range(ft_steps):
            if best_f < etol:
                return best_x, best_f, history
            probe = x + T * np.tan(math.pi * (rng.random((m, dim)) - 0.5))
            wide = np.abs(probe) > redraw[0]
            if wide.any():
                probe[wide] = x[wide] + T * np.tan(math.pi * (rng.random(int(wide.sum())) - 0.5))
            wide = np.abs(probe) > redraw[1]
            while wide.any():
                probe[wide] = x[wide] + T * np.tan(math.pi * (rng.random(int(wide.sum())) - 0.5))
                wide = np.abs(probe) > redraw[1]
            En = np.array([evaluate(probe[i]) for i in range(m)])
            finite = np.isfinite(E)
            Emax = E[finite].max() if finite.any() else 0.0
            w = np.where(finite, np.exp(np.where(finite, E - Emax, 0.0) / Tac), 1.0)
            A = w / w.sum()
            u = rng.random(m)
            for i in range(m):
                if En[i] < E[i] or A[i] > u[i]:
                    x[i], E[i] = probe[i], En[i]
                if En[i] < best_f:
                    best_x, best_f = probe[i].copy(), float(En[i])
            var = float(np.sum(A ** 2) / m - 1.0 / m ** 2)
            Tac = Tac * (1.0 - cr) if var < target else Tac * (1.0 + cr)
    return best_x, best_f, history
