"""Protocols (Table 1/2), the report writers and the CLI surface of `paper numerical` (no simulation)."""
import json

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
