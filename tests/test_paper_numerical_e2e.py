"""End to end on a reduced configuration: protocols -> actuator FMU -> PIDF / LS-SVM feed-forward -> report files.

The PIDF numbers of the report are checked against an independent computation (exact ZOH discretisation of the
plant's linearisation with scipy, the tuned gains, the discrete PIDF recursion), so they must come from the real
pipeline; LS-SVM numbers are checked for being finite, distinct per variant and consistent across the outputs.
"""
import csv
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy import signal

from lsffc_cosim.paper.metrics import max_steady_ne_pct
from lsffc_cosim.paper.numerical import StudyConfig, run_numerical_study
from lsffc_cosim.paper.protocols import CHIRP, TABLE1, TABLE2

pytestmark = pytest.mark.slow


def _reduced_config():
    durations = {"ramp-sine": 4.0, "sine": 3.0}
    protos = {n: replace(p, duration=durations[p.kind] if p.omega < 6 else 2.5, skip_cycles=0.4)
              for n, p in TABLE1.items()}
    variants = {
        "paper": {"kwargs": {"n_operators": 5, "kernel": "rbf", "tune": True, "tune_max_samples": 120,
                             "max_train_samples": 300}, "description": "reduced RBF"},
        "linear-lags5": {"kwargs": {"n_operators": 0, "kernel": "linear", "lags": 5, "tune": True, "cost": "loo"},
                         "description": "linear, lags"},
    }
    return StudyConfig(protocols=protos, models=dict(TABLE2), untrained=replace(CHIRP, duration=3.0, skip_cycles=0.2),
                       variants=variants, best_variant="auto", pidf_max_evaluations=40,
                       closedloop_variants=("paper", "linear-lags5"), selection="voltage-cv")


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper-numerical")
    cfg = _reduced_config()
    summary = run_numerical_study(out, progress=False, config=cfg)
    return out, cfg, summary


