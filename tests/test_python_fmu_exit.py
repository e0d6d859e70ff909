"""A host that loads one of our Python FMUs exits cleanly: pythonfmu (FMI 2) and pythonfmu3 (FMI 3) reset their
static interpreter state from a library destructor after its own static destructor has freed it (a use after
free: glibc aborts about 1 exit in 100), and the FMUs' shim resets it first (fmu/controller/pyfmu_loader.c).
valgrind reports the use after free on every exit, so one run under it decides; CI installs valgrind."""
import shutil
import subprocess
import sys

import pytest

from lsffc_cosim.control.fmu_python import build_feedforward_fmu
from lsffc_cosim.learning.hysteresis import stop_operator
from lsffc_cosim.learning.inverse import InverseHysteresisModel
from ffwd_signals import DT, excitation

_HOST = r"""
import sys
from fmpy import extract, read_model_description
path, fmi = sys.argv[1], sys.argv[2]
md = read_model_description(path)
kw = dict(unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier, instanceName="h")
if fmi == "2":
    from fmpy.fmi2 import FMU2Slave
    f = FMU2Slave(guid=md.guid, **kw)
    f.instantiate(); f.setupExperiment(startTime=0.0)
else:
    from fmpy.fmi3 import FMU3Slave
    f = FMU3Slave(guid=md.instantiationToken, **kw)
    f.instantiate()
f.enterInitializationMode(); f.exitInitializationMode()
f.doStep(0.0, 1e-3)
f.terminate(); f.freeInstance()
print("stepped")
"""


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed (.ci/run installs it)")
@pytest.mark.parametrize("fmi", [2, 3])
def test_a_host_exits_without_a_use_after_free(tmp_path, fmi):
    x = excitation(600, 0.01, 0)
    model = InverseHysteresisModel(n_operators=6, kernel="linear", tune=False).fit(
        x, 30 * x + 5 * stop_operator(x, 0.002), DT)
    fmu = build_feedforward_fmu(model.save(tmp_path / "m.npz"), tmp_path / f"p{fmi}.fmu", fmi=fmi)
    log = tmp_path / "valgrind.log"
    r = subprocess.run(["valgrind", "--undef-value-errors=no", "--num-callers=12", f"--log-file={log}",
                        sys.executable, "-c", _HOST, str(fmu), str(fmi)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0 and "stepped" in r.stdout, r.stderr[-2000:]
    text = log.read_text()
    assert "ERROR SUMMARY" in text                       # valgrind ran to the end
    assert "finalizePythonInterpreter" not in text, text[text.find("finalizePythonInterpreter") - 1500:][:3000]
