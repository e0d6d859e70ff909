"""LSSVR against independent references: the bordered KKT system, primal = dual, Nystrom -> dual, sklearn."""
import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import MinMaxScaler
from sklearn.utils.estimator_checks import check_estimator

from lsffc_cosim import LSSVR


def brute_kernel(A, B, kernel, sigma2=1.0, degree=3, coef0=1.0):
    if kernel == "rbf":
        d2 = ((A[:, None, :] - B[None, :, :]) ** 2).sum(-1)
        return np.exp(-d2 / (2 * sigma2))
    G = np.einsum("ik,jk->ij", A, B)
    return G if kernel == "linear" else (G + coef0) ** degree


def data(n=120, d=3, seed=0, m=None):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d)) * [1.0, 3.0, 0.2][:d] + 5.0
    f = np.sin(X[:, 0]) + 0.3 * X[:, 1]
    y = f + 0.05 * rng.normal(size=n) if m is None else np.column_stack([f * (j + 1) + j for j in range(m)])
    return X, y


@pytest.mark.parametrize("kernel", ["rbf", "linear", "poly"])
def test_kkt_residual_of_bordered_system(kernel):
    X, y = data()
    model = LSSVR(kernel=kernel, gamma=10.0, sigma2=2.0, degree=2, coef0=1.0, solver="dual").fit(X, y)
    Z = (X - X.mean(0)) / X.std(0, ddof=1)           # LS-SVMlab preprocessing, computed independently
    ys = (y - y.mean()) / y.std()
    np.testing.assert_allclose(model.support_vectors_, Z, atol=1e-13)
    K = brute_kernel(Z, Z, kernel, 2.0, 2, 1.0)
    n = len(y)
    A = np.zeros((n + 1, n + 1))
    A[0, 1:] = A[1:, 0] = 1.0
    A[1:, 1:] = K + np.eye(n) / 10.0
    sol = np.concatenate([[model.b_], model.alpha_])
    rhs = np.concatenate([[0.0], ys])
    assert np.max(np.abs(A @ sol - rhs)) <= 1e-10
    # predictions: y_mean + y_std * (K alpha + b)
    pred = y.mean() + y.std() * (K @ model.alpha_ + model.b_)
    np.testing.assert_allclose(model.predict(X), pred, rtol=0, atol=1e-10 * np.abs(y).max())


def test_raw_system_without_standardization():
    X, y = data(n=60)
    model = LSSVR(gamma=3.0, sigma2=4.0, solver="dual", standardize=False).fit(X, y)
    n = len(y)
    A = np.zeros((n + 1, n + 1))
    A[0, 1:] = A[1:, 0] = 1.0
    A[1:, 1:] = brute_kernel(X, X, "rbf", 4.0) + np.eye(n) / 3.0
    ref = np.linalg.solve(A, np.concatenate([[0.0], y]))
    np.testing.assert_allclose(model.b_, ref[0], atol=1e-9)
    np.testing.assert_allclose(model.alpha_, ref[1:], atol=1e-9)


@pytest.mark.parametrize("standardize", [True, False])
def test_primal_equals_dual_for_linear_kernel(standardize):
    X, y = data(n=200, d=3, seed=3)
    p = LSSVR(kernel="linear", gamma=0.7, solver="primal", standardize=standardize).fit(X, y)
    d = LSSVR(kernel="linear", gamma=0.7, solver="dual", standardize=standardize).fit(X, y)
    Xt, _ = data(n=50, d=3, seed=4)
    np.testing.assert_allclose(p.predict(Xt), d.predict(Xt), rtol=0, atol=1e-9)
    np.testing.assert_allclose(p.coef_, d.coef_, rtol=0, atol=1e-9)
    assert p.solver_ == "primal" and LSSVR(kernel="linear").fit(X, y).solver_ == "primal"


def test_nystrom_converges_to_exact_dual():
    X, y = data(n=150, d=2, seed=5)
    exact = LSSVR(gamma=5.0, sigma2=0.5, solver="dual").fit(X, y)
    Xt, _ = data(n=40, d=2, seed=6)
    ref = exact.predict(Xt)
    errs = []
    for M in (10, 40, 150):
        ny = LSSVR(gamma=5.0, sigma2=0.5, solver="nystrom", n_components=M, random_state=0).fit(X, y)
        errs.append(np.max(np.abs(ny.predict(Xt) - ref)))
        np.testing.assert_allclose(ny.alpha_, ny.projection_ @ ny.coef_)
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] <= 1e-7 * np.abs(ref).max()


