"""Kernel functions of the LS-SVM (one place, used by fitting, prediction, tuning and prototype selection).

Conventions (LS-SVMlab 1.8 ``kernel_matrix.m``, which is what its training, simulation and tuning use):

* ``"rbf"``:    K(x, z) = exp(-||x - z||^2 / (2 * sigma2))      (``RBF_kernel.m``'s docstring says /sigma2;
  the code everyone runs divides by 2*sigma2, and so do we). sklearn's ``gamma`` equals ``1 / (2 * sigma2)``.
* ``"linear"``: K(x, z) = x'z
* ``"poly"``:   K(x, z) = (x'z + coef0) ** degree              (``kernel_matrix.m``'s form, t = coef0)

All arrays are float64, rows are samples.
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

KERNELS = ("rbf", "linear", "poly")


def squared_distances(X: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """||x_i - z_j||^2 through one matrix product (clipped at 0 against round-off)."""
    xx = np.einsum("ij,ij->i", X, X)
    zz = np.einsum("ij,ij->i", Z, Z)
    d2 = X @ Z.T
    d2 *= -2.0
    d2 += xx[:, None]
    d2 += zz[None, :]
    np.maximum(d2, 0.0, out=d2)
    return d2


def kernel_matrix(X: np.ndarray, Z: np.ndarray, kernel: str = "rbf", sigma2: float = 1.0,
                  degree: int = 3, coef0: float = 1.0) -> np.ndarray:
    """Gram matrix K[i, j] = K(X[i], Z[j]) for the conventions in the module docstring."""
    if kernel == "rbf":
        d2 = squared_distances(X, Z)
        d2 *= -0.5 / sigma2
        return np.exp(d2, out=d2)
    if kernel == "linear":
        return X @ Z.T
    if kernel == "poly":
        K = X @ Z.T
        K += coef0
        return K ** degree
    raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")


#: rows per task of `rbf_gram_upper` (small enough to balance the triangle over the threads)
_GRAM_ROWS = 128


def rbf_gram_upper(d2: np.ndarray, sigma2: float, out: np.ndarray, threads: int | None = None) -> np.ndarray:
    """RBF Gram matrix from squared distances, written into ``out`` (N, N) on and above the diagonal only.

    The tuning loop rebuilds an N x N Gram per evaluation and then factorises one triangle of it: filling only
    that triangle halves the exponentials, and row blocks on ``threads`` threads (numpy's ufuncs release the
    GIL) use the cores that a single ``np.exp`` leaves idle. The strict lower triangle of ``out`` is left as it
    was. Returns the column sums of the full symmetric Gram (all entries are >= 0, so these are also the
    absolute column sums that the 1-norm needs), accumulated in a fixed block order: equal inputs, equal bits.
    """
    N = d2.shape[0]
    scale = -0.5 / sigma2
    if threads is None:
        threads = min(len(os.sched_getaffinity(0)), 8)

    def block(i0):
        i1 = min(i0 + _GRAM_ROWS, N)
        B = out[i0:i1, i0:]
        np.multiply(d2[i0:i1, i0:], scale, out=B)
        np.exp(B, out=B)
        # B's columns cover the diagonal block (both triangles) and the upper block; the upper block's rows
        # are the column sums of its mirror image below the diagonal
        return i0, B.sum(axis=0), B[:, i1 - i0:].sum(axis=1)

    starts = range(0, N, _GRAM_ROWS)
    if threads > 1 and N > _GRAM_ROWS:
        with ThreadPoolExecutor(threads) as pool:
            parts = list(pool.map(block, starts))
    else:
        parts = [block(i0) for i0 in starts]
    colsums = np.zeros(N)
    for i0, down, across in parts:
        colsums[i0:] += down
        colsums[i0:i0 + across.size] += across
    return colsums


def kernel_diag(X: np.ndarray, kernel: str = "rbf", sigma2: float = 1.0, degree: int = 3,
                coef0: float = 1.0) -> np.ndarray:
    """K(x_i, x_i) without forming the matrix."""
    if kernel == "rbf":
        return np.ones(X.shape[0])
    xx = np.einsum("ij,ij->i", X, X)
    if kernel == "linear":
        return xx
    if kernel == "poly":
        return (xx + coef0) ** degree
    raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
