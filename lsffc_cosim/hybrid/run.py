"""`run_hybrid`: one nominal hybrid simulation (+ optional robustness trials) with its report and summary.json.

Output folder: ``summary.json`` (``{"J": {"J1": ms, "J2": %, ..., "J9": %}, "stable_fraction": ...,
"trials": [...], ...}``), ``report.md`` with ``tracking.png``, ``floors.png``, ``errors.png``, ``nominal.npz``
(time series of the nominal run), ``trials.jsonl`` (one line per trial as it finishes) and ``trials.csv``.
Files are written atomically (temporary file, then rename); the summary is rewritten as trials arrive.
"""
from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..atomic import json_safe, replacing, write_json
from ..errors import InputError, RunError
from ..progress import Progress, log
from .robustness import aggregate, run_trials
from .scenario import CONTROLLERS, HybridSetup, simulate


ROWS_FILE = "nominal_rows_so_far.csv"   # a failed or diverged nominal run's rows up to the failure


def _write_rows(path: Path, results) -> None:
    with replacing(path) as tmp, tmp.open("w") as fh:
        fh.write(",".join(["time", *results.names]) + "\n")
        for t, row in zip(results.time.tolist(), results.data.tolist()):
            fh.write(",".join(map(repr, [t, *row])) + "\n")


def _with_rows(exc: RunError, out: Path) -> RunError:
    results = getattr(exc, "results", None)
    if results is None:
        return exc
    _write_rows(out / ROWS_FILE, results)
    return RunError(f"{exc} (rows so far: {out / ROWS_FILE}, {len(results)} rows)")


#: most trials of one run (each takes seconds; their records are kept in memory and in summary.json)
MAX_TRIALS = 100_000


def _clean(J):
    return None if J is None else json_safe(J)


def _name(x):
    return str(x) if isinstance(x, (str, Path)) else type(x).__name__


def validate(setup: HybridSetup) -> None:
    """Check the user's choices (files, names, numbers) before anything long runs."""
    from .integrators import INTEGRATORS
    from .model import load_structure
    from .scenario import sampled_record

    from .opensees_model import model_path
    if model_path(setup.structure) is not None:
        from .opensees import scenario_structure
        scenario_structure(setup)[0].close()   # loads and checks the model file (and the integrator) now
    else:
        load_structure(setup.structure)
        if setup.integrator not in INTEGRATORS:
            raise InputError(f"unknown integrator {setup.integrator!r}; choose one of {', '.join(INTEGRATORS)} "
                             "(newmark-implicit: OpenSees structures only)")
    from ..plant.model import check_variant
    from ..plant.params import load_params
    check_variant(setup.plant_variant)
    load_params(setup.plant)
    if setup.duration is not None and not setup.duration > 0:
        raise InputError(f"duration must be > 0 s, got {setup.duration}")
    gm, _ = sampled_record(setup)
    c = setup.controller
    if isinstance(c, str) and c not in CONTROLLERS and not c.lower().endswith(".fmu") and ":" not in c:
        raise InputError(f"unknown controller {c!r}: use one of {', '.join(CONTROLLERS)}, a .fmu file or "
                         "'module:Class'")
    if isinstance(c, str) and c.lower().endswith(".fmu") and not Path(c).is_file():
        raise FileNotFoundError(f"controller FMU {c} not found")
    if isinstance(c, str) and c not in CONTROLLERS and not c.lower().endswith(".fmu"):
        from .scenario import controller_class
        controller_class(c)
    if gm.pga == 0:
        raise InputError(f"record {gm.name!r} is all zeros")
    if isinstance(setup.seed, bool) or not isinstance(setup.seed, int) or setup.seed < 0:
        raise InputError(f"seed must be an integer >= 0, got {setup.seed!r}")


