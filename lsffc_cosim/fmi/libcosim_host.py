"""libcosim (libcosimpy) as a second, third-party host for our FMI 2.0 CS FMUs: tests and benchmarks cross-check
against it.

`run_in_libcosim` loads the FMUs as local slaves, applies connections (libcosim's fixed-step algorithm, i.e.
Jacobi), overrides inputs per step through a manipulator, and returns the requested variables after each step
(row k = values at ``(k + 1) h``). libcosim accepts FMI 1/2 only; an FMU it refuses raises `InputError` with
libcosim's own message instead of the segfault libcosimpy gives on a NULL slave.
"""
from __future__ import annotations

import os
from typing import Mapping, Sequence

import numpy as np

from ..errors import InputError


def run_in_libcosim(fmus: Mapping[str, os.PathLike | str], h: float, steps: int,
                    outputs: Sequence[str], inputs: Mapping[str, object] | None = None,
                    connections: Sequence[tuple[str, str]] = (),
                    parameters: Mapping[str, float] | None = None) -> dict[str, np.ndarray]:
    """Run ``steps`` steps of size ``h`` in libcosim; names are ``"component.variable"``.

    ``inputs`` maps a variable to a scalar (held) or an array of ``steps`` values (value k is set before step k);
    ``parameters`` are real initial values.
    """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy._internal import get_last_error_message

    log_output_level(CosimLogLevel.ERROR)
    exe = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    index, refs = {}, {}
    for name, path in fmus.items():
        slave = CosimLocalSlave(fmu_path=os.path.abspath(path), instance_name=name)
        if not slave.ptr():
            raise InputError(f"libcosim cannot load {path}: {get_last_error_message()}")
        index[name] = exe.add_local_slave(local_slave=slave)
        refs[name] = {v.name.decode(): v.reference for v in exe.slave_variables(index[name])}

    def where(var: str) -> tuple[int, int]:
        comp, _, name = var.partition(".")
        if comp not in refs or name not in refs[comp]:
            raise InputError(f"libcosim run: no variable {var!r}")
        return index[comp], refs[comp][name]

    for var, value in (parameters or {}).items():
        exe.real_initial_value(*where(var), float(value))
    for src, dst in connections:
        if exe.connect_real_variables(*where(src), *where(dst)) not in (0, True):
            raise InputError(f"libcosim refused the connection {src} -> {dst}: {get_last_error_message()}")
    manip = CosimManipulator.create_override()
    exe.add_manipulator(manipulator=manip)
    last = CosimObserver.create_last_value()
    exe.add_observer(observer=last)

    held, series = [], []
    for var, value in (inputs or {}).items():
        arr = np.asarray(value, dtype=float)
        (held if arr.ndim == 0 else series).append((where(var), arr))
    for (i, vr), arr in held:
        manip.slave_real_values(i, [vr], [float(arr)])
    out_where = [where(v) for v in outputs]
    result = np.empty((steps, len(outputs)))
    for k in range(steps):
        for (i, vr), arr in series:
            manip.slave_real_values(i, [vr], [float(arr[k])])
        exe.step(1)
        for j, (i, vr) in enumerate(out_where):
            result[k, j] = last.last_real_values(i, [vr])[0]
    return {v: result[:, j] for j, v in enumerate(outputs)}
