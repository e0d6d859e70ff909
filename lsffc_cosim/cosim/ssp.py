"""SSP 1.0 export and import of scenarios.

``export_ssp(scenario, out)`` writes a System Structure Package: ``SystemStructure.ssd`` (components with their
connectors, inline parameter bindings, connections, default experiment) and ``resources/*.fmu``. What SSP 1.0 has no
element for (communication step, algorithm, input signals and files, recorded variables, master options) goes into
one ``ssc:Annotation`` of type ``org.lsffc-cosim.scenario`` (JSON), with input files copied to
``resources/inputs/``. A Python slave (``slave = "pidf"``) becomes a component of type
``application/x-lsffc-cosim-slave`` with source ``lsffc-cosim:pidf`` (a model file it reads is copied to
``resources/files/``): the SSP then needs lsffc-cosim to run (the export warns); a scenario made of FMUs only
loads in other SSP tools (tested with libcosim).

``import_ssp(path)`` reads such a package (or any SSP 1.0 with FMU components and inline or ``.ssv`` parameter
bindings) back into a `Scenario`; the archive is extracted once into the cache (content-addressed).
"""
from __future__ import annotations

import hashlib
import json
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET
from xml.sax.saxutils import escape, quoteattr

from ..atomic import replacing
from ..errors import InputError
from ..fmi.spec import xml_text_problem
from ..paths import cache_dir
from ..userfiles import parse_json
from .graph import split_name
from .registry import is_path_param

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
ANNOTATION = "org.lsffc-cosim.scenario"
SLAVE_TYPE = "application/x-lsffc-cosim-slave"
FMU_TYPE = "application/x-fmu-sharedlibrary"


