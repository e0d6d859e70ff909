"""A hybrid simulation as a co-simulation scenario: structure slave + rig slaves + controller + plant FMU.

Components and signal path (all stepped by `lsffc_cosim.cosim.master.Master`, sampled-data, 4096 Hz)::

    ag ──> structure ──x_t──> daq ──x_t_q──> ctrl ──u──> dac ──x_ref──> plant (FMU)
              ^                ^  └──x_m────────^                          │
              └──── f_e ───────┴──── x, force ─────────────────────────────┘

``structure`` (`StructureSlave`) integrates the numerical substructure; ``daq`` (`physical.Sensors`) adds the
sensor noise, the A/D converters and the one-sample force delay; ``dac`` (`physical.Converter`) is the D/A on the
command; ``plant`` is the benchmark2020 actuator + specimen FMU (its ``x_ref`` input drives the inner loop).
``ctrl`` is one of: ``none`` (no component: x_t_q drives the D/A), ``sample`` (PI + lead), ``poly`` (polynomial
extrapolation), ``lssvm`` / ``lssvm+fb`` (LS-SVM feed-forward, alone or plus a PI on the tracking error), or any
user slave / ``.fmu``: its input ``x_t`` (or ``x_des``, ``x_ref``) gets the target, ``x_m`` (if present) the
measurement, and its output ``u`` is the command.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DivergenceError, InputError
from .criteria import evaluate
from .excitation import load_record
from .partition import Specimen, partition
from ..control.converters import Converter
from .physical import Sensors
from .structure import StructureSlave, simulate_structure

CONTROLLERS = ("none", "sample", "poly", "lssvm", "lssvm+fb")
TARGET_INPUTS = ("x_t", "x_des", "x_ref")


@dataclass(frozen=True)
class HybridSetup:
    """Everything one run needs; `replace(setup, ...)` derives variants (trials, records, structures)."""

    structure: Any = "case1"
    record: Any = "elcentro"
    scale: float = 0.4
    controller: Any = "sample"          # a name of CONTROLLERS, a Slave, a .fmu path, or "module:Class"
    fs: float = 4096.0
    duration: float | None = None       # None: the whole record
    integrator: str = "exact"
    noise: bool = True
    seed: int = 0                       # sensor noise
    perturbation: dict | None = None    # lumped plant values (rig.NOMINAL keys); None: nominal plant
    plant: Any = "benchmark2020"        # actuator parameter set (name or JSON file) in place of the transfer system
    plant_variant: str = "linear"       # its model variant (lsffc_cosim.plant.model.VARIANTS)
    poly_order: int = 3
    poly_tau: float = 0.024
    poly_spacing: int = 1               # samples between the polynomial's nodes (vrths_sample.PolyExtrapolation)
    feedforward: Any = None             # fitted InverseHysteresisModel or a model file, for lssvm*
    feedforward_backend: str = "fmu"    # "fmu": native C FMU generated from the model; "slave": Python slave
    fb_kp: float = 0.5                  # feedback correction of lssvm+fb: u = u_ff + kp e + ki int(e)
    fb_ki: float = 20.0
    divergence_factor: float = 20.0     # |x_t| beyond this many reference peaks: unstable
    structure_fmu: bool = False         # the numerical substructure as its CasADi-generated FMU
    partition_specimen: str = "nominal"  # "nominal": KN = K - KE(nominal k_e), as a lab that knows only the
    #                                      nominal specimen; "actual": the trial's perturbed k_e is partitioned out
    fastpath: bool | str = False        # run the loop compiled (True; "auto": when every piece has a native form)

    @property
    def dt(self) -> float:
        return 1.0 / self.fs


@dataclass
class HybridRun:
    setup: HybridSetup
    time: np.ndarray
    ag: np.ndarray
    x_ref: np.ndarray                    # (n_dof, N) reference structure
    stable: bool
    J: dict | None = None                # benchmark definition: x_m is the measured (noisy, A/D) signal
    J_actuator: dict | None = None       # the same criteria on the actuator's true displacement
    signals: dict = field(default_factory=dict)   # x_m, x_t, x_num (n_dof, N), u, x_act, f_e
    wall_s: float = 0.0
    us_per_step: float = 0.0
    message: str = ""
    partial: Any = None                  # an unstable run's rows up to the divergence (cosim Results)
    fastpath: bool = False               # the loop ran compiled (cosim.fastpath)


def controller_class(spec: str) -> type:
    """The Slave class a ``module:Class`` controller names; `InputError` unless it is one (nothing else that
    the module holds is ever called)."""
    import importlib

    from ..cosim.slave import Slave

    mod, _, name = spec.partition(":")
    try:
        obj = getattr(importlib.import_module(mod), name)
    except (ImportError, AttributeError, ValueError) as exc:
        raise InputError(f"--controller {spec!r}: cannot import ({exc})") from None
    if not (isinstance(obj, type) and issubclass(obj, Slave)):
        raise InputError(f"--controller {spec!r}: {name} is a {type(obj).__name__}, not a Slave class "
                         "(lsffc_cosim.cosim.slave.Slave)")
    return obj


def _controller(setup: HybridSetup):
    """(slaves, internal connections, target inputs, measured inputs, command output) of the controller."""
    c = setup.controller
    dt = setup.dt
    if isinstance(c, str) and c in CONTROLLERS:
        if c == "none":
            return {}, [], [], [], None
        if c == "sample":
            from ..control.vrths_sample import PILeadController
            return {"ctrl": PILeadController("ctrl", parameters={"dt": dt})}, [], ["ctrl.x_t"], ["ctrl.x_m"], "ctrl.u"
        if c == "poly":
            from ..control.vrths_sample import PolyExtrapolation
            s = PolyExtrapolation("ctrl", parameters={"order": setup.poly_order, "tau": setup.poly_tau, "dt": dt,
                                                         "spacing": setup.poly_spacing})
            return {"ctrl": s}, [], ["ctrl.x_t"], [], "ctrl.u"
        from .feedforward import controller_components
        if setup.feedforward is None:
            raise InputError(f"controller {c!r} needs a trained feed-forward model (setup.feedforward)")
        return controller_components(setup.feedforward, dt, c == "lssvm+fb", setup.fb_kp, setup.fb_ki,
                                     setup.feedforward_backend)
    if isinstance(c, (str, Path)) and str(c).lower().endswith(".fmu"):
        from ..cosim.fmu_slave import FMUSlave
        s = FMUSlave(c, "ctrl")
    elif isinstance(c, str) and ":" in c:
        s = controller_class(c)("ctrl")
    elif hasattr(c, "inputs") and hasattr(c, "outputs") and hasattr(c, "step"):
        s = c
    else:
        raise InputError(f"unknown controller {c!r}: use one of {', '.join(CONTROLLERS)}, a .fmu file or "
                         "'module:Class'")
    target = next((n for n in TARGET_INPUTS if n in s.inputs), None)
    if target is None or "u" not in s.outputs:
        raise InputError(f"controller {c!r} needs an input named one of {', '.join(TARGET_INPUTS)} and an output 'u'"
                         f" (has inputs {list(s.inputs)}, outputs {list(s.outputs)})")
    return {"ctrl": s}, [], [f"ctrl.{target}"], (["ctrl.x_m"] if "x_m" in s.inputs else []), "ctrl.u"


def sampled_record(setup: HybridSetup):
    """The scaled record and its samples on the run's grid (InputError if too short to evaluate J1-J9)."""
    gm = load_record(setup.record, setup.scale)
    if setup.duration is not None:
        from ..memory import check_fits

        n = setup.duration * setup.fs
        # about 40 recorded and internal time series of doubles per sample (signals, floors, reference)
        check_fits(40 * 8 * n, f"duration {setup.duration:g} s at {setup.fs:g} Hz ({n:.3g} samples; a shorter "
                   "--duration)")
    ag = gm.sample(setup.fs, setup.duration)
    if ag.size < 64:
        raise InputError(f"record {gm.name!r}: {ag.size} samples at {setup.fs} Hz is too short to evaluate")
    return gm, ag


