"""Nystrom ridge solve: the streamed-QR path (taken when the normal equations are ill conditioned) against a
backward-stable reference, numpy's SVD least squares on the whole augmented system."""
import warnings

import numpy as np
import pytest

from lsffc_cosim import LSSVR
from lsffc_cosim.learning.kernels import kernel_matrix
from lsffc_cosim.learning.lssvr import ConditioningWarning, _ridge_with_bias_qr, ridge_with_bias


def reference_fit(F, Y, gamma):
    """argmin ||F w + b - Y||^2 + ||w||^2 / gamma by SVD least squares on the augmented matrix."""
    N, p = F.shape
    A = np.vstack([np.column_stack([F, np.ones(N)]), np.column_stack([np.eye(p) / np.sqrt(gamma), np.zeros(p)])])
    sol = np.linalg.lstsq(A, np.vstack([Y, np.zeros((p, Y.shape[1]))]), rcond=None)[0]
    return sol[:p], sol[p]


def chunks(A, size):
    return (A[i:i + size] for i in range(0, A.shape[0], size))


def test_streamed_qr_equals_normal_equations_on_a_well_conditioned_problem():
    rng = np.random.default_rng(0)
    F = rng.normal(size=(1000, 12))
    Y = F @ rng.normal(size=(12, 2)) + 0.3 + 0.1 * rng.normal(size=(1000, 2))
    w_ne, b_ne = ridge_with_bias(F.T @ F, F.sum(axis=0), 1000, F.T @ Y, Y.sum(axis=0), 50.0)
    w, b, rcond = _ridge_with_bias_qr(chunks(F, 128), chunks(Y, 128), 12, 50.0)
    np.testing.assert_allclose(w, w_ne, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(b, b_ne, rtol=1e-10)
    assert 0.01 < rcond <= 1.0


@pytest.mark.parametrize("sigma2, gamma", [(1.0, 1e6), (10.0, 1e8), (30.0, 1e12)])
def test_ill_conditioned_nystrom_fit_matches_the_stable_reference(sigma2, gamma):
    """Wide kernels and weak regularisation: the normal equations alone were off by up to 0.4 (standardised
    units) in prediction here; the fit must agree with the SVD reference and not warn."""
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (1500, 2))
    y = np.sin(3 * X[:, 0]) * X[:, 1] + 0.01 * rng.normal(size=1500)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConditioningWarning)
        m = LSSVR(sigma2=sigma2, gamma=gamma, solver="nystrom", n_components=150, random_state=0).fit(X, y)
    Z = (X - m.x_mean_) / m.x_scale_
    ys = (y - m.y_mean_) / m.y_scale_
    F = kernel_matrix(Z, m.support_vectors_, sigma2=sigma2) @ m.projection_
    w, b = reference_fit(F, ys[:, None], gamma)
    np.testing.assert_allclose(F @ m.coef_ + m.b_, (F @ w + b).ravel(), atol=1e-8)
    Xt = rng.uniform(-1, 1, (200, 2))
    Ft = kernel_matrix((Xt - m.x_mean_) / m.x_scale_, m.support_vectors_, sigma2=sigma2) @ m.projection_
    # predict() goes through alpha_ = projection_ @ coef_, a different rounding path (|projection_| ~ 1e6)
    np.testing.assert_allclose(m.predict(Xt), m.y_mean_ + m.y_scale_ * (Ft @ w + b).ravel(), atol=1e-5)
