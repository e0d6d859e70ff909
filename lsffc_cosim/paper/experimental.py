"""Paper §4.3 (experimental study) on the virtual P-controlled rig, or on a laboratory's own logs.

Pipeline, each step a plain value handed to the next:

1. **Logs** (Table 5, Data #1-20: sinusoids 0.5 Hz at 10-150 mm, 1 Hz at 10-100 mm, 2 and 3 Hz at 10-40 mm). By
   default the virtual rig (`lsffc_cosim.paper.rig`) runs every protocol through the co-simulation master and
   writes ``OUT/logs/dataNN.csv`` in the lab format of `lsffc_cosim.paper.logs`; with ``log_dir`` the files
   ``dataNN.csv`` found there are used instead. Either way the study reads the logs back through the same
   validating reader. Record lengths (ours; the paper gives none): 8 cycles at 0.5 Hz, 10 at 1 Hz, 20 at 2 Hz,
   30 at 3 Hz (16, 10, 10, 10 s) (`experimental_protocols.CYCLES`).
2. **Filtering** (`lsffc_cosim.paper.filtering`): the first cycle (start-up of the P loop) is dropped, the rest is
   cut to whole cycles and band-passed 0.1-10 Hz with zero phase (periodic extension).
3. **LS-SVM Models 1-8** (Table 6) predict the filtered command (input) voltage from the filtered feedback voltage.
   Input layer: the feedback voltage, its derivative (backward difference) and ``n`` stop operators of it, ``n``
   the "number of neurons" of Table 6 (thresholds by Eq. 6). The paper also lists the input voltage and its
   derivative; in a P-loop log the input (command) voltage is the target itself, and the reference voltage fixes
   it by Eq. 8 (``v_cmd = 4 (v_ref - v_fdbk)`` where unsaturated), so neither can enter a model that has to run
   without the loop (feed-forward): we leave both out, and report Model 2 with the reference voltage as an extra
   input for comparison (``reference_voltage_input_check``). Kernel and neurons as in Table 6; gamma (and sigma^2 for
   RBF) by CSA + Nelder-Mead on 10-fold blocked CV (`lsffc_cosim.learning`). Models 1-4 are also fitted with
   the other input layers of `VARIANTS`; each model's best one is chosen on its training records only
   (``selection``, `SELECTIONS`): by default ``record-cv`` (fitted on one training record, the prediction of the
   other's command, both ways), or ``blocked-cv`` (the variant's own CV cost, kept as ``blocked_cv_pick``).
4. **Table 7**: every model tested on the records of its frequency; max |NE| (Eq. 7, normalized by the filtered
   reference command) over the steady state (`metrics.steady_state_mask`: two cycles after the window start,
   i.e. from the third cycle of the record on). Also against the raw (unfiltered) logged command.
5. **Sensitivity** (paper §4.3.1): kernel (Model 2 linear vs Model 8 RBF, Fig. 20) and neurons (Models 5, 6, 2, 7
   with 10, 50, 100, 150 stop operators, Fig. 21), with fit time, batch prediction time and streaming step time.
6. **Feed-forward on the rig** (rig only): each Table 7 model turns the desired trajectory (the protocol's
   reference on the 15 mm/V scale) into a command that goes straight to the valve, P loop bypassed; NE of the
   LVDT feedback (and of the true displacement) against the reference over the steady state. The actuator
   without specimen is an integrator, so any start-up or bias error stays as an offset; protocols faster than
   the actuator's nominal 0.5 m/s cannot be tracked at all (flagged in the table).

The protocols and tables (Tables 5-7, record lengths, the variants and feed-forward runs) are
`lsffc_cosim.paper.experimental_protocols`; ``table7.md``, ``table7.csv`` and the figures are written by
`lsffc_cosim.paper.experimental_report`. This module is the pipeline.
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import json_safe, write_json
from ..errors import InputError
from ..progress import Progress, log
from ..threads import single_thread
from . import experimental_report, filtering
from .experimental_protocols import (CYCLES, CYCLES_QUICK, FF_RUNS, FF_SKIP, MODELS, PAPER_MEANS, PAPER_TABLE7,
                                     PAPER_VARIANT, PROTOCOLS, SELECTION_DEFAULT, SELECTIONS, SKIP_CYCLES,
                                     STEADY_SKIP_CYCLES, TARGET_PCT, VARIANTS, Table6Model, record_duration)
from .logs import RigLog, find_logs, log_filename, read_log, write_log
from .metrics import max_steady_ne_pct


@dataclass
class Record:
    """One log, cut to whole cycles and filtered. Arrays cover ``window`` of the log."""

    data: int
    frequency_hz: float
    amplitude_mm: float
    log: RigLog
    window: slice
    t: np.ndarray
    v_fdbk: np.ndarray
    v_cmd: np.ndarray
    v_fdbk_raw: np.ndarray
    v_cmd_raw: np.ndarray
    v_ref: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def period(self) -> float:
        return 1.0 / self.frequency_hz


# ---------------------------------------------------------------------------------------------------- logs

@dataclass(frozen=True)
class RigPlant:
    """The virtual rig's actuator: parameter set, model variant, its FMU and the scales derived from the set.

    ``stroke_m`` maps onto +-10 V (the set's ``x_max``; 0.15 m for hifij, the paper's 15 mm/V); Table 5's
    amplitudes (written for +-150 mm) scale by ``stroke_m / 0.15``; ``max_speed_m_s`` = k_q / A, the no-load
    speed at full spool (0.5 m/s for hifij, the HIFI-J's nominal figure)."""

    plant: str
    variant: str
    fmu: Path
    stroke_m: float
    max_speed_m_s: float

    @property
    def amplitude_scale(self) -> float:
        from .rig import STROKE_M

        return self.stroke_m / STROKE_M

    @classmethod
    def build(cls, plant=None, variant=None) -> "RigPlant":
        from ..plant.model import check_variant
        from ..plant.params import load_params
        from .rig import RIG_PLANT, RIG_VARIANT, rig_fmu

        plant = RIG_PLANT if plant is None else str(plant)
        variant = RIG_VARIANT if variant is None else variant
        check_variant(variant)
        p = load_params(plant)
        fmu = rig_fmu(variant, plant)
        return cls(plant, variant, Path(fmu), float(p["x_max"]), float(p["k_q"] / p["A"]))


def acquire_rig_logs(log_dir: Path, datasets, quick: bool = False, seed: int = 0, progress: bool = True,
                     fmu=None, rig: RigPlant | None = None) -> dict[int, Path]:
    """Run the Table 5 protocols on the virtual rig and write one lab-format log per data set."""
    from .rig import STROKE_M, rig_fmu, run_rig

    fmu = rig.fmu if rig is not None else (fmu or rig_fmu())
    stroke = rig.stroke_m if rig is not None else STROKE_M
    datasets = list(datasets)
    bar = Progress(len(datasets), "[experimental] rig: Table 5 protocols", enabled=progress)
    paths = {}
    for i, d in enumerate(datasets):
        f, a = PROTOCOLS[d]
        run = run_rig(a * stroke / STROKE_M, f, record_duration(f, quick), seed=seed + d, fmu=fmu,
                      meta={"dataset": d, "protocol": f"Table 5, Data #{d}"}, stroke_m=stroke)
        paths[d] = write_log(Path(log_dir) / log_filename(d), run.log)
        bar.update(i + 1, f"Data #{d}")
    bar.close()
    return paths


def prepare_record(data: int, log: RigLog) -> Record:
    """Cut a log to whole cycles after the start-up cycle and band-pass it (see the module docstring)."""
    f = log.meta.get("frequency_hz")
    a = log.meta.get("amplitude_mm")
    if not isinstance(f, float):
        if data not in PROTOCOLS:
            raise InputError(f"{log.source}: no metadata frequency_hz and Data #{data} is not in Table 5")
        f = PROTOCOLS[data][0]
    if not isinstance(a, float):
        a = PROTOCOLS.get(data, (None, float("nan")))[1]
    fs = log.sample_rate_hz
    if fs < 4 * filtering.BAND_HZ[1]:
        raise InputError(f"{log.source}: sample rate {fs:.6g} Hz is too low for the 10 Hz band edge (need >= 40 Hz)")
    f_seen = dominant_frequency(log.v_ref, fs)
    if abs(f_seen - f) > 0.05 * f:
        raise InputError(f"{log.source}: the reference oscillates at {f_seen:.3g} Hz but Data #{data} is a {f:g} Hz "
                         f"protocol (check the file's number or its frequency_hz metadata)")
    try:
        w = filtering.whole_cycle_window(len(log.time), fs, f, SKIP_CYCLES)
    except InputError as exc:
        raise InputError(f"{log.source}: {exc}") from None
    if (w.stop - w.start) < (STEADY_SKIP_CYCLES + 1) * fs / f - 1:
        raise InputError(f"{log.source}: {len(log.time) / fs:.3g} s hold fewer than "
                         f"{SKIP_CYCLES + STEADY_SKIP_CYCLES + 1:g} cycles of {f:g} Hz")
    cs = fs / f
    return Record(data=data, frequency_hz=float(f), amplitude_mm=float(a), log=log, window=w, t=log.time[w],
                  v_fdbk=filtering.bandpass(log.v_fdbk[w], fs, cycle_samples=cs),
                  v_cmd=filtering.bandpass(log.v_cmd[w], fs, cycle_samples=cs),
                  v_fdbk_raw=log.v_fdbk[w], v_cmd_raw=log.v_cmd[w],
                  v_ref=filtering.bandpass(log.v_ref[w], fs, cycle_samples=cs))


def dominant_frequency(x, fs: float) -> float:
    """Frequency (Hz) of the largest spectral peak of ``x`` (mean removed, Hann window, parabolic interpolation)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    spec = np.abs(np.fft.rfft((x - x.mean()) * np.hanning(n), 8 * n))
    k = int(np.argmax(spec[1:])) + 1
    if 1 <= k < spec.size - 1:
        a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
        k = k + 0.5 * (a - c) / (a - 2 * b + c)
    return float(k * fs / (8 * n))



# ---------------------------------------------------------------------------------------------------- models
def select_variant(models: dict, record_cv: dict | None = None) -> tuple[str, dict]:
    """(name, {name: criterion}) of the best variant among fitted ``models`` on training data only.

    Without ``record_cv``: the lowest CV cost of each variant's own hyper-parameter search (``blocked-cv``); with
    it ({name: `record_cv` result}): the lowest geometric mean of the held-out NE (``record-cv``)."""
    costs = {}
    for name, model in models.items():
        if record_cv is None:
            c = (getattr(model, "tuning_", None) or {}).get("best_cost")
        else:
            c = record_cv.get(name, {}).get("gm_pct")
        if c is not None and math.isfinite(c):
            costs[name] = float(c)
    if not costs:
        return PAPER_VARIANT, {}
    return min(costs, key=costs.get), costs


def record_cv(spec: Table6Model, records: dict[int, "Record"], dt: float, quick=False, seed: int = 0,
              **overrides) -> dict:
    """``record-cv`` of one variant of ``spec``: fitted on each of its two training records alone, the max steady
    NE (Eq. 7) of its prediction of the other record's filtered command; their geometric mean. Training records
    only: a test set never enters."""
    if len(spec.train) != 2:
        raise ValueError(f"record-cv needs two training records, Model {spec.number} has {len(spec.train)}")
    folds = []
    for fit, held in (spec.train, spec.train[::-1]):
        r, h = records[fit], records[held]
        model = make_model(spec, quick, seed, **overrides).fit([r.v_fdbk], [r.v_cmd], dt)
        v, _ = _predict(model, h.v_fdbk, dt)
        folds.append({"fit": fit, "heldout": held,
                      "max_steady_ne_pct": round(max_steady_ne_pct(h.t, h.v_cmd, v, h.period, STEADY_SKIP_CYCLES),
                                                 4)})
    nes = [f["max_steady_ne_pct"] for f in folds]
    gm = math.exp(float(np.mean(np.log(np.maximum(nes, 1e-12))))) if all(map(math.isfinite, nes)) else math.inf
    return {"folds": folds, "gm_pct": round(gm, 4)}


def make_model(spec: Table6Model, quick: bool = False, seed: int = 0, **overrides):
    from ..learning.inverse import InverseHysteresisModel

    kw = {}
    if spec.kernel == "rbf":
        # dual tuning on every k-th row, then a Nystrom fit (the learning core's fast path)
        kw = {"tune_max_samples": 400, "n_components": 300} if quick else {"tune_max_samples": 1500}
    args = dict(n_operators=spec.n_neurons, kernel=spec.kernel, derivative="backward", lags=0, tune=True, cost="cv",
                folds=10, blocked=True, clip_output=True, clip_margin=0.2, random_state=seed, **kw)
    return InverseHysteresisModel(**{**args, **overrides})


def _predict(model, x, dt):
    from ..learning.inverse import OutOfRangeWarning

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", OutOfRangeWarning)
        v = model.predict(x, dt, exact=False)
    return np.asarray(v), any(issubclass(w.category, OutOfRangeWarning) for w in caught)


def _step_time_us(model, x, n=400) -> float:
    model.reset()
    t0 = time.perf_counter()
    for k in range(min(n, x.size)):
        model.step(float(x[k]))
    el = time.perf_counter() - t0
    model.reset()
    return 1e6 * el / min(n, x.size)


# ---------------------------------------------------------------------------------------------------- study
def run_experimental_study(out_dir, log_dir=None, quick: bool = False, progress: bool = True,
                           seed: int = 0, datasets=None, plant=None, variant: str | None = None,
                           selection: str | None = None) -> dict:
    """The whole §4.3 study into ``out_dir`` (see the module docstring); returns the summary dict.

    ``quick``: shorter records (4-9 cycles) and a lighter RBF tuning. ``datasets``: run only these Table 5
    protocols on the rig (models whose training data are missing are skipped, and tests without data left out).
    ``plant`` / ``variant``: the rig's actuator (parameter-set name or JSON file; default hifij, nonlinear).
    ``selection``: the rule that picks each of Models 1-4's best variant (`SELECTIONS`, default ``record-cv``).

    Writes ``table7.md``, ``table7.csv``, ``fig15_*.png`` ... ``fig24_*.png`` (+ ``fig25_feedforward.png`` on the
    rig), ``summary.json``, and on the rig the generated logs under ``logs/``.
    """
    selection = SELECTION_DEFAULT if selection is None else selection
    if selection not in SELECTIONS:
        raise InputError(f"--selection must be one of {', '.join(SELECTIONS)}, got {selection!r}")
    args = (out_dir, log_dir, quick, progress, seed, datasets, plant, variant, selection)
    # the LS-SVM solves are many small dense systems: one thread is several times faster on a shared machine
    with single_thread(user_api=None, rescan=True):
        return _run(*args)


def _run(out_dir, log_dir, quick, progress, seed, datasets, plant=None, variant=None,
         selection=SELECTION_DEFAULT) -> dict:
    t_start = time.perf_counter()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    if log_dir is not None and (plant is not None or variant is not None):
        raise InputError("--plant/--variant choose the virtual rig's actuator; they do not apply to --log-dir")
    records, rig, source = _acquire_records(out, log_dir, datasets, plant, variant, quick, seed, progress)
    models = [m for m in MODELS.values() if all(d in records for d in m.train)]
    skipped = [m.number for m in MODELS.values() if m not in models]
    if not models:
        need = sorted({d for m in MODELS.values() for d in m.train})
        raise InputError(f"{log_dir}: no model can be trained: none of Table 6's training pairs is complete "
                         f"(training logs: {', '.join(log_filename(d) for d in need)})")
    out.mkdir(parents=True, exist_ok=True)
    dt = float(np.median([r.log.dt for r in records.values()]))
    if any(abs(r.log.dt - dt) > 1e-9 * dt for r in records.values()):
        raise InputError(f"{log_dir}: the logs have different sample rates; the models need one")

    # 2-5. models, Table 7, sensitivity
    rows, model_info, fitted, predictions = [], [], {}, {}
    bar = Progress(len(models), "[experimental] LS-SVM models (Table 6)", enabled=progress)
    for i, spec in enumerate(models):
        variants, fit_times, rcv = _fit_variants(spec, records, dt, quick, seed, selection)
        fitted[spec.number] = variants
        info = _test_model(spec, variants, fit_times, records, dt, rows, predictions, rcv)
        model_info.append(info)
        bar.update(i + 1, f"Model {spec.number} fit {sum(fit_times.values()):.1f} s")
    bar.close()

    # why the reference voltage is not an input: with it, Eq. 8 gives the command away
    leak = _reference_voltage_check(records, dt, quick, seed)

    # 6. feed-forward on the rig
    pidf = None
    if rig is not None:
        log("[experimental] tuning a PIDF for the rig's actuator (ITAE, linear variant, training protocols)",
            progress)
        pidf = tune_rig_pidf(rig, quick)
        _feedforward(rows, fitted, records, rig, quick, seed, progress, pidf.parameters)

    # reports
    summary = _summary(source, quick, seed, rows, model_info, skipped, leak, pidf, rig, fitted, dt, selection)
    summary["elapsed_s"] = round(time.perf_counter() - t_start, 1)
    experimental_report.write_table7(out, summary)
    summary["figures"] = experimental_report.write_figures(out, summary, records, predictions)
    summary["elapsed_s"] = round(time.perf_counter() - t_start, 1)
    write_json(out / "summary.json", summary)
    log(f"[experimental] done in {summary['elapsed_s']:.1f} s: {out / 'table7.md'}", progress)
    return json_safe(summary)


def _acquire_records(out: Path, log_dir, datasets, plant, variant, quick, seed, progress
                     ) -> tuple[dict[int, Record], RigPlant | None, str]:
    """Step 1-2: the logs (run on the virtual rig into ``out/logs``, or found in ``log_dir``), read back through
    the validating reader and filtered; with the rig (None for lab logs) and a line naming the source."""
    rig = None
    source = "virtual rig" if log_dir is None else f"logs in {log_dir}"
    if log_dir is None:
        todo = sorted(PROTOCOLS) if datasets is None else sorted(int(d) for d in datasets)
        unknown = [d for d in todo if d not in PROTOCOLS]
        if unknown:
            raise InputError(f"datasets: {unknown} not in Table 5 (Data #1-20)")
        rig = RigPlant.build(plant, variant)
        source = f"virtual rig ({rig.plant}, {rig.variant} variant)"
        out.mkdir(parents=True, exist_ok=True)
        paths = acquire_rig_logs(out / "logs", todo, quick=quick, seed=seed, progress=progress, rig=rig)
    else:
        paths = find_logs(log_dir)
    records: dict[int, Record] = {}
    for d, p in sorted(paths.items()):
        records[d] = prepare_record(d, read_log(p))
    log(f"[experimental] {len(records)} logs read and filtered ({source})", progress)
    return records, rig, source


def _fit_variants(spec: Table6Model, records: dict[int, Record], dt: float, quick, seed,
                  selection: str = SELECTION_DEFAULT) -> tuple[dict, dict, dict | None]:
    """Step 3: the Table 6 model (and, for Models 1-4, every `VARIANTS` entry) fitted on its training records;
    ({variant: model}, {variant: fit time in s}, {variant: `record_cv`} with ``record-cv`` for Models 1-4, else
    None). A variant's fit time includes its record-cv fits."""
    train = [records[d] for d in spec.train]
    variants = {PAPER_VARIANT: make_model(spec, quick, seed)}
    if spec.in_table7:
        variants.update({n: make_model(spec, quick, seed, **kw) for n, kw in VARIANTS.items() if kw})
    fit_times = {}
    for name, model in variants.items():
        t1 = time.perf_counter()
        model.fit([r.v_fdbk for r in train], [r.v_cmd for r in train], dt)
        fit_times[name] = time.perf_counter() - t1
    rcv = None
    if spec.in_table7 and selection == "record-cv":
        rcv = {}
        for name in variants:
            t1 = time.perf_counter()
            rcv[name] = record_cv(spec, records, dt, quick, seed, **VARIANTS[name])
            fit_times[name] += time.perf_counter() - t1
    return variants, fit_times, rcv


def _test_model(spec: Table6Model, variants: dict, fit_times: dict, records: dict[int, Record], dt: float,
                rows: list, predictions: dict, rcv: dict | None = None) -> dict:
    """Step 4: one fitted model on each of its test records; appends the Table 7 rows to ``rows``, the Table 6
    model's predictions to ``predictions`` and returns the model's entry of ``summary["models"]``."""
    train = [records[d] for d in spec.train]
    fit_s = fit_times[PAPER_VARIANT]
    model = variants[PAPER_VARIANT]
    best, costs = select_variant(variants, rcv) if spec.in_table7 else (PAPER_VARIANT, {})
    blocked_pick, blocked_costs = select_variant(variants) if spec.in_table7 else (PAPER_VARIANT, {})
    pred_s, n_pred = 0.0, 0
    for d in spec.tests:
        if d not in records:
            continue
        r = records[d]
        t0 = time.perf_counter()
        v, extrapolated = _predict(model, r.v_fdbk, dt)
        pred_s += time.perf_counter() - t0
        n_pred += v.size
        predictions[(spec.number, d)] = v
        ne = max_steady_ne_pct(r.t, r.v_cmd, v, r.period, STEADY_SKIP_CYCLES)
        ne_raw = max_steady_ne_pct(r.t, r.v_cmd_raw, v, r.period, STEADY_SKIP_CYCLES)
        row = {"model": spec.number, "test": d, "in_table7": spec.in_table7,
               "frequency_hz": r.frequency_hz, "amplitude_mm": r.amplitude_mm,
               "trained_on": d in spec.train, "lssvm_max_steady_ne_pct": round(ne, 4),
               "lssvm_max_steady_ne_raw_pct": round(ne_raw, 4),
               "paper_max_steady_ne_pct": PAPER_TABLE7.get((spec.number, d)),
               "extrapolated": bool(extrapolated)}
        if spec.in_table7:
            for name, vm in variants.items():
                vv = v if name == PAPER_VARIANT else _predict(vm, r.v_fdbk, dt)[0]
                row[f"lssvm_{name}_max_steady_ne_pct"] = round(
                    max_steady_ne_pct(r.t, r.v_cmd, vv, r.period, STEADY_SKIP_CYCLES), 4)
            row["best_variant"] = best
            row["lssvm_best_max_steady_ne_pct"] = row[f"lssvm_{best}_max_steady_ne_pct"]
        rows.append(row)
    nes = [rw["lssvm_max_steady_ne_pct"] for rw in rows if rw["model"] == spec.number]
    info = {
        "model": spec.number, "training_data": list(spec.train), "n_neurons": spec.n_neurons,
        "kernel": spec.kernel, "in_table7": spec.in_table7, "gamma": model.gamma_,
        "sigma2": model.sigma2_ if spec.kernel == "rbf" else None, "solver": model.solver_,
        "n_training_samples": int(sum(r.v_fdbk.size for r in train)),
        "fit_s": round(fit_s, 3), "predict_us_per_sample": round(1e6 * pred_s / max(n_pred, 1), 3),
        "step_us": round(_step_time_us(model, train[0].v_fdbk), 2),
        "mean_ne_pct": round(float(np.mean(nes)), 4) if nes else None,
        "max_ne_pct": round(float(np.max(nes)), 4) if nes else None,
        "paper_mean_ne_pct": PAPER_MEANS.get(spec.number)}
    if spec.in_table7:
        info["variants"] = {n: {"cv_cost_v2": blocked_costs.get(n), "fit_s": round(fit_times[n], 3),
                                "gamma": vm.gamma_,
                                **({} if rcv is None else {"record_cv_gm_pct": rcv[n]["gm_pct"],
                                                           "record_cv_folds": rcv[n]["folds"]})}
                            for n, vm in variants.items()}
        info["best_variant"] = best
        info["blocked_cv_pick"] = blocked_pick
    return info


def _summary(source, quick, seed, rows, model_info, skipped, leak, pidf, rig, fitted, dt,
             selection=SELECTION_DEFAULT) -> dict:
    """The study's summary dict (without ``elapsed_s`` and ``figures``, added when the reports are written)."""
    t7 = [r for r in rows if r["in_table7"]]
    worst = max((r["lssvm_max_steady_ne_pct"] for r in t7), default=None)
    worst_best = max((r["lssvm_best_max_steady_ne_pct"] for r in t7), default=None)
    all_fitted = all(m in fitted for m in (1, 2, 3, 4))
    return {
        "study": "paper section 4.3 (experimental)", "source": source, "quick": bool(quick), "seed": seed,
        "rows": rows, "models": model_info, "skipped_models": skipped,
        "sensitivity": _sensitivity(model_info, rows),
        "reference_voltage_input_check": leak,
        "variants": {n: {"overrides": {k: list(v) if isinstance(v, tuple) else v for k, v in kw.items()}}
                     for n, kw in VARIANTS.items()},
        "pidf": None if pidf is None else pidf.to_dict(),
        "selection": selection, "variant_selection": SELECTIONS[selection],
        "targets": {"target_pct": TARGET_PCT, "models_1_4_max_steady_ne_pct": worst,
                    "met": worst is not None and worst <= TARGET_PCT and all_fitted,
                    "best_models_1_4_max_steady_ne_pct": worst_best,
                    "best_met": worst_best is not None and worst_best <= TARGET_PCT and all_fitted},
        "config": {"cycles": CYCLES_QUICK if quick else CYCLES, "skip_cycles": SKIP_CYCLES,
                   "steady_skip_cycles": STEADY_SKIP_CYCLES, "band_hz": list(filtering.BAND_HZ),
                   "filter_orders": [filtering.ORDER_LOW_EDGE, filtering.ORDER_HIGH_EDGE],
                   "sample_rate_hz": round(1.0 / dt, 6),
                   "input_layer": "feedback voltage, its backward derivative, n stop operators of it",
                   "rig": None if rig is None else {"plant": rig.plant, "variant": rig.variant,
                                                    "fmu": str(rig.fmu), "stroke_m": rig.stroke_m,
                                                    "amplitude_scale": rig.amplitude_scale,
                                                    "max_speed_m_s": rig.max_speed_m_s}},
    }


def tune_rig_pidf(rig: RigPlant, quick: bool = False, max_evaluations: int = 300):
    """A PIDF for the rig's actuator in place of its P gain (volts in, volts out), tuned by ITAE on the linear
    variant of the rig's parameter set (inner loop off) over the training protocols of Models 1-4, never a test
    set (`lsffc_cosim.control.pidf.tune_pidf`)."""
    from ..control.pidf import tune_pidf
    from ..plant.model import linear_state_space
    from ..plant.params import load_params
    from .rig import DT, V_RANGE

    A, B, C, D = (np.asarray(m, float) for m in linear_state_space(load_params(rig.plant), inner_loop=False))
    volts = V_RANGE / rig.stroke_m                       # plant x (m) -> feedback volts
    plant = (A, B[:, 1:2], volts * C[0:1, :], volts * D[0:1, 1:2])
    refs = []
    for d in sorted({d for m in (1, 2, 3, 4) for d in MODELS[m].train}):
        f, a_mm = PROTOCOLS[d]
        t = np.arange(int(round(record_duration(f, quick) / DT)) + 1) * DT
        refs.append(a_mm * rig.amplitude_scale / (1e3 * rig.stroke_m / V_RANGE) * np.sin(2 * np.pi * f * t))
    return tune_pidf(plant, refs, DT, max_evaluations=max_evaluations)


def _feedforward(rows, fitted, records, rig: RigPlant, quick, seed, progress, pidf=None):
    """Each Table 7 model as a feed-forward controller on the rig (see `FF_RUNS`), the rig's own P loop, and the
    PIDF tuned for the rig's actuator (`tune_rig_pidf`)."""
    from .rig import V_RANGE, run_rig

    todo = [r for r in rows if r["in_table7"]]
    disp_per_volt_mm = 1e3 * rig.stroke_m / V_RANGE
    bar = Progress(len(todo), "[experimental] feed-forward on the rig", enabled=progress)
    for i, row in enumerate(todo):
        d = row["test"]
        f, a = records[d].frequency_hz, records[d].amplitude_mm
        duration = record_duration(f, quick) if f in CYCLES else records[d].log.time[-1]
        n = int(round(duration / 1e-3))
        t = np.arange(n + 1) * 1e-3
        lg = records[d].log  # the protocol's own run: the rig's P loop alone, same steady window
        k = min(lg.time.size, t.size)
        row["p_loop_max_steady_ne_pct"] = round(max_steady_ne_pct(
            lg.time[:k], lg.x_ref_mm[:k], lg.v_fdbk[:k] * disp_per_volt_mm, 1 / f, FF_SKIP), 4)
        if pidf is not None:
            run = run_rig(a, f, duration, seed=seed + 100 + d, fmu=rig.fmu, pidf=pidf, stroke_m=rig.stroke_m,
                          meta={"dataset": d, "protocol": "PIDF"})
            for suffix, val in _ff_metrics(t, f, run, disp_per_volt_mm).items():
                row["pidf" + suffix] = val
        done_runs = {}
        for key, vname, with_p in FF_RUNS:
            vname = row["best_variant"] if vname == "best" else vname
            if (vname, with_p) in done_runs:  # "best" may be one of the named variants: same run, same bits
                for suffix, val in done_runs[(vname, with_p)].items():
                    row[key + suffix] = val
                continue
            model = fitted[row["model"]][vname]
            run = run_rig(a, f, duration, seed=seed + 100 + d, feedforward=model, fmu=rig.fmu,
                          with_p_loop=with_p, stroke_m=rig.stroke_m,
                          meta={"dataset": d, "protocol": f"feed-forward ({vname}{' + P' if with_p else ''}), "
                                                          f"Model {row['model']}"})
            vals = _ff_metrics(t, f, run, disp_per_volt_mm)
            done_runs[(vname, with_p)] = vals
            for suffix, val in vals.items():
                row[key + suffix] = val
            if key == "ff":
                x_meas_mm = run.log.v_fdbk * disp_per_volt_mm
                row["_ff"] = (t, run.log.x_ref_mm, x_meas_mm, run.v_ff)
        row["peak_speed_m_s"] = round(2 * np.pi * f * a * 1e-3, 4)
        row["beyond_nominal_speed"] = bool(row["peak_speed_m_s"] > rig.max_speed_m_s)
        bar.update(i + 1, f"Model {row['model']} Data #{d}")
    bar.close()


def _ff_metrics(t, f, run, disp_per_volt_mm) -> dict:
    """NE of one rig run over the steady state: LVDT and true displacement, the mean offset, and the NE with
    that offset taken out (a diagnostic of the integrator's constant start-up error)."""
    x_meas_mm = run.log.v_fdbk * disp_per_volt_mm
    x_ref_mm = run.log.x_ref_mm
    steady = t >= FF_SKIP / f
    offset = float(np.mean((x_meas_mm - x_ref_mm)[steady]))
    return {"_max_steady_ne_pct": round(max_steady_ne_pct(t, x_ref_mm, x_meas_mm, 1 / f, FF_SKIP), 4),
            "_true_max_steady_ne_pct": round(max_steady_ne_pct(t, x_ref_mm, 1e3 * run.x_true_m, 1 / f, FF_SKIP), 4),
            "_mean_offset_mm": round(offset, 4),
            "_max_steady_ne_offset_removed_pct": round(
                max_steady_ne_pct(t, x_ref_mm, x_meas_mm - offset, 1 / f, FF_SKIP), 4)}


def _reference_voltage_check(records, dt, quick, seed) -> dict | None:
    """Model 2 again with the filtered reference voltage as an extra input channel (the 'input voltage' of the
    paper's input layer read as V_ref). In a P-loop log v_cmd = 4 (v_ref - v_fdbk) wherever the command is not
    saturated, and feed-forward has no reference voltage: reported for comparison, not used."""
    spec = MODELS[2]
    if not all(d in records for d in spec.tests):
        return None
    from ..learning.inverse import InverseHysteresisModel

    model = InverseHysteresisModel(n_operators=spec.n_neurons, kernel="linear", derivative="backward", tune=True,
                                   cost="cv", folds=10, blocked=True, extra_names=["v_ref"], random_state=seed)
    train = [records[d] for d in spec.train]
    model.fit([r.v_fdbk for r in train], [r.v_cmd for r in train], dt, extra=[r.v_ref[:, None] for r in train])
    out = {}
    for d in spec.tests:
        r = records[d]
        v = np.asarray(model.predict(r.v_fdbk, dt, extra=r.v_ref[:, None], exact=False))
        out[str(d)] = round(max_steady_ne_pct(r.t, r.v_cmd, v, r.period, STEADY_SKIP_CYCLES), 4)
    return {"model": 2, "extra_input": "filtered reference voltage", "max_steady_ne_pct": out,
            "note": "v_cmd = 4 (v_ref - v_fdbk) in a P-loop log where unsaturated; a model with v_ref as an input "
                    "needs the running P loop, so it cannot serve feed-forward"}


def _sensitivity(model_info, rows) -> dict:
    by = {m["model"]: m for m in model_info}

    def ne(model, data):
        for r in rows:
            if r["model"] == model and r["test"] == data:
                return r["lssvm_max_steady_ne_pct"]
        return None

    kernel = [{"model": m, "kernel": by[m]["kernel"], "fit_s": by[m]["fit_s"], "step_us": by[m]["step_us"],
               "ne_trained_pct": [ne(m, 9), ne(m, 14)], "ne_data10_pct": ne(m, 10), "mean_ne_pct": by[m]["mean_ne_pct"]}
              for m in (2, 8) if m in by]
    neurons = [{"model": m, "n_neurons": by[m]["n_neurons"], "fit_s": by[m]["fit_s"], "step_us": by[m]["step_us"],
                "predict_us_per_sample": by[m]["predict_us_per_sample"],
                "ne_data9_pct": ne(m, 9), "ne_data14_pct": ne(m, 14), "mean_ne_pct": by[m]["mean_ne_pct"]}
               for m in (5, 6, 2, 7) if m in by]
    findings = []
    if len(kernel) == 2:
        lin, rbf = kernel
        fits_better = (rbf["ne_trained_pct"][0] or 0) + (rbf["ne_trained_pct"][1] or 0) < \
            (lin["ne_trained_pct"][0] or 0) + (lin["ne_trained_pct"][1] or 0)
        worse_other = (rbf["ne_data10_pct"] or 0) > (lin["ne_data10_pct"] or 0)
        findings.append(f"kernel: RBF fits its training data {'better' if fits_better else 'worse'} than linear "
                        f"(paper: better) and predicts Data #10 {'worse' if worse_other else 'better'} "
                        f"(paper: worse)")
    if len(neurons) == 4:
        means = [n["mean_ne_pct"] for n in neurons]
        fits = [n["fit_s"] for n in neurons]
        findings.append("neurons 10/50/100/150: mean NE " + "/".join(f"{m:.2f}" for m in means) + " %, fit "
                        + "/".join(f"{f:.2f}" for f in fits) + " s (paper: 10 overshoots, 50-100 best, more neurons "
                        "cost more and add high-frequency error)")
    return {"kernel": kernel, "neurons": neurons, "findings": findings}




