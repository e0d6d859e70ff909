"""Protocols (Table 1/2), the report writers and the CLI surface of `paper numerical` (no simulation)."""
import json
import math

import numpy as np
import pytest

from lsffc_cosim.cli.main import main
from lsffc_cosim.paper import report
from lsffc_cosim.paper.protocols import CHIRP, PAPER_TABLE3, PAPER_TABLE3_MEAN, TABLE1, TABLE2


def test_table1_protocols():
    assert sorted(TABLE1) == [1, 2, 3, 4, 5, 7, 8, 9, 10, 11, 12, 13, 14]  # no Data #6 in the paper
    assert [TABLE1[n].amplitude_v for n in range(1, 6)] == [0.30, 0.36, 0.45, 0.51, 0.60]
    assert [TABLE1[n].amplitude_v for n in range(7, 11)] == [3.0, 3.6, 5.1, 6.0]
    assert [TABLE1[n].amplitude_v for n in range(11, 15)] == [3.0, 3.6, 5.1, 6.0]
    t = np.linspace(0, 3, 7)
    np.testing.assert_allclose(TABLE1[3].voltage(t), 0.45 * t * np.sin(t))
    np.testing.assert_allclose(TABLE1[9].voltage(t), 5.1 * np.sin(2 * t))
    np.testing.assert_allclose(TABLE1[13].voltage(t), 5.1 * np.sin(6 * t))
    for p in list(TABLE1.values()) + [CHIRP]:
        tt = p.time()
        assert tt[1] - tt[0] == pytest.approx(1e-3)  # 1 kHz
        assert np.max(np.abs(p.voltage(tt))) < 10.0  # the valve (u_sat = 10 V) never saturates
        assert p.duration > p.skip_cycles * p.period  # a steady state exists
    # chirp: instantaneous frequency goes from 1 to 6 rad/s
    tt = CHIRP.time()
    phase = CHIRP.omega * tt + 0.5 * (CHIRP.omega_end - CHIRP.omega) / CHIRP.duration * tt ** 2
    np.testing.assert_allclose(np.gradient(phase, tt)[[0, -1]], [1.0, 6.0], atol=1e-3)


def test_table2_and_paper_values():
    assert {m: (s.train, s.test) for m, s in TABLE2.items()} == {
        1: ((1, 5), (2, 3, 4)), 2: ((7, 10), (8, 9)), 3: ((11, 14), (12, 13))}
    for m, s in TABLE2.items():
        vals = [PAPER_TABLE3[(m, n)] for n in s.test]
        assert PAPER_TABLE3_MEAN[m] == pytest.approx(sum(vals) / len(vals), abs=0.006)


def _summary():
    rows = [{"model": 1, "test": 2, "pid_max_steady_ne_pct": 1.5, "lssvm_max_steady_ne_pct": 0.25,
             "lssvm_a_max_steady_ne_pct": 0.25, "paper_lssvm_max_steady_ne_pct": 0.51}]
    return {"rows": rows, "means": {"1": {k: v for k, v in rows[0].items() if k.endswith("pct")}},
            "variants": {"a": {"description": "variant a"}}, "best_variant": "a", "untrained": [],
            "config": {"plant": "p", "sample_rate_hz": 1000.0, "skip_cycles": [2.0]}, "elapsed_s": 1.0,
            "bad": float("nan")}


def test_report_writers(tmp_path):
    s = _summary()
    md, csv_path = report.write_table3(tmp_path, s)
    text = md.read_text()
    assert "| 1 | Data #2 | 1.500 | 0.250 | 0.250 | 0.510 |" in text
    lines = csv_path.read_text().splitlines()
    assert lines[0] == ("model,test,pid_max_steady_ne_pct,lssvm_max_steady_ne_pct,lssvm_a_max_steady_ne_pct,"
                        "paper_lssvm_max_steady_ne_pct")
    assert lines[1] == "1,2,1.5,0.25,0.25,0.51" and lines[2].startswith("1,mean,")
    js = report.write_summary(tmp_path, s)
    assert json.loads(js.read_text())["bad"] is None  # NaN is not valid JSON: written as null
    t = np.linspace(0, 1, 50)
    png = report.plot_ne_figure(tmp_path / "f.png", "t", [{"label": "x", "t": t, "ne_pid": 0.01 * t,
                                                           "ne_lssvm": 0.001 * t, "extra": [("y", 5 * t)],
                                                           "steady_start": 0.5}])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.png", "summary.json", "table3.csv", "table3.md"]


