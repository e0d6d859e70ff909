"""Scenario files: TOML (or an SSP, see `ssp`) -> a validated `Scenario` -> slaves, master, inputs.

TOML layout (names are interface)::

    [simulation]
    step = 0.001                    # communication step, s
    stop = 2.0                      # s
    algorithm = "sampled-data"      # default; or "gauss-seidel", "jacobi" (see cosim.master)
    # optional: order = ["plant", "ctrl"] (gauss-seidel stepping order), t0, loops = "iterate",
    #           loop_tolerance, extrapolation (0..3), realtime (factor), bounds = { "plant.x" = [-0.1, 0.1] },
    #           fastpath = true (compiled loop when every component is a C FMU (FMI 2/3) or a slave with a C form)

    [components.plant]
    fmu = "actuator.fmu"            # relative to this file; or: actuator = "sharghi2020" (built on demand)
    parameters = { inner_loop = false }
    # optional: rate = 4 (steps every 4 communication steps)

    [components.ctrl]
    slave = "pidf"                  # a built-in slave (lsffc_cosim.cosim.registry)
    parameters = { kp = 50.0, ki = 10.0 }

    [[connections]]
    from = "plant.x"
    to = "ctrl.x"

    [inputs."ctrl.x_ref"]
    signal = "sine"                 # sine|chirp|step|ramp|square|constant|table, with its parameters
    amplitude = 0.01
    frequency = 1.0
    # or: file = "x_ref.csv"        (header; time in s, value; held between samples)

    [record]
    variables = ["plant.x", "ctrl.u"]

Parameters of Python slaves named ``model`` or ending in ``file`` are paths relative to the scenario file.
`load_scenario(path)` checks everything that can be checked without simulating (unknown tables and keys, types,
files, components, variables, causalities, types of connected variables, algebraic loops, signal parameters) and
raises `InputError` naming the file and the offending entry.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError, RunError
from ..userfiles import load_toml
from .graph import split_name
from .master import ALGORITHMS, DEFAULT_ALGORITHM, Master
from .registry import is_path_param, make_slave
from .ssp import import_ssp
from .signals import Signal, load_table_csv, make_signal

SIM_KEYS = {"step", "stop", "algorithm", "t0", "loops", "loop_tolerance", "extrapolation", "realtime", "bounds",
            "fastpath", "order"}
MASTER_OPTIONS = ("loops", "loop_tolerance", "extrapolation", "realtime", "bounds", "order")
COMP_KEYS = {"fmu", "slave", "actuator", "parameters", "rate", "fmi"}


@dataclass
class ComponentSpec:
    name: str
    kind: str                 # "fmu" | "slave" | "actuator"
    source: str               # FMU path (absolute), built-in slave name, or actuator parameter set
    parameters: dict = field(default_factory=dict)
    rate: int = 1
    fmi: int = 2


@dataclass
class InputSpec:
    ref: str
    kind: str                 # "signal" | "file"
    function: Signal          # what the master evaluates
    signal: str = ""          # signal kind
    params: dict = field(default_factory=dict)
    file: str = ""            # absolute path for "file"


@dataclass
class Scenario:
    """A validated scenario. ``slaves()`` builds fresh slaves; ``master()`` a `Master`; ``inputs()`` functions."""

    path: Path
    step: float
    stop: float
    algorithm: str = DEFAULT_ALGORITHM
    t0: float = 0.0
    options: dict = field(default_factory=dict)
    components: dict[str, ComponentSpec] = field(default_factory=dict)
    connections: list[tuple[str, str]] = field(default_factory=list)
    input_specs: dict[str, InputSpec] = field(default_factory=dict)
    record: list[str] | None = None

    def fmu_path(self, c: ComponentSpec) -> Path:
        if c.kind == "fmu":
            return Path(c.source)
        if c.kind == "actuator":
            from ..plant.build import build_actuator_fmu

            return Path(build_actuator_fmu(c.source, fmi=c.fmi))
        raise ValueError(f"{c.name} is not an FMU component")

    def slaves(self) -> dict:
        """The components, built; FMUs each in a process of their own with ``options["isolate"]``
        (`isolated.IsolatedFMU`, `run --isolate`)."""
        from .fmu_slave import FMUSlave
        from .isolated import IsolatedFMU

        fmu_class = IsolatedFMU if self.options.get("isolate") else FMUSlave
        out = {}
        for name, c in self.components.items():
            where = f"{self.path}: [components.{name}]: "
            if c.kind == "slave":
                out[name] = make_slave(c.source, name, c.parameters, where=where)
            else:
                try:
                    out[name] = fmu_class(self.fmu_path(c), name, c.parameters)
                except InputError as exc:
                    raise InputError(f"{where}{exc}") from None
        return out

    def document(self, relative_to: Path | None = None) -> dict:
        """The TOML-layout document of this scenario (`scenario_to_dict`)."""
        return scenario_to_dict(self, relative_to)

    def inputs(self) -> dict[str, Signal]:
        return {ref: spec.function for ref, spec in self.input_specs.items()}

    def master(self, slaves: dict | None = None) -> Master:
        slaves = self.slaves() if slaves is None else slaves
        opts = {k: v for k, v in self.options.items() if k in MASTER_OPTIONS}
        rates = {n: c.rate for n, c in self.components.items() if c.rate != 1}
        try:
            return Master(slaves, self.connections, self.step, self.algorithm, t0=self.t0, rates=rates, **opts)
        except InputError as exc:
            raise InputError(f"{self.path}: {exc}") from None

    def validate(self) -> Master:
        """Build slaves and master and check inputs and record names (no simulation). Python slaves are also
        set up once (that checks their parameters and model files; FMUs were checked against their model
        description)."""
        slaves = self.slaves()
        for name, s in slaves.items():
            if self.components[name].kind == "slave":
                try:
                    s.setup(self.t0)
                except InputError as exc:
                    raise InputError(f"{self.path}: [components.{name}]: {exc}") from None
                except (ValueError, FileNotFoundError) as exc:
                    raise InputError(f"{self.path}: [components.{name}]: {exc}") from None
                except Exception as exc:  # a KeyError/TypeError is the slave's bug, not bad input
                    raise RunError(f"{self.path}: [components.{name}]: setup failed: "
                                   f"{type(exc).__name__}: {exc}") from exc
                finally:
                    s.close()
        m = self.master(slaves)
        n = int(round((self.stop - self.t0) / self.step))
        try:
            m._external({ref: (lambda t: 0.0 * t) for ref in self.input_specs}, min(n, 2))
            m._record_list(self.record, {split_name(r): None for r in self.input_specs})
        except InputError as exc:
            raise InputError(f"{self.path}: {exc}") from None
        return m


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a TOML scenario or an ``.ssp`` (see `lsffc_cosim.cosim.ssp`)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scenario {path} not found")
    if path.suffix.lower() == ".ssp":
        doc, base = import_ssp(path)
        scn = scenario_from_dict(doc, base, confine=base.parent)   # a package's files stay inside it
        scn.path = path
    else:
        doc = load_toml(path)
        scn = scenario_from_dict(doc, path)
    scn.validate()
    return scn


def _num(where, key, v, positive=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise InputError(f"{where}: {key!r} must be a number, got {v!r}")
    if positive and v <= 0:
        raise InputError(f"{where}: {key!r} must be > 0, got {v!r}")
    return float(v)


#: most communication steps of one run: beyond, the time grid t0 + k h is no longer exact in doubles, and no run of
#: this tool (about 1 us per step at best) would end
MAX_STEPS = 2 ** 40


def check_steps(where: str, step: float, stop: float, t0: float = 0.0) -> int:
    """The number of steps from ``t0`` to ``stop``; `InputError` when it is absurd (not finite or > MAX_STEPS)."""
    n = (stop - t0) / step
    if not math.isfinite(n) or n > MAX_STEPS:
        raise InputError(f"{where}: stop - t0 = {stop - t0:g} s at step {step:g} s is {n:.3g} steps; at most "
                         f"{MAX_STEPS:.3g} (a larger step or an earlier stop)")
    return int(round(n))


def scenario_from_dict(doc: dict, path: Path, confine: Path | None = None) -> Scenario:
    """The description of a parsed scenario document (TOML layout), checked entry by entry. With ``confine``
    (an unpacked SSP) every file the scenario names must resolve inside that folder."""
    unknown = sorted(set(doc) - {"simulation", "components", "connections", "inputs", "record"})
    if unknown:
        raise InputError(f"{path}: unknown table [{unknown[0]}]; expected simulation, components, connections, "
                         "inputs, record")
    files = _Files(path.parent, confine)
    scn = _simulation(doc.get("simulation"), path)
    comps = doc.get("components")
    if not isinstance(comps, dict) or not comps:
        raise InputError(f"{path}: missing [components.NAME] tables")
    for name, c in comps.items():
        scn.components[name] = _component(name, c, f"{path}: [components.{name}]", files)
    scn.connections.extend(_connections(doc.get("connections", []), path))
    ins = doc.get("inputs", {})
    if not isinstance(ins, dict):
        raise InputError(f"{path}: inputs must be tables [inputs.\"comp.var\"]")
    for ref, spec in ins.items():
        scn.input_specs[ref] = _input(ref, spec, f"{path}: [inputs.\"{ref}\"]", files)
    rec = doc.get("record")
    if rec is not None:
        scn.record = _record(rec, f"{path}: [record]")
    return scn


@dataclass(frozen=True)
class _Files:
    """Where the scenario's relative paths resolve (its folder), and the folder they must stay in (an unpacked
    SSP package) or None."""

    base: Path
    confine: Path | None

    def resolve(self, where: str, what: str, ref: str) -> Path:
        p = (self.base / ref).resolve()
        if self.confine is not None and not p.is_relative_to(self.confine.resolve()):
            raise InputError(f"{where}: {what} {ref!r} resolves outside the package (refused)")
        return p


def _simulation(sim, path: Path) -> Scenario:
    """The [simulation] table: step, stop, t0, algorithm (an empty `Scenario` holding them) and the options."""
    if not isinstance(sim, dict):
        raise InputError(f"{path}: missing [simulation] table (step, stop, algorithm)")
    where = f"{path}: [simulation]"
    bad = sorted(set(sim) - SIM_KEYS)
    if bad:
        raise InputError(f"{where}: unknown key {bad[0]!r}; keys: {', '.join(sorted(SIM_KEYS))}")
    for k in ("step", "stop"):
        if k not in sim:
            raise InputError(f"{where}: missing {k!r}")
    step = _num(where, "step", sim["step"], positive=True)
    stop = _num(where, "stop", sim["stop"], positive=True)
    t0 = _num(where, "t0", sim.get("t0", 0.0))
    algorithm = sim.get("algorithm", DEFAULT_ALGORITHM)
    if algorithm not in ALGORITHMS:
        raise InputError(f"{where}: algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    if stop <= t0:
        raise InputError(f"{where}: stop ({stop}) must be after t0 ({t0})")
    n = (stop - t0) / step
    check_steps(where, step, stop, t0)
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise InputError(f"{where}: stop - t0 = {stop - t0} is not a whole number of steps of {step}")
    return Scenario(path=path, step=step, stop=stop, algorithm=algorithm, t0=t0, options=_options(sim, where))


def _options(sim: dict, where: str) -> dict:
    """The run options of the [simulation] table (loops, loop_tolerance, extrapolation, realtime, fastpath,
    order, bounds), each checked."""
    options = {k: sim[k] for k in ("loops", "loop_tolerance", "extrapolation", "realtime", "fastpath", "order")
               if k in sim}
    if "order" in options and not (isinstance(options["order"], list) and
                                   all(isinstance(c, str) for c in options["order"])):
        raise InputError(f"{where}: order must be a list of component names, e.g. order = [\"plant\", \"ctrl\"]")
    if "bounds" in sim:
        b = sim["bounds"]
        if not isinstance(b, dict):
            raise InputError(f"{where}: bounds must be a table {{\"comp.var\" = [lo, hi]}}")
        options["bounds"] = {}
        for ref, v in b.items():
            if not (isinstance(v, list) and len(v) == 2):
                raise InputError(f"{where}: bounds of {ref!r} must be [lo, hi]")
            options["bounds"][ref] = (_num(where, ref, v[0]), _num(where, ref, v[1]))
    if "fastpath" in options and not isinstance(options["fastpath"], bool):
        raise InputError(f"{where}: fastpath must be true or false")
    if "realtime" in options:
        options["realtime"] = _num(where, "realtime", options["realtime"], positive=True)
    if "loop_tolerance" in options:
        options["loop_tolerance"] = _num(where, "loop_tolerance", options["loop_tolerance"], positive=True)
    if "loops" in options and options["loops"] not in ("error", "iterate"):
        raise InputError(f"{where}: loops must be \"error\" or \"iterate\", got {options['loops']!r}")
    ex = options.get("extrapolation")
    if ex is not None and not isinstance(ex, dict) and (isinstance(ex, bool) or not isinstance(ex, int)
                                                        or not 0 <= ex <= 3):
        raise InputError(f"{where}: extrapolation must be an order 0..3 or a table {{\"comp.var\" = order}}, "
                         f"got {ex!r}")
    return options


def _component(name: str, c, where: str, files: _Files) -> ComponentSpec:
    """One [components.NAME] table: an FMU file, a built-in slave (its path parameters resolved) or an actuator
    parameter set, with its parameters, rate and FMI version."""
    if not isinstance(c, dict):
        raise InputError(f"{where}: must be a table")
    if "." in name:
        raise InputError(f"{where}: component names cannot contain '.'")
    bad = sorted(set(c) - COMP_KEYS)
    if bad:
        raise InputError(f"{where}: unknown key {bad[0]!r}; keys: fmu or slave or actuator, parameters, rate")
    kinds = [k for k in ("fmu", "slave", "actuator") if k in c]
    if len(kinds) != 1:
        raise InputError(f"{where}: needs exactly one of 'fmu = \"path\"', 'slave = \"name\"', "
                         "'actuator = \"parameter set\"'")
    kind = kinds[0]
    src = c[kind]
    if not isinstance(src, str) or not src:
        raise InputError(f"{where}: {kind!r} must be a non-empty string")
    params = c.get("parameters", {})
    if not isinstance(params, dict):
        raise InputError(f"{where}: parameters must be a table, e.g. parameters = {{ kp = 1.0 }}")
    if kind == "fmu":
        p = files.resolve(where, "FMU", src)
        if not p.is_file():
            raise InputError(f"{where}: FMU file {src!r} not found (looked for {p})")
        src = str(p)
    if kind == "slave":
        params = {k: (str(files.resolve(where, f"parameter {k!r}", v))
                      if isinstance(v, str) and is_path_param(k) else v) for k, v in params.items()}
    rate = c.get("rate", 1)
    if isinstance(rate, bool) or not isinstance(rate, int) or rate < 1:
        raise InputError(f"{where}: rate must be a positive integer, got {rate!r}")
    fmi = c.get("fmi", 2)
    if fmi not in (2, 3):
        raise InputError(f"{where}: fmi must be 2 or 3, got {fmi!r}")
    return ComponentSpec(name, kind, src, dict(params), rate, fmi)


def _connections(conns, path: Path) -> list[tuple[str, str]]:
    """The [[connections]] array: (from, to) pairs of "comp.var" names."""
    if not isinstance(conns, list):
        raise InputError(f"{path}: connections must be an array of tables: [[connections]] from = ..., to = ...")
    out: list[tuple[str, str]] = []
    for i, cn in enumerate(conns, start=1):
        where = f"{path}: connection {i}"
        if not isinstance(cn, dict) or set(cn) != {"from", "to"}:
            raise InputError(f"{where}: needs exactly 'from' and 'to'")
        if not all(isinstance(cn[k], str) for k in ("from", "to")):
            raise InputError(f"{where}: 'from' and 'to' must be strings 'comp.var'")
        split_name(cn["from"], f"{where}: ")
        split_name(cn["to"], f"{where}: ")
        out.append((cn["from"], cn["to"]))
    return out


def _input(ref: str, spec, where: str, files: _Files) -> InputSpec:
    """One [inputs."comp.var"] table: a CSV file (held table) or a built-in signal with its parameters."""
    split_name(ref, f"{where}: ")
    if not isinstance(spec, dict):
        raise InputError(f"{where}: must be a table with 'file' or 'signal'")
    if ("file" in spec) == ("signal" in spec):
        raise InputError(f"{where}: needs exactly one of 'file = \"x.csv\"' or 'signal = \"sine\"'")
    if "file" in spec:
        if set(spec) != {"file"}:
            raise InputError(f"{where}: a file input takes no other keys, got {sorted(set(spec) - {'file'})}")
        f = spec["file"]
        if not isinstance(f, str):
            raise InputError(f"{where}: file must be a path string")
        fp = files.resolve(where, "input file", f)
        if not fp.is_file():
            raise InputError(f"{where}: input file {f!r} not found (looked for {fp})")
        return InputSpec(ref, "file", load_table_csv(fp), file=str(fp))
    kind = spec["signal"]
    params = {k: v for k, v in spec.items() if k != "signal"}
    return InputSpec(ref, "signal", make_signal(kind, where=where, **params), signal=kind, params=params)


def _record(rec, where: str) -> list[str]:
    """The [record] table: the variables to record."""
    if not isinstance(rec, dict) or set(rec) != {"variables"} or not isinstance(rec["variables"], list) \
            or not all(isinstance(v, str) for v in rec["variables"]):
        raise InputError(f"{where}: expected variables = [\"comp.var\", ...]")
    return list(rec["variables"])


def scenario_to_dict(scn: Scenario, relative_to: Path | None = None) -> dict:
    """The TOML-layout document of a scenario (paths relative to ``relative_to`` where possible)."""

    def rel(p: str) -> str:
        if relative_to is None:
            return p
        try:
            return str(Path(p).resolve().relative_to(relative_to.resolve()))
        except ValueError:
            return p

    sim = {"step": scn.step, "stop": scn.stop, "algorithm": scn.algorithm}
    if scn.t0:
        sim["t0"] = scn.t0
    for k, v in scn.options.items():
        sim[k] = {r: list(b) for r, b in v.items()} if k == "bounds" else v
    comps = {}
    for name, c in scn.components.items():
        d: dict[str, Any] = {c.kind: rel(c.source) if c.kind == "fmu" else c.source}
        if c.parameters:
            d["parameters"] = dict(c.parameters)
        if c.rate != 1:
            d["rate"] = c.rate
        if c.kind == "actuator" and c.fmi != 2:
            d["fmi"] = c.fmi
        comps[name] = d
    doc: dict[str, Any] = {"simulation": sim, "components": comps,
                           "connections": [{"from": a, "to": b} for a, b in scn.connections]}
    if scn.input_specs:
        doc["inputs"] = {ref: ({"file": rel(s.file)} if s.kind == "file" else {"signal": s.signal, **s.params})
                         for ref, s in scn.input_specs.items()}
    if scn.record is not None:
        doc["record"] = {"variables": list(scn.record)}
    return doc
