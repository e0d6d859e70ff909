"""Tuning: closed-form LOO / fast CV / GCV against brute-force refits; CSA on standard test functions;
reproducibility of `tune`."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize

from lsffc_cosim import LSSVR, tune
from lsffc_cosim.learning.csa import csa
from lsffc_cosim.learning.kernels import kernel_matrix
from lsffc_cosim.learning.tuning import PrimalCost, dual_cost, make_folds


def standardized(n=45, d=2, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    y = np.sin(2 * X[:, 0]) + X[:, 1] ** 2 + 0.1 * rng.normal(size=n)
    Z = (X - X.mean(0)) / X.std(0, ddof=1)
    ys = (y - y.mean()) / y.std()
    return X, y, Z, ys


def brute_fold_mse(Z, ys, folds, **kw):
    """Refit on the complement of each fold (raw system), mean over folds of the fold MSE."""
    out = []
    for f in folds:
        train = np.setdiff1d(np.arange(len(ys)), f)
        m = LSSVR(standardize=False, **kw).fit(Z[train], ys[train])
        out.append(np.mean((ys[f] - m.predict(Z[f])) ** 2))
    return float(np.mean(out))


@pytest.mark.parametrize("gamma, sigma2", [(10.0, 0.7), (1e3, 3.0), (0.05, 0.2)])
def test_dual_loo_closed_form_equals_refits(gamma, sigma2):
    _, _, Z, ys = standardized()
    K = kernel_matrix(Z, Z, "rbf", sigma2)
    fast = dual_cost(K, ys[:, None], gamma, "loo")
    loo = [np.array([i]) for i in range(len(ys))]
    ref = brute_fold_mse(Z, ys, loo, gamma=gamma, sigma2=sigma2, solver="dual")
    assert abs(fast - ref) <= 1e-8 * max(ref, 1e-12)


@pytest.mark.parametrize("blocked", [False, True])
def test_dual_fast_cv_equals_refits(blocked):
    _, _, Z, ys = standardized(n=53)
    folds = make_folds(53, 7, blocked, np.random.default_rng(4))
    assert sorted(np.concatenate(folds).tolist()) == list(range(53))
    if blocked:
        assert all(np.all(np.diff(f) == 1) for f in folds)
    K = kernel_matrix(Z, Z, "rbf", 1.3)
    fast = dual_cost(K, ys[:, None], 20.0, "cv", folds)
    ref = brute_fold_mse(Z, ys, folds, gamma=20.0, sigma2=1.3, solver="dual")
    assert abs(fast - ref) <= 1e-8 * ref


def explicit_gcv(Z, ys, make):
    """GCV from the explicit smoother matrix S (columns = fits of unit vectors; the fit is linear in y)."""
    n = len(ys)
    S = np.column_stack([make().fit(Z, np.eye(n)[j]).predict(Z) for j in range(n)])
    e = ys - S @ ys
    return np.mean(e ** 2) / (1 - np.trace(S) / n) ** 2


def test_gcv_equals_explicit_smoother():
    _, _, Z, ys = standardized(n=30)
    K = kernel_matrix(Z, Z, "rbf", 0.9)
    fast = dual_cost(K, ys[:, None], 7.0, "gcv")
    ref = explicit_gcv(Z, ys, lambda: LSSVR(standardize=False, gamma=7.0, sigma2=0.9, solver="dual"))
    assert abs(fast - ref) <= 1e-8 * ref
    fastp = PrimalCost(Z, ys[:, None], "gcv")(7.0)
    refp = explicit_gcv(Z, ys, lambda: LSSVR(standardize=False, kernel="linear", gamma=7.0, solver="dual"))
    assert abs(fastp - refp) <= 1e-8 * refp


@pytest.mark.parametrize("cost", ["loo", "cv"])
def test_primal_costs_equal_refits(cost):
    _, _, Z, ys = standardized(n=60, d=2, seed=2)
    folds = make_folds(60, 6, False, np.random.default_rng(0)) if cost == "cv" else \
        [np.array([i]) for i in range(60)]
    fast = PrimalCost(Z, ys[:, None], cost, folds if cost == "cv" else None)(3.0)
    ref = brute_fold_mse(Z, ys, folds, kernel="linear", gamma=3.0, solver="dual")
    assert abs(fast - ref) <= 1e-8 * ref


def test_tune_reproducible_and_refitted():
    X, y, _, _ = standardized(n=60, seed=5)
    a, ha = tune(LSSVR(), X, y, cost="cv", folds=5, random_state=11)
    b, hb = tune(LSSVR(), X, y, cost="cv", folds=5, random_state=11)
    assert [h["cost"] for h in ha["history"]] == [h["cost"] for h in hb["history"]]
    assert ha["best_params"] == hb["best_params"]
    assert np.array_equal(a.predict(X), b.predict(X))
    _, hc = tune(LSSVR(), X, y, cost="cv", folds=5, random_state=12)
    assert [h["cost"] for h in hc["history"]] != [h["cost"] for h in ha["history"]]
    # LS-SVMlab budget: 105 CSA evaluations, then at most 25 simplex evaluations
    stages = [h["stage"] for h in ha["history"]]
    assert stages.count("csa") == 105 and 0 < stages.count("simplex") <= 26
    # the refitted estimator carries the best parameters; best cost is the minimum seen
    assert a.gamma == ha["best_params"]["gamma"] and a.sigma2 == ha["best_params"]["sigma2"]
    assert hasattr(a, "alpha_")
    assert ha["best_cost"] == min(h["cost"] for h in ha["history"])
    # best cost equals a brute-force CV at the best parameters (original units)
    folds = make_folds(60, 5, False, np.random.default_rng(11))
    Z = (X - X.mean(0)) / X.std(0, ddof=1)
    ref = brute_fold_mse(Z, (y - y.mean()) / y.std(), folds, solver="dual", **ha["best_params"]) * y.var()
    assert abs(ha["best_cost"] - ref) <= 1e-8 * ref


def test_tune_methods_and_kernels():
    X, y, _, _ = standardized(n=50, seed=6)
    g, hg = tune(LSSVR(), X, y, cost="loo", method="grid")
    assert len(hg["history"]) == 98 and {"gamma", "sigma2"} == set(hg["best_params"])
    lin, hl = tune(LSSVR(kernel="linear"), X, y, cost="gcv", random_state=0)
    assert set(hl["best_params"]) == {"gamma"} and hl["solver"] == "primal"
    # tuning improves on the default parameters (independent brute-force LOO)
    loo = [np.array([i]) for i in range(50)]
    Z = (X - X.mean(0)) / X.std(0, ddof=1)
    ys = (y - y.mean()) / y.std()
    default = brute_fold_mse(Z, ys, loo, gamma=1.0, sigma2=1.0, solver="dual")
    best = brute_fold_mse(Z, ys, loo, solver="dual", **hg["best_params"])
    assert best < default


def test_tune_bad_arguments():
    X, y, _, _ = standardized(n=20)
    with pytest.raises(ValueError, match="cost"):
        tune(LSSVR(), X, y, cost="aic")
    with pytest.raises(ValueError, match="method"):
        tune(LSSVR(), X, y, method="pso")
    with pytest.raises(ValueError, match="folds"):
        tune(LSSVR(), X, y, cost="cv", folds=1)
    with pytest.raises(ValueError, match="estimator"):
        tune(object(), X, y)


TEST_FUNCTIONS = {
    "sphere": (lambda x: float(np.sum((x - [1.5, -2.0]) ** 2)), np.array([1.5, -2.0])),
    "rastrigin": (lambda x: float(20 + np.sum((x - 0.5) ** 2 - 10 * np.cos(2 * np.pi * (x - 0.5)))),
                  np.array([0.5, 0.5])),
    "ackley": (lambda x: float(-20 * np.exp(-0.2 * np.sqrt(0.5 * np.sum(x ** 2)))
                               - np.exp(0.5 * np.sum(np.cos(2 * np.pi * x))) + math.e + 20), np.zeros(2)),
    "rosenbrock": (lambda x: float(100 * (x[1] - x[0] ** 2) ** 2 + (1 - x[0]) ** 2), np.ones(2)),
}


@pytest.mark.parametrize("name", sorted(TEST_FUNCTIONS))
def test_csa_then_simplex_finds_global_minimum(name):
    f, xstar = TEST_FUNCTIONS[name]
    hits = 0
    for seed in range(3):
        x, fx, hist = csa(f, 2, fe_max=4000, random_state=seed)
        assert len(hist) == 4005 and fx == min(h[1] for h in hist)
        res = minimize(f, x, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12, "maxiter": 2000})
        hits += np.max(np.abs(res.x - xstar)) < 1e-4
    assert hits >= 2


def test_csa_reproducible_and_lssvmlab_budget():
    f = TEST_FUNCTIONS["sphere"][0]
    a = csa(f, 2, random_state=3)
    b = csa(f, 2, random_state=3)
    assert len(a[2]) == 105
    assert np.array_equal(np.array([h[0] for h in a[2]]), np.array([h[0] for h in b[2]]))
    assert all(np.all(np.abs(h[0]) <= 15) for h in a[2][5:])


def test_multi_output_cost_is_mean_of_per_output_costs():
    X, y, _, _ = standardized(n=40, seed=9)
    Y = np.column_stack([y, 100.0 * np.cos(X[:, 0])])
    _, hm = tune(LSSVR(), X, Y, cost="loo", method="grid")
    _, h0 = tune(LSSVR(), X, Y[:, 0], cost="loo", method="grid")
    _, h1 = tune(LSSVR(), X, Y[:, 1], cost="loo", method="grid")
    for a, b, c in zip(hm["history"], h0["history"], h1["history"]):
        assert a["gamma"] == b["gamma"] == c["gamma"]
        assert abs(a["cost"] - 0.5 * (b["cost"] + c["cost"])) <= 1e-8 * a["cost"]


def test_poly_kernel_tunes_gamma_and_coef0():
    X, y, Z, ys = standardized(n=40, seed=10)
    est, h = tune(LSSVR(kernel="poly", degree=2), X, y, cost="loo", random_state=0)
    assert set(h["best_params"]) == {"gamma", "coef0"} and est.degree == 2
    loo = [np.array([i]) for i in range(40)]
    ref = brute_fold_mse(Z, ys, loo, kernel="poly", degree=2, solver="dual", **h["best_params"]) * y.var()
    assert abs(h["best_cost"] - ref) <= 1e-8 * ref


def test_nystrom_costs_with_all_points_match_dual_costs():
    X, y, _, _ = standardized(n=40, seed=12)
    _, hn = tune(LSSVR(solver="nystrom", n_components=40, random_state=0), X, y, cost="loo", method="grid")
    _, hd = tune(LSSVR(solver="dual"), X, y, cost="loo", method="grid")
    assert hn["solver"] == "nystrom"
    both = [(a["cost"], b["cost"]) for a, b in zip(hn["history"], hd["history"])
            if a["sigma2"] >= 0.5 and a["gamma"] <= 1e3]        # well-conditioned part of the grid
    assert len(both) > 10
    for a, b in both:
        assert abs(a - b) <= 1e-7 * b


@pytest.mark.parametrize("cost", ["loo", "gcv", "cv"])
def test_upper_triangle_gram_gives_the_full_gram_cost(cost):
    """The tuning loop's threaded upper-triangle Gram (garbage below the diagonal) costs what the full Gram
    costs, and its column sums are the Gram's."""
    from lsffc_cosim.learning.kernels import rbf_gram_upper, squared_distances
    _, _, Z, ys = standardized(n=300, d=3)
    K = kernel_matrix(Z, Z, sigma2=0.8)
    work = np.full_like(K, np.nan)          # anything read below the diagonal would poison the cost
    colsums = rbf_gram_upper(squared_distances(Z, Z), 0.8, work, threads=2)
    iu = np.triu_indices_from(K)
    np.testing.assert_allclose(work[iu], K[iu], rtol=1e-15, atol=0)
    np.testing.assert_allclose(colsums, K.sum(axis=0), rtol=1e-13)
    folds = make_folds(300, 5, True, np.random.default_rng(0))
    full = dual_cost(K, ys[:, None], 30.0, cost, folds)
    tri = dual_cost(work, ys[:, None], 30.0, cost, folds, overwrite=True, abs_colsums=colsums)
    assert math.isfinite(full) and tri == pytest.approx(full, rel=1e-12)
