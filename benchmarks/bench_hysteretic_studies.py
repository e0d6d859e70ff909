"""Issue 12 targets: the three studies on the hysteretic actuator sets, one table.

    .venv/bin/python benchmarks/bench_hysteretic_studies.py [--out DIR] [--quick] [--only numerical,experimental,hybrid]
        [--hybrid-plant SET:VARIANT] [--selection RULE] [--numerical-from DIR]

Runs (each through the CLI's library entry, results kept under --out, default a temporary folder):

* numerical study (`paper numerical --plant SET --variant hysteretic`) on `lab25kn-paper` and `hifij-hysteretic`:
  the linear feed-forward's worst max steady NE (target >= 1 %: the plant really is hysteretic), the best LS-SVM
  variant on every test set (target <= 0.5 %) and its gain over `linear-lags5` on that worst test set (>= 3x),
  open loop and with the P loop closed around it, and the best variant fitted on the closed inner loop (the same
  targets), the P loop alone and the PIDF; the study's run time (<= 180 s on 2 cores);
* experimental study (`paper experimental --plant hifij-hysteretic --variant hysteretic`): the best LS-SVM
  variant's max steady NE over the test sets of Models 1-4 (target <= 3 %), every variant's, and the variant the
  other selection rule would have picked; ``--only experimental-attribution`` runs the same study on a copy of the
  set with valve_hysteresis = 0 (what the valve's hysteresis costs; not part of the default run);
* hybrid, benchmark Case 1, El Centro x 0.4, `lab25kn` hysteretic in place of the transfer system: J2, J2 above
  the noise floor sqrt(J2^2 - floor^2) (target <= 1 %), J2 of the noise-free actuator displacement (<= 1 %), J4
  (<= 5 %), for the benchmark's sample and poly controllers as published, poly with its delay and node spacing
  identified on the rig, the linear feed-forward, the band-limited variants and the best (auto) LS-SVM, with and
  without the PI correction (`lssvm+fb`), trained as before and with the training level/band from the predicted
  target (`training_rms`/`training_band` "auto"), and the variants whose stop-operator thresholds reach the
  valve play's scale (stopxdot30/50, fig4-50, stopxdot10-range0.2; rows 18-21).
  ``--only hybrid --hybrid-plant benchmark2020:linear`` gives the same rows on the benchmark's own transfer system.
  Which hysteretic element costs what: `benchmarks/bench_hybrid_plant_ablation.py`.

Timings are wall-clock on this machine; they are upper bounds when other work shares the cores (the table prints
the load average).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

SETS = ("lab25kn-paper", "hifij-hysteretic")   # the numerical study's sets (lab25kn is the hybrid's)
#: (label, run_hybrid options): the benchmark's controllers as published, then the same fitted to the rig by the
#: identification rules (training level/band and poly's delay from the predicted target and a training run)
AUTO = {"training_rms": "auto", "training_band": "auto"}
HYBRID_ROWS = (
    ("none", {"controller": "none"}),
    ("sample", {"controller": "sample"}),
    ("poly (tau 24 ms)", {"controller": "poly"}),
    ("poly, tau + spacing identified", {"controller": "poly", "poly_tau": "auto", "poly_spacing": "auto", **AUTO}),
    ("linear feed-forward (linear-lags40)", {"controller": "lssvm", "ff_variant": "linear-lags40"}),
    ("linear feed-forward on raw x (linear-lags40-raw)", {"controller": "lssvm", "ff_variant": "linear-lags40-raw"}),
    ("LS-SVM best (auto, training data)", {"controller": "lssvm", "ff_variant": "auto"}),
    ("linear-lags40, training level/band auto", {"controller": "lssvm", "ff_variant": "linear-lags40", **AUTO}),
    ("linear-lags160-bl, training auto", {"controller": "lssvm", "ff_variant": "linear-lags160-bl", **AUTO}),
    ("stopxdot10-lags160-bl, training auto", {"controller": "lssvm", "ff_variant": "stopxdot10-lags160-bl", **AUTO}),
    ("linear-lags40 + fb, training auto", {"controller": "lssvm+fb", "ff_variant": "linear-lags40", **AUTO}),
    ("linear-lags160-bl + fb, training auto", {"controller": "lssvm+fb", "ff_variant": "linear-lags160-bl", **AUTO}),
    ("stopxdot10-lags160-bl + fb, training auto",
     {"controller": "lssvm+fb", "ff_variant": "stopxdot10-lags160-bl", **AUTO}),
    ("LS-SVM best (auto) + fb, training auto", {"controller": "lssvm+fb", "ff_variant": "auto", **AUTO}),
    ("linear-lags160-bl + fb gains auto, training auto",
     {"controller": "lssvm+fb", "ff_variant": "linear-lags160-bl", "fb_gains": "auto", **AUTO}),
    ("stopxdot10-lags160-bl + fb gains auto, training auto",
     {"controller": "lssvm+fb", "ff_variant": "stopxdot10-lags160-bl", "fb_gains": "auto", **AUTO}),
    ("LS-SVM best in the loop (auto-loop), training auto", {"controller": "lssvm", "ff_variant": "auto-loop", **AUTO}),
    ("LS-SVM best in the loop (auto-loop) + fb gains auto, training auto",
     {"controller": "lssvm+fb", "ff_variant": "auto-loop", "fb_gains": "auto", **AUTO}),
    # candidates with stop-operator thresholds at the valve play's scale (and the Fig. 4 layout for the friction's
    # sign); auto-loop above chooses among them on the validation record
    ("stopxdot30-lags160-bl + fb gains auto, training auto",
     {"controller": "lssvm+fb", "ff_variant": "stopxdot30-lags160-bl", "fb_gains": "auto", **AUTO}),
    ("stopxdot50-lags160-bl + fb gains auto, training auto",
     {"controller": "lssvm+fb", "ff_variant": "stopxdot50-lags160-bl", "fb_gains": "auto", **AUTO}),
    ("fig4-50-lags160-bl + fb gains auto, training auto",
     {"controller": "lssvm+fb", "ff_variant": "fig4-50-lags160-bl", "fb_gains": "auto", **AUTO}),
    ("stopxdot10-range0.2-lags160-bl + fb gains auto, training auto",
     {"controller": "lssvm+fb", "ff_variant": "stopxdot10-range0.2-lags160-bl", "fb_gains": "auto", **AUTO}),
)


def _fmt(v, nd=3):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def numerical(out: Path, quick: bool, selection: str | None = None, summaries: Path | None = None) -> list[list]:
    """The numerical rows; ``summaries``: read DIR/numerical-SET/summary.json of earlier runs instead of running."""
    from lsffc_cosim.paper.numerical import run_numerical_study

    rows = []
    for name in SETS:
        if summaries is not None:
            s = json.loads((summaries / f"numerical-{name}" / "summary.json").read_text())
        else:
            s = run_numerical_study(out / f"numerical-{name}", quick=quick, progress=False, plant=name,
                                    variant="hysteretic", selection=selection)
        tg = s["targets"]
        best = s["best_variant"]
        pbest = s["ploop"].get("best_variant", best)
        ploop = [r.get("lssvm_ploop_max_steady_ne_pct") for r in s["rows"]]
        worst_lin = tg.get("linear_lags5_worst_max_steady_ne_pct")
        rows += [
            [f"numerical {name}", "linear-lags5 worst max steady NE (%)", ">= 1", _fmt(worst_lin),
             worst_lin is not None and worst_lin >= 1.0],
            [f"numerical {name}", f"best LS-SVM ({best}) max over test sets, open loop (%)", "<= 0.5",
             _fmt(tg["lssvm_max_steady_ne_pct_max"]), tg["lssvm_le_0_5_pct_on_every_test"]],
            [f"numerical {name}", "best LS-SVM gain over linear-lags5 on its worst test, open loop", ">= 3x",
             _fmt(tg.get("improvement_over_linear_lags5"), 2), (tg.get("improvement_over_linear_lags5") or 0) >= 3],
            [f"numerical {name}", f"best LS-SVM + P loop ({pbest}), max over test sets (%)", "<= 0.5",
             _fmt(max(ploop)), max(ploop) <= 0.5],
        ]
        rows += _selection_rows(name, s)
        rows += _same_configuration_rows(name, s)
        cl = s.get("closedloop") or {}
        if cl.get("best_variant"):
            clb = [r["lssvm_closedloop_max_steady_ne_pct"] for r in s["rows"]]
            gain = tg.get("closedloop_improvement_over_linear_lags5_open_loop")
            rows += [
                [f"numerical {name}", f"best LS-SVM on the closed loop ({cl['best_variant']}), max over test sets "
                 "(%)", "<= 0.5", _fmt(max(clb)), max(clb) <= 0.5],
                [f"numerical {name}", "closed-loop best gain over linear-lags5 (open loop) on its worst test "
                 "(across configurations: see the same-configuration rows)", ">= 3x",
                 _fmt(gain, 2), (gain or 0) >= 3],
            ]
            for v in cl["variants"]:
                vals = [r[f"lssvm_{v}_closedloop_max_steady_ne_pct"] for r in s["rows"]]
                rows.append([f"numerical {name}", f"LS-SVM {v} on the closed loop, max over test sets (%)",
                             "(report)", _fmt(max(vals)), None])
        if "ploop_only_max_steady_ne_pct" in s["rows"][0]:
            rows.append([f"numerical {name}", "P loop alone, max over test sets (%)", "(report)",
                         _fmt(max(r["ploop_only_max_steady_ne_pct"] for r in s["rows"])), None])
        rows.append([f"numerical {name}", "PIDF, max over test sets (%)", "(report)",
                     _fmt(max(r["pid_max_steady_ne_pct"] for r in s["rows"])), None])
        rows.append([f"numerical {name}", f"whole study (s), {s['config'].get('jobs', 1)} worker processes",
                     "<= 180", _fmt(s["elapsed_s"], 1), s["elapsed_s"] <= 180])
    return rows


def _selection_rows(name: str, s: dict) -> list[list]:
    """Which variant each training-data rule picks (open loop, + P loop, closed loop) and its worst test set."""
    out = []
    cl = s.get("closedloop") or {}
    for label, sel, pick, col in (
            ("open loop", s.get("best_variant_selection") or {}, s["best_variant"], "lssvm_{}_max_steady_ne_pct"),
            ("+ P loop", s["ploop"].get("best_variant_selection") or {}, s["ploop"].get("best_variant"),
             "lssvm_{}_ploop_max_steady_ne_pct"),
            ("closed loop", cl.get("best_variant_selection") or {}, cl.get("best_variant"),
             "lssvm_{}_closedloop_max_steady_ne_pct")):
        if not pick:
            continue
        plant_rule = next((r for r, key in (("displacement-cv", "displacement_cv"), ("tail-holdout", "tail_holdout"))
                           if sel.get(key)), None)
        used = plant_rule or "voltage-cv"
        picks = {used: pick}
        if plant_rule and sel.get("voltage_cv_pick"):
            picks["voltage-cv"] = sel["voltage_cv_pick"]
        for rule, v in picks.items():
            vals = [r.get(col.format(v)) for r in s["rows"]]
            worst = max(vals) if all(x is not None for x in vals) else None
            out.append([f"numerical {name}", f"{label}: {rule} picks {v}{' (used)' if rule == used else ''}, max "
                        "over test sets (%)", "(report)", _fmt(worst), None])
    return out


def _same_configuration_rows(name: str, s: dict) -> list[list]:
    """The honest comparison: the training-data pick, and the best stop-operator variant in hindsight (chosen on
    the test sets: what any rule could get from stop operators at best), against linear-lags5 in the SAME
    configuration, on linear-lags5's worst test set of that configuration (ratio = linear-lags5 / the other)."""
    out = []
    for conf, label in (("open_loop", "open loop"), ("ploop", "+ P loop"), ("closed_loop", "closed loop")):
        e = (s.get("same_configuration") or {}).get(conf)
        if not e:
            continue
        r = e.get("pick_improvement_over_linear_lags5")
        out.append([f"numerical {name}", f"{label}: pick ({e.get('pick')}) vs linear-lags5, same configuration, "
                    f"worst test set ({_fmt(e.get('pick_on_that_test_pct'))} vs "
                    f"{_fmt(e['linear_lags5_worst_pct'])} %): ratio", ">= 3x", _fmt(r, 2), (r or 0) >= 3])
        if e.get("best_stop_operator_by_test_sets"):
            r = e.get("best_stop_operator_improvement_over_linear_lags5")
            out.append([f"numerical {name}", f"{label}: best stop-operator variant in hindsight "
                        f"({e['best_stop_operator_by_test_sets']}, max "
                        f"{_fmt(e['stop_operator_max_pct'][e['best_stop_operator_by_test_sets']])} %) vs linear-lags5, "
                        "same configuration, worst test set: ratio", "(report)", _fmt(r, 2), None])
    return out


