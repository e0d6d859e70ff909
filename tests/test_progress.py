"""Progress lines: redrawn in place on a terminal, whole lines at a bounded rate in a log."""
import io

from lsffc_cosim.progress import Progress


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_log_stream_gets_whole_lines_at_a_bounded_rate():
    buf = io.StringIO()
    bar = Progress(1000, "work", stream=buf)
    for i in range(1000):
        bar.update(i)
    bar.update(1000)
    bar.close("done")
    text = buf.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert text.endswith("\n")
    # first update, the 100 % line, the closing line with its note: no line per update
    assert 2 <= len(lines) <= 4, lines
    assert lines[0].startswith("work   0.0%")
    assert lines[-1].startswith("work 100.0%") and lines[-1].endswith("done")
    assert sum("100.0%" in ln for ln in lines) <= 2


def test_log_stream_prints_the_finished_line_once():
    buf = io.StringIO()
    bar = Progress(10, "x", stream=buf)
    bar.update(10)
    bar.close()
    assert buf.getvalue().count("100.0%") == 1


def test_terminal_redraws_one_line_and_pads_over_longer_text():
    buf = FakeTTY()
    bar = Progress(2, "t", stream=buf)
    bar.update(0, "a much longer note")
    bar.close()
    out = buf.getvalue()
    assert out.count("\n") == 1 and out.endswith("\n")
    first, second = out.rstrip("\n").split("\r")[1:]
    assert len(second) >= len(first)
    assert second.startswith("t 100.0%")


def test_disabled_progress_writes_nothing():
    buf = io.StringIO()
    bar = Progress(5, "q", enabled=False, stream=buf)
    bar.update(3)
    bar.close()
    assert buf.getvalue() == ""
