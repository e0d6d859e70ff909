"""Where the project's data lives: model definitions, FMI wrapper sources and the build cache.

`models/` and `fmu/` sit beside the package in the source tree (install with ``pip install -e .``).
Built artefacts (FMUs, compiled hosts) go to a content-addressed cache, never into the source tree.
"""
from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MODELS_DIR = ROOT / "models"
FMU_SRC_DIR = ROOT / "fmu"


def cache_dir() -> Path:
    """Build cache: ``$LSFFC_COSIM_CACHE`` or ``~/.cache/lsffc-cosim`` (created on demand)."""
    path = Path(os.environ.get("LSFFC_COSIM_CACHE", Path.home() / ".cache" / "lsffc-cosim"))
    path.mkdir(parents=True, exist_ok=True)
    return path
