"""Python FMUs: any Python slave (`Slave` subclass) of this package as an FMI 2.0 CS (pythonfmu) or FMI 3.0 CS
(pythonfmu3) FMU.

Build side: `build_slave_fmu` packs a slave class path, its parameters and the files it needs (a model file) into
an FMU whose resources hold the pythonfmu template from ``fmu/controller/``, a ``slave.json`` and a copy of the
``lsffc_cosim`` sources the slave needs. `build_feedforward_fmu` is the LS-SVM feed-forward controller case.

What such an FMU needs, and where it runs (`HOST_REQUIREMENTS`): a host that is itself a CPython process (FMPy,
libcosimpy, ecospy, fmu-manipulation-toolbox containers run by one of them), on Linux x86_64, whose interpreter
can import numpy; nothing else (no scipy, scikit-learn, CasADi or lsffc-cosim: the controller's run-time path
imports numpy only, and the package copy travels in the FMU). It does not load in a C host (no libpython
linkage): use the native build (`lsffc_cosim.control.fmu_native`) there and on real-time targets.

Isolation: the bundled package is imported under a name unique to the FMU's content (``lsffc_cosim_<digest>``),
and so is the template module, so two different Python FMUs in one process (or an installed lsffc-cosim) never
run each other's code. The GUID / instantiation token is derived from the FMU's content as well.

The FMI 3 FMU's binary is a small C shim (``fmu/controller/pyfmu3_shim.c``) in front of pythonfmu3's library,
which throws a C++ exception, aborting the host, from functions it does not implement
(fmi3GetNumberOfVariableDependencies and others): the shim implements the dependency queries from the
ModelStructure and returns fmi3Error for the rest; everything else is forwarded.

Run side (imported by the template inside the FMU): `SlaveRuntime` instantiates the slave, maps FMI variables to
`Slave.get`/`Slave.set`, forwards the slave's warnings to the FMI logger and turns `Slave.get_state()` into
JSON (exact for floats) for FMU state serialization.
"""
from __future__ import annotations

import base64
import hashlib
import importlib
import json
import os
import shutil
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from typing import Any, Callable
from xml.etree import ElementTree as ET

from ..atomic import replacing
from ..errors import InputError

CONFIG_NAME = "slave.json"
TEMPLATES = {2: "lsffc_slave_fmi2.py", 3: "lsffc_slave_fmi3.py"}
PACKAGE_DIR = Path(__file__).resolve().parent.parent

#: where the Python slave FMUs run (``build-fmu controller --help`` and README say the same)
HOST_REQUIREMENTS = ("pythonfmu (FMI 2) / pythonfmu3 (FMI 3) slave. Runs only in hosts that are CPython processes "
                     "(FMPy, libcosimpy, ecospy; FMU containers run by them) on Linux x86_64, and needs numpy in "
                     "that Python, nothing else (no scipy, no lsffc-cosim). It cannot load in a C host (no "
                     "libpython link): C hosts and real-time targets take --kind native.")


# -- run side -------------------------------------------------------------------------------------------------
def import_class(spec: str):
    """``"lsffc_cosim.module:Class"`` -> the class, from the package this module belongs to (inside an FMU: the
    bundled copy under its unique name, never an installed lsffc_cosim)."""
    module, _, attr = spec.partition(":")
    root = __name__.split(".")[0]
    if module == "lsffc_cosim" or module.startswith("lsffc_cosim."):
        module = root + module[len("lsffc_cosim"):]
    return getattr(importlib.import_module(module), attr)


