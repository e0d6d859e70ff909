"""Characterise an actuator FMU: quasi-static loops and amplitude-dependent frequency responses.

Experiments (each one Co-Simulation run of the FMU with step ``dt``: FMI 2.0 in the compiled C host, FMI 3.0
through `lsffc_cosim.cosim.fmu_slave.FMUSlave`, slower):

* **valve loop** (inner loop off): triangle ``u_valve`` at ``loop_hz`` with amplitudes in % of the rated command
  (1/K_v when the FMU has the parameter ``K_v``, else ``u_sat``), output ``spool``;
* **velocity loop** (inner loop off): triangle ``u_valve`` at ``velocity_hz`` (the piston integrates the flow, so
  a slow loop would run into the end stops or the pressure limit of a stiff specimen), output ``xdot``;
* **position loop** (inner loop on): triangle ``x_ref`` at ``loop_hz`` with amplitudes in % of ``x_max``, output ``x``;
* **frequency response** (inner loop on): sine ``x_ref`` per amplitude and frequency; after ``settle_s`` the
  fundamental of x is fitted over an integer number of periods: gain |X/X_ref| and phase (deg).

Loop width: on the last period, the command at which the output crosses its mid level (the mean of its extremes)
on the rising branch minus the command on the falling branch; positive for the usual counter-clockwise lag.
It is reported in command units and in % of the command range (rated command or x_max) and of the amplitude.

Results (`characterize` returns the same dict it writes):

``characterization.json`` (rewritten after each group of experiments, ``complete`` false until the end): ``fmu``,
``model``, ``command_unit``, ``rated_command``, ``x_max_m``, ``dt_s``,
``overrides``, ``config``, ``valve_loops`` / ``velocity_loops`` / ``position_loops`` (lists of ``{amplitude,
amplitude_pct, frequency_hz, width, width_pct_of_range, width_pct_of_amplitude, peak_output, end_stop}``; units: the
command unit for valve/velocity loops, m for the position loop; ``peak_output`` in the output's SI unit),
``frequency_response`` (list of ``{amplitude_m, amplitude_pct, points: [{frequency_hz, gain, phase_deg}]}``), and
``valve_loop_width_pct`` (the valve loop width at the largest valve amplitude, % of the rated command).
``loops.png`` (one row per plant: spool vs command, velocity vs command, x - x_ref vs x_ref; last period) and
``frequency_response.png`` (gain and phase per amplitude).
"""
from __future__ import annotations

import math
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import json_safe, write_json
from ..figures import save_png, subplots
from ..errors import InputError
from ..progress import Progress

REQUIRED = {"input": ("x_ref", "u_valve"), "output": ("x", "xdot", "spool"), "parameter": ("inner_loop",)}


@dataclass
class CharacterizationConfig:
    dt: float = 1e-3
    loop_hz: float = 0.05
    loop_periods: int = 2
    velocity_hz: float = 0.5
    valve_amplitudes_pct: tuple = (5.0, 20.0, 50.0)        # of the rated command
    velocity_amplitudes_pct: tuple = (3.0, 5.0, 10.0)      # of the rated command
    position_amplitudes_pct: tuple = (2.0, 5.0, 20.0)      # of x_max
    fr_amplitudes_pct: tuple = (1.0, 5.0, 20.0)            # of x_max
    fr_frequencies_hz: tuple = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
    settle_s: float = 1.0
    fit_s: float = 1.0

    def check(self) -> None:
        for name in ("dt", "loop_hz", "velocity_hz", "settle_s", "fit_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"characterize: {name} must be a positive number, got {v!r}")
        if int(self.loop_periods) < 2:
            raise InputError(f"characterize: loop_periods must be >= 2 (the last period is measured), got "
                             f"{self.loop_periods}")
        for name in ("valve_amplitudes_pct", "velocity_amplitudes_pct", "position_amplitudes_pct",
                     "fr_amplitudes_pct", "fr_frequencies_hz"):
            vals = getattr(self, name)
            if not vals or not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in vals):
                raise InputError(f"characterize: {name} must be a non-empty list of positive numbers, got {vals!r}")
        if max(self.fr_frequencies_hz) >= 0.5 / self.dt:
            raise InputError(f"characterize: frequency {max(self.fr_frequencies_hz)} Hz is not below the Nyquist "
                             f"frequency {0.5 / self.dt:g} Hz of dt = {self.dt} s")


