"""Kernel functions of the LS-SVM (one place, used by fitting, prediction, tuning and prototype selection).

Conventions (LS-SVMlab 1.8 ``kernel_matrix.m``, which is what its training, simulation and tuning use):

* ``"rbf"``:    K(x, z) = exp(-||x - z||^2 / (2 * sigma2))      (``RBF_kernel.m``'s docstring says /sigma2;
  the code everyone runs divides by 2*sigma2, and so do we). sklearn's ``gamma`` equals ``1 / (2 * sigma2)``.
* ``"linear"``: K(x, z) = x'z
* ``"poly"``:   K(x, z) = (x'z + coef0) ** degree              (``kernel_matrix.m``'s form, t = coef0)

All arrays are float64, rows are samples.
"""
from __future__ import annotations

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


def kernel_from_sqdist(d2: np.ndarray, sigma2: float) -> np.ndarray:
    """RBF kernel from precomputed squared distances (tuning reuses d2 across sigma2 values)."""
    return np.exp(d2 * (-0.5 / sigma2))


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