class SlaveRuntime:
    """The slave inside a Python FMU, configured by ``resources/slave.json``.

    Config keys: ``class`` ("module:Class"), ``parameters`` (fixed values), ``file_parameters`` (parameter ->
    file name inside resources), ``variables`` (``[{name, causality, type, start}]`` in FMI order).
    """

    def __init__(self, resources: str | os.PathLike, instance_name: str, warn: Callable[[str], None] | None = None):
        self.resources = Path(resources)
        cfg = json.loads((self.resources / CONFIG_NAME).read_text())
        self.config = cfg
        params = dict(cfg.get("parameters", {}))
        for name, fname in cfg.get("file_parameters", {}).items():
            params[name] = str(self.resources / fname)
        cls = import_class(cfg["class"])
        self.slave = cls(name=instance_name, parameters=params)
        if warn is not None and hasattr(self.slave, "on_warning"):
            self.slave.on_warning = warn
        self.variables = cfg["variables"]
        self.t0 = 0.0

    def getter(self, name: str, kind: type) -> Callable[[], Any]:
        get = self.slave.get
        return lambda: kind(get((name,))[0])

    def setter(self, name: str, kind: type) -> Callable[[Any], None]:
        set_ = self.slave.set
        return lambda v: set_((name,), (kind(v),))

    def initialize(self) -> None:
        self.slave.setup(self.t0)

    def step(self, t: float, h: float) -> None:
        self.slave.step(t, h)

    def get_state(self) -> dict:
        return {"slave": encode_state(self.slave.get_state())}

    def set_state(self, state: dict) -> None:
        self.slave.set_state(decode_state(state["slave"]))


def encode_state(obj: Any) -> Any:
    """JSON-safe, exact encoding of a slave state (nested tuples/lists/dicts of numbers, numpy arrays)."""
    import numpy as np

    if isinstance(obj, np.ndarray):
        return {"__ndarray__": base64.b64encode(np.ascontiguousarray(obj).tobytes()).decode("ascii"),
                "dtype": obj.dtype.str, "shape": list(obj.shape)}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, tuple):
        return {"__tuple__": [encode_state(v) for v in obj]}
    if isinstance(obj, list):
        return [encode_state(v) for v in obj]
    if isinstance(obj, dict):
        if not all(isinstance(k, str) for k in obj):
            return {"__items__": [[encode_state(k), encode_state(v)] for k, v in obj.items()]}
        return {k: encode_state(v) for k, v in obj.items()}
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise TypeError(f"cannot serialize slave state of type {type(obj).__name__}")


def decode_state(obj: Any) -> Any:
    import numpy as np

    if isinstance(obj, list):
        return [decode_state(v) for v in obj]
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            arr = np.frombuffer(base64.b64decode(obj["__ndarray__"]), dtype=np.dtype(obj["dtype"]))
            return arr.reshape(obj["shape"]).copy()
        if "__tuple__" in obj:
            return tuple(decode_state(v) for v in obj["__tuple__"])
        if "__items__" in obj:
            return {decode_state(k): decode_state(v) for k, v in obj["__items__"]}
        return {k: decode_state(v) for k, v in obj.items()}
    return obj


# -- build side -----------------------------------------------------------------------------------------------
#: FMI 3 functions pythonfmu3 (0.3.4) leaves unimplemented (it throws from them); the shim refuses them instead
SHIM_REFUSED = ("fmi3GetClock", "fmi3SetClock", "fmi3GetBinary", "fmi3SetBinary", "fmi3GetAdjointDerivative",
                "fmi3GetIntervalDecimal", "fmi3GetIntervalFraction", "fmi3GetShiftDecimal", "fmi3GetShiftFraction",
                "fmi3SetIntervalDecimal", "fmi3SetIntervalFraction", "fmi3SetShiftDecimal", "fmi3SetShiftFraction",
                "fmi3EvaluateDiscreteStates", "fmi3ActivateModelPartition")
#: typed getters/setters pythonfmu3 throws from (the FMU has no variables of these types)
SHIM_NO_VARIABLES = tuple(f"fmi3{d}{t}" for t in ("Float32", "Int8", "Int16", "UInt8", "UInt16", "UInt32")
                          for d in ("Get", "Set"))
SHIM_ANSWERED = ("fmi3GetNumberOfVariableDependencies", "fmi3GetVariableDependencies")