def test_cli_surface(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["paper", "numerical", "--help"])
    assert e.value.code == 0
    assert "--out" in capsys.readouterr().out
    assert main(["paper"]) == 2
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["paper", "numerical", "--out", str(f), "--quiet"]) == 2
    assert "not a folder" in capsys.readouterr().err
    for bad, msg in (("0", "must be >= 1, got 0"), ("two", "not an integer: 'two'")):
        with pytest.raises(SystemExit) as e:
            main(["paper", "numerical", "--jobs", bad, "--out", str(tmp_path / "j"), "--quiet"])
        assert e.value.code == 2 and f"--jobs: {msg}" in capsys.readouterr().err
    assert not (tmp_path / "j").exists()


def test_study_config_refuses_bad_jobs_and_closed_loop_variants(tmp_path):
    from dataclasses import replace

    from lsffc_cosim.errors import InputError
    from lsffc_cosim.paper.numerical import StudyConfig, run_numerical_study

    for cfg, msg in ((replace(StudyConfig(), jobs=0), "jobs must be a whole number >= 1"),
                     (replace(StudyConfig(), closedloop_variants=("nope",)), "closedloop_variants ['nope']")):
        with pytest.raises(InputError, match=msg.replace("[", r"\[").replace("]", r"\]")):
            run_numerical_study(tmp_path / "o", progress=False, config=cfg)
        assert not (tmp_path / "o").exists()


def test_best_variant_is_chosen_on_training_costs_only():
    from lsffc_cosim.paper.numerical import select_best_variant

    info = {
        "a": {"models": {"1": {"tuning": {"best_cost": 1e-2}}, "2": {"tuning": {"best_cost": 1e-6}}}},  # gm 1e-4
        "b": {"models": {"1": {"tuning": {"best_cost": 1e-3}}, "2": {"tuning": {"best_cost": 1e-4}}}},  # gm 3e-4
        "untuned": {"models": {"1": {"tuning": None}, "2": {"tuning": None}}},
    }
    best, crit = select_best_variant(info)
    assert best == "a" and set(crit) == {"a", "b"}
    assert crit["a"] == pytest.approx(1e-4)
    assert select_best_variant({"u": info["untuned"]}) == ("u", {})


def test_displacement_selection_takes_the_lowest_geometric_mean_of_held_out_errors():
    from lsffc_cosim.paper.numerical import select_by_displacement

    # a: folds 1 % and 4 % (geometric mean 2 %); b: 3 % and 1 % (1.732 %): b, although its worst fold is worse
    best, crit = select_by_displacement({"a": [1.0, 4.0], "b": [3.0, 1.0]})
    assert best == "b" and crit["a"] == pytest.approx(2.0) and crit["b"] == pytest.approx(math.sqrt(3.0))
    # a diverged held-out run (inf / nan) makes the candidate ineligible
    best, crit = select_by_displacement({"a": [0.1, math.inf], "b": [5.0, 5.0], "c": [float("nan"), 0.1]})
    assert best == "b" and crit["a"] == math.inf and crit["c"] == math.inf


def test_selection_folds_hold_out_each_training_record_once():
    from lsffc_cosim.errors import InputError
    from lsffc_cosim.paper.numerical import selection_folds

    assert selection_folds((1, 5)) == [((5,), 1), ((1,), 5)]
    assert selection_folds((1, 5, 7)) == [((5, 7), 1), ((1, 7), 5), ((1, 5), 7)]
    with pytest.raises(InputError, match="needs >= 2 training records"):
        selection_folds((1,))


class _StubPool:
    """Records every submitted unit; its result is the stub candidate's known held-out error for that record."""

    def __init__(self, errors):
        self.errors, self.calls = errors, []

    def submit(self, fn, *args):
        from concurrent.futures import Future

        _fmu, _dt, kwargs, segments, _seed, heldout, _kp, closed_loop, _exact = args
        self.calls.append((kwargs["stub"], segments, heldout, closed_loop))
        held = next(n for n, arr in _StubPool.x_ref.items() if arr is heldout[1])
        e = self.errors[(kwargs["stub"], held, closed_loop)]
        f = Future()
        f.set_result({"ne": {"closedloop": e} if closed_loop else {"open": e, "ploop": 10 * e},
                      "warnings": 0, "fit_s": 0.0, "runs_s": 0.0})
        return f


