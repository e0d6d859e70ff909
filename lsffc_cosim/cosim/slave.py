"""The Slave contract: the one interface the master steps.

Two families implement it: the FMU adapter (FMI 2.0/3.0 Co-Simulation via fmpy, `lsffc_cosim.cosim.fmu_slave`) and
native Python slaves (structure, controllers, signal sources). The master cannot tell them apart.

Semantics (FMI-like, fixed-step):

* ``inputs``, ``outputs``, ``parameters``: ordered dicts ``name -> start value`` (floats; booleans as 0/1).
* ``feedthrough``: ``{output: set of inputs it depends on directly}`` (FMI "dependencies"). An output missing
  from the dict depends on no input (it is a function of the state only), which lets a Gauss-Seidel master
  order components and detect algebraic loops.
* ``setup(t0)``: apply parameters, initialise the state at ``t0``; outputs are valid afterwards.
* ``set(names, values)`` / ``get(names)``: inputs and parameters in, outputs (or any variable) out. Outputs read
  after ``set`` of inputs reflect those inputs (direct feedthrough).
* ``step(t, h)``: advance from ``t`` to ``t + h`` with the inputs held constant (zero-order hold).
* ``get_state()`` / ``set_state(s)``: an opaque snapshot; restoring it and repeating the same calls
  reproduces the same outputs bit for bit.
* ``close()``: free resources; safe to call twice.

Errors: a user mistake raises `lsffc_cosim.errors.InputError`; a failure while stepping raises
`lsffc_cosim.errors.RunError` (the master adds component name and time).
"""
from __future__ import annotations

import copy
from typing import Any, Iterable, Sequence

from ..errors import InputError


class Slave:
    """Base class for native slaves. Subclasses fill the three dicts and implement ``_do_step``.

    Values live in ``self.values`` (one flat dict over parameters, inputs and outputs); a subclass computes
    its outputs into ``self.values`` in ``_outputs()`` (called after ``setup``, ``set`` and each step).
    ``get_state`` deep-copies ``self.values`` plus whatever ``_get_internal`` returns.
    """

    inputs: dict[str, float] = {}
    outputs: dict[str, float] = {}
    parameters: dict[str, Any] = {}
    feedthrough: dict[str, set[str]] = {}

    def __init__(self, name: str = "slave", parameters: dict[str, Any] | None = None):
        self.name = name
        self.values: dict[str, Any] = {}
        self.values.update(self.parameters)
        self.values.update(self.inputs)
        self.values.update(self.outputs)
        if parameters:
            self.set(list(parameters), list(parameters.values()))

    # -- contract -------------------------------------------------------------------------------------
    def setup(self, t0: float = 0.0) -> None:
        self.time = float(t0)
        self._setup(t0)
        self._outputs()

    def set(self, names: Sequence[str], values: Sequence[Any]) -> None:
        for n, v in zip(names, values):
            if n not in self.values or n in self.outputs:
                raise InputError(f"{self.name}: no settable variable {n!r}")
            self.values[n] = v
        if hasattr(self, "time"):
            self._outputs()

    def get(self, names: Iterable[str]) -> list[Any]:
        try:
            return [self.values[n] for n in names]
        except KeyError as exc:
            raise InputError(f"{self.name}: no variable {exc.args[0]!r}") from None

    def step(self, t: float, h: float) -> None:
        self._do_step(t, h)
        self.time = t + h
        self._outputs()

    def get_state(self) -> Any:
        return (copy.deepcopy(self.values), getattr(self, "time", 0.0), copy.deepcopy(self._get_internal()))

    def set_state(self, state: Any) -> None:
        values, t, internal = state
        self.values = copy.deepcopy(values)
        self.time = t
        self._set_internal(copy.deepcopy(internal))

    def close(self) -> None:
        pass

    # -- for subclasses -------------------------------------------------------------------------------
    def _setup(self, t0: float) -> None:
        pass

    def _do_step(self, t: float, h: float) -> None:
        raise NotImplementedError

    def _outputs(self) -> None:
        pass

    def _get_internal(self) -> Any:
        return None

    def _set_internal(self, internal: Any) -> None:
        pass