def _fmi_functions(version: int = 3) -> list[tuple[str, str, str, list[str]]]:
    """(return type, name, parameter text, parameter names) of every function in fmi{version}FunctionTypes.h; a
    parameter the header leaves unnamed (``fmi2Byte[]``) gets the name ``arg<i>``."""
    import re

    from ..fmi.export import fmi_header_dir

    text = (fmi_header_dir() / f"fmi{version}FunctionTypes.h").read_text()
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    out = []
    pattern = rf"typedef\s+([\w\s\*]+?)\s*\b(fmi{version}\w+)TYPE\s*\(([^;]*?)\)\s*;"
    for ret, name, params in re.findall(pattern, text):
        params = " ".join(params.split())
        parts, names = [], []
        for i, p in ([] if params == "void" else enumerate(params.split(","))):
            p = p.strip()
            unnamed = re.fullmatch(r"(const\s+)?(\w+)\s*\[\s*\]", p)
            if unnamed:
                p = f"{unnamed.group(1) or ''}{unnamed.group(2)} arg{i}[]"
            parts.append(p)
            names.append(re.findall(r"(\w+)\s*(?:\[\s*\])?\s*$", p)[0])
        out.append((" ".join(ret.split()), name, ", ".join(parts) or params, names))
    return out


def _forwarder(version: int, ret: str, name: str, params: str, names: list[str]) -> str:
    """C function ``name`` that calls the real library's function of that name (see pyfmu_loader.c)."""
    fail = {"void": "return;", f"fmi{version}Status": f"return fmi{version}Error;",
            "fmi2Component": "return NULL;", "fmi3Instance": "return NULL;",
            "const char*": "return fmi2TypesPlatform;" if name == "fmi2GetTypesPlatform"
            else f"return fmi{version}Version;"}[ret]
    call = f"f({', '.join(names)})"
    body = f"{call};" if ret == "void" else f"return {call};"
    return (f"FMI{version}_Export {ret} {name}({params}) {{\n    static {name}TYPE *f;\n"
            f"    if (!f) f = ({name}TYPE *)real_sym(\"{name}\");\n    if (!f) {fail}\n    {body}\n}}\n")


def _shim_text(template: str, fields: dict) -> str:
    """A shim template of ``fmu/controller`` with pyfmu_loader.c inlined and every @FIELD@ filled in."""
    text = (_template_dir() / template).read_text()
    text = text.replace("@LOADER@", (_template_dir() / "pyfmu_loader.c").read_text())
    for key, value in fields.items():
        text = text.replace(f"@{key}@", value)
    return text


def fmi2_shim_source(real_name: str) -> str:
    """C source of the FMI 2 shim (``fmu/controller/pyfmu2_shim.c`` filled in): forwarders to ``real_name``."""
    fwd = [_forwarder(2, *f) for f in _fmi_functions(2)]
    return _shim_text("pyfmu2_shim.c", {"REAL": real_name, "FORWARDERS": "\n".join(fwd)})


def fmi3_shim_source(dependencies: dict[int, list[int]], real_name: str, max_vr: int) -> str:
    """C source of the FMI 3 shim (``fmu/controller/pyfmu3_shim.c`` filled in): ``dependencies`` maps each
    output value reference to the value references it depends on directly; ``max_vr``: the largest one."""
    fwd = []
    for ret, name, params, names in _fmi_functions(3):
        if name in SHIM_ANSWERED:
            continue
        if name in SHIM_REFUSED or name in SHIM_NO_VARIABLES:
            unused = " ".join(f"(void){n};" for n in names)
            ok = "nValueReferences == 0 ? fmi3OK : fmi3Error" if name in SHIM_NO_VARIABLES else "fmi3Error"
            fwd.append(f"FMI3_Export {ret} {name}({params}) {{\n    {unused}\n    return {ok};\n}}\n")
            continue
        fwd.append(_forwarder(3, ret, name, params, names))
    outs = sorted(dependencies)
    first = [0]
    deps = []
    for vr in outs:
        deps += dependencies[vr]
        first.append(len(deps))
    fields = {"REAL": real_name, "MAXVR": str(int(max_vr)), "NDEP": str(len(outs)), "NDEP1": str(max(len(outs), 1)),
              "NDEP1P": str(len(outs) + 1), "NDEPVR": str(max(len(deps), 1)),
              "OUT_VR": ", ".join(map(str, outs)) or "0", "DEP_FIRST": ", ".join(map(str, first)),
              "DEP_VR": ", ".join(map(str, deps)) or "0", "FORWARDERS": "\n".join(fwd)}
    return _shim_text("pyfmu3_shim.c", fields)