@dataclass
class Plant:
    path: Path
    fmi: int
    model: str
    command_unit: str
    rated_command: float
    x_max: float
    parameters: dict = field(default_factory=dict)   # start values of the Real parameters


def open_plant(path, overrides: dict | None = None) -> Plant:
    """Read and check the FMU: an FMI 2.0 or 3.0 Co-Simulation FMU with the actuator's variables (InputError
    naming what is wrong). ``overrides``: parameter name -> value, checked to exist."""
    from fmpy import read_model_description

    path = Path(path)
    if not path.is_file():
        raise InputError(f"FMU {str(path)!r} does not exist")
    if not zipfile.is_zipfile(path):
        raise InputError(f"{str(path)!r} is not an FMU (not a zip file)")
    try:
        md = read_model_description(str(path))
    except Exception as exc:  # noqa: BLE001 - fmpy raises several types for unreadable descriptions
        raise InputError(f"{str(path)!r} is not a readable FMU: {exc}") from None
    if md.fmiVersion.split(".")[0] not in ("2", "3") or md.coSimulation is None:
        raise InputError(f"{path.name}: characterize needs an FMI 2.0 or 3.0 Co-Simulation FMU, got FMI "
                         f"{md.fmiVersion}{'' if md.coSimulation else ' without Co-Simulation'}")
    var = {v.name: v for v in md.modelVariables}
    for causality, names in REQUIRED.items():
        for n in names:
            if n not in var or var[n].causality != causality:
                raise InputError(f"{path.name}: not an actuator plant FMU: no {causality} {n!r}")
    real = ("Real", "Float64")
    pars = {n: float(v.start) for n, v in var.items() if v.causality == "parameter" and v.type in real}
    for n, value in (overrides or {}).items():
        if n not in var or var[n].causality != "parameter":
            raise InputError(f"{path.name}: --set {n}: no such parameter")
        if var[n].type in real:
            pars[n] = float(value)
    rated = 1.0 / pars["K_v"] if pars.get("K_v", 0) > 0 else pars.get("u_sat", 1.0)
    x_max = pars.get("x_max", 0.05)
    fmi = int(md.fmiVersion.split(".")[0])
    return Plant(path, fmi, md.modelName, var["u_valve"].unit or "1", rated, x_max, pars)


def triangle(t, amplitude: float, freq: float) -> np.ndarray:
    """Zero-mean triangle starting at 0 and rising: amplitude * (2/pi) asin(sin(2 pi f t))."""
    return amplitude * (2 / np.pi) * np.arcsin(np.sin(2 * np.pi * freq * t))


def loop_width(cmd, out) -> float:
    """Rising-branch minus falling-branch command where ``out`` crosses its mid level; NaN if it does not cross
    once each way (``cmd`` and ``out`` sampled over one period)."""
    cmd, out = np.asarray(cmd, float), np.asarray(out, float)
    level = 0.5 * (out.max() + out.min())
    s = out - level
    dc = np.gradient(cmd)
    up = [k for k in np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0)) if dc[k] > 0]
    dn = [k for k in np.flatnonzero((s[:-1] > 0) & (s[1:] <= 0)) if dc[k] < 0]
    if len(up) != 1 or len(dn) != 1 or not np.ptp(out) > 0:
        return float("nan")

    def at(k):
        f = s[k] / (s[k] - s[k + 1])
        return cmd[k] + f * (cmd[k + 1] - cmd[k])

    return float(at(up[0]) - at(dn[0]))


def fundamental(t, y, freq: float) -> complex:
    """Complex amplitude a + jb of y ~ c + a sin(w t) + b cos(w t) (least squares)."""
    w = 2 * np.pi * freq
    M = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(M, y, rcond=None)[0]
    return complex(a, b)


def _run(plant: Plant, inputs: dict, outputs: list, dt: float, params: dict) -> dict:
    """{output: array}, row k = the outputs after step k (input row k held over that step)."""
    if plant.fmi == 2:
        from ..fmi.chost import run_fmu

        r = run_fmu(plant.path, inputs, outputs, h=dt, parameters=params)
        return {n: r[n] for n in outputs}
    from ..cosim.fmu_slave import FMUSlave

    slave = FMUSlave(plant.path, "plant", parameters=params)
    names = list(inputs)
    u = np.column_stack([np.asarray(inputs[n], float) for n in names])
    y = np.empty((len(u), len(outputs)))
    slave.setup(0.0)
    try:
        for k, row in enumerate(u):
            slave.set(names, [float(v) for v in row])
            slave.step(k * dt, dt)
            y[k] = slave.get(outputs)
    finally:
        slave.close()
    return {n: y[:, j] for j, n in enumerate(outputs)}