def _validation_costs(setup: HybridSetup, candidates: dict, what: str, progress: bool) -> tuple[str, dict]:
    """(best key, {key: J2 of the actuator displacement}) of one run of ``setup`` under the validation record
    (`validation_record`; same structure, rig, controller and noise seed) per candidate, ``candidates`` = {key:
    `HybridSetup` fields that differ}; a run that goes unstable costs inf, the first of equal costs wins."""
    rec = validation_record(setup.record)
    costs = {}
    bar = Progress(len(candidates), f"[hybrid] {what} on {rec}", enabled=progress)
    for i, (key, fields) in enumerate(candidates.items()):
        run = simulate(replace(setup, record=rec, fastpath="auto", **fields))
        costs[key] = run.J_actuator["J2"] if run.stable else float("inf")
        bar.update(i + 1)
    bar.close()
    return min(costs, key=costs.get), costs


def _select_in_loop(setup: HybridSetup, progress: bool, **train_kwargs):
    """(model, name, {name: J2 of the actuator}) of the `FF_VARIANTS` entry whose closed hybrid loop under the
    validation record tracks best (`_validation_costs`)."""
    from .feedforward import FF_VARIANTS, select_feedforward

    models = {}
    for name in FF_VARIANTS:
        log(f"[hybrid] feed-forward variant {name}", progress)
        models[name] = select_feedforward(name, progress=progress, **train_kwargs)[0]
    best, costs = _validation_costs(setup, {n: {"feedforward": m} for n, m in models.items()},
                                    "feed-forward variants in the loop", progress)
    return models[best], best, costs


#: (kp, ki) candidates of the PI correction for fb_gains "auto"
FB_GRID = tuple((kp, ki) for kp in (0.5, 1.0, 1.5) for ki in (10.0, 20.0))


def validation_record(record) -> str:
    """The shipped record a selection runs on: another one than the evaluated ``record``."""
    return "kobe" if str(record) == "elcentro" else "elcentro"


def select_fb_gains(setup: HybridSetup, progress: bool = False) -> dict:
    """kp, ki of `FB_GRID` with the lowest actuator J2 on a validation run (`validation_record`, same scale,
    structure, rig, noise seed and feed-forward); the costs of all candidates."""
    rec = validation_record(setup.record)
    best, costs = _validation_costs(setup, {f"kp={kp:g},ki={ki:g}": {"fb_kp": kp, "fb_ki": ki} for kp, ki in FB_GRID},
                                    "PI correction gains", progress)
    kp, ki = FB_GRID[list(costs).index(best)]
    return {"kp": kp, "ki": ki, "validation_record": rec, "validation_J_actuator_J2": costs,
            "rule": "lowest J2 of the actuator displacement on the validation record"}


#: training_band "auto": BAND_MARGIN x the frequency holding BAND_POWER of the predicted target's power
BAND_POWER, BAND_MARGIN = 0.9999, 1.25


def _training_level(setup, rms, band, kind="bln") -> tuple[float, tuple[float, float]]:
    """(rms in m, (low, high) in Hz) of the training excitation: given, default, or "auto" from the target the
    models predict for this run (`scenario.predicted_target`): the band holding `BAND_POWER` of its power (times
    `BAND_MARGIN`), the level at which the excitation's peak equals the target's (the feed-forward then stays inside
    its training range, and a hysteretic rig is trained on loops of the test's size)."""
    from .feedforward import TRAINING_BAND, TRAINING_RMS, training_signal

    x = None
    if "auto" in (rms, band):
        from .scenario import predicted_target
        x = predicted_target(setup)
    lo, hi = TRAINING_BAND
    if band == "auto":
        p = np.abs(np.fft.rfft(x - np.mean(x))) ** 2
        f = np.fft.rfftfreq(x.size, setup.dt)
        hi = float(f"{BAND_MARGIN * f[np.searchsorted(np.cumsum(p) / np.sum(p), BAND_POWER)]:.3g}")
    elif band is not None:
        hi = band
    if isinstance(hi, bool) or not isinstance(hi, (int, float)) or not lo < hi < setup.fs / 2:
        raise InputError(f"training_band must be 'auto' or an upper edge in Hz in ({lo:g}, {setup.fs / 2:g}), "
                         f"got {band!r}")
    if rms is None:
        rms = TRAINING_RMS
    elif rms == "auto":
        # crest factor at the default level (a unit rms would meet the converters' +-3.8 limit)
        crest = float(np.max(np.abs(training_signal(kind, TRAINING_RMS, (lo, hi), fs=setup.fs)))) / TRAINING_RMS
        rms = float(f"{np.max(np.abs(x)) / crest:.3g}")
    if isinstance(rms, bool) or not isinstance(rms, (int, float)) or not 0 < rms < 1:
        raise InputError(f"training_rms must be 'auto' or a number of metres in (0, 1), got {rms!r}")
    return float(rms), (lo, float(hi))


