"""`DiscreteLinearSlave`: a native slave of the discrete-time system x[k+1] = A x[k] + B u[k], y = C x + D u.

One update per ``step`` (whatever h), inputs ``u0..``, outputs ``y0..``, feedthrough from the nonzeros of D.
Plain Python floats (no numpy per step), so it is both an exact reference component for tests and a cheap
native slave for benchmarks. The same system as an FMU: `lsffc_cosim.cosim.testfmu.build_dlti_fmu`.
"""
from __future__ import annotations

import numpy as np

from .slave import Slave


class DiscreteLinearSlave(Slave):
    def __init__(self, name: str, A, B, C, D, x0=None):
        A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
        nx, nu, ny = A.shape[0], B.shape[1], C.shape[0]
        if A.shape != (nx, nx) or B.shape != (nx, nu) or C.shape != (ny, nx) or D.shape != (ny, nu):
            raise ValueError("A, B, C, D have inconsistent shapes")
        self.A, self.B, self.C, self.D = A.tolist(), B.tolist(), C.tolist(), D.tolist()
        self.x0 = [0.0] * nx if x0 is None else [float(v) for v in np.ravel(x0)]
        self._u_names = [f"u{i}" for i in range(nu)]
        self._y_names = [f"y{i}" for i in range(ny)]
        self.inputs = {n: 0.0 for n in self._u_names}
        self.outputs = {n: 0.0 for n in self._y_names}
        self.parameters = {}
        self.feedthrough = {y: {self._u_names[j] for j in range(nu) if D[i, j] != 0}
                            for i, y in enumerate(self._y_names)}
        self.x = list(self.x0)
        super().__init__(name)

    def _setup(self, t0):
        self.x = list(self.x0)

    def _outputs(self):
        vals, x = self.values, self.x
        u = [vals[n] for n in self._u_names]
        for name, c, d in zip(self._y_names, self.C, self.D):
            vals[name] = sum(ci * xi for ci, xi in zip(c, x)) + sum(di * ui for di, ui in zip(d, u))

    def _do_step(self, t, h):
        vals, x = self.values, self.x
        u = [vals[n] for n in self._u_names]
        self.x = [sum(a * xi for a, xi in zip(row, x)) + sum(b * ui for b, ui in zip(brow, u))
                  for row, brow in zip(self.A, self.B)]

    def _get_internal(self):
        return list(self.x)

    def _set_internal(self, x):
        self.x = list(x)
