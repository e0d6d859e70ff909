"""The actuator FMU in other hosts: libcosim (libcosimpy) gives the same numbers as fmpy and the C host, and
`fmpy compile` rebuilds the binary from the shipped sources."""
import os
import shutil
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from lsffc_cosim.fmi.chost import run_fmu
from lsffc_cosim.plant.build import build_actuator_fmu

N, H = 200, 1e-3


def fmpy_run(path):
    sig = np.array([(0.0, 0.005), (1.0, 0.005)], dtype=[("time", float), ("x_ref", float)])
    r = simulate_fmu(str(path), stop_time=N * H, step_size=H, output_interval=H, input=sig, output=["x", "force"],
                     fmi_type="CoSimulation")
    return r["x"], r["force"]


def test_libcosim_matches_fmpy():
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy._internal import get_last_error_message

    path = build_actuator_fmu("benchmark2020")
    log_output_level(CosimLogLevel.ERROR)
    exe = CosimExecution.from_step_size(step_size=int(H * 1e9))
    slave = CosimLocalSlave(fmu_path=os.path.abspath(path), instance_name="plant")
    assert slave.ptr(), get_last_error_message()
    i = exe.add_local_slave(local_slave=slave)
    vr = {v.name.decode(): v.reference for v in exe.slave_variables(i)}
    manip = CosimManipulator.create_override()
    exe.add_manipulator(manipulator=manip)
    manip.slave_real_values(i, [vr["x_ref"]], [0.005])
    last = CosimObserver.create_last_value()
    exe.add_observer(observer=last)
    x = []
    for _ in range(N):
        exe.step()
        x.append(last.last_real_values(i, [vr["x"]])[0])
    x_fmpy, _ = fmpy_run(path)
    # fmpy's first row is t = 0; libcosim's values are after each step
    assert np.max(np.abs(np.array(x) - x_fmpy[1:N + 1])) < 1e-12 * np.max(np.abs(x_fmpy))


def test_c_host_matches_fmpy():
    path = build_actuator_fmu("benchmark2020")
    r = run_fmu(path, {"x_ref": np.full(N, 0.005)}, ["x", "force"], h=H)
    x_fmpy, f_fmpy = fmpy_run(path)
    # fmpy computes each step size as a difference of times, so the last bits may differ
    assert np.max(np.abs(r["x"] - x_fmpy[1:N + 1])) < 1e-12 * np.max(np.abs(x_fmpy))
    assert np.max(np.abs(r["force"] - f_fmpy[1:N + 1])) < 1e-12 * np.max(np.abs(f_fmpy))


@pytest.mark.parametrize("fmi", [2, 3])
def test_fmpy_compile_rebuilds_from_sources(tmp_path, fmi):
    from fmpy.build import build_platform_binary
    from fmpy import extract

    src = build_actuator_fmu("benchmark2020", fmi=fmi)
    unzip = tmp_path / "u"
    extract(str(src), str(unzip))
    shutil.rmtree(unzip / "binaries")
    build_platform_binary(str(unzip))
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as z:
        for f in unzip.rglob("*"):
            z.write(f, f.relative_to(unzip).as_posix())
    assert validate_fmu(str(rebuilt)) == []
    kw = dict(stop_time=0.05, step_size=H, output_interval=H, output=["x"], fmi_type="CoSimulation",
              start_values={"inner_loop": False, "u_valve": 1e-3})
    a, b = simulate_fmu(str(rebuilt), **kw)["x"], simulate_fmu(str(src), **kw)["x"]
    assert np.max(np.abs(a)) > 0 and np.allclose(a, b, rtol=1e-12, atol=0)
