"""Benchmark of the learning core: LSSVR fit time and peak memory vs N per solver, next to sklearn KernelRidge
(dense) and the PyPI `lssvr` package at the same hyperparameters (so at equal accuracy: the test RMSE column shows
it), plus the issue's targets. Prints Markdown tables.

    .venv/bin/python benchmarks/bench_learning_solvers.py            # full run (several minutes)
    .venv/bin/python benchmarks/bench_learning_solvers.py --quick    # N up to 10k, tuning at N = 1k
    .venv/bin/python benchmarks/bench_learning_solvers.py --targets-only [--json results.json]

Memory is the tracemalloc peak of the fit (numpy buffers are traced; BLAS work space is not).
Hyperparameter mapping: KernelRidge alpha = 1/gamma, its RBF gamma = 1/(2 sigma2); lssvr C = gamma, same RBF
gamma. KernelRidge has no bias term, lssvr solves the bordered system iteratively (scipy lsmr, default tol).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
import tracemalloc
import warnings

import numpy as np

from lsffc_cosim import LSSVR, tune

GAMMA, SIGMA2 = 10.0, 5.0
RESULTS: dict[str, list] = {}     # every printed table, for --json


def make_data(n, d, seed, kind):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d))
    if kind == "linear":
        w = np.random.default_rng(99).normal(size=d)
        y = X @ w + 0.5 * rng.normal(size=n)
    else:
        y = np.sin(X[:, 0]) + 0.5 * np.cos(2 * X[:, 1]) + 0.3 * X[:, 2] * X[:, 3] + 0.1 * rng.normal(size=n)
    return X, (y - y.mean()) / y.std()


def measure(make, X, y, Xt, yt):
    tracemalloc.start()
    t0 = time.perf_counter()
    model = make().fit(X, y)
    t = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
    tracemalloc.stop()
    rmse = float(np.sqrt(np.mean((model.predict(Xt) - yt) ** 2)))
    return t, peak, rmse


def peers(kernel):
    from sklearn.kernel_ridge import KernelRidge
    import lssvr as pypi_lssvr

    g_sk = 1.0 / (2 * SIGMA2)
    out = {"sklearn KernelRidge (dense)": lambda: KernelRidge(alpha=1 / GAMMA, kernel=kernel,
                                                              gamma=g_sk if kernel == "rbf" else None)}
    out["PyPI lssvr 0.1.0 (lsmr)"] = lambda: pypi_lssvr.LSSVR(C=GAMMA, kernel=kernel,
                                                               gamma=g_sk if kernel == "rbf" else None)
    return out


def table(rows, header, key=None):
    if key:
        RESULTS[key] = [dict(zip(header, r)) for r in rows]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |")
    print()
    sys.stdout.flush()


def solver_tables(sizes, dense_max):
    for kernel, d in (("rbf", 10), ("linear", 100)):
        rows = []
        Xt, yt = make_data(2000, d, 1, kernel)
        for N in sizes:
            X, y = make_data(N, d, 0, kernel)
            cands = {}
            if kernel == "linear":
                cands["ours primal"] = lambda: LSSVR(kernel="linear", gamma=GAMMA, solver="primal")
            cands["ours dual (Cholesky)"] = lambda: LSSVR(kernel=kernel, gamma=GAMMA, sigma2=SIGMA2, solver="dual")
            if kernel == "rbf":
                cands["ours Nystrom M=1000"] = lambda: LSSVR(gamma=GAMMA, sigma2=SIGMA2, solver="nystrom",
                                                              n_components=1000, random_state=0)
            cands.update(peers(kernel))
            for name, make in cands.items():
                dense = name.startswith("ours dual") or "KernelRidge" in name or "lssvr" in name
                if dense and N > dense_max:
                    rows.append([N, d, name, "skipped", f"~{8 * N * N / 2 ** 30:.0f} GiB dense", "-"])
                    continue
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    t, peak, rmse = measure(make, X, y, Xt, yt)
                rows.append([N, d, name, f"{t:.3f}", f"{peak:.0f}", f"{rmse:.4f}"])
        print(f"### {kernel} kernel (gamma={GAMMA}, sigma2={SIGMA2}), fit time and peak memory\n")
        table(rows, ["N", "d", "solver", "fit time [s]", "peak traced memory [MiB]", "test RMSE"], key=kernel)


def factor_floor(n):
    """Best-of-3 time of dpotrf + dtrtri on an SPD n x n matrix: the LAPACK work of one exact LOO evaluation."""
    import scipy.linalg as sla
    A = np.random.default_rng(0).standard_normal((n, n // 4))
    S = A @ A.T + n * np.eye(n)
    best = math.inf
    for _ in range(3):
        H = np.asfortranarray(S)
        t0 = time.perf_counter()
        c, _ = sla.lapack.dpotrf(H, lower=1, clean=1, overwrite_a=1)
        sla.lapack.dtrtri(c, lower=1, overwrite_c=1)
        best = min(best, time.perf_counter() - t0)
    return best


def targets(quick):
    print("### Targets\n")
    print("| target | goal | measured |\n|---|---|---|")

    class Rows(list):            # rows are printed as they are measured (the tuning row takes minutes)
        def append(self, r):
            RESULTS.setdefault("targets", []).append(dict(zip(["target", "goal", "measured"], r)))
            print("| " + " | ".join(str(c) for c in r) + " |")
            sys.stdout.flush()

    rows = Rows()
    X, y = make_data(40000, 100, 0, "linear")
    ts = []
    for _ in range(3):
        t0 = time.perf_counter()
        LSSVR(kernel="linear", gamma=GAMMA).fit(X, y)
        ts.append(time.perf_counter() - t0)
    rows.append(["linear kernel, N=40k, d=100, fit (best of 3)", "<= 0.2 s", f"{min(ts):.3f} s"])
    X, y = make_data(40000, 102, 0, "rbf")
    t, peak, _ = measure(lambda: LSSVR(gamma=GAMMA, sigma2=100.0, solver="nystrom", n_components=1000,
                                       random_state=0), X, y, X[:10], y[:10])
    rows.append(["Nystrom M=1000, N=40k, d=102 (inverse-model size), fit", "<= 3 s", f"{t:.2f} s ({peak:.0f} MiB)"])
    if not quick:
        X, y = make_data(100000, 102, 0, "rbf")
        t, peak, _ = measure(lambda: LSSVR(gamma=GAMMA, sigma2=100.0, solver="nystrom", n_components=1000,
                                           random_state=0), X, y, X[:10], y[:10])
        rows.append(["Nystrom M=1000, N=100k, d=102, peak memory", "< 2 GB", f"{peak:.0f} MiB ({t:.1f} s)"])
    n_tune = 1000 if quick else 5000
    X, y = make_data(n_tune, 5, 0, "rbf")
    t0 = time.perf_counter()
    _, hist = tune(LSSVR(solver="dual"), X, y, cost="loo", random_state=0, verbose=True)
    t = time.perf_counter() - t0
    n_eval = len(hist['history'])
    rows.append([f"CSA + Nelder-Mead, closed-form LOO, dual RBF, N={n_tune}, {n_eval} evaluations",
                 "<= 20 s (N=5k)", f"{t:.1f} s ({t / n_eval:.2f} s per evaluation)"])
    # what the exact cost cannot go below: every evaluation factorises and inverts one N x N triangle
    floor = factor_floor(n_tune)
    rows.append([f"  of which the floor: {n_eval} x (Cholesky + triangular inverse, N={n_tune})", "",
                 f"{n_eval * floor:.1f} s ({floor:.2f} s each, {2 * n_tune ** 3 / 3 / floor / 1e9:.0f} GFLOP/s)"])
    print()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N up to 10k, tuning at N=1k")
    ap.add_argument("--targets-only", action="store_true", help="only the table of the issue's targets")
    ap.add_argument("--json", metavar="PATH", help="also write the tables as JSON")
    a = ap.parse_args()
    sizes = [1000, 10000] if a.quick else [1000, 10000, 40000, 100000]
    if not a.targets_only:
        solver_tables(sizes, dense_max=10000)
    targets(a.quick)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(RESULTS, fh, indent=1)


if __name__ == "__main__":
    main()
