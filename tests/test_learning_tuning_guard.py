"""Tuning robustness: the search never leaves CSA's box, ill-conditioned candidates cost +inf (against an
independent condition number), the fit warns on unreliable systems / Nystrom bases, and stays reproducible."""
import math
import warnings

import numpy as np
import pytest

from lsffc_cosim import LSSVR, tune
from lsffc_cosim.learning.kernels import kernel_matrix
from lsffc_cosim.learning.lssvr import NYS_MIN_TRACE, RCOND_MIN, ConditioningWarning
from lsffc_cosim.learning.tuning import BOX, PRIMAL_BOX, PrimalCost, dual_cost


def near_linear(n=40, seed=0, noise=1e-3):
    """A target the LOO cost keeps rewarding for ever larger gamma (and sigma2): the search wants to run away."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 2))
    return X, X @ [1.0, -2.0] + noise * rng.normal(size=n)


def in_box(history, box=BOX):
    for h in history:
        for k in ("gamma", "sigma2", "coef0"):
            if k in h and not abs(math.log(h[k])) <= box * (1 + 1e-12):
                return False
    return True


@pytest.mark.parametrize("kernel", ["linear", "rbf"])
def test_search_stays_in_box(kernel):
    # unbounded, Nelder-Mead walked this problem to ln gamma ~ 26..50 (checked against the previous code)
    X, y = near_linear()
    for seed in range(3):
        est, h = tune(LSSVR(kernel=kernel, solver="dual"), X, y, cost="loo", random_state=seed)
        assert in_box(h["history"])
        assert any(s == "simplex" for s in (e["stage"] for e in h["history"]))
        assert abs(math.log(est.gamma)) <= BOX * (1 + 1e-12)
        assert h["best_cost"] == min(e["cost"] for e in h["history"])
        assert math.isfinite(h["best_cost"])


def test_primal_search_has_the_wide_box():
    # the linear-kernel primal costs are exact for any gamma: the simplex may go past e^15, not past e^50
    X, y = near_linear(noise=1e-6)
    est, h = tune(LSSVR(kernel="linear"), X, y, cost="loo", random_state=0)
    assert h["solver"] == "primal"
    assert in_box(h["history"], PRIMAL_BOX) and not in_box(h["history"], BOX)
    assert all(abs(math.log(e["gamma"])) <= BOX for e in h["history"] if e["stage"] == "csa")


def test_custom_box_and_grid_stay_inside():
    X, y = near_linear(seed=1)
    _, h = tune(LSSVR(), X, y, cost="loo", random_state=0, csa_options={"redraw": (5.0, 8.0)})
    assert in_box(h["history"], 8.0)
    assert not in_box(h["history"], 7.0)           # the search does press on the edge here
    _, hg = tune(LSSVR(), X, y, cost="loo", method="grid")
    assert in_box(hg["history"]) and len(hg["history"]) == 98


def test_reproducible_at_the_box_edge():
    X, y = near_linear(seed=2)
    _, a = tune(LSSVR(), X, y, cost="cv", folds=4, random_state=7)
    _, b = tune(LSSVR(), X, y, cost="cv", folds=4, random_state=7)
    assert [(e["gamma"], e["sigma2"], e["cost"]) for e in a["history"]] == \
        [(e["gamma"], e["sigma2"], e["cost"]) for e in b["history"]]


def rbf_system(n=50, seed=3):
    rng = np.random.default_rng(seed)
    Z = rng.normal(size=(n, 3))
    ys = np.sin(Z[:, 0]) + 0.1 * rng.normal(size=n)
    return Z, (ys - ys.mean())[:, None]


def test_dual_guard_matches_independent_condition_number():
    Z, Y = rbf_system()
    seen = {"finite": 0, "inf": 0}
    for sigma2 in (1.0, 1e3, 1e6, 1e9):
        K = kernel_matrix(Z, Z, "rbf", sigma2)
        for lg in range(-2, 34, 3):
            gamma = 10.0 ** lg
            H = K + np.eye(len(K)) / gamma
            cond1 = np.linalg.cond(H, 1)               # exact 1-norm condition number (explicit inverse)
            val = dual_cost(K, Y, gamma, "loo")
            # the LAPACK estimate is within a small factor of the exact value: decide only away from it
            if cond1 < 0.1 / RCOND_MIN:
                assert math.isfinite(val)
                seen["finite"] += 1
            elif cond1 > 100 / RCOND_MIN or not np.all(np.linalg.eigvalsh(H) > 0):
                assert val == math.inf, (sigma2, gamma, cond1)
                seen["inf"] += 1
            # the K passed in is never modified without overwrite=True
            assert np.array_equal(K, kernel_matrix(Z, Z, "rbf", sigma2))
    assert seen["finite"] >= 10 and seen["inf"] >= 10


def test_dual_guard_rejects_indefinite_and_nonfinite():
    Z, Y = rbf_system(n=20)
    K = kernel_matrix(Z, Z, "rbf", 1.0)
    assert dual_cost(-K, Y, 10.0, "cv", [np.arange(10), np.arange(10, 20)]) == math.inf   # Cholesky fails
    Kn = K.copy()
    Kn[0, 0] = np.nan
    assert dual_cost(Kn, Y, 10.0, "gcv") == math.inf
    assert dual_cost(K.copy(), Y, 10.0, "loo", overwrite=True) == dual_cost(K, Y, 10.0, "loo")


def test_tune_moves_away_from_rejected_region():
    # the kernel solve at extreme (gamma, sigma2) is rejected; every finite cost in the history is reliable
    X, y = near_linear(n=60, seed=4, noise=1e-4)
    _, h = tune(LSSVR(), X, y, cost="loo", random_state=0)
    Z = (X - X.mean(0)) / X.std(0, ddof=1)
    for e in h["history"]:
        H = kernel_matrix(Z, Z, "rbf", e["sigma2"]) + np.eye(60) / e["gamma"]
        if math.isfinite(e["cost"]):
            assert np.linalg.cond(H, 1) < 100 / RCOND_MIN
        elif np.linalg.cond(H, 1) < 0.1 / RCOND_MIN:
            pytest.fail(f"well-conditioned candidate rejected: {e}")
    assert math.isfinite(h["best_cost"])


def test_primal_guard_for_nystrom_features():
    rng = np.random.default_rng(5)
    base = rng.normal(size=(80, 1))
    Phi = np.column_stack([base, base + 1e-7 * rng.normal(size=(80, 1)), rng.normal(size=(80, 2))])
    Y = (base[:, 0] + 0.1 * rng.normal(size=80))[:, None]
    Pc = Phi - Phi.mean(0)
    folds = [np.arange(0, 40), np.arange(40, 80)]
    for cost in ("loo", "gcv", "cv"):
        guarded = PrimalCost(Phi, Y, cost, folds, cond_max=1.0 / RCOND_MIN)
        plain = PrimalCost(Phi, Y, cost, folds)
        for gamma in (1.0, 1e3, 1e9, 1e16):
            cond2 = np.linalg.cond(Pc.T @ Pc + np.eye(4) / gamma)
            if cond2 <= 0.5 / RCOND_MIN:
                assert guarded(gamma) == plain(gamma)          # the guard changes nothing where it passes
            elif cond2 >= 2 / RCOND_MIN:
                assert guarded(gamma) == math.inf and math.isfinite(plain(gamma))


def test_nystrom_tuning_cost_unchanged_when_well_conditioned():
    X, y = near_linear(n=40, seed=6, noise=0.3)
    _, hn = tune(LSSVR(solver="nystrom", n_components=40, random_state=0), X, y, cost="loo", method="grid",
                 refit=False)
    _, hd = tune(LSSVR(solver="dual"), X, y, cost="loo", method="grid", refit=False)
    both = [(a["cost"], b["cost"]) for a, b in zip(hn["history"], hd["history"])
            if math.isfinite(a["cost"]) and math.isfinite(b["cost"])]
    assert len(both) > 20
    # two different computations of the same cost agree to the guard's bound (cond * eps <= 1e-4) wherever
    # both pass it, including the box edge ln gamma = 15
    for a, b in both:
        assert abs(a - b) <= 1e-4 * b


def fit_warnings(est, X, y):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        est.fit(X, y)
    return [str(x.message) for x in w if issubclass(x.category, ConditioningWarning)]


def test_fit_warns_on_ill_conditioned_dual_only():
    X, y = near_linear(n=80, seed=7)
    assert fit_warnings(LSSVR(gamma=10.0, sigma2=1.0), X, y) == []
    msgs = fit_warnings(LSSVR(gamma=1e13, sigma2=1e9), X, y)
    assert len(msgs) == 1 and "ill conditioned" in msgs[0] and "gamma=1e+13" in msgs[0]
    # a warning only: same numbers as without the check
    a = LSSVR(gamma=10.0, sigma2=1.0).fit(X, y)
    H = kernel_matrix(a.support_vectors_, a.support_vectors_, "rbf", 1.0) + np.eye(80) / 10.0
    assert np.linalg.cond(H, 1) < 1e4


def brute_coverage(Z, C, sigma2):
    """1 - relative trace error of the Nystrom approximation K_NC K_CC^+ K_CN of K_NN (RBF: diag 1)."""
    Knc = kernel_matrix(Z, C, "rbf", sigma2)
    approx = Knc @ np.linalg.pinv(kernel_matrix(C, C, "rbf", sigma2), rcond=1e-12, hermitian=True) @ Knc.T
    return float(np.trace(approx)) / len(Z)


@pytest.mark.parametrize("sigma2, M", [(0.02, 10), (0.02, 150), (5.0, 10)])
def test_nystrom_fit_warns_when_basis_too_small(sigma2, M):
    rng = np.random.default_rng(8)
    X = rng.normal(size=(150, 2))
    y = np.sin(X[:, 0])
    est = LSSVR(gamma=1.0, sigma2=sigma2, solver="nystrom", n_components=M, random_state=0)
    msgs = fit_warnings(est, X, y)
    cov = brute_coverage((X - est.x_mean_) / est.x_scale_, est.support_vectors_, sigma2)
    assert abs(cov - NYS_MIN_TRACE) > 0.05               # cases chosen away from the threshold
    assert any("Nystrom basis" in m for m in msgs) == (cov < NYS_MIN_TRACE)