#: node spacings (samples) poly_spacing "auto" chooses from on the validation record
POLY_SPACINGS = (1, 2, 4, 8, 16, 32)


def _poly_settings(setup, tau, spacing, training, training_rms, band, plant, variant, progress) -> dict:
    """tau (s) and node spacing (samples) of the ``poly`` controller, each given, default or "auto" (identified)."""
    rule = {}
    if tau is None:
        tau = setup.poly_tau
    elif tau == "auto":
        from .feedforward import identify_delay
        from .scenario import predicted_target
        tau = identify_delay(training, training_rms, band, fs=setup.fs, params=plant, variant=variant,
                             progress=progress, target=predicted_target(setup))
        rule["tau"] = (f"phase delay of the rig on the training excitation ({training}, rms {training_rms:g} m, "
                       f"{band[0]:g}-{band[1]:g} Hz), weighted by the predicted target's power spectrum")
    if isinstance(tau, bool) or not isinstance(tau, (int, float)) or not 0 <= tau < 1:
        raise InputError(f"poly_tau must be 'auto' or a delay in seconds in [0, 1), got {tau!r}")
    costs = None
    if spacing is None:
        spacing = setup.poly_spacing
    elif spacing == "auto":
        # a wider spacing keeps the A/D quantum out of the command but puts the polynomial's largest gain at
        # fs / (2 spacing), which must miss the rig's resonances: measured, on a run under another record
        rec = validation_record(setup.record)
        best, costs = _validation_costs(
            setup, {str(m): {"controller": "poly", "poly_tau": float(tau), "poly_spacing": m} for m in POLY_SPACINGS},
            "poly node spacing", progress)
        spacing = int(best)
        rule["spacing"] = (f"lowest J2 of the actuator displacement on the validation record {rec} among "
                           f"{', '.join(map(str, POLY_SPACINGS))} samples")
    if isinstance(spacing, bool) or not isinstance(spacing, int) or spacing < 1:
        raise InputError(f"poly_spacing must be 'auto' or an integer >= 1 (samples), got {spacing!r}")
    out = {"tau_s": float(tau), "spacing": int(spacing), "order": setup.poly_order, "rule": rule}
    if costs is not None:
        out["validation_J_actuator_J2"] = costs
    return out


#: a window whose lead-in (|ag| below this fraction of the record's peak) is longer than LEAD_IN_MAX of it
LEAD_IN_LEVEL, LEAD_IN_MAX = 1e-3, 0.5


def record_warnings(setup: HybridSetup) -> list[str]:
    """Warnings about the evaluated window of the record: J on a window that is mostly the record's lead-in
    (quiet samples before the motion starts) measures the sensor noise, not the tracking."""
    from .scenario import sampled_record

    gm, ag = sampled_record(setup)
    moving = np.flatnonzero(np.abs(ag) > LEAD_IN_LEVEL * gm.pga)
    lead = moving[0] if moving.size else ag.size
    if lead > LEAD_IN_MAX * ag.size:
        return [f"record {gm.name!r}: {100 * lead / ag.size:.0f} % of the evaluated {ag.size / setup.fs:.3g} s is "
                f"lead-in (the motion starts at {lead / setup.fs:.3g} s); J weighs that quiet part (sensor noise) "
                "like the motion (choose a longer --duration)"]
    return []


