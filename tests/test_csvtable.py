"""The one CSV reader (`lsffc_cosim.csvtable`): numbers bit-equal to Python's float() of each cell, comment lines,
units rows and delimiters as documented, and every error naming file, line, data row and column."""
import numpy as np
import pytest

from lsffc_cosim.csvtable import read_csv
from lsffc_cosim.errors import InputError


def test_numbers_are_pythons_floats_of_the_cells(tmp_path):
    rng = np.random.default_rng(3)
    x = rng.standard_normal((200, 3)) * 10.0 ** rng.integers(-200, 200, (200, 3))
    cells = [[repr(float(v)) for v in row] for row in x]
    cells[5][1] = " 2.5e-3 "                    # spaces around a number are allowed, as float() allows them
    p = tmp_path / "t.csv"
    p.write_text("a,b,c\n" + "\n".join(",".join(r) for r in cells) + "\n\n")
    got = read_csv(p).numbers()
    want = np.array([[float(c) for c in r] for r in cells])
    assert got.shape == (200, 3) and np.array_equal(got.view(np.int64), want.view(np.int64))
    assert np.array_equal(read_csv(p).numbers([2, 0]), want[:, [2, 0]])


def test_comments_units_and_delimiters(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("# rate = 1000\n\n# note\ntime;x_mm\ns;mm\n0;1.5\n\n0.001;2\n")
    t = read_csv(p, comments=True, units="optional", delimiters=",;\t")
    assert t.comments == [(1, "rate = 1000"), (3, "note")]
    assert (t.names, t.header_line, t.units, t.units_line, t.lines) == (["time", "x_mm"], 4, ["s", "mm"], 5, [6, 8])
    assert t.numbers().tolist() == [[0.0, 1.5], [0.001, 2.0]]
    p.write_text("time,x\n0,1\n")             # no units row: the row under the header is data
    t = read_csv(p, units="optional")
    assert t.units is None and t.numbers().tolist() == [[0.0, 1.0]]


@pytest.mark.parametrize("text, kwargs, message", [
    ("t,x\n0,1\n0.5,abc\n", {}, r"t\.csv: line 3 \(data row 2\), column 'x': 'abc' is not a number"),
    ("t,x\n0,1\n0.5\n", {}, r"line 3 \(data row 2\): 1 cells, no value for column 'x'"),
    ("t,x\n0,1\n0.5,inf\n", {}, r"line 3 \(data row 2\), column 'x': value 'inf' is not finite"),
    ("t,x\n0,1\n0.5,1,2\n", {"strict": True}, r"line 3 \(data row 2\): 3 cells for 2 columns"),
    ("0,1\n1,2\n", {"named": True}, r"line 1: expected column names \(a header row\)"),
    ("t,t\n0,1\n", {"unique": True}, r"line 1: duplicate column\(s\) t"),
    ("t,x\n", {"units": "required"}, r"line 2: missing units line"),
    ("t,x\ns\n0,1\n", {"units": "required", "strict": True}, r"line 2: 1 units for 2 columns"),
    ("", {}, r"empty file"),
    ("t\n0\n", {"min_columns": 2}, r"at least 2 columns, got 1"),
])
def test_errors_name_line_row_and_column(tmp_path, text, kwargs, message):
    p = tmp_path / "t.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=message):
        read_csv(p, **kwargs).numbers()


def test_not_found_and_not_utf8(tmp_path):
    with pytest.raises(FileNotFoundError, match="log file not found"):
        read_csv(tmp_path / "none.csv", what="log file")
    (tmp_path / "b.csv").write_bytes(b"t,x\n0,\xff\n")
    with pytest.raises(InputError, match="b.csv: not UTF-8"):
        read_csv(tmp_path / "b.csv")