@pytest.mark.parametrize("prototypes", ["renyi", "kmeans", "random"])
def test_nystrom_prototype_methods_reasonable(prototypes):
    X, y = data(n=400, d=2, seed=7)
    exact = LSSVR(gamma=10.0, sigma2=1.0, solver="dual").fit(X, y)
    ny = LSSVR(gamma=10.0, sigma2=1.0, solver="nystrom", n_components=60, prototypes=prototypes,
               random_state=1).fit(X, y)
    assert ny.support_vectors_.shape == (60, 2)
    assert np.sqrt(np.mean((ny.predict(X) - exact.predict(X)) ** 2)) < 0.05 * np.std(y)
    again = LSSVR(gamma=10.0, sigma2=1.0, solver="nystrom", n_components=60, prototypes=prototypes,
                  random_state=1).fit(X, y)
    assert np.array_equal(again.predict(X), ny.predict(X))


def test_renyi_selection_increases_entropy():
    from lsffc_cosim.learning.lssvr import select_prototypes
    rng = np.random.default_rng(0)
    Z = rng.normal(size=(500, 2))

    def entropy(S):
        return -np.log(brute_kernel(S, S, "rbf", 0.5).sum() / len(S) ** 2)

    start = Z[np.sort(np.random.default_rng(3).choice(500, 30, replace=False))]
    S = select_prototypes(Z, 30, "renyi", "rbf", 0.5, 3, 1.0, np.random.default_rng(3), n_iter=3000)
    assert entropy(S) > entropy(start) + 0.1


@pytest.mark.parametrize("solver", ["dual", "nystrom", "primal"])
def test_multi_output_equals_separate_fits(solver):
    X, Y = data(n=100, d=2, seed=8, m=3)
    kernel = "linear" if solver == "primal" else "rbf"
    kw = dict(kernel=kernel, gamma=4.0, sigma2=1.5, solver=solver, n_components=30, random_state=0)
    multi = LSSVR(**kw).fit(X, Y)
    P = multi.predict(X)
    assert P.shape == (100, 3) and np.shape(multi.b_) == (3,)
    for j in range(3):
        single = LSSVR(**kw).fit(X, Y[:, j])
        np.testing.assert_allclose(P[:, j], single.predict(X), rtol=1e-10, atol=1e-10)


def test_auto_solver_choice():
    X, y = data(n=300)
    assert LSSVR(max_dual_samples=500).fit(X, y).solver_ == "dual"
    m = LSSVR(max_dual_samples=100, n_components=50).fit(X, y)
    assert m.solver_ == "nystrom" and m.support_vectors_.shape[0] == 50


@pytest.mark.parametrize("bad, match", [
    (dict(gamma=0.0), "gamma"), (dict(gamma=-1.0), "gamma"), (dict(sigma2=0.0), "sigma2"),
    (dict(sigma2=-2.0), "sigma2"), (dict(kernel="sinc"), "kernel"), (dict(solver="qr"), "solver"),
    (dict(solver="primal"), "primal"), (dict(kernel="poly", degree=0), "degree"),
    (dict(n_components=0, solver="nystrom"), "n_components")])
def test_bad_parameters(bad, match):
    X, y = data(n=20)
    with pytest.raises(ValueError, match=match):
        LSSVR(**bad).fit(X, y)


def test_bad_data():
    X, y = data(n=20)
    Xn = X.copy()
    Xn[3, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        LSSVR().fit(Xn, y)
    Xi = X.copy()
    Xi[0, 0] = np.inf
    with pytest.raises(ValueError, match="infinity"):
        LSSVR().fit(Xi, y)
    with pytest.raises(ValueError, match="inconsistent numbers of samples"):
        LSSVR().fit(X, y[:-1])
    with pytest.raises(ValueError, match="1 sample"):
        LSSVR().fit(X[:1], y[:1])
    with pytest.raises(ValueError):
        LSSVR().fit(X[:0], y[:0])
    Xc = X.copy()
    Xc[:, 2] = 4.0
    with pytest.raises(ValueError, match="column 2 is constant"):
        LSSVR().fit(Xc, y)
    LSSVR(standardize=False).fit(Xc, y)   # a constant column is harmless in the raw system


def test_sklearn_compatibility():
    for est in (LSSVR(), LSSVR(kernel="linear"), LSSVR(solver="nystrom", n_components=150, random_state=0)):
        check_estimator(est)
    X, y = data(n=80)
    gs = GridSearchCV(LSSVR(), {"gamma": [1.0, 100.0], "sigma2": [0.5, 5.0]}, cv=3).fit(X, y)
    assert set(gs.best_params_) == {"gamma", "sigma2"}
    pipe = make_pipeline(MinMaxScaler(), LSSVR(standardize=False, gamma=50.0)).fit(X, y)
    assert pipe.score(X, y) > 0.9
    c = clone(LSSVR(gamma=3.0, kernel="poly"))
    assert c.get_params()["gamma"] == 3.0 and not hasattr(c, "alpha_")
