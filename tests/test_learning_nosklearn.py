"""Without scikit-learn (a test dependency only; e.g. inside a Python controller FMU) LSSVR, tune and the inverse
model keep working with the same API and the same numbers."""
import json
import os
import subprocess
import sys

import numpy as np

SCRIPT = r"""
import importlib.abc, json, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in ("sklearn", "threadpoolctl"):
            raise ImportError(f"blocked {name}")
sys.meta_path.insert(0, Block())
import numpy as np
from lsffc_cosim.learning import lssvr
from lsffc_cosim import LSSVR, tune, InverseHysteresisModel
assert not lssvr.HAVE_SKLEARN and "sklearn" not in sys.modules
rng = np.random.default_rng(0)
X = rng.normal(size=(80, 3)); y = np.sin(X[:, 0]) + X[:, 1]
out = {}
for solver in ("dual", "nystrom", "primal"):
    m = LSSVR(kernel="linear" if solver == "primal" else "rbf", solver=solver, n_components=30, random_state=0)
    out[solver] = m.fit(X, y).predict(X).tolist()
out["score"] = LSSVR().fit(X, y).score(X, y)
est, hist = tune(LSSVR(), X, y, cost="cv", folds=4, random_state=3)
out["tuned"] = hist["best_params"]
out["params"] = sorted(LSSVR().get_params())
for bad in ([[np.nan, 1, 2]], ):
    try:
        LSSVR().fit(np.array(bad * 3), [1.0, 2.0, 3.0]); out["nan"] = "no error"
    except ValueError as e:
        out["nan"] = str(e)
x = np.sin(np.arange(600) * 0.02) * 0.01; v = 40 * x + np.cos(np.arange(600) * 0.02)
inv = InverseHysteresisModel(n_operators=5, kernel="rbf", tune=False, solver="dual").fit(x, v, 1e-3)
inv.save(sys.argv[1])
back = InverseHysteresisModel.load(sys.argv[1]); back.reset()
out["stream"] = [back.step(a) for a in x[:100]]
out["batch"] = inv.predict(x, 1e-3)[:100].tolist()
print(json.dumps(out))
"""


def test_learning_core_without_sklearn(tmp_path):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    res = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "m.npz")], capture_output=True, text=True,
                         env=env, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))), timeout=120)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    from lsffc_cosim import LSSVR, tune
    rng = np.random.default_rng(0)
    X = rng.normal(size=(80, 3))
    y = np.sin(X[:, 0]) + X[:, 1]
    for solver in ("dual", "nystrom", "primal"):
        m = LSSVR(kernel="linear" if solver == "primal" else "rbf", solver=solver, n_components=30, random_state=0)
        np.testing.assert_allclose(out[solver], m.fit(X, y).predict(X), rtol=1e-10, atol=1e-10)
    assert abs(out["score"] - LSSVR().fit(X, y).score(X, y)) < 1e-12
    _, hist = tune(LSSVR(), X, y, cost="cv", folds=4, random_state=3)
    for k, v in hist["best_params"].items():
        assert abs(out["tuned"][k] - v) <= 1e-8 * v
    assert out["params"] == sorted(LSSVR().get_params())
    assert "NaN" in out["nan"]
    assert out["stream"] == out["batch"]