def build(setup: HybridSetup, plant=None):
    """Components, connections, external inputs, recorded names, stop time and the sampled record."""
    from ..cosim.fmu_slave import FMUSlave
    from .rig import plant_fmu, plant_parameters

    gm, ag = sampled_record(setup)
    if setup.partition_specimen not in ("nominal", "actual"):
        raise InputError(f"partition_specimen must be 'nominal' or 'actual', got {setup.partition_specimen!r}")
    k_e = (setup.perturbation or {}).get("k_e") if setup.partition_specimen == "actual" else None
    from .opensees_model import model_path
    if model_path(setup.structure) is not None:     # an OpenSees model file: its own slave and reference
        from .opensees import scenario_structure
        structure, part = scenario_structure(setup)
    elif setup.structure_fmu:
        from .structure_fmu import build_structure_fmu
        part = partition(setup.structure, Specimen() if k_e is None else Specimen(k_e=float(k_e)))
        structure = FMUSlave(build_structure_fmu(part, integrator=setup.integrator), "structure")
    else:
        part = partition(setup.structure, Specimen() if k_e is None else Specimen(k_e=float(k_e)))
        structure = StructureSlave("structure", part, integrator=setup.integrator, dt=setup.dt)
    daq = Sensors("daq", parameters={"seed": int(setup.seed), **({} if setup.noise else
                                                                   {"x_noise_std": 0.0, "f_noise_std": 0.0})})
    dac = Converter("dac")
    fmu = plant if plant is not None else plant_fmu(setup.plant, setup.plant_variant)
    params = {"inner_loop": True, **plant_parameters(setup.perturbation, setup.plant)}
    plant_slave = FMUSlave(fmu, "plant", parameters=params)
    ctrl_slaves, ctrl_conns, targets, measured, command = _controller(setup)
    slaves = {"structure": structure, "daq": daq, **ctrl_slaves}
    # the load cell measures the force on the specimen: an actuator model with seal friction gives it apart from
    # the hydraulic force (which also pushes the friction), the others have none (force is the specimen's)
    force = "plant.force_specimen" if "force_specimen" in plant_slave.outputs else "plant.force"
    conns = [("structure.x_t", "daq.x_t"), ("plant.x", "daq.x"), (force, "daq.force"),
             ("daq.f_e", "structure.f_e"), ("dac.out", "plant.x_ref"), *ctrl_conns,
             ("daq.x_t_q" if command is None else command, "dac.in")]
    conns += [("daq.x_t_q", t) for t in targets] + [("daq.x_m", m) for m in measured]
    slaves["dac"] = dac
    slaves["plant"] = plant_slave
    n = part.n_dof
    record = ["daq.x_m", "structure.x_t", *[f"structure.x{i + 1}" for i in range(n)], "plant.x", "dac.out",
              "daq.f_e"]
    stop = (ag.size - 1) * setup.dt
    return slaves, conns, {"structure.ag": ag}, record, stop, ag, part


