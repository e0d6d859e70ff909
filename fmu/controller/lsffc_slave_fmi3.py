"""pythonfmu3 (FMI 3.0 Co-Simulation) slave template: one lsffc-cosim Slave behind the FMI 3 API.

Same as lsffc_slave_fmi2.py for FMI 3 (Float64 variables and the `time` independent variable pythonfmu3 needs).
"""
import os
import sys
import traceback

_HERE = os.path.dirname(os.path.abspath(__file__))
if "lsffc_cosim" not in sys.modules:
    sys.path.insert(0, _HERE)

from pythonfmu3 import Boolean, Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64  # noqa: E402
from pythonfmu3.enums import Fmi3Status  # noqa: E402

from lsffc_cosim.control.fmu_python import SlaveRuntime  # noqa: E402

_CAUSALITY = {"parameter": Fmi3Causality.parameter, "input": Fmi3Causality.input, "output": Fmi3Causality.output}
_VARIABILITY = {"parameter": Fmi3Variability.fixed, "input": Fmi3Variability.continuous,
                "output": Fmi3Variability.continuous}


class LsffcSlaveFmi3(Fmi3Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.runtime = SlaveRuntime(self.resources, self.instance_name,
                                    warn=lambda msg: self.log(msg, Fmi3Status.warning))
        cfg = self.runtime.config
        self.modelName = cfg["model_identifier"]
        self.description = cfg.get("description")
        self.time = 0.0
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        for v in self.runtime.variables:
            kind, py = (Boolean, bool) if v["type"] == "Boolean" else (Float64, float)
            self.register_variable(kind(v["name"], causality=_CAUSALITY[v["causality"]],
                                        variability=_VARIABILITY[v["causality"]],
                                        getter=self.runtime.getter(v["name"], py),
                                        setter=None if v["causality"] == "output"
                                        else self.runtime.setter(v["name"], py)))

    def setup_experiment(self, start_time):
        self.runtime.t0 = float(start_time)
        self.time = float(start_time)

    def exit_initialization_mode(self):
        self.runtime.initialize()

    def do_step(self, current_time, step_size):
        try:
            self.runtime.step(current_time, step_size)
        except Exception as exc:
            self.log(f"doStep at t={current_time}: {exc}\n{traceback.format_exc()}", Fmi3Status.error)
            return False
        self.time = current_time + step_size
        return True

    def _get_fmu_state(self):
        return {"time": self.time, **self.runtime.get_state()}

    def _set_fmu_state(self, state):
        self.time = state["time"]
        self.runtime.set_state(state)
