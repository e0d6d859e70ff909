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


def source_digest(*parts: str) -> str:
    """SHA-256 (hex, 16 chars) of the project's own source files under ``parts`` (paths relative to the repo root,
    e.g. ``"lsffc_cosim/learning"``, ``"fmu"``): part of every cache key whose value depends on our code, so a
    cached artefact never outlives the code that made it."""
    import hashlib

    h = hashlib.sha256()
    for part in parts:
        base = ROOT / part
        files = [base] if base.is_file() else sorted(p for p in base.rglob("*") if p.suffix in {".py", ".c", ".h"})
        for f in files:
            h.update(str(f.relative_to(ROOT)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]