def run_hybrid(structure="case1", record="elcentro", scale=0.4, controller="lssvm", trials=0, seed=0,
               scheduler=None, out_dir="hybrid-out", progress=True, duration=None, integrator=None,
               noise=True, workers=None, feedforward=None, training="bln", plant="benchmark2020",
               variant="linear", ff_variant="linear-lags40", training_rms=None, training_band=None, poly_tau=None,
               poly_spacing=None, fb_gains=None, **setup_options) -> dict:
    """Run the nominal hybrid simulation and ``trials`` perturbed ones; write the report; return the summary.

    ``feedforward``: a fitted model or model file for ``lssvm``/``lssvm+fb`` (default: trained here on the
    nominal rig's response to ``training`` = "bln" (band-limited noise 0.1-20 Hz) or "chirp" (0.1-20 Hz), cached).
    ``plant``/``variant``: the actuator in place of the benchmark's transfer system (parameter set, model
    variant); ``ff_variant``: the LS-SVM variant (`feedforward.FF_VARIANTS`, or "auto": the lowest command error on
    a validation run of the rig, `feedforward.select_feedforward`; "auto-loop": the lowest actuator J2 of the closed
    loop under the validation record, `validation_record`).
    ``training_rms``: rms (m) of the training excitation (None: `feedforward.TRAINING_RMS`), or "auto": the level
    whose peak is the peak of the target predicted from the models before the run (`scenario.predicted_target`), so
    the rig is trained where the test will drive it (a 3 mm, 0.1-20 Hz noise asks 0.22 m/s rms, the no-load speed
    of a 25 kN actuator).
    ``training_band``: upper edge (Hz) of the training excitation (None: `feedforward.TRAINING_BAND`'s), or "auto":
    `BAND_MARGIN` x the frequency below which `BAND_POWER` of the predicted target's power lies (a fit weighs the
    band by the excitation's spectrum; flat noise to 20 Hz spends the model on content the test does not have).
    ``poly_tau`` (s) / ``poly_spacing`` (samples) of ``poly`` (None: the `HybridSetup` defaults, 24 ms and 1), or
    "auto": the rig delay identified on the training excitation (`feedforward.identify_delay`, weighted by the
    predicted target's spectrum) and the spacing of `POLY_SPACINGS` best on a validation run under another record.
    ``fb_gains`` "auto" (``lssvm+fb``): kp and ki of the PI correction chosen from `FB_GRID` on a validation run,
    the same loop under another shipped record (`validation_record`), by J2 of the actuator's displacement (never
    the evaluated record); None: the `HybridSetup` values (``fb_kp``, ``fb_ki``).
    ``setup_options``: further `HybridSetup` fields. ``structure``: a case name, an M, K, C JSON file or
    ``"opensees:FILE.py"`` (an openseespy model file, `opensees_model`); ``integrator`` None: ``exact`` for
    matrices, ``newmark`` (OpenSees NewmarkExplicit) for an OpenSees model.
    """
    if integrator is None:
        from .opensees_model import model_path
        integrator = "newmark" if model_path(structure) is not None else "exact"
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    if not isinstance(trials, int) or trials < 0:
        raise InputError(f"trials must be an integer >= 0, got {trials!r}")
    if trials > MAX_TRIALS:
        raise InputError(f"trials: at most {MAX_TRIALS} in one run, got {trials} (split a larger study over "
                         "several runs with different --seed)")
    try:
        scale = float(scale)
    except (TypeError, ValueError):
        raise InputError(f"scale must be a number, got {scale!r}") from None
    setup = HybridSetup(structure=structure, record=record, scale=scale, controller=controller, duration=duration,
                        integrator=integrator, noise=noise, seed=int(seed), plant=plant, plant_variant=variant,
                        **setup_options)
    validate(setup)
    training_rms, band = _training_level(setup, training_rms, training_band, training)
    if controller != "poly":   # the settings are unused: nothing to identify
        poly_tau, poly_spacing = (None if v == "auto" else v for v in (poly_tau, poly_spacing))
    poly = _poly_settings(setup, poly_tau, poly_spacing, training, training_rms, band, plant, variant, progress)
    setup = replace(setup, poly_tau=poly["tau_s"], poly_spacing=poly["spacing"])
    warnings = record_warnings(setup)
    for w in warnings:
        log(f"[hybrid] warning: {w}", True)
    from .feedforward import FF_VARIANTS
    if ff_variant not in ("auto", "auto-loop") and ff_variant not in FF_VARIANTS:
        raise InputError(f"--ff-variant must be 'auto', 'auto-loop' or one of {', '.join(FF_VARIANTS)}, "
                         f"got {ff_variant!r}")
    from .rig import plant_fmu
    plant_fmu(plant, variant)  # builds (cached) or refuses the set/variant before any training
    from .feedforward import EXCITATIONS
    if training not in EXCITATIONS:
        raise InputError(f"training excitation must be one of {', '.join(EXCITATIONS)}, got {training!r}")
    t_start = time.perf_counter()
    ff_path = None
    ff_selection = None
    if isinstance(controller, str) and controller.startswith("lssvm"):
        from .feedforward import select_feedforward

        if feedforward is not None:
            model = feedforward
        else:
            if ff_variant == "auto-loop":
                model, chosen, costs = _select_in_loop(setup, progress, excitation=training, params=plant,
                                                       variant=variant, rms=training_rms, band=band)
                ff_selection = {"requested": ff_variant, "chosen": chosen, "validation_J_actuator_J2": costs,
                                "rule": f"lowest J2 of the actuator displacement in the loop under the validation "
                                        f"record {validation_record(setup.record)}"}
            else:
                model, chosen, costs = select_feedforward(ff_variant, progress=progress, excitation=training,
                                                          params=plant, variant=variant, rms=training_rms,
                                                          band=band)
                ff_selection = {"requested": ff_variant, "chosen": chosen, "validation_rel_error": costs,
                                "rule": "lowest RMS command error on a validation run of the rig, raw measured x"}
        if isinstance(model, (str, Path)):
            ff_path = str(model)
        else:
            out.mkdir(parents=True, exist_ok=True)
            ff_path = str(out / "feedforward_model.npz")   # JSON + arrays in an npz (zip) container
            model.save(ff_path)
        setup = replace(setup, feedforward=ff_path)
    fb_selection = None
    if fb_gains == "auto" and controller == "lssvm+fb":
        fb_selection = select_fb_gains(setup, progress)
        setup = replace(setup, fb_kp=fb_selection["kp"], fb_ki=fb_selection["ki"])
    elif fb_gains is not None and fb_gains != "auto":
        raise InputError(f"fb_gains must be 'auto' or None, got {fb_gains!r}")
    out.mkdir(parents=True, exist_ok=True)

    log(f"[hybrid] nominal run: {_name(structure)}, {_name(record)} x {scale:g}, controller {_name(controller)}",
        progress)
    from .scenario import build  # validate inputs (files, names) before the long part
    n_samples = build(setup)[5].size
    if setup.fastpath is True:
        from .scenario import fastpath_problem

        why = fastpath_problem(setup)
        if why:
            raise InputError(f"--fastpath not possible: {why}")
    bar = Progress((n_samples - 1) * setup.dt, "[hybrid] nominal", enabled=progress)
    from ..cosim.watchdog import Watchdog
    from ..outdir import finish_now

    # a controller FMU whose doStep never returns still yields to Ctrl-C/SIGTERM (the watchdog ends the process)
    with Watchdog(lambda status, message: finish_now(out, status, message)):
        try:
            run = simulate(setup, progress=bar)
        except RunError as exc:   # a component failed mid-run: its message and the rows before it
            bar.close("failed")
            raise _with_rows(exc, out) from exc
    bar.close("unstable" if not run.stable else "")
    if not run.stable and run.partial is not None:
        _write_rows(out / ROWS_FILE, run.partial)
        run.message += f" (rows so far: {out / ROWS_FILE})"
    sim_s = (n_samples - 1) * setup.dt
    # J2 of a perfect actuator: what the sensor chain alone (noise + A/D) adds to x_m in this very run
    sig = run.signals
    noise_floor = float(100 * np.std(sig["x_m"] - sig["x_act"]) / np.std(sig["x_t"])) if run.stable else 0.0
    summary = {
        "status": "running", "warnings": warnings,
        "J": _clean(run.J), "stable_fraction": None, "trials": [],
        "J_actuator": _clean(run.J_actuator), "stable": run.stable, "message": run.message,
        "noise_floor_J2_pct": noise_floor,
        "fastpath": run.fastpath,   # which path ran: the compiled loop (true) or the generated Python loop
        "setup": {"structure": _name(structure), "record": _name(record), "scale": scale,
                  "controller": _name(controller), "fs": setup.fs, "duration_s": sim_s, "integrator": integrator,
                  "noise": noise, "seed": int(seed), "trials": trials, "scheduler": scheduler,
                  "partition_specimen": setup.partition_specimen,
                  "feedforward_model": ff_path, "feedforward_variant": ff_selection,
                  "plant": _name(plant), "plant_variant": variant,
                  "training": training if ff_path and feedforward is None else None,
                  "training_rms_m": training_rms if ff_path and feedforward is None else None,
                  "training_band_hz": list(band) if ff_path and feedforward is None else None,
                  "poly": poly if controller == "poly" else None,
                  "fb": ({"kp": setup.fb_kp, "ki": setup.fb_ki, "selection": fb_selection}
                         if controller == "lssvm+fb" else None)},
        "timing": {"wall_s": round(run.wall_s, 3), "us_per_step": round(run.us_per_step, 2),
                   "realtime_factor": round(sim_s / run.wall_s, 2) if run.wall_s > 0 else None},
    }
    if run.stable:
        with replacing(out / "nominal.npz") as tmp:
            np.savez(tmp, time=run.time, ag=run.ag, x_ref=run.x_ref, **run.signals)
    summary["stable_fraction"] = 1.0 if run.stable else 0.0
    write_json(out / "summary.json", summary)

    results: list[dict] = []
    if trials:
        log(f"[hybrid] {trials} perturbed trials ({'dask ' + scheduler if scheduler else 'local processes'})",
            progress)
        tbar = Progress(trials, "[hybrid] trials", enabled=progress)
        jl = out / "trials.jsonl"
        jl.write_text("")
        with jl.open("a") as fh:
            def on_result(r):
                r = {**r, "J": _clean(r.get("J")), "J_actuator": _clean(r.get("J_actuator"))}
                results.append(r)
                fh.write(json.dumps(json_safe(r), allow_nan=False) + "\n")
                fh.flush()
                agg = aggregate(results)
                summary["trials"] = sorted(results, key=lambda x: x["index"])
                summary["stable_fraction"] = agg["stable_fraction"]
                summary["robustness"] = agg
                write_json(out / "summary.json", summary)
                tbar.update(len(results), f"stable {agg['n_stable']}/{len(results)}")

            run_trials(setup, trials, seed=int(seed), scheduler=scheduler, workers=workers, on_result=on_result)
        tbar.close()
    summary["trials"] = sorted(results, key=lambda x: x["index"])
    summary["timing"]["total_s"] = round(time.perf_counter() - t_start, 2)
    from .report import write_report

    write_report(summary, run, out, summary["trials"])
    summary["status"] = "ok"
    write_json(out / "summary.json", summary)
    return summary


__all__ = ["run_hybrid", "CONTROLLERS"]
