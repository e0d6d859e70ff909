"""The Slave contract: the one interface the master steps.

Two families implement it: the FMU adapter (FMI 2.0/3.0 Co-Simulation via fmpy, `lsffc_cosim.cosim.fmu_slave`) and
Python slaves (in-process `Slave` subclasses: structure, controllers, signal sources). The master cannot tell
them apart.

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
* ``live_values`` (optional class attribute): True declares that ``self.values`` holds the current outputs at
  all times (after ``setup``, every ``set`` / ``bind`` setter and every ``step``), so the master may read them
  there instead of calling ``get``. Default: detected (True for slaves using the base class's set/get/bind).
* ``types`` (optional): ``{name: "Real"|"Integer"|"Boolean"|"String"}``; a name missing from it is Real. The
  master connects Real variables only and refuses a connection whose two ends differ in type.
* ``bind(inputs, outputs) -> (set_inputs, get_outputs)`` (optional fast accessors the master uses in its loop):
  names are checked once, then ``set_inputs(values)`` equals ``set(inputs, values)`` and ``get_outputs()`` equals
  ``get(outputs)``. The base class provides it; a subclass that overrides ``set``/``get`` gets a version that
  calls them (so overriding is always safe), and may provide a faster one.

Errors: a user mistake raises `lsffc_cosim.errors.InputError`; a failure while stepping raises
`lsffc_cosim.errors.RunError` (the master adds component name and time).
"""
from __future__ import annotations

import copy
from typing import Any, Callable, Iterable, Sequence

from ..errors import InputError


class Slave:
    """Base class for Python slaves. Subclasses fill the three dicts and implement ``_do_step``.

    Values live in ``self.values`` (one flat dict over parameters, inputs and outputs); a subclass computes
    its outputs into ``self.values`` in ``_outputs()`` (called after ``setup``, ``set`` and each step).
    ``get_state`` deep-copies ``self.values`` plus whatever ``_get_internal`` returns.
    """

    inputs: dict[str, float] = {}
    outputs: dict[str, float] = {}
    parameters: dict[str, Any] = {}
    feedthrough: dict[str, set[str]] = {}
    types: dict[str, str] = {}
    live_values: bool | None = None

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

    def step_deferred(self, t: float, h: float) -> None:
        """``step`` without refreshing the outputs afterwards. The master uses it only where the next call on
        this slave sets its inputs (which refreshes them) and nothing reads its outputs in between, so the
        post-step refresh would be thrown away. Subclasses that override ``step`` or ``set`` never get it."""
        self._do_step(t, h)
        self.time = t + h

    def get_state(self) -> Any:
        return (copy.deepcopy(self.values), getattr(self, "time", 0.0), copy.deepcopy(self._get_internal()))

    def set_state(self, state: Any) -> None:
        values, t, internal = state
        # in place: accessors made by `bind` keep referring to the same dict
        self.values.clear()
        self.values.update(copy.deepcopy(values))
        self.time = t
        self._set_internal(copy.deepcopy(internal))

    def close(self) -> None:
        pass

    def bind(self, inputs: Sequence[str], outputs: Sequence[str]
             ) -> tuple[Callable[[Sequence[Any]], None], Callable[[], list[Any]]]:
        """Fast accessors ``(set_inputs(values), get_outputs() -> list)`` for fixed name lists (see module doc)."""
        inputs, outputs = tuple(inputs), tuple(outputs)
        for n in inputs:
            if n not in self.values or n in self.outputs:
                raise InputError(f"{self.name}: no settable variable {n!r}")
        for n in outputs:
            if n not in self.values:
                raise InputError(f"{self.name}: no variable {n!r}")
        cls = type(self)
        if cls.set is not Slave.set or cls.get is not Slave.get:
            slave_set, slave_get = self.set, self.get

            def set_inputs(vals: Sequence[Any]) -> None:
                slave_set(inputs, vals)

            def get_outputs() -> list[Any]:
                return slave_get(outputs)
            return set_inputs, get_outputs

        values, refresh, pairs = self.values, self._outputs, inputs

        if len(inputs) == 1:
            (a,) = inputs

            def set_inputs(vals: Sequence[Any]) -> None:
                values[a] = vals[0]
                refresh()
        elif len(inputs) == 2:
            a, b = inputs

            def set_inputs(vals: Sequence[Any]) -> None:
                values[a] = vals[0]
                values[b] = vals[1]
                refresh()
        else:
            def set_inputs(vals: Sequence[Any]) -> None:
                for n, v in zip(pairs, vals):
                    values[n] = v
                refresh()

        if len(outputs) == 1:
            (only,) = outputs

            def get_outputs() -> list[Any]:
                return [values[only]]
        else:
            def get_outputs() -> list[Any]:
                return [values[n] for n in outputs]
        return set_inputs, get_outputs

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
