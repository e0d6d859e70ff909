"""Actuator parameter sets: JSON data files in ``models/actuator/``, checked against one schema.

A parameter file holds, for every key of `SCHEMA`, ``{"value": v, "unit": "...", "source": "..."}`` in SI units
(the command unit ``cmd`` is the set's own: ``m`` for benchmark2020, ``V`` for sharghi2020 and hifij), plus
``command_unit`` and a free-text ``description``. Every value states where it comes from or the assumption made.

`load_params` returns a `ParamSet`: a plain ``dict[str, float]`` (SI) with the set's metadata as attributes.
Integer-like structural keys (``valve_order``) and the Boolean default ``inner_loop`` are floats in that dict too.

`HYSTERESIS` is an optional group (valve hysteresis and threshold, seal friction, two-chamber cylinder): a set may
carry none, some or all of its keys; every key present is range-checked like the others, and the ``hysteretic``
variant of the model refuses a set that lacks any of them (`require_hysteresis`, naming the missing keys).
"""
from __future__ import annotations

import math
from pathlib import Path

from ..errors import InputError
from ..paths import MODELS_DIR
from ..userfiles import json_number, load_json

PARAM_DIR = MODELS_DIR / "actuator"
BUILTIN = ("benchmark2020", "sharghi2020", "hifij", "lab25kn", "lab25kn-paper", "hifij-hysteretic")

# key -> (unit template, lower bound, strict lower bound?, description). "{cmd}" is the set's command unit.
SCHEMA: dict[str, tuple[str, float | None, bool, str]] = {
    "A": ("m2", 0.0, True, "piston area"),
    "beta_e": ("Pa", 0.0, True, "effective bulk modulus of the oil"),
    "V_t": ("m3", 0.0, True, "total compressed oil volume (both chambers)"),
    "k_q": ("m3/s", 0.0, True, "valve flow gain: load flow at full spool opening (spool = 1)"),
    "k_c": ("m3/(s.Pa)", 0.0, False, "valve flow-pressure coefficient"),
    "C_l": ("m3/(s.Pa)", 0.0, False, "cross-piston leakage coefficient"),
    "m": ("kg", 0.0, True, "moving mass (piston, rod and specimen)"),
    "c": ("N.s/m", 0.0, False, "viscous damping (actuator friction and specimen)"),
    "k": ("N/m", 0.0, False, "specimen stiffness"),
    "valve_wn": ("rad/s", 0.0, True, "servo-valve natural frequency (2nd-order valve)"),
    "valve_zeta": ("1", 0.0, True, "servo-valve damping ratio (2nd-order valve)"),
    "valve_tau": ("s", 0.0, True, "servo-valve time constant (1st-order valve)"),
    "K_v": ("1/{cmd}", 0.0, True, "valve static gain: spool opening per unit of valve command"),
    "kp": ("{cmd}/m", 0.0, False, "inner proportional loop gain: valve command per metre of error"),
    "ref_gain": ("1", None, False, "gain on x_ref in the inner loop (the benchmark's 'gain')"),
    "u_sat": ("{cmd}", 0.0, True, "valve-command saturation (symmetric)"),
    "p_s": ("Pa", 0.0, True, "supply minus return pressure (nonlinear orifice flow)"),
    "F_c": ("N", 0.0, False, "Coulomb friction force (nonlinear variant)"),
    "v_s": ("m/s", 0.0, True, "velocity scale of the smooth Coulomb friction tanh(xdot/v_s)"),
    "x_max": ("m", 0.0, True, "stroke limit (end stops at +-x_max, nonlinear variant)"),
    "k_stop": ("N/m", 0.0, False, "end-stop stiffness"),
    "c_stop": ("N.s/m", 0.0, False, "end-stop damping"),
    "valve_order": ("1", None, False, "servo-valve model order, 1 or 2 (structural, fixed at build time)"),
    "inner_loop": ("1", None, False, "default of the Boolean parameter inner_loop (1 on, 0 off)"),
}
# The optional group the ``hysteretic`` variant needs: key -> (unit, lower bound, strict?, description, upper bound
# (exclusive) or None). Widths are fractions of the rated command 1/K_v (the datasheet convention: "% of rated
# current"), so a width of 1 would be 100 % of the command range.
HYSTERESIS: dict[str, tuple[str, float | None, bool, str, float | None]] = {
    "valve_hysteresis": ("1", 0.0, False, "servo-valve hysteresis: loop width command-to-spool, fraction of the "
                         "rated command 1/K_v (increasing minus decreasing command for the same spool)", 1.0),
    "valve_threshold": ("1", 0.0, False, "servo-valve threshold/dead band: spool opening below which no flow "
                        "passes (overlap), fraction of full opening", 1.0),
    "valve_tau_tm": ("s", 0.0, True, "torque-motor time constant (first-order lag of the command ahead of the "
                     "hysteresis)", None),
    "valve_slew": ("1/s", 0.0, True, "largest rate of the torque-motor signal, rated commands per second "
                   "(large-signal limit; 1/slew = 0-100 % time)", None),
    "area_ratio": ("1", 0.0, True, "rod-side to cap-side piston area A_B/A_A (1: double-ended, equal areas); "
                   "A is A_A", None),
    "V_A0": ("m3", 0.0, True, "oil volume of chamber A (cap side) at x = 0, lines and valve ports included", None),
    "V_B0": ("m3", 0.0, True, "oil volume of chamber B (rod side) at x = 0, lines and valve ports included", None),
    "p_t": ("Pa", 0.0, False, "tank (return) pressure; the supply pressure is p_t + p_s", None),
    "F_s": ("N", 0.0, False, "static (break-away) seal friction, the peak of the Stribeck curve (>= F_c)", None),
    "v_st": ("m/s", 0.0, True, "Stribeck velocity: friction falls from F_s to F_c as exp(-(xdot/v_st)^2)", None),
    "c_seal": ("N.s/m", 0.0, False, "viscous seal friction of the actuator (c stays the specimen's and any other "
               "viscous damping)", None),
}
COMMAND_UNITS = ("m", "V")