def _install_shim(entries: dict, md: ET.Element, fmi: int, tmp: Path) -> dict:
    """pythonfmu's / pythonfmu3's Linux x86_64 binary moves to ``<id>_pythonfmu[3].so``; the shim
    (`fmi2_shim_source` / `fmi3_shim_source`), compiled here, becomes ``<id>.so``, its source
    ``sources/lsffc_pyfmu<fmi>_shim.c``. FMI 2: the other platforms' binaries stay pythonfmu's own; FMI 3: they are
    dropped (pythonfmu3's throw from unimplemented functions would end their hosts), the FMU is for Linux x86_64."""
    from ..cbuild import compile_c
    from ..errors import RunError
    from ..fmi.export import fmi_header_dir

    ident = md.find("CoSimulation").get("modelIdentifier")
    platform, tool = ("linux64", "pythonfmu") if fmi == 2 else ("x86_64-linux", "pythonfmu3")
    binary = f"binaries/{platform}/{ident}.so"
    if binary not in entries:
        raise RunError(f"{tool} built no {binary}")
    real = f"{ident}_{tool}.so"
    if fmi == 2:
        text = fmi2_shim_source(real)
    else:
        deps = {int(o.get("valueReference")): [int(d) for d in o.get("dependencies", "").split()]
                for o in md.find("ModelStructure").findall("Output")}
        text = fmi3_shim_source(deps, real, max(int(v.get("valueReference")) for v in md.find("ModelVariables")))
    src = tmp / f"pyfmu{fmi}_shim.c"
    src.write_text(text)
    lib = tmp / f"{ident}_shim{fmi}.so"
    compile_c(["-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-std=c99", f"-I{fmi_header_dir()}", str(src),
               "-ldl"], lib, f"the FMI {fmi} shim")
    item, data = entries.pop(binary)
    out = dict(entries) if fmi == 2 else {k: v for k, v in entries.items() if not k.startswith("binaries/")}
    out[f"binaries/{platform}/{real}"] = (item, data)
    out[binary] = (item, lib.read_bytes())
    out[f"sources/lsffc_pyfmu{fmi}_shim.c"] = (item, src.read_bytes())
    return out


def _template_dir() -> Path:
    from ..paths import FMU_SRC_DIR

    return FMU_SRC_DIR / "controller"


def slave_variables(slave) -> list[dict]:
    """FMI variable list of a Slave instance: parameters (bool -> Boolean, number -> Real; strings are fixed at
    build time and not exposed; ``tunable`` when the slave lists them in its ``tunable`` attribute, i.e. it reads
    them at every step, else ``fixed``), inputs, outputs; each with its start value and unit (``units``)."""
    out = []
    for name, start in slave.parameters.items():
        value = slave.values[name]
        if isinstance(value, str) or value is None:
            continue
        declared = getattr(slave, "types", {}).get(name)
        if declared not in (None, "Real", "Boolean"):
            continue
        kind = "Boolean" if declared == "Boolean" or isinstance(start, bool) else "Real"
        out.append({"name": name, "causality": "parameter", "type": kind,
                    "start": bool(value) if kind == "Boolean" else float(value),
                    "variability": "tunable" if name in getattr(slave, "tunable", ()) else "fixed"})
    for name in slave.inputs:
        out.append({"name": name, "causality": "input", "type": "Real", "start": float(slave.values[name])})
    for name in slave.outputs:
        out.append({"name": name, "causality": "output", "type": "Real", "start": float(slave.values[name])})
    units, docs = getattr(slave, "units", {}), getattr(slave, "descriptions", {})
    for v in out:
        if units.get(v["name"]):
            v["unit"] = units[v["name"]]
        if docs.get(v["name"]):
            v["description"] = docs[v["name"]]
    return out


#: what a Python slave FMU bundles: the package's top-level modules and these files / sub-packages (the slave
#: contract, the controllers and the learning core); the rest (plant, fmi, cosim master, hybrid, paper, cli) is
#: never needed inside a controller FMU.
BUNDLED = ("cosim/__init__.py", "cosim/slave.py", "control", "learning")