def test_files_and_schema(study):
    out, cfg, summary = study
    for name in ("table3.md", "table3.csv", "summary.json", "fig8_model1.png", "fig9_model2.png",
                 "fig10_model3.png", "fig_untrained_chirp.png", "timeseries.npz"):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.glob("*.tmp*"))
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["rows"] == summary["rows"]
    pairs = [(r["model"], r["test"]) for r in summary["rows"]]
    assert pairs == [(1, 2), (1, 3), (1, 4), (2, 8), (2, 9), (3, 12), (3, 13)]
    for r in summary["rows"]:
        for k in ("pid_max_steady_ne_pct", "lssvm_max_steady_ne_pct", "lssvm_paper_max_steady_ne_pct"):
            assert isinstance(r[k], float) and math.isfinite(r[k]) and r[k] > 0, (k, r)
        assert r["lssvm_max_steady_ne_pct"] == r[f"lssvm_{summary['best_variant']}_max_steady_ne_pct"]
        assert r["lssvm_paper_max_steady_ne_pct"] != r["lssvm_max_steady_ne_pct"]
    crit = summary["best_variant_selection"]["criterion_v2"]
    assert summary["best_variant"] == min(crit, key=crit.get) and set(crit) == {"paper", "linear-lags5"}
    assert set(summary["means"]) == {"1", "2", "3"}
    m2 = [r["pid_max_steady_ne_pct"] for r in summary["rows"] if r["model"] == 2]
    assert math.isclose(summary["means"]["2"]["pid_max_steady_ne_pct"], sum(m2) / 2)
    assert [u["model"] for u in summary["untrained"]] == [1, 2, 3]
    assert summary["elapsed_s"] > 0 and "pidf" in summary and summary["pidf"]["parameters"]["kp"] > 0
    # the CSV holds the same numbers
    with open(out / "table3.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[3]["lssvm_max_steady_ne_pct"]) == summary["rows"][3]["lssvm_max_steady_ne_pct"]
    assert rows[-1]["test"] == "mean"
    # every LS-SVM number of the table is Eq. 7 on the recorded signals, written out here independently of
    # paper.metrics: max |x_ref - x_ff| / max |x_ref| over the samples from skip_cycles periods on, in %
    with np.load(out / "timeseries.npz", allow_pickle=False) as ts:
        for r in summary["rows"]:
            p = cfg.protocols[r["test"]]
            t, x_ref = ts[f"data{r['test']}_t"], ts[f"data{r['test']}_x_ref"]
            steady = t >= t[0] + p.skip_cycles * p.period
            for variant in cfg.variants:
                x_ff = ts[f"model{r['model']}_{variant}_data{r['test']}_x_ff"]
                ne = 100.0 * np.max(np.abs(x_ref - x_ff)[steady]) / np.max(np.abs(x_ref))
                assert r[f"lssvm_{variant}_max_steady_ne_pct"] == pytest.approx(ne, rel=1e-12), (variant, r)
    md = (out / "table3.md").read_text()
    assert "| 3 | Data #13 |" in md and "chirp" in md


def test_pid_numbers_match_an_independent_computation(study):
    out, cfg, summary = study
    from lsffc_cosim.plant.model import linear_state_space
    from lsffc_cosim.plant.params import load_params

    A, B, C, D = (np.asarray(m, float) for m in linear_state_space(load_params("sharghi2020"), inner_loop=False))
    h = cfg.dt
    Ap, Bp, Cp, _, _ = signal.cont2discrete((A, B[:, 1:2], C[0:1], D[0:1, 1:2]), h, method="zoh")
    gains = summary["pidf"]["parameters"]
    a = math.exp(-h / gains["tf"])
    for row in summary["rows"][3:5] + summary["rows"][5:6]:
        p = cfg.protocols[row["test"]]
        t = p.time(h)
        v = p.voltage(t)
        # open loop reference (x recorded at t_k, before the step with v_k)
        z = np.zeros(A.shape[0])
        x_ref = np.empty(t.size)
        for k in range(t.size):
            x_ref[k] = (Cp @ z)[0]
            z = Ap @ z + Bp[:, 0] * v[k]
        # PIDF loop, written out from the documented difference equations
        z = np.zeros(A.shape[0])
        qi = qe = qr = 0.0
        x = np.empty(t.size)
        for k in range(t.size):
            x[k] = (Cp @ z)[0]
            r = x_ref[k]
            e = r - x[k]
            u = (gains["kp"] * e + gains["ki"] * qi + gains["kd"] * (e - qe) / gains["tf"]
                 + gains["kf"] * (r - qr) / gains["tf"] + gains["kr"] * r)
            qi, qe, qr = qi + h * e, a * qe + (1 - a) * e, a * qr + (1 - a) * r
            z = Ap @ z + Bp[:, 0] * u
        expected = max_steady_ne_pct(t, x_ref, x, p.period, p.skip_cycles)
        assert row["pid_max_steady_ne_pct"] == pytest.approx(expected, rel=1e-4), row


def test_closed_loop_columns_are_eq7_on_the_recorded_runs(study):
    """The closed-loop and P-loop-alone columns are Eq. 7 on the recorded signals; the closed-loop best is the
    lowest training-data criterion (never a test set)."""
    out, cfg, summary = study
    cl = summary["closedloop"]
    assert cl["variants"] == ["paper", "linear-lags5"]
    crit = cl["best_variant_selection"]["criterion_m2"]
    assert set(crit) == set(cl["variants"]) and cl["best_variant"] == min(crit, key=crit.get)
    with np.load(out / "timeseries.npz", allow_pickle=False) as ts:
        for r in summary["rows"]:
            p = cfg.protocols[r["test"]]
            t, x_ref = ts[f"data{r['test']}_t"], ts[f"data{r['test']}_x_ref"]
            steady = t >= t[0] + p.skip_cycles * p.period

            def ne(x):
                return 100.0 * np.max(np.abs(x_ref - x)[steady]) / np.max(np.abs(x_ref))
            assert r["ploop_only_max_steady_ne_pct"] == pytest.approx(ne(ts[f"data{r['test']}_x_ploop"]), rel=1e-12)
            for v in cl["variants"]:
                x = ts[f"model{r['model']}_{v}_closedloop_data{r['test']}_x"]
                assert r[f"lssvm_{v}_closedloop_max_steady_ne_pct"] == pytest.approx(ne(x), rel=1e-12)
            best = r[f"lssvm_{cl['best_variant']}_closedloop_max_steady_ne_pct"]
            assert r["lssvm_closedloop_max_steady_ne_pct"] == best
    md = (out / "table3.md").read_text()
    assert "LS-SVM best on the closed loop (%)" in md and "P loop alone (%)" in md


def test_results_do_not_depend_on_the_worker_count(tmp_path):
    small = _reduced_config()
    small = replace(small, models={2: small.models[2]}, untrained=None, pidf_max_evaluations=10,
                    variants={"linear-lags5": small.variants["linear-lags5"]}, closedloop_variants=None)
    one = run_numerical_study(tmp_path / "one", progress=False, config=replace(small, jobs=1))
    two = run_numerical_study(tmp_path / "two", progress=False, config=replace(small, jobs=2))
    assert one["rows"] == two["rows"] and one["config"]["jobs"] == 1 and two["config"]["jobs"] == 2
    # closedloop_variants None: those of CLOSEDLOOP_VARIANTS that are configured
    assert one["closedloop"]["variants"] == ["linear-lags5"]
    assert "lssvm_linear-lags5_closedloop_max_steady_ne_pct" in one["rows"][0]


def test_a_failing_work_unit_stops_the_study_and_its_workers(tmp_path):
    import multiprocessing

    small = _reduced_config()
    bad = {"kwargs": {"n_operators": 0, "kernel": "linear", "lags": -3, "tune": False}, "description": "bad"}
    cfg = replace(small, models={2: small.models[2]}, untrained=None, pidf_max_evaluations=10,
                  variants={"bad": bad}, closedloop_variants=(), jobs=2)
    with pytest.raises(ValueError, match="lags"):
        run_numerical_study(tmp_path / "o", progress=False, config=cfg)
    assert multiprocessing.active_children() == []


def _two_linear_candidates(selection: str):
    """Model 2 only, two linear candidates (linear-lags5, lags2) open and closed loop, under ``selection``."""
    small = _reduced_config()
    variants = {"linear-lags5": small.variants["linear-lags5"],
                "lags2": {"kwargs": {"n_operators": 0, "kernel": "linear", "lags": 2, "tune": True, "cost": "loo"},
                          "description": "linear, 2 lags"}}
    return replace(small, models={2: small.models[2]}, untrained=None, pidf_max_evaluations=10, variants=variants,
                   closedloop_variants=("linear-lags5", "lags2"), selection=selection, jobs=1), variants


def test_displacement_cv_folds_are_held_out_training_records_run_through_the_plant(tmp_path):
    """selection displacement-cv: the picks are the lowest geometric mean of the fold errors; one fold is
    recomputed here (fit on one training record, feed-forward through the plant FMU on the other, Eq. 7 written
    out), and no fold touches a test record."""
    from lsffc_cosim.paper.numerical import Runner, _fit_model

    cfg, variants = _two_linear_candidates("displacement-cv")
    s = run_numerical_study(tmp_path / "d", progress=False, config=cfg)
    sel = s["best_variant_selection"]
    assert sel["selection"] == "displacement-cv" and sel["voltage_cv_pick"] == min(sel["criterion_v2"],
                                                                                   key=sel["criterion_v2"].get)
    tables = {"open": sel["displacement_cv"], "ploop": s["ploop"]["best_variant_selection"]["displacement_cv"],
              "closed": s["closedloop"]["best_variant_selection"]["displacement_cv"]}
    picks = {"open": s["best_variant"], "ploop": s["ploop"]["best_variant"], "closed": s["closedloop"]["best_variant"]}
    for name, tab in tables.items():
        assert set(tab["candidates"]) == set(variants) and len(tab["folds"]) == 2
        for v in variants:
            vals = [f["max_steady_ne_pct"][v] for f in tab["folds"]]
            assert tab["criterion_pct"][v] == pytest.approx(math.sqrt(vals[0] * vals[1]), rel=1e-12)
        assert picks[name] == min(tab["criterion_pct"], key=tab["criterion_pct"].get) == tab["best"]
        assert {(tuple(f["fit"]), f["heldout"]) for f in tab["folds"]} == {((10,), 7), ((7,), 10)}
    for r in s["rows"]:
        assert r["lssvm_max_steady_ne_pct"] == r[f"lssvm_{picks['open']}_max_steady_ne_pct"]
        assert r["lssvm_ploop_max_steady_ne_pct"] == r[f"lssvm_{picks['ploop']}_ploop_max_steady_ne_pct"]
        assert r["lssvm_closedloop_max_steady_ne_pct"] == r[f"lssvm_{picks['closed']}_closedloop_max_steady_ne_pct"]
        # the voltage-cv pick's numbers stay in the table (open loop and + P loop)
        assert f"lssvm_{sel['voltage_cv_pick']}_ploop_max_steady_ne_pct" in r
    # one fold written out: lags2 fitted on Data #10, run open loop on Data #7
    with np.load(tmp_path / "d" / "timeseries.npz", allow_pickle=False) as ts:
        t7, x7 = ts["data7_t"], ts["data7_x_ref"]
        model = _fit_model(variants["lags2"]["kwargs"], [(ts["data10_x_ref"], ts["data10_v"])], cfg.dt, cfg.seed)
    x = Runner(s["config"]["plant_fmu"], cfg.dt).feedforward(model, t7, x7)[0]
    p = cfg.protocols[7]
    steady = t7 >= t7[0] + p.skip_cycles * p.period
    ne = 100.0 * np.max(np.abs(x7 - x)[steady]) / np.max(np.abs(x7))
    fold = next(f for f in tables["open"]["folds"] if f["heldout"] == 7)
    assert fold["max_steady_ne_pct"]["lags2"] == pytest.approx(ne, rel=1e-9)


def test_tail_holdout_scores_the_held_out_tail_of_whole_training_records_run_through_the_plant(tmp_path):
    """selection tail-holdout: each candidate is fitted once per model on the heads of both training records, the
    picks are the lowest geometric mean over the records' tail errors; one tail score is recomputed here (fit on the
    first 75 % of Data #7 and #10, feed-forward through the plant FMU from t = 0 over the whole Data #10, Eq. 7 over
    the last 25 % written out), and a second run gives the same bits."""
    from lsffc_cosim.paper.numerical import Runner, _fit_model, _tail_holdout_unit

    cfg, variants = _two_linear_candidates("tail-holdout")
    s = run_numerical_study(tmp_path / "d", progress=False, config=cfg)
    sel = s["best_variant_selection"]
    assert sel["selection"] == "tail-holdout" and sel["displacement_cv"] is None
    tables = {"open": sel["tail_holdout"], "ploop": s["ploop"]["best_variant_selection"]["tail_holdout"],
              "closed": s["closedloop"]["best_variant_selection"]["tail_holdout"]}
    picks = {"open": s["best_variant"], "ploop": s["ploop"]["best_variant"], "closed": s["closedloop"]["best_variant"]}
    n7 = len(cfg.protocols[7].time(cfg.dt))
    k = int(round(0.75 * (n7 - 1)))
    for name, tab in tables.items():
        assert set(tab["candidates"]) == set(variants) and len(tab["folds"]) == 2
        for f in tab["folds"]:
            assert f["fit"] == [7, 10] and f["fit_samples"] == {"7": k, "10": k}
            assert f["score_from_s"] == pytest.approx(k * cfg.dt)
        for v in variants:
            vals = [f["max_steady_ne_pct"][v] for f in tab["folds"]]
            assert tab["criterion_pct"][v] == pytest.approx(math.sqrt(vals[0] * vals[1]), rel=1e-12)
        assert picks[name] == min(tab["criterion_pct"], key=tab["criterion_pct"].get) == tab["best"]
    # the same-configuration comparison names linear-lags5's worst test set and the pick on it
    for conf, col in (("open_loop", "lssvm_{}_max_steady_ne_pct"), ("ploop", "lssvm_{}_ploop_max_steady_ne_pct"),
                      ("closed_loop", "lssvm_{}_closedloop_max_steady_ne_pct")):
        sc = s["same_configuration"][conf]
        worst = max(s["rows"], key=lambda r: r[col.format("linear-lags5")])
        assert sc["linear_lags5_worst_test"] == {"model": worst["model"], "test": worst["test"]}
        assert sc["pick_improvement_over_linear_lags5"] == pytest.approx(
            worst[col.format("linear-lags5")] / worst[col.format(sc["pick"])])
    # one tail score written out: lags2 fitted on the heads of Data #7 and #10, run open loop over the whole Data #10
    with np.load(tmp_path / "d" / "timeseries.npz", allow_pickle=False) as ts:
        segs = [(ts[f"data{n}_x_ref"][:k], ts[f"data{n}_v"][:k]) for n in (7, 10)]
        t10, x10 = ts["data10_t"], ts["data10_x_ref"]
    model = _fit_model(variants["lags2"]["kwargs"], segs, cfg.dt, cfg.seed)
    x = Runner(s["config"]["plant_fmu"], cfg.dt).feedforward(model, t10, x10)[0]
    tail = t10 >= k * cfg.dt - 1e-12
    ne = 100.0 * np.max(np.abs(x10 - x)[tail]) / np.max(np.abs(x10))
    fold = next(f for f in tables["open"]["folds"] if f["heldout"] == 10)
    assert fold["max_steady_ne_pct"]["lags2"] == pytest.approx(ne, rel=1e-9)
    # deterministic: the same unit twice, the same bits
    runs = [(10, t10, x10, k * cfg.dt)]
    a, b = (_tail_holdout_unit(s["config"]["plant_fmu"], cfg.dt, variants["lags2"]["kwargs"], segs, cfg.seed, runs,
                               s["ploop"]["kp"], False) for _ in range(2))
    assert a["ne"] == b["ne"] and a["ne"][10]["open"] == pytest.approx(ne, rel=1e-9)
