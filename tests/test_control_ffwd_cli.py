"""`lsffc-cosim train` and `lsffc-cosim build-fmu controller`: results and bad-input handling (exit 2)."""
import numpy as np
import pytest

from lsffc_cosim.cli.main import main
from lsffc_cosim.learning.hysteresis import stop_operator
from lsffc_cosim.learning.inverse import InverseHysteresisModel

DT = 1e-3


def _write_csv(path, n=700, x_unit_scale=1e3):
    t = np.arange(n) * DT
    x = 0.01 * np.sin(2 * np.pi * 2.0 * t) * (0.7 + 0.3 * np.cos(2 * np.pi * 0.5 * t))
    v = 50.0 * x + 20.0 * stop_operator(x, 0.003)
    with open(path, "w") as fh:
        fh.write("time,x_mm,v_cmd,other\n")
        for row in zip(t, x * x_unit_scale, v, np.ones(n)):
            fh.write(",".join(repr(float(c)) for c in row) + "\n")
    return t, x, v


def _train(tmp_path, *extra, data=None):
    data = data or tmp_path / "log.csv"
    return main(["train", "--data", str(data), "--time-column", "time", "--x-column", "x_mm", "--x-unit", "mm",
                 "--v-column", "v_cmd", "--out", str(tmp_path / "model.npz"), "--quiet", *extra])


@pytest.mark.parametrize("kernel", ["linear", "rbf"])
def test_train_writes_the_model_the_library_fits(tmp_path, kernel, capsys):
    t, x, v = _write_csv(tmp_path / "log.csv")
    assert _train(tmp_path, "--kernel", kernel, "--neurons", "12") == 0
    assert capsys.readouterr().out.strip().endswith("model.npz")
    m = InverseHysteresisModel.load(tmp_path / "model.npz")
    assert m.n_operators == 12 and m.kernel_ == kernel and m.dt_ == pytest.approx(DT, rel=1e-12)
    x_si = np.array([float(repr(float(c))) for c in x * 1e3]) * 1e-3     # what the CSV holds, back in m
    ref = InverseHysteresisModel(n_operators=12, kernel=kernel, tune=False).fit(x_si, v, DT)
    np.testing.assert_allclose(m.predict(x_si, DT), ref.predict(x_si, DT), rtol=0, atol=1e-12)
    assert m.x_range_ == pytest.approx((x.min(), x.max()), abs=1e-15)


def test_train_tune_is_reproducible(tmp_path):
    _write_csv(tmp_path / "log.csv", n=400)
    assert _train(tmp_path, "--kernel", "linear", "--neurons", "5", "--tune") == 0
    m = InverseHysteresisModel.load(tmp_path / "model.npz")
    assert m.tuning_ is not None and m.tuning_["n_evaluations"] > 1
    assert m.gamma_ == m.tuning_["gamma"]
    assert _train(tmp_path, "--kernel", "linear", "--neurons", "5", "--tune", "--seed", "0") == 0
    b = InverseHysteresisModel.load(tmp_path / "model.npz")
    assert b.gamma_ == m.gamma_
    np.testing.assert_array_equal(b.coef_, m.coef_)


