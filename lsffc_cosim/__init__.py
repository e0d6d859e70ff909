"""lsffc-cosim: LS-SVM feed-forward control of servo-hydraulic actuators on FMI co-simulation.

Top-level names are imported lazily so that `import lsffc_cosim` stays cheap (no CasADi/fmpy at import).
"""
from __future__ import annotations

__version__ = "0.1.0"

_LAZY = {
    "LSSVR": ("lsffc_cosim.learning.lssvr", "LSSVR"),
    "tune": ("lsffc_cosim.learning.tuning", "tune"),
    "InverseHysteresisModel": ("lsffc_cosim.learning.inverse", "InverseHysteresisModel"),
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(module), attr)
    raise AttributeError(f"module 'lsffc_cosim' has no attribute {name!r}")


__all__ = ["LSSVR", "tune", "InverseHysteresisModel", "__version__"]