def measure(fmu, config: CharacterizationConfig | None = None, overrides: dict | None = None,
            progress: bool = True, partial=None) -> tuple[dict, dict]:
    """Run every experiment on ``fmu``: (result dict as in the module docstring, traces for the loop plots).
    ``partial(result)`` is called after each group of experiments with what is measured so far."""
    cfg = config or CharacterizationConfig()
    cfg.check()
    over = dict(overrides or {})
    plant = open_plant(fmu, over)
    dt = cfg.dt
    n_runs = (len(cfg.valve_amplitudes_pct) + len(cfg.velocity_amplitudes_pct) + len(cfg.position_amplitudes_pct)
              + len(cfg.fr_amplitudes_pct) * len(cfg.fr_frequencies_hz))
    bar = Progress(n_runs, f"characterize {plant.path.name}", enabled=progress)
    done = 0
    traces = {"valve": [], "velocity": [], "position": []}

    def loops(kind, amps_pct, freq, inner, inp, out, rng):
        nonlocal done
        rows = []
        period = 1.0 / freq
        n = int(round(cfg.loop_periods * period / dt))
        t = np.arange(n) * dt
        last = t >= (cfg.loop_periods - 1) * period
        for pct in amps_pct:
            amp = pct / 100 * rng
            cmd = triangle(t, amp, freq)
            r = _run(plant, {inp: cmd}, [out, "x"], dt, {**over, "inner_loop": inner})
            # the output after step k belongs to t[k] + dt, where the held command was cmd[k]
            y = r[out]
            w = loop_width(cmd[last], y[last])
            x_peak = float(np.max(np.abs(r["x"])))
            rows.append({"amplitude": amp, "amplitude_pct": pct, "frequency_hz": freq, "width": w,
                         "width_pct_of_range": 100 * w / rng, "width_pct_of_amplitude": 100 * w / amp,
                         "peak_output": float(np.max(np.abs(y))), "end_stop": bool(x_peak > 0.98 * plant.x_max)})
            traces[kind].append((pct, cmd[last], y[last]))
            done += 1
            bar.update(done, f"{kind} loop {pct:g} %")
        return rows

    result = {"fmu": str(plant.path), "model": plant.model, "command_unit": plant.command_unit,
              "rated_command": plant.rated_command, "x_max_m": plant.x_max, "dt_s": dt, "overrides": over,
              "config": {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(cfg).items()}}
    report = partial or (lambda res: None)
    result["valve_loops"] = loops("valve", cfg.valve_amplitudes_pct, cfg.loop_hz, False, "u_valve", "spool",
                                  plant.rated_command)
    report(json_safe(result))
    result["velocity_loops"] = loops("velocity", cfg.velocity_amplitudes_pct, cfg.velocity_hz, False, "u_valve",
                                     "xdot", plant.rated_command)
    report(json_safe(result))
    result["position_loops"] = loops("position", cfg.position_amplitudes_pct, cfg.loop_hz, True, "x_ref", "x",
                                     plant.x_max)
    report(json_safe(result))
    fr = []
    for pct in cfg.fr_amplitudes_pct:
        amp = pct / 100 * plant.x_max
        points = []
        for f in cfg.fr_frequencies_hz:
            n_fit = int(round(max(1, math.ceil(cfg.fit_s * f)) / f / dt))
            n_settle = int(round(math.ceil(cfg.settle_s * f) / f / dt))
            t = np.arange(n_settle + n_fit) * dt
            u = amp * np.sin(2 * np.pi * f * t)
            r = _run(plant, {"x_ref": u}, ["x"], dt, {**over, "inner_loop": True})
            tt, yy = t[n_settle:] + dt, r["x"][n_settle:]
            H = fundamental(tt, yy, f) / amp
            # the held input's fundamental is the sine times the ZOH response (1 - e^{-jwh})/(jwh)
            w = 2 * np.pi * f
            H /= (1 - np.exp(-1j * w * dt)) / (1j * w * dt)
            points.append({"frequency_hz": f, "gain": abs(H), "phase_deg": math.degrees(np.angle(H))})
            done += 1
            bar.update(done, f"frequency response {pct:g} % at {f:g} Hz")
        fr.append({"amplitude_m": amp, "amplitude_pct": pct, "points": points})
    result["frequency_response"] = fr
    widest = max(result["valve_loops"], key=lambda r: r["amplitude"])
    result["valve_loop_width_pct"] = widest["width_pct_of_range"]
    bar.close("done")
    return json_safe(result), traces  # NaN (a loop that does not cross) -> None: standard JSON