def experimental(out: Path, quick: bool, plant: str = "hifij-hysteretic", tag: str = "") -> list[list]:
    from lsffc_cosim.paper.experimental import run_experimental_study
    from lsffc_cosim.paper.experimental_protocols import VARIANTS

    name = f"experimental {Path(plant).stem}{tag}"
    s = run_experimental_study(out / f"experimental-{Path(plant).stem}", quick=quick, progress=False,
                               plant=plant, variant="hysteretic")
    tg = s["targets"]
    t7 = [r for r in s["rows"] if r["in_table7"]]
    # protocols faster than the actuator's no-load speed cannot be tracked by any controller (the report flags them)
    ffp = [r.get("ff_best_p_max_steady_ne_pct") for r in t7
           if r.get("ff_best_p_max_steady_ne_pct") is not None and not r.get("beyond_nominal_speed")]
    rows = [
        [name, "Table 6 configuration, max over Models 1-4 (%)", "(paper: 12.85)",
         _fmt(tg["models_1_4_max_steady_ne_pct"]), tg["met"]],
        [name, f"best LS-SVM variant ({s.get('selection', 'blocked-cv')}), max over Models 1-4 (%)", "<= 3",
         _fmt(tg["best_models_1_4_max_steady_ne_pct"]), tg["best_met"]],
    ]
    picks = {i["model"]: i.get("blocked_cv_pick") for i in s["models"] if i.get("blocked_cv_pick")}
    if picks and s.get("selection") != "blocked-cv":
        worst = max(r[f"lssvm_{picks[r['model']]}_max_steady_ne_pct"] for r in t7)
        rows.append([name, "variant picked by blocked-cv instead, max over Models 1-4 (%)", "(report)",
                     _fmt(worst), None])
    for v in VARIANTS:
        rows.append([name, f"{v} for every model, max over Models 1-4 (%)", "(report)",
                     _fmt(max(r[f"lssvm_{v}_max_steady_ne_pct"] for r in t7)), None])
    rows += [[name, "rig tracking, best FF + P loop, max over Models 1-4 within the no-load speed (%)", "(report)",
              _fmt(max(ffp) if ffp else None), None],
             [name, "whole study (s)", "(report)", _fmt(s["elapsed_s"], 1), None]]
    return rows