def _package_files() -> list[tuple[Path, str]]:
    """(source file, path inside the package) of the lsffc_cosim sources a slave FMU bundles."""
    out = []
    for src in sorted(PACKAGE_DIR.rglob("*.py")):
        rel = src.relative_to(PACKAGE_DIR)
        if "__pycache__" in rel.parts:
            continue
        if len(rel.parts) > 1 and not any(rel.as_posix() == b or rel.parts[0] == b for b in BUNDLED):
            continue
        out.append((src, rel.as_posix()))
    return out


def _digest(parts: list[bytes]) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(hashlib.sha256(p).digest())
    return h.hexdigest()


def build_slave_fmu(slave_class: str, out: str | os.PathLike, *, fmi: int = 2, parameters: dict | None = None,
                    files: dict[str, str | os.PathLike] | None = None, model_identifier: str = "LsffcSlave",
                    description: str = "", default_step: float = 1e-3, units: dict[str, str] | None = None) -> Path:
    """Build a Python slave FMU for ``slave_class`` ("lsffc_cosim.module:Class") and write it to ``out`` atomically.

    ``parameters`` are fixed values passed to the slave's constructor; ``files`` maps a parameter name to a
    file (or directory) that is embedded in resources and passed to the slave as its path at run time.
    ``default_step``: the DefaultExperiment step size; ``units``: variable units on top of the slave's ``units``.
    """
    if fmi not in TEMPLATES:
        raise InputError(f"--fmi must be 2 or 3, got {fmi!r}")
    out = Path(out)
    if out.suffix != ".fmu":
        raise InputError(f"output {out} must end in .fmu")
    parameters = dict(parameters or {})
    files = {k: Path(v) for k, v in (files or {}).items()}
    for name, path in files.items():
        if not path.exists():
            raise FileNotFoundError(f"{name}: no such file {path}")
    cls = import_class(slave_class)

    with tempfile.TemporaryDirectory(prefix="lsffc_pyfmu_") as tmp:
        tmp = Path(tmp)
        stage = tmp / "project"
        stage.mkdir()
        file_params = {}
        for name, path in files.items():
            dest = stage / f"{name}{''.join(path.suffixes)}"
            (shutil.copytree if path.is_dir() else shutil.copy2)(path, dest)
            file_params[name] = dest.name
        # Instantiate once here: checks the model and gives the variable list with start values.
        probe = cls(name="probe", parameters={**parameters, **{k: str(stage / v) for k, v in file_params.items()}})
        variables = slave_variables(probe)
        for v in variables:
            if (units or {}).get(v["name"]):
                v["unit"] = units[v["name"]]
        cfg = {"class": slave_class, "parameters": parameters, "file_parameters": file_params,
               "variables": variables, "model_identifier": model_identifier,
               "description": description or (cls.__doc__ or "").strip().splitlines()[0],
               "feedthrough": {k: sorted(v) for k, v in getattr(probe, "feedthrough", {}).items()},
               "default_experiment": [0.0, 1.0, float(default_step)]}
        probe.close()
        template = (_template_dir() / TEMPLATES[fmi]).read_bytes()
        package = _package_files()
        staged = sorted(p for p in stage.rglob("*") if p.is_file())
        # one name per content: the bundled package and the template module never collide with another FMU's
        tag = _digest([json.dumps(cfg, sort_keys=True).encode(), template, str(fmi).encode()]
                      + [rel.encode() + src.read_bytes() for src, rel in package]
                      + [p.relative_to(stage).as_posix().encode() + p.read_bytes() for p in staged])[:16]
        cfg["package"] = f"lsffc_cosim_{tag}"
        (stage / CONFIG_NAME).write_text(json.dumps(cfg, indent=1))
        for src, rel in package:
            target = stage / cfg["package"] / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, target)
        script = tmp / f"{Path(TEMPLATES[fmi]).stem}_{tag}.py"
        script.write_bytes(template)
        project_files = sorted(stage.iterdir())
        built_dir = tmp / "built"
        built_dir.mkdir()
        # The builder imports the template by module name; make sure a stale copy from another build is not reused.
        sys.modules.pop(script.stem, None)
        try:
            if fmi == 2:
                from pythonfmu.builder import FmuBuilder

                opts = dict(needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                            canHandleVariableCommunicationStepSize=True)
                built = FmuBuilder.build_FMU(script, dest=built_dir / f"{model_identifier}.fmu",
                                             project_files=project_files, **opts)
            else:
                from pythonfmu3.builder import FmuBuilder as Fmu3Builder

                opts = dict(needsExecutionTool=False, canGetAndSetFMUState=True, canSerializeFMUState=True)
                built = Fmu3Builder.build_FMU(script, dest=built_dir, project_files=project_files, **opts)
        finally:
            sys.modules.pop(script.stem, None)
            for name in [m for m in sys.modules if m == cfg["package"] or m.startswith(cfg["package"] + ".")]:
                sys.modules.pop(name)              # the builder's probe import of the bundled copy
            if str(script.parent) in sys.path:
                sys.path.remove(str(script.parent))
        with replacing(out) as part:
            _finalize(Path(built), part, cfg, fmi, tmp)
    return out


