"""A small native FMI 2.0 CS FMU of a discrete-time linear system, built at run time with gcc.

``build_dlti_fmu(A, B, C, D, out_dir=None, name="dlti") -> Path``: ``x[k+1] = A x[k] + B u[k]``,
``y[k] = C x[k] + D u[k]`` (one update per ``fmi2DoStep``, whatever the step size), inputs ``u0..``, outputs
``y0..`` with the feedthrough that the nonzeros of D imply, Real parameters ``A_i_j``, ``B_i_j``, ``C_i_j``,
``D_i_j``, ``x0_i`` (start values = the given matrices), ``fail_time`` and Integer ``fail_status``
(fmi2DoStep at ``t >= fail_time`` returns ``fail_status``: 3 Error, 4 Fatal, other numbers as they are; -1 never
returns, -2 raises SIGSEGV). With the environment variable
``LSFFC_DLTI_COUNT`` set to a file, every instantiate/free appends +1/-1 to it (tests check hosts free instances).

It is the master's exact, controllable test double (FMU path, faults, fast path, libcosim cross-checks) and needs
nothing but gcc; the source is ``fmu/fastpath/dlti_fmu.c``. Built FMUs are cached by content.
"""
from __future__ import annotations

import hashlib
import shutil
import tempfile
import zipfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..atomic import replacing
from ..cbuild import compile_c
from ..paths import FMU_SRC_DIR, cache_dir

SOURCE = FMU_SRC_DIR / "fastpath" / "dlti_fmu.c"


def fmi2_headers() -> Path:
    import fmpy

    return Path(fmpy.__file__).parent / "c-code"


def build_dlti_fmu(A, B, C, D, out_dir=None, name: str = "dlti", x0=None) -> Path:
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    nx, nu, ny = A.shape[0], B.shape[1], C.shape[0]
    if A.shape != (nx, nx) or B.shape != (nx, nu) or C.shape != (ny, nx) or D.shape != (ny, nu):
        raise ValueError("A, B, C, D have inconsistent shapes")
    x0 = np.zeros(nx) if x0 is None else np.asarray(x0, float).ravel()
    src = SOURCE.read_text()
    key = hashlib.sha256(repr((src, name, A.tolist(), B.tolist(), C.tolist(), D.tolist(), x0.tolist())).encode()
                         ).hexdigest()[:16]
    out_dir = Path(out_dir) if out_dir is not None else cache_dir() / "dlti"
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{name}-{key}.fmu"
    if target.exists():
        return target
    guid = "{dlti-" + key + "}"
    with tempfile.TemporaryDirectory() as tmpname:
        tmp = Path(tmpname)
        (tmp / "binaries" / "linux64").mkdir(parents=True)
        (tmp / "sources").mkdir()
        so = tmp / "binaries" / "linux64" / f"{name}.so"
        start = [*A.ravel(), *B.ravel(), *C.ravel(), *D.ravel(), *x0, *np.zeros(nu), *np.zeros(ny), 1e300]
        header = (f"#define NX {nx}\n#define NU {nu}\n#define NY {ny}\n"
                  f"static const double DLTI_START[] = {{{', '.join(repr(float(v)) for v in start)}}};\n")
        (tmp / "sources" / "dlti_start.h").write_text(header)
        compile_c(["-std=c99", "-O2", "-shared", "-fPIC", "-Wall", "-Wno-unused-parameter",
                   f"-I{tmp / 'sources'}", f"-I{fmi2_headers()}", str(SOURCE)], so, f"{name}.fmu")
        shutil.copy(SOURCE, tmp / "sources" / "dlti_fmu.c")
        (tmp / "modelDescription.xml").write_text(_model_description(name, guid, A, B, C, D, x0))
        with replacing(target) as part, zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted(tmp.rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(tmp).as_posix())
    return target


def _model_description(name, guid, A, B, C, D, x0) -> str:
    nx, nu, ny = A.shape[0], B.shape[1], C.shape[0]
    vars_: list[str] = []

    def real(vname, causality, variability, start=None, initial=None):
        attrs = f'name={quoteattr(vname)} valueReference="{len(vars_)}" causality="{causality}" ' \
                f'variability="{variability}"'
        if initial:
            attrs += f' initial="{initial}"'
        inner = f'<Real start="{start!r}"/>' if start is not None else "<Real/>"
        vars_.append(f"    <ScalarVariable {attrs}>{inner}</ScalarVariable>")

    for M, lab in ((A, "A"), (B, "B"), (C, "C"), (D, "D")):
        for i in range(M.shape[0]):
            for j in range(M.shape[1]):
                real(f"{lab}_{i}_{j}", "parameter", "fixed", float(M[i, j]), "exact")
    for i in range(nx):
        real(f"x0_{i}", "parameter", "fixed", float(x0[i]), "exact")
    for i in range(nu):
        real(f"u{i}", "input", "discrete", 0.0)
    first_y = len(vars_)
    for i in range(ny):
        real(f"y{i}", "output", "discrete", None, "calculated")
    real("fail_time", "parameter", "fixed", 1e300, "exact")
    nreal = len(vars_)
    vars_.append('    <ScalarVariable name="fail_status" valueReference="0" causality="parameter" '
                 'variability="fixed" initial="exact"><Integer start="3"/></ScalarVariable>')
    first_u = nx * nx + nx * nu + ny * nx + ny * nu + nx  # 0-based index of u0
    outs = []
    for i in range(ny):
        deps = " ".join(str(first_u + j + 1) for j in range(nu) if D[i, j] != 0)
        outs.append(f'      <Unknown index="{first_y + i + 1}" dependencies="{deps}"/>')
    assert nreal == first_y + ny + 1
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{name}" guid="{guid}" generationTool="lsffc_cosim.cosim.testfmu"
    variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="{name}" canHandleVariableCommunicationStepSize="true"
      canGetAndSetFMUstate="true" canSerializeFMUstate="true">
  </CoSimulation>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.001"/>
  <ModelVariables>
{chr(10).join(vars_)}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
{chr(10).join(outs)}
    </Outputs>
    <InitialUnknowns>
{chr(10).join(outs)}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""