def _ssc_type(t: str) -> str:
    return {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String"}.get(t, "Real")


def _value_xml(v) -> tuple[str, str]:
    if isinstance(v, bool):
        return "Boolean", "true" if v else "false"
    if isinstance(v, int):
        return "Integer", str(v)
    if isinstance(v, float):
        return "Real", repr(v)
    return "String", str(v)


def export_ssp(scn: Any, out: str | Path, warn=None) -> Path:
    """Write ``scn`` (a `scenario.Scenario`) as an SSP 1.0 archive at ``out`` (written to a temporary file, then
    renamed)."""
    out = Path(out)
    warn = warn or (lambda m: print(f"warning: {m}", file=sys.stderr))
    slaves = scn.slaves()  # also checks every component once more
    doc = scn.document()
    files: dict[str, Path] = {}
    comp_xml = []
    python_slaves = []
    for name, c in scn.components.items():
        s = slaves[name]
        if c.kind == "slave":
            python_slaves.append(name)
            source, typ = f"lsffc-cosim:{c.source}", SLAVE_TYPE
        else:
            fmu = scn.fmu_path(c)
            arc = f"resources/{fmu.name}"
            if arc in files and files[arc] != fmu:
                arc = f"resources/{name}-{fmu.name}"
            files[arc] = fmu
            source, typ = arc, FMU_TYPE
        types = getattr(s, "types", {}) or {}
        conns = []
        for kind, names in (("input", s.inputs), ("output", s.outputs)):
            for v in names:
                conns.append(f'          <ssd:Connector name={quoteattr(v)} kind="{kind}">'
                             f'<ssc:{_ssc_type(types.get(v, "Real"))}/></ssd:Connector>')
        values = dict(c.parameters)
        if c.kind == "slave":
            # files a Python slave reads (a model file) travel in the package, referenced relative to it
            for p, v in values.items():
                if is_path_param(p) and isinstance(v, str) and Path(v).is_file():
                    arc = f"resources/files/{name}-{Path(v).name}"
                    files[arc] = Path(v)
                    values[p] = arc
        params = []
        for p, v in values.items():
            t, val = _value_xml(v)
            params.append(f'                  <ssv:Parameter name={quoteattr(p)}><ssv:{t} value={quoteattr(val)}/>'
                          f'</ssv:Parameter>')
        binding = ""
        if params:
            binding = ("        <ssd:ParameterBindings>\n          <ssd:ParameterBinding>\n"
                       "            <ssd:ParameterValues>\n"
                       f'              <ssv:ParameterSet version="1.0" name={quoteattr(name + "-parameters")}>\n'
                       "                <ssv:Parameters>\n" + "\n".join(params) + "\n"
                       "                </ssv:Parameters>\n              </ssv:ParameterSet>\n"
                       "            </ssd:ParameterValues>\n          </ssd:ParameterBinding>\n"
                       "        </ssd:ParameterBindings>\n")
        comp_xml.append(f'      <ssd:Component name={quoteattr(name)} type="{typ}" source={quoteattr(source)}>\n'
                        "        <ssd:Connectors>\n" + "\n".join(conns) + "\n        </ssd:Connectors>\n"
                        + binding + "      </ssd:Component>")
    conn_xml = []
    for a, b in scn.connections:
        (sc, sv), (dc, dv) = split_name(a), split_name(b)
        conn_xml.append(f"      <ssd:Connection startElement={quoteattr(sc)} startConnector={quoteattr(sv)} "
                        f"endElement={quoteattr(dc)} endConnector={quoteattr(dv)}/>")
    # what SSP 1.0 cannot say: annotation (the TOML layout as JSON, without the components' sources)
    note = {k: v for k, v in doc.items() if k != "components"}
    note["components"] = {n: {k: v for k, v in d.items() if k == "rate"} for n, d in doc["components"].items()}
    for ref, spec in scn.input_specs.items():
        if spec.kind == "file":
            arc = f"resources/inputs/{len(files)}-{Path(spec.file).name}"
            files[arc] = Path(spec.file)
            note["inputs"][ref] = {"file": arc}
    scenario_json = escape(json.dumps(note, sort_keys=True))
    ssd = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{NS['ssd']}" xmlns:ssc="{NS['ssc']}" xmlns:ssv="{NS['ssv']}"
    version="1.0" name={quoteattr(scn.path.stem)} generationTool="lsffc-cosim">
  <ssd:System name="root">
    <ssd:Elements>
{chr(10).join(comp_xml)}
    </ssd:Elements>
    <ssd:Connections>
{chr(10).join(conn_xml)}
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="{scn.t0!r}" stopTime="{scn.stop!r}"/>
  <ssc:Annotations>
    <ssc:Annotation type="{ANNOTATION}"><lsffc-scenario>{scenario_json}</lsffc-scenario></ssc:Annotation>
  </ssc:Annotations>
</ssd:SystemStructureDescription>
"""
    try:    # names and values are escaped; what XML 1.0 cannot hold at all (control characters) is refused
        ET.fromstring(ssd.encode("utf-8"))
    except ET.ParseError as exc:
        bad = next((f"{what} {text!r}" for what, text in _texts(scn) if xml_text_problem(text)), "a name or value")
        raise InputError(f"{scn.path}: cannot be written as SSP: {bad} holds a character XML cannot ({exc})") \
            from None
    with replacing(out) as part, zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        for arc, src in files.items():
            z.write(src, arc)
    for s in slaves.values():
        s.close()
    if python_slaves:
        warn(f"{out.name}: components {', '.join(python_slaves)} are lsffc-cosim Python slaves; other SSP tools need "
             "FMUs in their place")
    return out


#: limits on what a package may unpack to: total bytes, and the expansion ratio of any member above 1 MiB
MAX_UNPACKED = 1 << 30
MAX_RATIO = 100


def _check_members(path: Path, z: zipfile.ZipFile, root: Path) -> None:
    total = 0
    for info in z.infolist():
        target = (root / info.filename).resolve()
        if not target.is_relative_to(root.resolve()):
            raise InputError(f"{path}: archive member {info.filename!r} escapes the package")
        total += info.file_size
        if info.file_size > (1 << 20) and info.file_size > MAX_RATIO * max(1, info.compress_size):
            raise InputError(f"{path}: archive member {info.filename!r} expands {info.compress_size} bytes to "
                             f"{info.file_size} (more than {MAX_RATIO}x: a zip bomb?)")
    if total > MAX_UNPACKED:
        raise InputError(f"{path}: the package unpacks to {total / 2 ** 20:.0f} MiB, more than the "
                         f"{MAX_UNPACKED / 2 ** 20:.0f} MiB allowed")


def _texts(scn):
    """(what, text) of every name and string value an export writes into the SSD."""
    yield "scenario name", scn.path.stem
    for name, c in scn.components.items():
        yield "component", name
        for p, v in c.parameters.items():
            yield f"component {name!r} parameter", p
            if isinstance(v, str):
                yield f"component {name!r} parameter {p!r} value", v
    for a, b in scn.connections:
        yield "connection", f"{a} -> {b}"


def _extract(path: Path) -> Path:
    """The package unpacked into the cache (content-addressed). Concurrent runs of one package on a cold cache
    each unpack into their own temporary folder; the first rename wins and the others use its folder, which
    is complete and never deleted while in use."""
    digest = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    dest = cache_dir() / "ssp" / f"{path.stem}-{digest}"
    if (dest / "SystemStructure.ssd").is_file():
        return dest
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=dest.parent, prefix=".extract-"))
    try:
        with zipfile.ZipFile(path) as z:
            _check_members(path, z, tmp)
            z.extractall(tmp)
        if not (tmp / "SystemStructure.ssd").is_file():
            raise InputError(f"{path}: no SystemStructure.ssd in the package")
        if dest.exists() and not (dest / "SystemStructure.ssd").is_file():
            # an incomplete folder from an older version: moved aside atomically, then deleted
            junk = Path(tempfile.mkdtemp(dir=dest.parent, prefix=".stale-"))
            try:
                dest.rename(junk / "old")
            except OSError:
                pass
            shutil.rmtree(junk, ignore_errors=True)
        try:
            tmp.rename(dest)
        except OSError:
            if not (dest / "SystemStructure.ssd").is_file():
                raise
            # another run unpacked the same package first: identical content, use that one
    except (zipfile.BadZipFile, zipfile.LargeZipFile, NotImplementedError) as exc:
        raise InputError(f"{path}: not a readable SSP (zip) archive ({exc})") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return dest


def _typed(el, where: str):
    for t in ("Real", "Integer", "Boolean", "String"):
        v = el.find(f"ssv:{t}", NS)
        if v is not None:
            raw = v.get("value")
            try:
                if t == "Real":
                    return float(raw)
                if t == "Integer":
                    return int(raw)
                if t == "Boolean":
                    if raw not in ("true", "false", "1", "0"):
                        raise ValueError(raw)
                    return raw in ("true", "1")
                return raw
            except (TypeError, ValueError):
                raise InputError(f"{where}: bad {t} value {raw!r}") from None
    raise InputError(f"{where}: parameter without a value")


def _inside(root: Path, ref: str, what: str) -> Path:
    """``ref`` (relative to the package) as a file of the package; `InputError` if it resolves outside it."""
    p = (root / ref).resolve()
    if not p.is_relative_to(root.resolve()):
        raise InputError(f"{what} {ref!r} resolves outside the package (refused)")
    if not p.is_file():
        raise InputError(f"{what} {ref!r} not in the package")
    return p


#: what the lsffc-cosim annotation may hold, and the type of each entry
_NOTE_KEYS = {"simulation": dict, "components": dict, "connections": list, "inputs": dict, "record": dict}


def _check_note(path: Path, note) -> None:
    where = f"{path}: lsffc-cosim annotation"
    if not isinstance(note, dict):
        raise InputError(f"{where}: must be a JSON object, got {type(note).__name__}")
    for k, v in note.items():
        if k not in _NOTE_KEYS:
            raise InputError(f"{where}: unknown entry {k!r}")
        if not isinstance(v, _NOTE_KEYS[k]):
            raise InputError(f"{where}: {k!r} must be a JSON {_NOTE_KEYS[k].__name__}, got {type(v).__name__}")
    for name, c in note.get("components", {}).items():
        # only what SSP cannot say (the rate); a component's source and parameters come from the SSD alone
        if not isinstance(c, dict) or set(c) - {"rate"}:
            raise InputError(f"{where}: components.{name} may only hold 'rate'")


def import_ssp(path: str | Path) -> tuple[dict, Path]:
    """Read an SSP 1.0 archive into a scenario document (the TOML layout) and the path its relative names resolve
    against; `scenario.load_scenario` turns it into a validated `Scenario`."""
    path = Path(path)
    root_dir = _extract(path)
    try:
        tree = ET.parse(root_dir / "SystemStructure.ssd")
    except ET.ParseError as exc:
        raise InputError(f"{path}: SystemStructure.ssd is not valid XML: {exc}") from None
    root = tree.getroot()
    system = root.find("ssd:System", NS)
    if system is None:
        raise InputError(f"{path}: SystemStructure.ssd has no ssd:System")
    note = {}
    for ann in root.iter(f"{{{NS['ssc']}}}Annotation"):
        if ann.get("type") == ANNOTATION:
            el = ann.find("lsffc-scenario")
            note = parse_json(el.text or "{}" if el is not None else "{}", f"{path}: lsffc-cosim annotation")
            _check_note(path, note)
    comps = {}
    for k, comp in enumerate(system.iter(f"{{{NS['ssd']}}}Component"), start=1):
        name = comp.get("name")
        if not name:
            raise InputError(f"{path}: ssd:Component number {k} has no name")
        if name in comps:
            raise InputError(f"{path}: two ssd:Component elements are named {name!r}")
        where = f"{path}: component {name!r}"
        src, typ = comp.get("source", ""), comp.get("type", FMU_TYPE)
        params = {}
        for pb in comp.iter(f"{{{NS['ssd']}}}ParameterBinding"):
            psets = list(pb.iter(f"{{{NS['ssv']}}}ParameterSet"))
            ssv_source = pb.get("source")
            if ssv_source:
                ssv = _inside(root_dir, ssv_source, f"{where}: parameter file")
                try:
                    psets += list(ET.parse(ssv).getroot().iter(f"{{{NS['ssv']}}}ParameterSet"))
                except ET.ParseError as exc:
                    raise InputError(f"{where}: parameter file {ssv_source!r} is not valid XML: {exc}") \
                        from None
            prefix = pb.get("prefix", "")
            for ps in psets:
                for p in ps.iter(f"{{{NS['ssv']}}}Parameter"):
                    pname = p.get("name")
                    if not pname:
                        raise InputError(f"{where}: an ssv:Parameter has no name")
                    if prefix and pname.startswith(prefix):
                        pname = pname[len(prefix):]
                    params[pname] = _typed(p, f"{where}, parameter {pname!r}")
        d: dict[str, Any]
        if typ == SLAVE_TYPE or src.startswith("lsffc-cosim:"):
            d = {"slave": src.split(":", 1)[1]}
        else:
            d = {"fmu": str(_inside(root_dir, src, f"{where}: FMU"))}
        if params:
            d["parameters"] = params
        d.update(note.get("components", {}).get(name, {}))
        comps[name] = d
    conns = []
    for k, cn in enumerate(system.iter(f"{{{NS['ssd']}}}Connection"), start=1):
        ends = [cn.get(a) for a in ("startElement", "startConnector", "endElement", "endConnector")]
        if not all(ends):
            raise InputError(f"{path}: ssd:Connection number {k} lacks startElement, startConnector, endElement "
                             "or endConnector")
        conns.append({"from": f"{ends[0]}.{ends[1]}", "to": f"{ends[2]}.{ends[3]}"})
    sim = dict(note.get("simulation", {}))
    de = root.find("ssd:DefaultExperiment", NS)
    stop_time = de.get("stopTime") if de is not None else None
    if "stop" not in sim and stop_time:
        try:
            sim["stop"] = float(stop_time)
        except ValueError:
            raise InputError(f"{path}: ssd:DefaultExperiment stopTime={stop_time!r} is not a number") \
                from None
    if "step" not in sim:
        # SSP 1.0 has no step-size element: without our annotation take the FMUs' default experiment step
        from fmpy import read_model_description

        steps = []
        for d in comps.values():
            if "fmu" in d:
                de_fmu = read_model_description(d["fmu"], validate=False).defaultExperiment
                if de_fmu is not None and de_fmu.stepSize:
                    steps.append(float(de_fmu.stepSize))
        if not steps:
            raise InputError(f"{path}: no communication step (no lsffc-cosim annotation, and no FMU states a "
                             "default step size)")
        sim["step"] = min(steps)
    sim.setdefault("stop", 1.0)
    doc = {"simulation": sim, "components": comps, "connections": conns}
    if note.get("inputs"):
        doc["inputs"] = note["inputs"]
    if note.get("record"):
        doc["record"] = note["record"]
    # relative names resolve against the extracted package (load_scenario keeps them inside it)
    return doc, root_dir / "SystemStructure.ssd"