_REFERENCES: dict = {}


def reference_response(setup: HybridSetup, part, ag) -> np.ndarray:
    """The whole structure's response to the record (the J reference), computed once per process for named
    structures and records: every trial of a robustness study shares it (the plant perturbation does not enter)."""
    named = all(isinstance(x, (str, Path)) for x in (setup.structure, setup.record))
    key = (str(setup.structure), str(setup.record), float(setup.scale), setup.fs, setup.duration) if named else None
    if key is not None and hasattr(part, "reference"):   # OpenSees: the file's content and the integrator enter
        key += (part.digest, part.integrator)
    if key is not None and key in _REFERENCES:
        return _REFERENCES[key].copy()
    if hasattr(part, "reference"):   # OpenSees: the model again with the nominal specimen attached
        x_ref = part.reference(ag, setup.dt)
    else:
        x_ref = simulate_structure(part.full, ag, setup.dt, integrator="exact", specimen=None)
    if key is not None:
        if len(_REFERENCES) >= 4:
            _REFERENCES.pop(next(iter(_REFERENCES)))
        _REFERENCES[key] = x_ref.copy()
    return x_ref


def predicted_target(setup: HybridSetup) -> np.ndarray:
    """The target x_t this run will ask the actuator for, predicted from the models before anything runs: the
    reference structure's interface-DOF response to the record (the J4 reference; no rig, no measured run)."""
    from dataclasses import replace

    slaves, _, _, _, _, ag, part = build(replace(setup, controller="none"))
    for s in slaves.values():
        s.close()
    return reference_response(setup, part, ag)[part.dof]


def fastpath_problem(setup: HybridSetup, plant=None) -> str | None:
    """Why this set-up's loop cannot run compiled (None if it can), checked before anything runs."""
    from ..cosim import fastpath
    from ..cosim.master import Master

    slaves, conns, *_ = build(setup, plant)
    return fastpath.unsupported(Master(slaves, conns, step=setup.dt))


def simulate(setup: HybridSetup, plant=None, progress=None) -> HybridRun:
    """Run one hybrid simulation through the master; J1-J9 against the reference (None when unstable)."""
    from ..cosim.master import Master

    slaves, conns, inputs, record, stop, ag, part = build(setup, plant)
    x_ref = reference_response(setup, part, ag)
    peak = float(np.max(np.abs(x_ref[part.dof]))) or 1e-3
    bound = setup.divergence_factor * peak
    master = Master(slaves, conns, step=setup.dt, bounds={"structure.x_t": (-bound, bound)},
                    fastpath=setup.fastpath)
    t = np.arange(ag.size) * setup.dt
    run = HybridRun(setup=setup, time=t, ag=ag, x_ref=x_ref, stable=False)
    t0 = time.perf_counter()
    try:
        res = master.run(stop, inputs=inputs, record=record, progress=progress)
    except DivergenceError as exc:
        run.fastpath = bool((getattr(exc, "results", None) and exc.results.stats.get("fastpath")))
        run.wall_s = time.perf_counter() - t0
        run.message = str(exc)
        run.partial = getattr(exc, "results", None)
        return run
    run.wall_s = time.perf_counter() - t0
    run.us_per_step = float(res.stats.get("us_per_step", 1e6 * run.wall_s / max(1, ag.size - 1)))
    run.fastpath = bool(res.stats.get("fastpath"))
    n = part.n_dof
    sig = {"x_m": res["daq.x_m"], "x_t": res["structure.x_t"],
           "x_num": np.vstack([res[f"structure.x{i + 1}"] for i in range(n)]),
           "x_act": res["plant.x"], "u": res["dac.out"], "f_e": res["daq.f_e"]}
    run.signals = sig
    run.stable = True
    run.J = evaluate(sig["x_m"], sig["x_t"], x_ref, sig["x_num"], setup.dt)
    run.J_actuator = evaluate(sig["x_act"], sig["x_t"], x_ref, sig["x_num"], setup.dt)
    return run