def characterize(fmu, out_dir=None, config: CharacterizationConfig | None = None, overrides: dict | None = None,
                 progress: bool = True, compare=None) -> dict:
    """`measure` ``fmu`` (and ``compare``, another plant FMU, with the same configuration, without overrides);
    with ``out_dir`` write ``characterization.json`` (the compared plant's result under ``"compare"``),
    ``loops.png`` (one row per plant) and ``frequency_response.png``, each all or nothing. Returns the JSON dict."""
    if compare is not None:
        open_plant(compare)  # bad input is refused before the long runs
    out_dir = None if out_dir is None else Path(out_dir)

    def partial(res):  # results as they are produced: the JSON so far, marked incomplete
        out_dir.mkdir(parents=True, exist_ok=True)
        write_json(out_dir / "characterization.json", {**res, "complete": False})

    result, traces = measure(fmu, config, overrides, progress, partial if out_dir is not None else None)
    rows = {result["model"]: (result, traces)}
    if compare is not None:
        other, other_traces = measure(compare, config, None, progress)
        result["compare"] = other
        rows[other["model"] if other["model"] not in rows else f"{other['model']} (compare)"] = (other, other_traces)
    result["complete"] = True
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        plot_loops(rows, out_dir / "loops.png")
        plot_frequency_response(result, out_dir / "frequency_response.png")
        write_json(out_dir / "characterization.json", result)
    return result


def plot_loops(results: dict, path, dpi: int = 70) -> Path:
    """One row of three loop panels (spool vs command, velocity vs command, x - x_ref vs x_ref) per entry of
    ``results`` (label -> (result dict, traces)); written atomically."""
    fig, axes = subplots(len(results), 3, figsize=(11, 3.2 * len(results)), squeeze=False)
    for row, (label, (res, traces)) in zip(axes, results.items()):
        unit = res["command_unit"]
        rated = res["rated_command"]
        for pct, c, y in traces["valve"]:
            row[0].plot(100 * c / rated, 100 * y, label=f"{pct:g} %")
        row[0].set(xlabel="valve command (% of rated)", ylabel="spool opening (%)",
                   title=f"{label}: valve, {res['valve_loops'][0]['frequency_hz']:g} Hz")
        for pct, c, y in traces["velocity"]:
            row[1].plot(c, 1e3 * y, label=f"{pct:g} %")
        row[1].set(xlabel=f"valve command ({unit})", ylabel="piston velocity (mm/s)",
                   title=f"velocity, {res['velocity_loops'][0]['frequency_hz']:g} Hz, inner loop off")
        for pct, c, y in traces["position"]:  # the diagonal removed, so the loop is visible
            row[2].plot(1e3 * c, 1e6 * (y - c), label=f"{pct:g} % x_max")
        row[2].set(xlabel="x_ref (mm)", ylabel="x - x_ref (um)",
                   title=f"position, {res['position_loops'][0]['frequency_hz']:g} Hz, inner loop on")
        for ax in row:
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path, dpi=dpi)


def plot_frequency_response(res: dict, path) -> Path:
    fig, (ag, ap) = subplots(2, 1, figsize=(6, 5.5), sharex=True)
    for fr in res["frequency_response"]:
        f = [p["frequency_hz"] for p in fr["points"]]
        label = f"{1e3 * fr['amplitude_m']:g} mm ({fr['amplitude_pct']:g} % x_max)"
        ag.semilogx(f, [p["gain"] for p in fr["points"]], "o-", label=label)
        ap.semilogx(f, [p["phase_deg"] for p in fr["points"]], "o-", label=label)
    ag.set(ylabel="gain |X / X_ref| (-)", title=f"{res['model']}: x / x_ref, inner loop on")
    ap.set(xlabel="frequency (Hz)", ylabel="phase (deg)")
    for ax in (ag, ap):
        ax.grid(True, which="both", alpha=0.3)
    ag.legend(fontsize=8)
    fig.tight_layout()
    return save_png(fig, path, dpi=80)