def test_displacement_cv_picks_the_stub_with_known_held_out_errors_and_never_sees_a_test_set():
    from dataclasses import replace

    from lsffc_cosim.paper.numerical import StudyConfig, _collect_selection, _submit_selection_units
    from lsffc_cosim.paper.protocols import Table2Model

    rng = np.random.default_rng(0)
    train, test = (1, 5), (2, 3)
    # only the training records exist: touching a test record's data raises KeyError
    data = {n: (np.arange(10.0), rng.normal(size=10), rng.normal(size=10)) for n in train}
    cl_data = {n: (data[n][0], data[n][2], rng.normal(size=10)) for n in train}
    _StubPool.x_ref = {n: data[n][2] for n in train}
    variants = {"a": {"kwargs": {"stub": "a"}}, "b": {"kwargs": {"stub": "b"}}}
    cfg = replace(StudyConfig(), models={1: Table2Model(1, train, test, "stub")}, variants=variants,
                  selection="displacement-cv", selection_variants=("a", "b"), closedloop_variants=("a", "b"))
    # open loop: a 1 % / 4 % (gm 2), b 3 % / 1 % (gm 1.73) -> b; closed loop: a 0.5 / 0.5, b 0.2 / 2 (gm 0.63) -> a
    errors = {("a", 1, False): 1.0, ("a", 5, False): 4.0, ("b", 1, False): 3.0, ("b", 5, False): 1.0,
              ("a", 1, True): 0.5, ("a", 5, True): 0.5, ("b", 1, True): 0.2, ("b", 5, True): 2.0}
    pool = _StubPool(errors)
    units = _submit_selection_units(pool, cfg, "plant.fmu", data, cl_data, kp=1.0)
    assert len(pool.calls) == 8
    for stub, segments, heldout, closed_loop in pool.calls:
        held = next(n for n in train if heldout[1] is data[n][2])
        other = 5 if held == 1 else 1
        # fitted on the other training record (closed loop: its P-loop response -> reference), run on this one
        src = cl_data[other] if closed_loop else data[other]
        assert len(segments) == 1 and segments[0][0] is src[2] and segments[0][1] is src[1]
        assert heldout[0] is data[held][0]
        assert heldout[2:] == (cfg.protocols[held].period, cfg.protocols[held].skip_cycles)
    timings = {}
    op = _collect_selection(units, cfg, "open", timings)
    assert op["open"]["best"] == "b" and op["open"]["criterion_pct"]["a"] == pytest.approx(2.0)
    assert op["ploop"]["best"] == "b" and op["ploop"]["criterion_pct"]["b"] == pytest.approx(10 * math.sqrt(3))
    assert {(f["fit"][0], f["heldout"]) for f in op["open"]["folds"]} == {(5, 1), (1, 5)}
    cl = _collect_selection(units, cfg, "closed", timings)["closedloop"]
    assert cl["best"] == "a" and cl["criterion_pct"]["b"] == pytest.approx(math.sqrt(0.4))
    # voltage-cv submits nothing
    assert _submit_selection_units(_StubPool(errors), replace(cfg, selection="voltage-cv"), "f", data, cl_data,
                                   1.0) == {}


def test_tail_holdout_windows_are_the_last_quarter_of_each_record_within_its_steady_state():
    from lsffc_cosim.errors import InputError
    from lsffc_cosim.paper.numerical import tail_holdout_windows

    # Data #1 (16 s, steady from 4 pi = 12.57 s): fit on t < 12 s, scored from 12.57 s; Data #7 (20 s): fit on
    # t < 15 s, scored from 15 s; Data #11 the same at 6 rad/s
    win = tail_holdout_windows((1, 5, 7, 11), TABLE1, 1e-3)
    assert win[1] == (12000, pytest.approx(4 * math.pi)) and win[5] == win[1]
    assert win[7] == (15000, pytest.approx(15.0)) and win[11] == (15000, pytest.approx(15.0))
    assert tail_holdout_windows((7,), TABLE1, 1e-3, fraction=0.5)[7] == (10000, pytest.approx(10.0))
    for bad in (0.0, 1.0, -0.1, "0.25"):
        with pytest.raises(InputError, match="holdout_fraction"):
            tail_holdout_windows((7,), TABLE1, 1e-3, fraction=bad)
    with pytest.raises(InputError, match="Data #1.*no steady"):   # the record ends before its steady state starts
        tail_holdout_windows((1,), {1: TABLE1[1].shortened(12.0)}, 1e-3)


class _TailStubPool:
    """Records every submitted tail-holdout unit; its result: the stub candidate's known error per record."""

    def __init__(self, errors):
        self.errors, self.calls = errors, []

    def submit(self, fn, *args):
        from concurrent.futures import Future

        _fmu, _dt, kwargs, segments, _seed, runs, _kp, closed_loop, _exact = args
        self.calls.append((fn.__name__, kwargs["stub"], segments, runs, closed_loop))
        ne = {}
        for n, *_ in runs:
            e = self.errors[(kwargs["stub"], n, closed_loop)]
            ne[n] = {"closedloop": e} if closed_loop else {"open": e, "ploop": 10 * e}
        f = Future()
        f.set_result({"ne": ne, "warnings": 0, "fit_s": 0.0, "runs_s": 0.0})
        return f


