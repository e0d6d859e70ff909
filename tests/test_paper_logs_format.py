"""Rig log format: round trip, unit conversion, Eq. 8 for a missing command column, and every validation error
naming the file, the line/row and the column (and exit code 2 from the CLI)."""
import numpy as np
import pytest

from lsffc_cosim.errors import InputError
from lsffc_cosim.paper.logs import RigLog, find_logs, read_log, write_log

HEADER = "# lsffc-cosim rig log 1\n# sample_rate_hz = 1000\n# disp_per_volt_mm = 15\n# p_gain = 4\n"


def _rows(n=50, dt=1e-3):
    t = np.arange(n) * dt
    v_ref = 0.5 * np.sin(2 * np.pi * 2 * t)
    v_fdbk = 0.45 * np.sin(2 * np.pi * 2 * t - 0.1)
    return t, v_ref, v_fdbk, 4.0 * (v_ref - v_fdbk)


def _write(tmp_path, text, name="data09.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _csv(cols, units, rows, header=HEADER):
    body = "\n".join(",".join(f"{v:.9g}" for v in r) for r in rows)
    return header + ",".join(cols) + "\n" + ",".join(units) + "\n" + body + "\n"


def test_round_trip_bit_exact_to_the_written_digits(tmp_path):
    t, vr, vf, vc = _rows()
    log = RigLog(time=t, v_ref=vr, v_fdbk=vf, v_cmd=vc, x_ref_mm=15 * vr,
                 meta={"sample_rate_hz": 1000.0, "disp_per_volt_mm": 15.0, "p_gain": 4.0, "dataset": 9.0})
    p = write_log(tmp_path / "data09.csv", log)
    back = read_log(p)
    np.testing.assert_allclose(back.time, t, atol=1e-9)
    np.testing.assert_allclose(back.v_fdbk, vf, rtol=1e-6)
    np.testing.assert_allclose(back.v_cmd, vc, rtol=1e-6, atol=1e-12)
    assert back.meta["dataset"] == 9.0 and back.sample_rate_hz == pytest.approx(1000.0)
    assert not list(tmp_path.glob("*.tmp*"))  # written atomically


def test_units_are_converted_and_command_follows_eq8(tmp_path):
    t, vr, vf, vc = _rows()
    # time in ms, displacements in mm, no command column: v_cmd = p_gain (v_ref - v_fdbk)
    rows = np.column_stack([1e3 * t, 15 * vr, 15 * vf])
    p = _write(tmp_path, _csv(["time", "x_ref", "x_fdbk"], ["ms", "mm", "mm"], rows))
    log = read_log(p)
    np.testing.assert_allclose(log.time, t, atol=1e-12)
    np.testing.assert_allclose(log.v_fdbk, vf, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(log.v_cmd, vc, rtol=1e-7, atol=1e-9)
    # voltages in mV
    rows = np.column_stack([t, 1e3 * vr, 1e3 * vf, 1e3 * vc])
    log = read_log(_write(tmp_path, _csv(["time", "v_ref", "v_fdbk", "v_cmd"], ["s", "mV", "mV", "mV"], rows)))
    np.testing.assert_allclose(log.v_cmd, vc, rtol=1e-8, atol=1e-12)


def _good_rows():
    t, vr, vf, vc = _rows()
    return np.column_stack([t, vr, vf, vc])


COLS = ["time", "v_ref", "v_fdbk", "v_cmd"]
UNITS = ["s", "V", "V", "V"]


def _expect(tmp_path, text, *needles):
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        read_log(p)
    msg = str(exc.value)
    assert str(p) in msg
    for needle in needles:
        assert needle in msg, msg
    return msg


def test_bad_header(tmp_path):
    _expect(tmp_path, "# sample_rate_hz = 1000\ntime,v_ref,v_fdbk\ns,V,V\n0,0,0\n", "missing required column",
            "v_cmd")
    _expect(tmp_path, HEADER + "time,v_ref,v_ref,v_cmd\ns,V,V,V\n", "duplicate column", "v_ref")
    _expect(tmp_path, HEADER + "time,v_ref,v_fdbk,v_cmd\n", "missing units line")
    _expect(tmp_path, HEADER + "time,v_ref,v_fdbk,v_cmd\ns,V,V\n0,0,0,0\n", "line 6", "3 units for 4 columns")
    _expect(tmp_path, HEADER + "0,0,0,0\n0.001,0,0,0\n", "line 5", "expected column names")


def test_bad_unit_names_column(tmp_path):
    msg = _expect(tmp_path, _csv(COLS, ["s", "V", "mm", "V"], _good_rows()), "column 'v_fdbk'", "'mm'", "line 6")
    assert "V, mV" in msg


def test_non_numeric_cell_names_row_and_column(tmp_path):
    text = _csv(COLS, UNITS, _good_rows()).splitlines()
    cells = text[18].split(",")  # file line 19 = data row 13 (4 metadata lines, names, units)
    cells[2] = "n/a"
    text[18] = ",".join(cells)
    _expect(tmp_path, "\n".join(text) + "\n", "line 19", "data row 13", "column 'v_fdbk'", "'n/a'")
    text = _csv(COLS, UNITS, _good_rows()).splitlines()
    text[9] = text[9] + ",7"
    _expect(tmp_path, "\n".join(text) + "\n", "line 10", "5 cells for 4 columns")


def test_non_monotonic_time(tmp_path):
    rows = _good_rows()
    rows[20, 0] = rows[19, 0]
    _expect(tmp_path, _csv(COLS, UNITS, rows), "line 27", "data row 21", "column 'time'", "does not increase")


def test_gap(tmp_path):
    rows = np.delete(_good_rows(), [30, 31], axis=0)
    _expect(tmp_path, _csv(COLS, UNITS, rows), "data row 31", "gap", "column 'time'")


def test_wrong_sample_rate(tmp_path):
    rows = _good_rows()
    rows[:, 0] *= 2  # 500 Hz but the header says 1000
    _expect(tmp_path, _csv(COLS, UNITS, rows), "sample_rate_hz", "500")
    # without the metadata the file is fine, but a caller may insist on 1000 Hz
    p = _write(tmp_path, _csv(COLS, UNITS, rows, header="# p_gain = 4\n"))
    assert read_log(p).sample_rate_hz == pytest.approx(500)
    with pytest.raises(InputError, match="expected 1000 Hz"):
        read_log(p, expected_rate_hz=1000)


def test_missing_scale_and_not_finite(tmp_path):
    t, vr, vf, vc = _rows()
    rows = np.column_stack([t, 15 * vr, vf, vc])
    _expect(tmp_path, _csv(["time", "x_ref", "v_fdbk", "v_cmd"], ["s", "mm", "V", "V"], rows, header=""),
            "disp_per_volt_mm")
    rows = _good_rows()
    body = _csv(COLS, UNITS, rows).splitlines()
    c = body[10].split(",")
    c[1] = "nan"
    body[10] = ",".join(c)
    _expect(tmp_path, "\n".join(body) + "\n", "line 11", "column 'v_ref'", "not finite")


def test_find_logs(tmp_path):
    with pytest.raises(FileNotFoundError):
        find_logs(tmp_path / "nope")
    with pytest.raises(InputError, match="dataNN.csv"):
        find_logs(tmp_path)
    (tmp_path / "data03.csv").write_text("x")
    (tmp_path / "data14.csv").write_text("x")
    (tmp_path / "notes.csv").write_text("x")
    assert sorted(find_logs(tmp_path)) == [3, 14]


def test_other_columns_are_kept_and_need_a_unit(tmp_path):
    t, vr, vf, vc = _rows()
    rows = np.column_stack([t, vr, vf, vc, 1.5 * vf])
    log = read_log(_write(tmp_path, _csv(COLS + ["force"], UNITS + ["kN"], rows)))
    np.testing.assert_allclose(log.extra["force"], 1.5 * vf, rtol=1e-8)
    _expect(tmp_path, _csv(COLS + ["force"], UNITS + [""], rows), "column 'force'", "empty unit")