def test_train_bad_input_exits_2_naming_the_problem(tmp_path, capsys):
    _write_csv(tmp_path / "log.csv")
    assert _train(tmp_path, data=tmp_path / "missing.csv") == 2
    assert "missing.csv" in capsys.readouterr().err
    rc = main(["train", "--data", str(tmp_path / "log.csv"), "--time-column", "time", "--x-column", "x",
               "--v-column", "v_cmd", "--out", str(tmp_path / "m.npz"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "no column 'x'" in err and "x_mm" in err
    lines = (tmp_path / "log.csv").read_text().splitlines()
    lines[5] = lines[5].replace(lines[5].split(",")[2], "abc")
    (tmp_path / "bad.csv").write_text("\n".join(lines) + "\n")
    assert _train(tmp_path, data=tmp_path / "bad.csv") == 2
    err = capsys.readouterr().err
    assert "line 6 (data row " in err and "column 'v_cmd': 'abc' is not a number" in err
    lines = (tmp_path / "log.csv").read_text().splitlines()
    del lines[300]
    (tmp_path / "gap.csv").write_text("\n".join(lines) + "\n")
    assert _train(tmp_path, data=tmp_path / "gap.csv") == 2
    assert "uniformly sampled" in capsys.readouterr().err
    assert not (tmp_path / "model.npz").exists() and not (tmp_path / "m.npz").exists()


def test_build_fmu_controller_refuses_bad_models_and_leaves_no_file(tmp_path, capsys):
    out = tmp_path / "c.fmu"
    (tmp_path / "corrupt.npz").write_bytes(b"\x00garbage")
    (tmp_path / "text.npz").write_text('{"format": "something else"}')
    np.savez(tmp_path / "foreign.npz", a=np.zeros(3))
    for kind in ("python", "native"):
        for name in ("missing.npz", "corrupt.npz", "text.npz", "foreign.npz"):
            rc = main(["build-fmu", "controller", "--model", str(tmp_path / name), "--kind", kind,
                       "--out", str(out)])
            err = capsys.readouterr().err
            assert rc == 2, (kind, name, err)
            assert name in err and "Traceback" not in err
            assert not out.exists()
            assert not [p for p in tmp_path.iterdir() if p.name.startswith(".c.fmu")]
    _write_csv(tmp_path / "log.csv", n=400)
    x, v = np.sin(np.arange(400) * 0.02) * 0.01, np.cos(np.arange(400) * 0.02)
    InverseHysteresisModel(n_operators=3, kernel="linear", tune=False, extra_names=["force"]).fit(
        x, v, DT, extra=v[:, None]).save(tmp_path / "needs_force.npz")
    rc = main(["build-fmu", "controller", "--model", str(tmp_path / "needs_force.npz"), "--kind", "native",
               "--out", str(out)])
    assert rc == 2 and "force" in capsys.readouterr().err and not out.exists()
    assert main(["build-fmu", "controller", "--pidf", str(tmp_path / "nope.json"), "--kind", "native",
                 "--out", str(out)]) == 2
    (tmp_path / "pidf.json").write_text('{"kp": 1.0, "tf": -1}')
    assert main(["build-fmu", "controller", "--pidf", str(tmp_path / "pidf.json"), "--kind", "python",
                 "--out", str(out)]) == 2
    assert "tf" in capsys.readouterr().err and not out.exists()


def test_build_fmu_controller_help_names_the_variables(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["build-fmu", "controller", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for word in ("x_des", "--kind", "--fmi", "clamp", "--pidf"):
        assert word in out


def test_train_reads_the_shipped_rig_log_as_the_readme_runs_it(tmp_path, capsys):
    """README: `lsffc-cosim train --data examples/data09.csv --out model.npz` (rig-log defaults time, x_fdbk,
    v_cmd); the model equals one fitted on the log's columns in SI (x = v_fdbk * disp_per_volt_mm / 1000)."""
    from lsffc_cosim.learning.inverse import InverseHysteresisModel
    from lsffc_cosim.paper.logs import read_log
    from lsffc_cosim.paths import repo_path

    log_file = repo_path("examples") / "data09.csv"
    assert main(["train", "--data", str(log_file), "--kernel", "linear", "--neurons", "10", "--quiet",
                 "--out", str(tmp_path / "m.npz")]) == 0
    lg = read_log(log_file)
    x = lg.v_fdbk * lg.meta["disp_per_volt_mm"] * 1e-3
    ref = InverseHysteresisModel(n_operators=10, kernel="linear", tune=False).fit(x, lg.v_cmd, lg.dt)
    got = InverseHysteresisModel.load(tmp_path / "m.npz")
    assert np.array_equal(got.predict(x, lg.dt), ref.predict(x, lg.dt))


def test_train_reads_any_csv_with_comments_a_units_row_and_semicolons(tmp_path):
    """A CSV with '#' metadata, ';' delimiters and a units row (ms, mm) trains the same model as the plain one
    in s and m."""
    from lsffc_cosim.learning.inverse import InverseHysteresisModel

    t = np.arange(600) * 1e-3
    x = 0.008 * np.sin(2 * np.pi * 1.3 * t)
    v = 40 * x + 0.1 * np.sign(np.cos(2 * np.pi * 1.3 * t))
    plain = tmp_path / "plain.csv"
    plain.write_text("t,x,v\n" + "".join(f"{a:.17g},{b:.17g},{c:.17g}\n" for a, b, c in zip(t, x, v)))
    fancy = tmp_path / "fancy.csv"
    fancy.write_text("# recorded on rig 2\n# operator = me\n\nt;x;v\nms;mm;V\n"
                     + "".join(f"{a * 1e3:.17g};{b * 1e3:.17g};{c:.17g}\n" for a, b, c in zip(t, x, v)))
    for path, name in ((plain, "a.npz"), (fancy, "b.npz")):
        assert main(["train", "--data", str(path), "--time-column", "t", "--x-column", "x", "--v-column", "v",
                     "--kernel", "linear", "--neurons", "8", "--quiet", "--out", str(tmp_path / name)]) == 0
    a, b = (InverseHysteresisModel.load(tmp_path / n) for n in ("a.npz", "b.npz"))
    assert np.allclose(a.predict(x, 1e-3), b.predict(x, 1e-3), rtol=0, atol=1e-9)
    # a unit the file gives that contradicts --x-unit is refused
    assert main(["train", "--data", str(fancy), "--time-column", "t", "--x-column", "x", "--x-unit", "m",
                 "--v-column", "v", "--quiet", "--out", str(tmp_path / "c.npz")]) == 2
    # a CSV that is not a rig log needs its column names
    assert main(["train", "--data", str(plain), "--quiet", "--out", str(tmp_path / "d.npz")]) == 2
