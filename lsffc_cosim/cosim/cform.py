"""C forms of Python slaves: what the compiled loop needs to run a Python slave's arithmetic in C, bit for bit.

A slave class with a C form sets ``c_kind`` (a kind of ``fmu/fastpath/native_ops.c``) and implements
``c_form(n) -> CForm`` (called after ``setup``, ``n`` = steps of the run) and optionally ``c_form_check(step) ->
reason or None`` (called before the run). The C side looks like an FMI 2.0 component to the loop: value reference
j is ``names[j]``; ``values`` holds those values first, then the kind's parameters and state, in the layout its C
code documents.
"""
from __future__ import annotations

import ctypes
import glob
import os
from dataclasses import dataclass, field

import numpy as np

KINDS = {"quantizer": 1, "sensors": 2, "state_space": 3, "pi_lead": 4, "poly_extrap": 5, "pi_correction": 6}

DgemvF = ctypes.CFUNCTYPE(None, ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64, ctypes.c_double,
                          ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p, ctypes.c_int64, ctypes.c_double,
                          ctypes.c_void_p, ctypes.c_int64)


class NativeOp(ctypes.Structure):
    _fields_ = [("kind", ctypes.c_int), ("n", ctypes.c_int), ("n_out", ctypes.c_int), ("dof", ctypes.c_int),
                ("v", ctypes.POINTER(ctypes.c_double)), ("arr", ctypes.POINTER(ctypes.c_double)),
                ("i", ctypes.c_long), ("s", ctypes.POINTER(ctypes.c_double)), ("o", ctypes.POINTER(ctypes.c_double)),
                ("dgemv", ctypes.c_void_p)]


@dataclass
class CForm:
    kind: str
    names: list[str]                  # variable of value reference j
    values: list[float]               # initial v: the named values, then parameters and state
    n: int = 0                        # state_space: states; poly_extrap: history length (order x spacing)
    arr: np.ndarray | None = None     # sensors: noise pairs; state_space: T (n x n+2)
    vectors: tuple | None = None      # state_space: the current and the next [state, u] vector
    n_out: int = 0
    dof: int = 0
    _keep: list = field(default_factory=list, repr=False)

    def instance(self) -> NativeOp:
        """The C instance (its buffers are kept alive by this CForm)."""
        v = (ctypes.c_double * max(1, len(self.values)))(*[float(x) for x in self.values])
        op = NativeOp(KINDS[self.kind], self.n, self.n_out, self.dof, v)
        self._keep = [v, op]
        if self.arr is not None:
            arr = np.ascontiguousarray(self.arr, dtype=float)
            self._keep.append(arr)
            op.arr = arr.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        if self.vectors is not None:
            s, o = (np.ascontiguousarray(x, dtype=float) for x in self.vectors)
            self._keep += [s, o]
            op.s = s.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            op.o = o.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            op.dgemv = dgemv_address()
        return op


_DGEMV: list = []


def dgemv_address() -> int | None:
    """The address of the ``cblas_dgemv`` numpy's own BLAS exports, if it gives np.dot's bits (checked once on
    random products); None otherwise (then a slave stepping by np.dot has no C form)."""
    if _DGEMV:
        return _DGEMV[0]
    found = None
    libdirs = [os.path.join(os.path.dirname(np.__file__), d) for d in (".libs",)]
    libdirs.append(os.path.join(os.path.dirname(os.path.dirname(np.__file__)), "numpy.libs"))
    for d in libdirs:
        for path in sorted(glob.glob(os.path.join(d, "*openblas*.so*"))):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for name in ("scipy_cblas_dgemv64_", "cblas_dgemv64_", "cblas_dgemv"):
                fn = getattr(lib, name, None)
                ptr = None if fn is None else ctypes.cast(fn, ctypes.c_void_p).value
                if ptr is not None and _same_bits(DgemvF(ptr), name):
                    found = ptr
                    break
            if found:
                break
        if found:
            break
    _DGEMV.append(found)
    return found


def _same_bits(fn, name: str) -> bool:
    if not name.endswith("64_"):
        return False  # 32-bit integer interfaces are not the ones numpy's wheels use
    rng = np.random.default_rng(7)
    for n in (2, 6, 12):
        T = rng.standard_normal((n, n + 2))
        for _ in range(50):
            x = rng.standard_normal(n + 2) * 10.0 ** rng.integers(-6, 3, n + 2)
            want = np.empty(n)
            np.dot(T, x, out=want)
            got = np.empty(n)
            fn(101, 111, n, n + 2, 1.0, T.ctypes.data, n + 2, x.ctypes.data, 1, 0.0, got.ctypes.data, 1)
            if not np.array_equal(want, got):
                return False
    return True