def unit_of(key: str, command_unit: str) -> str:
    """SI unit string of parameter ``key`` for a set whose valve command is in ``command_unit``."""
    return (SCHEMA[key] if key in SCHEMA else HYSTERESIS[key])[0].replace("{cmd}", command_unit)


def has_hysteresis(p: dict) -> bool:
    """True when ``p`` carries every key of the optional `HYSTERESIS` group."""
    return all(k in p for k in HYSTERESIS)


def require_hysteresis(p: dict, what: str = "the hysteretic variant") -> None:
    """InputError naming the `HYSTERESIS` keys ``p`` lacks (the set's name in the message)."""
    missing = [k for k in HYSTERESIS if k not in p]
    if missing:
        name = getattr(p, "name", "") or "custom"
        raise InputError(f"parameter set {name!r}: {what} needs the hysteresis parameter(s) {', '.join(missing)} "
                         f"(see models/actuator/lab25kn.json for the format)")


class ParamSet(dict):
    """``dict[str, float]`` of SI values; ``name``, ``command_unit``, ``description``, ``sources`` as attributes."""

    name: str = ""
    command_unit: str = "m"
    description: str = ""
    sources: dict[str, str]

    def copy(self) -> "ParamSet":
        new = ParamSet(self)
        new.name, new.command_unit, new.description = self.name, self.command_unit, self.description
        new.sources = dict(getattr(self, "sources", {}))
        return new


def resolve(name_or_path) -> Path:
    """Path of a built-in set name or of a user JSON file; InputError naming it when it does not exist."""
    if isinstance(name_or_path, (str, Path)) and str(name_or_path) in BUILTIN:
        return PARAM_DIR / f"{name_or_path}.json"
    path = Path(name_or_path)
    if path.suffix.lower() != ".json" and not path.exists():
        raise InputError(
            f"unknown parameter set {str(name_or_path)!r}: use one of {', '.join(BUILTIN)} or a .json file")
    if not path.is_file():
        raise InputError(f"parameter file {str(path)!r} does not exist")
    return path


def write_copy(name_or_path, out_dir, overrides: dict, name: str, why: str) -> Path:
    """``OUT_DIR/NAME.json``: the parameter set ``name_or_path`` with the values of ``overrides`` (SI) replaced,
    everything else equal (e.g. an element switched off to measure its share); each replaced value's source and
    the description say ``why``. Use it as ``--plant FILE``."""
    import json

    from ..atomic import write_text

    doc = json.loads(resolve(name_or_path).read_text())
    unknown = [k for k in overrides if k not in doc["parameters"]]
    if unknown:
        raise InputError(f"{resolve(name_or_path)}: no parameter {', '.join(map(repr, unknown))} to replace")
    doc["name"] = name
    doc["description"] = f"{why}: " + doc.get("description", "")
    for k, v in overrides.items():
        doc["parameters"][k] = {**doc["parameters"][k], "value": v, "source": why}
    return write_text(Path(out_dir) / f"{name}.json", json.dumps(doc, indent=1))


