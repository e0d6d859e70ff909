"""Learning: stop/play operators, the LS-SVM regressor, its tuning and the inverse hysteresis model.

Modules: `hysteresis` (stop/play operators, `StopOperatorBank`), `kernels` (RBF exp(-d^2/(2 sigma2)), linear,
poly), `lssvr` (`LSSVR`), `csa` (coupled simulated annealing: `csa.csa`), `tuning` (`tune`), `features` (the inverse
model's feature builder), `inverse` (`InverseHysteresisModel`), `modelfile` (`save_model`, `load_model`).
Names are imported lazily so that importing the package does not import scikit-learn.
"""
from __future__ import annotations

_LAZY = {
    "stop_operator": "hysteresis", "play_operator": "hysteresis", "StopOperatorBank": "hysteresis",
    "kernel_matrix": "kernels", "LSSVR": "lssvr", "tune": "tuning",
    "FeatureBuilder": "features", "InverseHysteresisModel": "inverse", "OutOfRangeWarning": "inverse",
    "save_model": "modelfile", "load_model": "modelfile",
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(_LAZY)
