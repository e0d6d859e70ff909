"""The compiled loop library (``fmu/fastpath/loop.c``): built once with gcc into the cache, loaded with ctypes.

It holds the fast path's stepping loop (`fastpath.FastPlan`) and the one-call helpers the Python loop uses for an
FMU (set + doStep + get, set + get); the ctypes structures here mirror the C ones.
"""
from __future__ import annotations

import ctypes

from ..cbuild import cached_binary
from ..paths import FMU_SRC_DIR

LOOP_SRC = FMU_SRC_DIR / "fastpath" / "loop.c"
CFLAGS = ["-O2", "-std=c99", "-ffp-contract=off", "-shared", "-fPIC"]  # no FMA contraction: same bits as Python


class Comp(ctypes.Structure):
    _fields_ = [("inst", ctypes.c_void_p), ("set", ctypes.c_void_p), ("get", ctypes.c_void_p),
                ("step", ctypes.c_void_p), ("n_in", ctypes.c_int), ("n_out", ctypes.c_int),
                ("vr_in", ctypes.POINTER(ctypes.c_uint)), ("vr_out", ctypes.POINTER(ctypes.c_uint)),
                ("in_slot", ctypes.c_int), ("out_slot", ctypes.c_int), ("rate", ctypes.c_int),
                ("fmi", ctypes.c_int)]


class Op(ctypes.Structure):
    _fields_ = [("code", ctypes.c_int), ("comp", ctypes.c_int), ("guard", ctypes.c_int), ("rate", ctypes.c_int),
                ("dst", ctypes.c_int), ("src", ctypes.c_int)]


class Sync(ctypes.Structure):
    _fields_ = [("c", Comp), ("inp", ctypes.POINTER(ctypes.c_double)), ("out", ctypes.POINTER(ctypes.c_double))]


_P = ctypes.POINTER


class Plan(ctypes.Structure):
    _fields_ = [("t0", ctypes.c_double), ("h", ctypes.c_double), ("n", ctypes.c_long),
                ("n_comp", ctypes.c_int), ("n_ops_a", ctypes.c_int), ("n_ops_bc", ctypes.c_int),
                ("comps", _P(Comp)), ("ops_a", _P(Op)), ("ops_bc", _P(Op)), ("V", _P(ctypes.c_double)),
                ("n_ext", ctypes.c_int), ("ext_slot", _P(ctypes.c_int)), ("ext", _P(ctypes.c_double)),
                ("n_rec", ctypes.c_int), ("rec_slot", _P(ctypes.c_int)), ("rec", _P(ctypes.c_double)),
                ("n_guard", ctypes.c_int), ("guard_first", ctypes.c_int), ("n_bounds", ctypes.c_int),
                ("bound_slot", _P(ctypes.c_int)), ("bound_lo", _P(ctypes.c_double)),
                ("bound_hi", _P(ctypes.c_double)), ("ext_k0", ctypes.c_long), ("rec_k0", ctypes.c_long)]


class Fail(ctypes.Structure):
    _fields_ = [("k", ctypes.c_long), ("kind", ctypes.c_int), ("comp", ctypes.c_int), ("op", ctypes.c_int),
                ("status", ctypes.c_int), ("index", ctypes.c_int), ("rows", ctypes.c_long)]


_LIB = None


def library() -> ctypes.CDLL:
    """The compiled loop (built once per source version into the cache)."""
    global _LIB
    if _LIB is not None:
        return _LIB
    srcs = sorted((FMU_SRC_DIR / "fastpath").glob("*.c"))
    srcs = [LOOP_SRC] + [s for s in srcs if s.name not in ("loop.c", "bare_host.c", "dlti_fmu.c")]
    so = cached_binary("fastpath", "loop", srcs, CFLAGS, "the fast path", libs=["-lm"], suffix=".so")
    lib = ctypes.CDLL(str(so))
    lib.lsffc_fastpath_run.argtypes = [ctypes.POINTER(Plan), ctypes.c_long, ctypes.c_long, ctypes.c_int,
                                       ctypes.POINTER(Fail)]
    lib.lsffc_fastpath_run.restype = ctypes.c_long
    for name in ("lsffc_sync2", "lsffc_sync3"):
        fn = getattr(lib, name)
        fn.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
        fn.restype = ctypes.c_int
    for name in ("lsffc_xchg2", "lsffc_xchg3"):
        fn = getattr(lib, name)
        fn.argtypes = [ctypes.c_void_p]
        fn.restype = ctypes.c_int
    _LIB = lib
    return lib


def addr(fn) -> int:
    """The address of a ctypes function (a loaded symbol is never at NULL)."""
    ptr = ctypes.cast(fn, ctypes.c_void_p).value
    if ptr is None:
        raise RuntimeError(f"{fn!r}: NULL function pointer")
    return ptr