def load_params(name_or_path) -> ParamSet:
    """Load and check a parameter set: built-in name, JSON path, a `ParamSet`, or a flat ``{key: SI value}`` dict
    (optional ``command_unit``, default ``"m"``) such as a modified copy of a loaded set.

    Raises `InputError` naming the file and the key for a missing or unknown key, a wrong unit, a non-finite
    value or one outside its physical range.
    """
    if isinstance(name_or_path, dict):
        if isinstance(name_or_path, ParamSet):
            return name_or_path.copy()
        raw, where = name_or_path, "parameter dict"
        if "parameters" not in raw:  # a flat {key: SI value} dict (e.g. a modified copy of a loaded set)
            flat = {k: v for k, v in raw.items() if k not in ("command_unit", "name")}
            cmd = raw.get("command_unit", "m")
            raw = {"name": raw.get("name", "custom"), "command_unit": cmd,
                   "parameters": {k: {"value": v, "unit": unit_of(k, cmd) if k in SCHEMA or k in HYSTERESIS else "?"}
                                  for k, v in flat.items()}}
    else:
        path = resolve(name_or_path)
        where = f"parameter file {str(path)!r}"
        raw = load_json(path, "parameter file")
    if not isinstance(raw, dict) or "parameters" not in raw:
        raise InputError(f"{where}: expected an object with 'parameters'")
    cmd = raw.get("command_unit")
    if cmd not in COMMAND_UNITS:
        raise InputError(f"{where}: command_unit must be one of {COMMAND_UNITS}, got {cmd!r}")
    entries = raw["parameters"]
    missing = [k for k in SCHEMA if k not in entries]
    unknown = [k for k in entries if k not in SCHEMA and k not in HYSTERESIS]
    if missing:
        raise InputError(f"{where}: missing parameter(s) {', '.join(missing)}")
    if unknown:
        raise InputError(f"{where}: unknown parameter(s) {', '.join(unknown)}")
    out = ParamSet()
    out.sources = {}
    for key, entry in entries.items():
        if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
            raise InputError(f"{where}: parameter {key!r} needs 'value' and 'unit'")
        expected = unit_of(key, cmd)
        if entry["unit"] != expected:
            raise InputError(f"{where}: parameter {key!r} has unit {entry['unit']!r}, expected {expected!r}")
        out[key] = json_number(entry["value"], where, f"parameter {key!r} value")
        out.sources[key] = str(entry.get("source", ""))
    check_values(out, where)
    out.name = str(raw.get("name", getattr(name_or_path, "stem", "custom")))
    out.command_unit = cmd
    out.description = str(raw.get("description", ""))
    from ..fmi.spec import xml_text_problem
    bad = xml_text_problem(out.description)
    if bad:
        raise InputError(f"{where}: description: {bad}")
    return out


def check_values(p: dict, where: str = "parameters") -> None:
    """Physical-range check of every value (the FMU repeats the same bounds at run time)."""
    for key, (_, lo, strict, desc) in SCHEMA.items():
        v = p[key]
        if not math.isfinite(v):
            raise InputError(f"{where}: parameter {key!r} ({desc}) is not finite: {v}")
        if lo is not None and (v <= lo if strict else v < lo):
            raise InputError(f"{where}: parameter {key!r} ({desc}) must be {'>' if strict else '>='} {lo}, got {v}")
    if p["valve_order"] not in (1.0, 2.0):
        raise InputError(f"{where}: parameter 'valve_order' must be 1 or 2, got {p['valve_order']}")
    if p["inner_loop"] not in (0.0, 1.0):
        raise InputError(f"{where}: parameter 'inner_loop' must be 0 or 1, got {p['inner_loop']}")
    for key, (_, lo, strict, desc, hi) in HYSTERESIS.items():
        if key not in p:
            continue
        v = p[key]
        if not math.isfinite(v):
            raise InputError(f"{where}: parameter {key!r} ({desc}) is not finite: {v}")
        if lo is not None and (v <= lo if strict else v < lo):
            raise InputError(f"{where}: parameter {key!r} ({desc}) must be {'>' if strict else '>='} {lo}, got {v}")
        if hi is not None and v >= hi:
            raise InputError(f"{where}: parameter {key!r} ({desc}) must be < {hi} (100 % of the command range), "
                             f"got {v}")
    # cross-parameter limits: the chambers keep oil over the whole stroke, the Stribeck peak is not below F_c
    if "V_A0" in p and p["V_A0"] - p["A"] * p["x_max"] <= 0:
        raise InputError(f"{where}: parameter 'V_A0' ({p['V_A0']} m3) must exceed A x_max = "
                         f"{p['A'] * p['x_max']:.6g} m3 (chamber A would be empty at x = -x_max)")
    if "V_B0" in p and "area_ratio" in p and p["V_B0"] - p["area_ratio"] * p["A"] * p["x_max"] <= 0:
        raise InputError(f"{where}: parameter 'V_B0' ({p['V_B0']} m3) must exceed area_ratio A x_max = "
                         f"{p['area_ratio'] * p['A'] * p['x_max']:.6g} m3 (chamber B would be empty at x = x_max)")
    if "F_s" in p and p["F_s"] < p["F_c"]:
        raise InputError(f"{where}: parameter 'F_s' (static friction, {p['F_s']} N) must be >= F_c ({p['F_c']} N)")
