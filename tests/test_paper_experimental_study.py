"""End to end on a reduced configuration: rig -> logs -> filtering -> Model 3 -> Table 7 files, figures and
summary schema; the same logs fed back through --log-dir give the same numbers; a bad lab log exits with 2."""
import csv
import json

import numpy as np
import pytest

from lsffc_cosim.cli.main import main
from lsffc_cosim.paper.experimental import run_experimental_study

# tests on the rig study are slow: its fixture alone takes over 5 s on 2 cores


@pytest.fixture(scope="module")
def rig_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("exp")
    summary = run_experimental_study(out, quick=True, progress=False, datasets=(15, 16, 17))
    return out, summary


@pytest.mark.slow
def test_files_and_schema(rig_study):
    out, s = rig_study
    for name in ("table7.md", "table7.csv", "summary.json", "fig16_input_filtered.png", "fig17_input_derivative.png",
                 "fig18_feedback_filtered.png", "fig19_feedback_derivative.png", "fig24_models3_4.png",
                 "fig25_feedforward.png", "logs/data15.csv", "logs/data16.csv", "logs/data17.csv"):
        assert (out / name).is_file(), name
    assert (out / "fig24_models3_4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["rows"] == s["rows"]
    rows = [r for r in on_disk["rows"] if r["in_table7"]]
    assert [(r["model"], r["test"]) for r in rows] == [(3, 15), (3, 16), (3, 17)]
    for r in rows:
        assert np.isfinite(r["lssvm_max_steady_ne_pct"]) and r["lssvm_max_steady_ne_pct"] >= 0
        # the model predicts the command voltage it was asked for (paper: 1-13 %)
        assert r["lssvm_max_steady_ne_pct"] < 5.0
        assert np.isfinite(r["ff_max_steady_ne_pct"]) and "peak_speed_m_s" in r
    assert on_disk["skipped_models"] == [1, 2, 4, 5, 6, 7, 8]
    assert on_disk["targets"]["models_1_4_max_steady_ne_pct"] == max(r["lssvm_max_steady_ne_pct"] for r in rows)
    assert on_disk["targets"]["met"] is False  # Models 1, 2 and 4 were not run
    assert on_disk["elapsed_s"] > 0
    with open(out / "table7.csv") as fh:
        table = list(csv.DictReader(fh))
    assert [int(r["test"]) for r in table] == [15, 16, 17]
    assert float(table[1]["lssvm_max_steady_ne_pct"]) == rows[1]["lssvm_max_steady_ne_pct"]
    md = (out / "table7.md").read_text()
    assert "| Model 3 | Data #16 | 20 | 2.0 | 12.85 |" in md and "Runtime" in md


@pytest.mark.slow
def test_lab_logs_reproduce_the_rig_numbers(rig_study, tmp_path):
    out, s = rig_study
    lab = run_experimental_study(tmp_path / "lab", log_dir=out / "logs", quick=True, progress=False)
    assert lab["source"].startswith("logs in")
    got = {(r["model"], r["test"]): r["lssvm_max_steady_ne_pct"] for r in lab["rows"]}
    want = {(r["model"], r["test"]): r["lssvm_max_steady_ne_pct"] for r in s["rows"]}
    assert got == want
    assert all("ff_max_steady_ne_pct" not in r for r in lab["rows"])  # no rig to run feed-forward on


@pytest.mark.slow
def test_bad_lab_log_exits_2_naming_file_line_column(rig_study, tmp_path, capsys):
    out, _ = rig_study
    logs = tmp_path / "logs"
    logs.mkdir()
    lines = (out / "logs" / "data15.csv").read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("s,"))  # units line
    cells = lines[k + 40].split(",")
    cells[3] = "12..5"
    lines[k + 40] = ",".join(cells)
    (logs / "data15.csv").write_text("\n".join(lines) + "\n")
    rc = main(["paper", "experimental", "--out", str(tmp_path / "o"), "--log-dir", str(logs), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "data15.csv" in err and f"line {k + 41}" in err and "column 'v_fdbk'" in err and "12..5" in err
    assert "Traceback" not in err
    assert main(["paper", "experimental", "--out", str(tmp_path / "o"), "--log-dir", str(tmp_path / "none"),
                 "--quiet"]) == 2


@pytest.mark.slow
def test_paper_style_lab_logs_displacements_and_no_command_column(rig_study, tmp_path):
    """A lab that logged what the paper logged (reference and feedback displacement in mm, command from Eq. 8 with
    the P gain as metadata) gets the same study: the command then lacks only the converters' rounding."""
    from lsffc_cosim.paper.logs import read_log

    out, s = rig_study
    lab = tmp_path / "lab"
    lab.mkdir()
    for d in (15, 16, 17):
        log = read_log(out / "logs" / f"data{d}.csv")
        body = "\n".join(f"{t * 1e3:.3f},{xr:.6f},{1e-3 * 15 * vf:.9f}"
                         for t, xr, vf in zip(log.time, log.x_ref_mm, log.v_fdbk))
        (lab / f"data{d}.csv").write_text(
            "\ufeff# p_gain = 4\n# disp_per_volt_mm = 15\n# frequency_hz = 2\ntime,x_ref,x_fdbk\nms,mm,m\n"
            + body + "\n")
    got = run_experimental_study(tmp_path / "o", log_dir=lab, quick=True, progress=False)
    want = {(r["model"], r["test"]): r["lssvm_max_steady_ne_pct"] for r in s["rows"]}
    for r in got["rows"]:
        assert r["lssvm_max_steady_ne_pct"] == pytest.approx(want[(r["model"], r["test"])], abs=0.3)


def test_too_short_or_too_slow_logs_are_refused(tmp_path):
    t = np.arange(0, 2.5, 1e-3)
    v = 0.5 * np.sin(2 * np.pi * t)
    rows = "\n".join(f"{a:.3f},{b:.6f},{0.9 * b:.6f}" for a, b in zip(t, v))
    (tmp_path / "data09.csv").write_text("# p_gain = 4\ntime,v_ref,v_fdbk\ns,V,V\n" + rows + "\n")
    with pytest.raises(ValueError, match=r"data09.csv.*cycles of 1 Hz"):
        run_experimental_study(tmp_path / "o", log_dir=tmp_path, progress=False)
    t = np.arange(0, 12, 0.05)  # 20 Hz: no room for the 10 Hz band edge
    rows = "\n".join(f"{a:.3f},{np.sin(2 * np.pi * a):.6f},{np.sin(2 * np.pi * a):.6f}" for a in t)
    (tmp_path / "data09.csv").write_text("# p_gain = 4\ntime,v_ref,v_fdbk\ns,V,V\n" + rows + "\n")
    with pytest.raises(ValueError, match=r"data09.csv.*sample rate 20 Hz"):
        run_experimental_study(tmp_path / "o", log_dir=tmp_path, progress=False)


def test_log_of_the_wrong_protocol_is_refused(tmp_path):
    from lsffc_cosim.paper.experimental import dominant_frequency

    t = np.arange(0, 12, 1e-3)
    assert dominant_frequency(np.sin(2 * np.pi * 1.37 * t), 1000.0) == pytest.approx(1.37, rel=1e-3)
    v = 0.5 * np.sin(2 * np.pi * 2.0 * t)  # a 2 Hz record filed as Data #9 (1 Hz)
    rows = "\n".join(f"{a:.3f},{b:.6f},{0.9 * b:.6f}" for a, b in zip(t, v))
    (tmp_path / "data09.csv").write_text("# p_gain = 4\ntime,v_ref,v_fdbk\ns,V,V\n" + rows + "\n")
    with pytest.raises(ValueError, match=r"data09.csv.*oscillates at 2 Hz.*1 Hz protocol"):
        run_experimental_study(tmp_path / "o", log_dir=tmp_path, progress=False)


@pytest.mark.slow
def test_record_cv_uses_only_training_records_and_picks_its_minimum(rig_study):
    """record-cv (the default rule): each variant fitted on one training record predicts the other's command; the
    pick is the lowest geometric mean, computed without any test record (a records dict holding only the two
    training records is enough), and equal to refitting by hand; blocked-cv's pick is kept beside it."""
    from lsffc_cosim.paper.experimental import make_model, prepare_record, record_cv
    from lsffc_cosim.paper.experimental_protocols import MODELS, STEADY_SKIP_CYCLES, VARIANTS
    from lsffc_cosim.paper.logs import read_log
    from lsffc_cosim.paper.metrics import max_steady_ne_pct

    out, s = rig_study
    info = next(i for i in s["models"] if i["model"] == 3)
    gm = {v: d["record_cv_gm_pct"] for v, d in info["variants"].items()}
    assert set(gm) == set(VARIANTS) and s["selection"] == "record-cv"
    assert info["best_variant"] == min(gm, key=gm.get)
    cv = {v: d["cv_cost_v2"] for v, d in info["variants"].items()}
    assert info["blocked_cv_pick"] == min(cv, key=cv.get)
    assert all(r["best_variant"] == info["best_variant"] for r in s["rows"] if r["model"] == 3)

    spec = MODELS[3]
    recs = {d: prepare_record(d, read_log(out / "logs" / f"data{d}.csv")) for d in spec.train}  # no Data #16
    dt = recs[15].log.dt
    got = record_cv(spec, recs, dt, quick=True, seed=0, **VARIANTS["linear-lags5"])
    assert [(f["fit"], f["heldout"]) for f in got["folds"]] == [(15, 17), (17, 15)]
    assert got["folds"] == info["variants"]["linear-lags5"]["record_cv_folds"]
    for f in got["folds"]:  # the same held-out error, refitted here
        m = make_model(spec, True, 0, **VARIANTS["linear-lags5"]).fit([recs[f["fit"]].v_fdbk],
                                                                      [recs[f["fit"]].v_cmd], dt)
        h = recs[f["heldout"]]
        ne = max_steady_ne_pct(h.t, h.v_cmd, m.predict(h.v_fdbk, dt), h.period, STEADY_SKIP_CYCLES)
        assert f["max_steady_ne_pct"] == pytest.approx(ne, abs=1e-4)
    a, b = (f["max_steady_ne_pct"] for f in got["folds"])
    assert got["gm_pct"] == pytest.approx(np.sqrt(a * b), abs=1e-4)
    assert "record-cv" in (out / "table7.md").read_text()


@pytest.mark.slow
def test_blocked_cv_selection_and_bad_selection(rig_study, tmp_path):
    """--selection blocked-cv picks by the variants' own CV costs (the historical rule, no record-cv fits);
    an unknown rule is refused before anything runs (the CLI's exit 2: test_paper_any_plant)."""
    out, _ = rig_study
    s = run_experimental_study(tmp_path / "b", log_dir=out / "logs", quick=True, progress=False,
                               selection="blocked-cv")
    info = next(i for i in s["models"] if i["model"] == 3)
    cv = {v: d["cv_cost_v2"] for v, d in info["variants"].items()}
    assert info["best_variant"] == min(cv, key=cv.get) == info["blocked_cv_pick"]
    assert all("record_cv_gm_pct" not in d for d in info["variants"].values())
    with pytest.raises(ValueError, match="--selection"):
        run_experimental_study(tmp_path / "c", log_dir=out / "logs", progress=False, selection="loo")
    assert not (tmp_path / "c").exists()