def test_tail_holdout_fits_the_heads_of_both_records_runs_the_whole_records_and_never_sees_a_test_set():
    from dataclasses import replace

    from lsffc_cosim.paper.numerical import StudyConfig, _collect_selection, _submit_selection_units
    from lsffc_cosim.paper.protocols import Table2Model

    rng = np.random.default_rng(1)
    train, test = (7, 10), (8, 9)
    protos = {n: replace(p, duration=4.0, skip_cycles=0.5) for n, p in TABLE1.items()}
    n_samples = 4001
    # only the training records exist: touching a test record's data raises KeyError
    data = {n: (np.arange(n_samples) * 1e-3, rng.normal(size=n_samples), rng.normal(size=n_samples)) for n in train}
    cl_data = {n: (data[n][0], data[n][2], rng.normal(size=n_samples)) for n in train}
    variants = {"a": {"kwargs": {"stub": "a"}}, "b": {"kwargs": {"stub": "b"}}}
    cfg = replace(StudyConfig(), protocols=protos, models={2: Table2Model(2, train, test, "stub")},
                  variants=variants, selection="tail-holdout", selection_variants=("a", "b"),
                  closedloop_variants=("a", "b"))
    # open loop: a 1 % / 4 % (gm 2), b 3 % / 1 % (gm 1.73) -> b; closed loop: a 0.5 / 0.5, b 0.2 / 2 (gm 0.63) -> a
    errors = {("a", 7, False): 1.0, ("a", 10, False): 4.0, ("b", 7, False): 3.0, ("b", 10, False): 1.0,
              ("a", 7, True): 0.5, ("a", 10, True): 0.5, ("b", 7, True): 0.2, ("b", 10, True): 2.0}
    pool = _TailStubPool(errors)
    units = _submit_selection_units(pool, cfg, "plant.fmu", data, cl_data, kp=1.0)
    assert len(pool.calls) == 4          # one fit per (loop, candidate, model), run on both records
    k = 3000                             # the head: 75 % of 4 s, samples t < 3 s
    for fn, _stub, segments, runs, closed_loop in pool.calls:
        assert fn == "_tail_holdout_unit"
        src = cl_data if closed_loop else data
        assert len(segments) == 2
        for (x, target), n in zip(segments, train):
            np.testing.assert_array_equal(x, src[n][2][:k])
            np.testing.assert_array_equal(target, src[n][1][:k])
        # whole records from t = 0, scored from the tail's start (3 s; steady from 0.5 periods = 0.785 s)
        assert [n for n, *_ in runs] == list(train)
        for n, t, x_des, score_from in runs:
            assert t is data[n][0] and x_des is data[n][2] and score_from == pytest.approx(3.0)
    timings = {}
    op = _collect_selection(units, cfg, "open", timings)
    assert op["open"]["best"] == "b" and op["open"]["criterion_pct"]["a"] == pytest.approx(2.0)
    assert op["ploop"]["best"] == "b" and op["ploop"]["criterion_pct"]["b"] == pytest.approx(10 * math.sqrt(3))
    assert "tail" in op["open"]["rule"]
    for f in op["open"]["folds"]:
        assert f["fit"] == [7, 10] and f["fit_samples"] == {"7": k, "10": k}
        assert f["score_from_s"] == pytest.approx(3.0)
    assert {f["heldout"] for f in op["open"]["folds"]} == {7, 10}
    cl = _collect_selection(units, cfg, "closed", timings)["closedloop"]
    assert cl["best"] == "a" and cl["criterion_pct"]["b"] == pytest.approx(math.sqrt(0.4))


def test_study_config_refuses_a_bad_selection(tmp_path):
    from dataclasses import replace

    from lsffc_cosim.errors import InputError
    from lsffc_cosim.paper.numerical import StudyConfig, run_numerical_study
    from lsffc_cosim.paper.protocols import Table2Model

    for cfg, msg in ((replace(StudyConfig(), selection="test-set"), "selection must be one of"),
                     (replace(StudyConfig(), selection_variants=("nope",)), "selection_variants"),
                     (replace(StudyConfig(), selection="displacement-cv",
                              models={1: Table2Model(1, (1,), (2,), "one record")}), "needs >= 2 training records"),
                     (replace(StudyConfig(), selection="tail-holdout", holdout_fraction=1.5), "holdout_fraction")):
        with pytest.raises(InputError, match=msg):
            run_numerical_study(tmp_path / "o", progress=False, config=cfg)
        assert not (tmp_path / "o").exists()
    with pytest.raises(SystemExit) as e:
        main(["paper", "numerical", "--selection", "test-set", "--out", str(tmp_path / "c"), "--quiet"])
    assert e.value.code == 2 and not (tmp_path / "c").exists()