def _finalize(built: Path, dest: Path, cfg: dict, fmi: int, tmp: Path) -> None:
    """Rewrite modelDescription.xml (output dependencies and InitialUnknowns, which pythonfmu omits and
    `fmpy validate` reports; units; DefaultExperiment; description; a GUID / instantiation token derived from the
    content instead of pythonfmu's time-based one) and put the shim in front of pythonfmu's / pythonfmu3's Linux
    binary."""
    with zipfile.ZipFile(built) as zin:
        entries = {item.filename: (item, zin.read(item.filename)) for item in zin.infolist()}
    md = ET.fromstring(entries.pop("modelDescription.xml")[1])
    if cfg.get("description"):
        md.set("description", cfg["description"])
    if fmi == 2:
        _fix_structure_fmi2(md, cfg)
    else:
        _fix_structure_fmi3(md, cfg)
    entries = _install_shim(entries, md, fmi, tmp)
    _add_units_and_experiment(md, cfg, fmi)
    key = "guid" if fmi == 2 else "instantiationToken"
    md.set(key, "")
    md.attrib.pop("generationDateAndTime", None)
    digest = _digest([ET.tostring(md)] + [name.encode() + data for name, (_, data) in sorted(entries.items())])
    md.set(key, "{" + str(uuid.UUID(digest[:32])) + "}")
    xml = ET.tostring(md, encoding="UTF-8", xml_declaration=True)
    dest.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for name, data, attr in [("modelDescription.xml", xml, 0o644 << 16)] + [
                (name, data, item.external_attr) for name, (item, data) in sorted(entries.items())]:
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))   # same content, same bytes
            info.external_attr = attr
            info.compress_type = zipfile.ZIP_DEFLATED
            zout.writestr(info, data)


def _add_units_and_experiment(md: ET.Element, cfg: dict, fmi: int) -> None:
    """Units on the variables + <UnitDefinitions>, and <DefaultExperiment>, where the schema wants them."""
    from ..fmi.units import base_exponents

    units = {v["name"]: v["unit"] for v in cfg["variables"] if v.get("unit") and v["unit"] != "1"}
    for tag in ("UnitDefinitions", "DefaultExperiment"):
        old = md.find(tag)
        if old is not None:
            md.remove(old)
    if units:
        defs = ET.Element("UnitDefinitions")
        for u in sorted(set(units.values())):
            ET.SubElement(ET.SubElement(defs, "Unit", name=u), "BaseUnit",
                          {k: str(e) for k, e in base_exponents(u).items()})
        md.insert([c.tag for c in md].index("CoSimulation") + 1, defs)
    t0, t1, h = cfg["default_experiment"]
    exp = ET.Element("DefaultExperiment", startTime=repr(float(t0)), stopTime=repr(float(t1)), stepSize=repr(float(h)))
    md.insert([c.tag for c in md].index("ModelVariables"), exp)
    if fmi == 2:
        for sv in md.find("ModelVariables").findall("ScalarVariable"):
            real = sv.find("Real")
            if real is not None and sv.get("name") in units:
                real.set("unit", units[sv.get("name")])
    else:
        for var in md.find("ModelVariables"):
            if var.tag == "Float64" and var.get("name") in units:
                var.set("unit", units[var.get("name")])


