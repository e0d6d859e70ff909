"""pythonfmu (FMI 2.0 Co-Simulation) slave template: one lsffc-cosim Slave behind the FMI 2 API.

Copied into the FMU by lsffc_cosim.control.fmu_python.build_slave_fmu. What it runs is configured by
resources/slave.json; the lsffc_cosim sources sit beside this file. Warnings of the slave (e.g. input outside the
training range) go to the FMI logger with status fmi2Warning; an exception in a step is logged and returns
fmi2Error instead of taking the host down.
"""
import os
import sys
import traceback

_HERE = os.path.dirname(os.path.abspath(__file__))
if "lsffc_cosim" not in sys.modules:
    # An importing Python host that already has lsffc_cosim loaded keeps it; otherwise use the bundled copy.
    sys.path.insert(0, _HERE)

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402

from lsffc_cosim.control.fmu_python import SlaveRuntime  # noqa: E402

_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input, "output": Fmi2Causality.output}
_VARIABILITY = {"parameter": Fmi2Variability.fixed, "input": Fmi2Variability.continuous,
                "output": Fmi2Variability.continuous}


class LsffcSlaveFmi2(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.runtime = SlaveRuntime(self.resources, self.instance_name,
                                    warn=lambda msg: self.log(msg, Fmi2Status.warning))
        cfg = self.runtime.config
        self.modelName = cfg["model_identifier"]
        self.description = cfg.get("description")
        for v in self.runtime.variables:
            kind, py = (Boolean, bool) if v["type"] == "Boolean" else (Real, float)
            self.register_variable(kind(v["name"], causality=_CAUSALITY[v["causality"]],
                                        variability=_VARIABILITY[v["causality"]],
                                        getter=self.runtime.getter(v["name"], py),
                                        setter=None if v["causality"] == "output"
                                        else self.runtime.setter(v["name"], py)))

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.runtime.t0 = float(start_time)

    def exit_initialization_mode(self):
        self.runtime.initialize()

    def do_step(self, current_time, step_size):
        try:
            self.runtime.step(current_time, step_size)
        except Exception as exc:  # report through the FMI logger, never crash the host
            self.log(f"doStep at t={current_time}: {exc}\n{traceback.format_exc()}", Fmi2Status.error)
            return False
        return True

    def _get_fmu_state(self):
        return self.runtime.get_state()

    def _set_fmu_state(self, state):
        self.runtime.set_state(state)
