"""DESIGN.md's module map and the code tell the same story: every `module.name` it lists under a sub-package
exists there (a rename without the map, or the map without the code, fails here)."""
import importlib
import re
from pathlib import Path

import pytest

DESIGN = Path(__file__).resolve().parent.parent / "DESIGN.md"


def listed_names():
    text = DESIGN.read_text(encoding="utf-8")
    text = text[text.index("## Module map"):]
    out = []
    # sections: **pkg** (`lsffc_cosim/pkg/` ...) up to the next bold section header
    for m in re.finditer(r"\*\*(\w+)\*\* \(`lsffc_cosim/(\w+)/`(.*?)(?=\n\*\*\w+\*\* \(|\Z)", text, re.S):
        pkg, body = m.group(2), m.group(3)
        for tok in re.findall(r"`([^`]+)`", body):
            if "/" in tok:          # a file path, not a name
                continue
            for ref in re.findall(r"(?<![\w.])([a-z_]+)\.([A-Za-z_]\w*)", tok):
                if ref[0] != "lsffc_cosim":      # a dotted path of the package itself, not a name
                    out.append((pkg, *ref))
    return sorted(set(out))


NAMES = listed_names()


def test_the_map_lists_names_for_every_sub_package():
    assert {p for p, _, _ in NAMES} >= {"plant", "fmi", "learning", "cosim", "control", "hybrid"}
    assert len(NAMES) > 30


@pytest.mark.parametrize("pkg, module, name", NAMES)
def test_listed_name_exists(pkg, module, name):
    try:
        mod = importlib.import_module(f"lsffc_cosim.{pkg}.{module}")
    except ModuleNotFoundError:
        pytest.fail(f"DESIGN.md lists {module}.{name} under {pkg}, but lsffc_cosim.{pkg}.{module} does not exist")
    assert hasattr(mod, name), f"DESIGN.md lists {module}.{name}, but lsffc_cosim.{pkg}.{module} has no {name!r}"