def experimental_attribution(out: Path, quick: bool) -> list[list]:
    """The experimental study again on hifij-hysteretic with valve_hysteresis = 0: what the valve's hysteresis
    costs the Table 7 figures (the plant of the study itself is never changed)."""
    from lsffc_cosim.plant.params import write_copy

    copy = write_copy("hifij-hysteretic", out, {"valve_hysteresis": 0.0}, "hifij-hysteretic-no-valve-hysteresis",
                      "bench_hysteretic_studies: valve hysteresis switched off (attribution run)")
    return experimental(out, quick, str(copy),
                        " (valve hysteresis 0)")


def hybrid(out: Path, quick: bool, plant: str = "lab25kn", variant: str = "hysteretic", only=None) -> list[list]:
    from lsffc_cosim.hybrid.run import run_hybrid

    rows = []
    for i, (label, kw) in enumerate(HYBRID_ROWS):
        if only is not None and i not in only:
            continue
        s = run_hybrid(structure="case1", record="elcentro", scale=0.4, out_dir=out / f"hybrid-{plant}-{i:02d}",
                       progress=False, duration=10.0 if quick else None, plant=plant, variant=variant, **kw)
        J, Ja = s.get("J") or {}, s.get("J_actuator") or {}
        floor = s.get("noise_floor_J2_pct") or 0.0
        j2 = J.get("J2")
        above = math.sqrt(max(j2 ** 2 - floor ** 2, 0.0)) if j2 is not None else None
        chosen = (s["setup"].get("feedforward_variant") or {}).get("chosen")
        auto = chosen and str(kw.get("ff_variant")).startswith("auto")
        tag = f"hybrid {plant}, {label}" + (f" -> {chosen}" if auto else "")
        fb = s["setup"].get("fb") or {}
        if kw.get("fb_gains") == "auto":
            tag += f" -> kp {fb['kp']:g}, ki {fb['ki']:g}"
        rows += [[tag, "J2 above the noise floor (%)", "<= 1", _fmt(above), above is not None and above <= 1.0],
                 [tag, "J2 of the noise-free actuator (J_actuator) (%)", "<= 1", _fmt(Ja.get("J2")),
                  Ja.get("J2") is not None and Ja["J2"] <= 1.0],
                 [tag, "J4 (%)", "<= 5", _fmt(J.get("J4")), J.get("J4") is not None and J["J4"] <= 5.0],
                 [tag, "J2 (%), noise floor (%)", "", f"{_fmt(j2)}, {_fmt(floor)}", None]]
        print(f"# {tag}: J2 {_fmt(j2)} above floor {_fmt(above)} J_actuator {_fmt(Ja.get('J2'))} "
              f"J4 {_fmt(J.get('J4'))}" + ("" if s.get("stable") else " (unstable)"), flush=True)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=None, help="keep every study's folder here (default: a temporary folder)")
    ap.add_argument("--quick", action="store_true", help="the studies' quick configurations (not the targets)")
    ap.add_argument("--only", default="numerical,experimental,hybrid")
    ap.add_argument("--hybrid-rows", default=None, metavar="I,J,...",
                    help="only these rows of HYBRID_ROWS (0-based; default all)")
    ap.add_argument("--hybrid-plant", default="lab25kn:hysteretic", metavar="SET:VARIANT",
                    help="actuator of the hybrid part (default lab25kn:hysteretic; benchmark2020:linear for the "
                         "benchmark's own transfer system, to compare)")
    ap.add_argument("--selection", default=None, choices=("voltage-cv", "displacement-cv", "tail-holdout"),
                    help="the numerical study's selection rule (default: the study's default)")
    ap.add_argument("--numerical-from", default=None, metavar="DIR",
                    help="numerical rows from DIR/numerical-SET/summary.json of earlier runs (no run)")
    args = ap.parse_args(argv)
    tmp = None
    if args.out is None:
        tmp = tempfile.TemporaryDirectory(prefix="bench-hyst-")
        out = Path(tmp.name)
    else:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
    hp, _, hv = args.hybrid_plant.partition(":")
    only = None if args.hybrid_rows is None else {int(i) for i in args.hybrid_rows.split(",")}
    parts = {"numerical": lambda o, q: numerical(o, q, args.selection,
                                                 None if args.numerical_from is None else Path(args.numerical_from)),
             "experimental": experimental, "experimental-attribution": experimental_attribution,
             "hybrid": lambda o, q: hybrid(o, q, hp, hv or "linear", only)}
    rows = []
    t0 = time.perf_counter()
    for name in args.only.split(","):
        rows += parts[name](out, args.quick)
        print(f"# {name} done ({time.perf_counter() - t0:.0f} s)", flush=True)
    quick = " (quick configuration)" if args.quick else ""
    print(f"\nload average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores{quick}")
    print("\n| study | figure | target | measured | met |\n|---|---|---|---|---|")
    for r in rows:
        met = "-" if r[4] is None else ("yes" if r[4] else "**no**")
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {met} |")
    (out / "bench_hysteretic_studies.json").write_text(json.dumps(rows, indent=1, default=str))
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
