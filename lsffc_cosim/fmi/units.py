"""Unit strings (``m3/(s.Pa)``, ``N.s/m``, ``1/V``) -> SI base-unit exponents for <UnitDefinitions>."""
from __future__ import annotations

import re

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
# derived units in base exponents (kg, m, s, A, K, mol, cd, rad)
KNOWN = {
    "kg": (1, 0, 0, 0, 0, 0, 0, 0), "m": (0, 1, 0, 0, 0, 0, 0, 0), "s": (0, 0, 1, 0, 0, 0, 0, 0),
    "A": (0, 0, 0, 1, 0, 0, 0, 0), "K": (0, 0, 0, 0, 1, 0, 0, 0), "mol": (0, 0, 0, 0, 0, 1, 0, 0),
    "cd": (0, 0, 0, 0, 0, 0, 1, 0), "rad": (0, 0, 0, 0, 0, 0, 0, 1),
    "N": (1, 1, -2, 0, 0, 0, 0, 0), "Pa": (1, -1, -2, 0, 0, 0, 0, 0), "J": (1, 2, -2, 0, 0, 0, 0, 0),
    "W": (1, 2, -3, 0, 0, 0, 0, 0), "V": (1, 2, -3, -1, 0, 0, 0, 0), "Hz": (0, 0, -1, 0, 0, 0, 0, 0),
    "1": (0,) * 8,
}
_TOKEN = re.compile(r"\s*(\(|\)|/|\.|\*|[A-Za-z]+-?\d*|\d+)")


def base_exponents(unit: str) -> dict[str, int]:
    """``"m3/(s.Pa)"`` -> ``{"kg": -1, "m": 4, "s": 1}`` (non-zero exponents only). ValueError if unknown."""
    tokens = _TOKEN.findall(unit)
    if "".join(tokens).replace(" ", "") != unit.replace(" ", ""):
        raise ValueError(f"cannot parse unit {unit!r}")
    pos = 0

    def factor():
        nonlocal pos
        tok = tokens[pos]
        pos += 1
        if tok == "(":
            v = product()
            if pos >= len(tokens) or tokens[pos] != ")":
                raise ValueError(f"unbalanced parentheses in unit {unit!r}")
            pos += 1
            return v
        m = re.fullmatch(r"([A-Za-z]+)(-?\d*)|(\d+)", tok)
        if m is None:
            raise ValueError(f"cannot parse unit {unit!r}")
        if m.group(3):
            if m.group(3) != "1":
                raise ValueError(f"cannot parse unit {unit!r}")
            return [0] * 8
        name, exp = m.group(1), int(m.group(2) or 1)
        if name not in KNOWN:
            raise ValueError(f"unknown unit {name!r} in {unit!r}")
        return [e * exp for e in KNOWN[name]]

    def product():
        nonlocal pos
        v = factor()
        while pos < len(tokens) and tokens[pos] in "/.*":
            op = tokens[pos]
            pos += 1
            w = factor()
            v = [a - b if op == "/" else a + b for a, b in zip(v, w)]
        return v

    v = product()
    if pos != len(tokens):
        raise ValueError(f"cannot parse unit {unit!r}")
    return {b: e for b, e in zip(BASE, v) if e}