def test_valve_play_variants_are_candidates_on_the_hysteretic_plant_variant_only():
    from dataclasses import replace

    from lsffc_cosim.paper.numerical import VALVE_PLAY_VARIANTS, StudyConfig, _study_config

    play = VALVE_PLAY_VARIANTS[0]
    hyst = _study_config(False, None, "lab25kn-paper", "hysteretic", None)
    assert play in hyst.variants and play in hyst.closedloop_variants and play in hyst.selection_variants
    for plant, variant in (("sharghi2020", "linear"), ("lab25kn-paper", "nonlinear")):
        cfg = _study_config(False, None, plant, variant, None)
        assert play not in cfg.variants and play not in cfg.closedloop_variants + cfg.selection_variants
    forced = _study_config(False, replace(StudyConfig(), valve_play_variants=True), None, None, None)
    assert play in forced.variants
    off = _study_config(False, replace(StudyConfig(), valve_play_variants=False), "lab25kn-paper", "hysteretic", None)
    assert play not in off.variants


def test_same_configuration_compares_with_linear_lags5_on_its_worst_test_set_in_each_configuration(tmp_path):
    from lsffc_cosim.paper.numerical import same_configuration

    variants = {"linear-lags5": {"kwargs": {"n_operators": 0}}, "stops": {"kwargs": {"n_operators": 10}},
                "more-stops": {"kwargs": {"n_operators": 100}}}
    # open loop: linear-lags5 worst on (3, 12) 8 %; + P only linear-lags5 and stops ran; closed: none of stops
    rows = [{"model": 1, "test": 2, "lssvm_linear-lags5_max_steady_ne_pct": 2.0, "lssvm_stops_max_steady_ne_pct": 5.0,
             "lssvm_more-stops_max_steady_ne_pct": 1.0, "lssvm_linear-lags5_ploop_max_steady_ne_pct": 0.5,
             "lssvm_stops_ploop_max_steady_ne_pct": 0.1, "lssvm_linear-lags5_closedloop_max_steady_ne_pct": 0.3},
            {"model": 3, "test": 12, "lssvm_linear-lags5_max_steady_ne_pct": 8.0, "lssvm_stops_max_steady_ne_pct": 2.0,
             "lssvm_more-stops_max_steady_ne_pct": 6.0, "lssvm_linear-lags5_ploop_max_steady_ne_pct": 0.2,
             "lssvm_stops_ploop_max_steady_ne_pct": 0.4, "lssvm_linear-lags5_closedloop_max_steady_ne_pct": 0.6}]
    out = same_configuration(rows, variants, ["linear-lags5", "stops"], ["linear-lags5"],
                             {"open_loop": "more-stops", "ploop": "stops", "closed_loop": "linear-lags5"})
    op = out["open_loop"]
    assert op["linear_lags5_worst_test"] == {"model": 3, "test": 12} and op["linear_lags5_worst_pct"] == 8.0
    assert op["pick"] == "more-stops" and op["pick_on_that_test_pct"] == 6.0 and op["pick_max_pct"] == 6.0
    assert op["pick_improvement_over_linear_lags5"] == pytest.approx(8.0 / 6.0)
    # hindsight: the lowest max over the test sets among the stop-operator variants (stops 5 < more-stops 6)
    assert op["best_stop_operator_by_test_sets"] == "stops" and op["stop_operator_max_pct"] == {"stops": 5.0,
                                                                                               "more-stops": 6.0}
    assert op["best_stop_operator_improvement_over_linear_lags5"] == pytest.approx(4.0)
    pl = out["ploop"]     # linear-lags5's worst + P test is (1, 2): the pick there 0.1
    assert pl["linear_lags5_worst_test"] == {"model": 1, "test": 2}
    assert pl["pick_improvement_over_linear_lags5"] == pytest.approx(5.0)
    assert set(pl["stop_operator_max_pct"]) == {"stops"}
    cl = out["closed_loop"]
    assert cl["pick_improvement_over_linear_lags5"] == pytest.approx(1.0)
    assert "best_stop_operator_by_test_sets" not in cl
    lines = report._same_configuration_lines(out)
    assert any(ln.startswith("| open loop | 8.000 | model 3 Data #12 | more-stops | 6.000 | 6.000 | 1.33 | stops |")
               for ln in lines)