def _fix_structure_fmi2(md: ET.Element, cfg: dict) -> None:
    svs = md.find("ModelVariables").findall("ScalarVariable")
    index = {sv.get("name"): i + 1 for i, sv in enumerate(svs)}
    structure = md.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outs = [v["name"] for v in cfg["variables"] if v["causality"] == "output"]
    if outs:
        node = ET.SubElement(structure, "Outputs")
        init = ET.Element("InitialUnknowns")
        for name in outs:
            deps = " ".join(str(index[d]) for d in cfg["feedthrough"].get(name, []))
            ET.SubElement(node, "Unknown", index=str(index[name]), dependencies=deps)
            ET.SubElement(init, "Unknown", index=str(index[name]), dependencies=deps)
        structure.append(init)
    for sv in svs:
        if sv.get("causality") == "output":
            sv.set("initial", "calculated")
            for real in sv:
                real.attrib.pop("start", None)


def _fix_structure_fmi3(md: ET.Element, cfg: dict) -> None:
    variables = list(md.find("ModelVariables"))
    vr = {v.get("name"): v.get("valueReference") for v in variables}
    structure = md.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    for v in cfg["variables"]:
        if v["causality"] != "output":
            continue
        deps = " ".join(vr[d] for d in cfg["feedthrough"].get(v["name"], []))
        ET.SubElement(structure, "Output", valueReference=vr[v["name"]], dependencies=deps)
    for v in cfg["variables"]:
        if v["causality"] == "output":
            deps = " ".join(vr[d] for d in cfg["feedthrough"].get(v["name"], []))
            ET.SubElement(structure, "InitialUnknown", valueReference=vr[v["name"]], dependencies=deps)


def build_feedforward_fmu(model: str | os.PathLike, out: str | os.PathLike, *, fmi: int = 2,
                          clamp: bool = False, u_min: float = -1e9, u_max: float = 1e9,
                          preview: bool = False) -> Path:
    """The LS-SVM feed-forward controller (model file embedded) as a Python slave FMU with the native build's
    interface: inputs ``x_des``, ``x_des_next`` (m), outputs ``u`` (units of the training data) and
    ``x_des_out_of_range``, tunable parameters ``clamp``, ``u_min``, ``u_max``, ``preview`` (start values here);
    DefaultExperiment step = the model's sample time."""
    from .feedforward import check_model_file

    model = Path(model)
    fitted = check_model_file(model)
    if u_min > u_max:
        raise InputError(f"u_min ({u_min}) must not be greater than u_max ({u_max})")
    return build_slave_fmu("lsffc_cosim.control.feedforward:FeedForwardController", out, fmi=fmi,
                           parameters={"clamp": bool(clamp), "u_min": float(u_min), "u_max": float(u_max),
                                       "preview": bool(preview)},
                           files={"model": model}, model_identifier="LssvmFeedForward",
                           description="LS-SVM feed-forward controller (lsffc-cosim): x_des [m] -> u",
                           default_step=float(fitted.dt_))


def build_pidf_fmu(parameters: dict, out: str | os.PathLike, *, fmi: int = 2) -> Path:
    """The PIDF controller as a Python slave FMU (inputs ``x_ref``, ``x`` (m); output ``u``; gains as
    parameters, fixed after initialization: `PIDF` reads them at setup, unlike the native build's tunable ones)."""
    from .native import PIDF_UNITS
    from .pidf import PIDF

    unknown = set(parameters) - set(PIDF.parameters)
    if unknown:
        raise InputError(f"PIDF: unknown parameter(s) {sorted(unknown)} (known: {', '.join(PIDF.parameters)})")
    probe = PIDF(parameters=parameters)
    probe.setup(0.0)  # validates tf > 0, u_min <= u_max, finiteness
    return build_slave_fmu("lsffc_cosim.control.pidf:PIDF", out, fmi=fmi, parameters=dict(parameters),
                           model_identifier="PIDFController", units=PIDF_UNITS,
                           description="PIDF controller (lsffc-cosim): parallel PID with filtered derivative "
                                       "and feed-forward")
