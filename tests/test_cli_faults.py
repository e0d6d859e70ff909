"""Faults, signals and hostile files through the CLI (issue 15): a table of cases, each run as a user would run it,
checking the exit code, the one-line message and what the output folder holds afterwards.

Add a row to `CASES` for every defect found: ``Case(id, make, rc, message)`` where ``make(tmp)`` writes what the
case needs into the folder ``tmp`` and returns the argv; ``check(tmp)`` (optional) asserts the folder state. Cases
that need a real signal, a file-size limit or several processes run the CLI as a subprocess (further below).
"""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

from lsffc_cosim.cli.main import MESSAGE_LIMIT, main

H = 1e-3
SCENARIO = """[simulation]
step = 0.001
stop = {stop}
{sim}
[components.plant]
fmu = "plant.fmu"
{params}
[inputs."plant.u0"]
signal = "sine"
amplitude = 1.0
frequency = 2.0

[record]
variables = ["plant.y0"]
"""


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory) -> Path:
    from lsffc_cosim.cosim.testfmu import build_dlti_fmu

    d = tmp_path_factory.mktemp("fmu")
    return Path(shutil.copy(build_dlti_fmu([[0.9]], [[0.1]], [[1.0]], [[0.0]], name="plant"), d / "plant.fmu"))


def scenario(tmp: Path, stop=0.3, sim="", params="", name="s.toml") -> Path:
    shutil.copy(PLANT[0], tmp / "plant.fmu")
    p = tmp / name
    p.write_text(SCENARIO.format(stop=stop, sim=sim, params=params))
    return p


PLANT: list[Path] = []   # set by the autouse fixture (the table's make functions take only tmp)


@pytest.fixture(autouse=True)
def _plant(plant_fmu):
    PLANT[:] = [plant_fmu]


def csv_rows(path: Path) -> list[str]:
    """Data lines of a results CSV; every line complete (ends in a newline, has every column)."""
    text = path.read_text()
    assert text.endswith("\n"), "torn last line"
    lines = text.splitlines()
    ncol = len(lines[0].split(","))
    assert all(len(line.split(",")) == ncol for line in lines), "a line without every column"
    for line in lines[1:]:
        [float(v) for v in line.split(",")]
    return lines[1:]


def summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


# ---------------------------------------------------------------------------------------------- the table
@dataclass
class Case:
    id: str
    make: Callable[[Path], list[str]]
    rc: int
    message: str                   # must be in the one error line on stderr ("" for rc 0)
    check: Callable[[Path], None] | None = None


def _first_run(tmp: Path, plot=False) -> Path:
    scn = scenario(tmp)
    assert main(["run", str(scn), "--out", str(tmp / "o"), "--quiet", *(["--plot"] if plot else [])]) == 0
    return scn


def rerun_refused(tmp):
    scn = _first_run(tmp)
    (tmp / "before.csv").write_bytes((tmp / "o" / "results.csv").read_bytes())
    return ["run", str(scn), "--out", str(tmp / "o"), "--quiet", "--stop", "0.1"]


def unchanged(tmp):
    assert (tmp / "o" / "results.csv").read_bytes() == (tmp / "before.csv").read_bytes()
    assert summary(tmp / "o")["status"] == "ok" and summary(tmp / "o")["stop"] == 0.3
    assert not list(tmp.glob(".o.*"))


def rerun_force_failing(tmp):
    _first_run(tmp, plot=True)
    scn = scenario(tmp, params="parameters = { fail_time = 0.1 }", name="fail.toml")
    return ["run", str(scn), "--out", str(tmp / "o"), "--quiet", "--force"]


def replaced_by_the_failed_run(tmp):
    s = summary(tmp / "o")
    assert s["status"] == "failed" and "t=0.1" in s["error"]
    rows = csv_rows(tmp / "o" / "results.csv")
    assert len(rows) == s["rows_written"] == 101          # this run's rows, not a cut of the old 301
    assert not (tmp / "o" / "results.png").exists()        # nothing of the earlier run
    assert not list(tmp.glob(".o.*"))


def rerun_force_bad_input(tmp):
    _first_run(tmp)
    (tmp / "before.csv").write_bytes((tmp / "o" / "results.csv").read_bytes())
    bad = tmp / "bad.toml"
    bad.write_text(scenario(tmp).read_text().replace('signal = "sine"', 'signal = "nosuch"'))
    return ["run", str(bad), "--out", str(tmp / "o"), "--quiet", "--force"]


def out_is_a_file(tmp):
    (tmp / "o").write_text("mine")
    return ["run", str(scenario(tmp)), "--out", str(tmp / "o"), "--quiet"]


def out_is_someone_elses_folder(tmp):
    (tmp / "o").mkdir()
    (tmp / "o" / "notes.txt").write_text("mine")
    return ["run", str(scenario(tmp)), "--out", str(tmp / "o"), "--quiet", "--force"]


def notes_kept(tmp):
    assert [p.name for p in (tmp / "o").iterdir()] == ["notes.txt"]


def nothing_written(tmp):
    assert not (tmp / "o").exists()


def sim_option(sim):
    return lambda tmp: ["run", str(scenario(tmp, sim=sim)), "--out", str(tmp / "o"), "--quiet"]


def absurd_grid(tmp):
    p = scenario(tmp)
    p.write_text(p.read_text().replace("step = 0.001", "step = 1e-300").replace("stop = 0.3", "stop = 1e300"))
    return ["run", str(p), "--out", str(tmp / "o"), "--quiet"]


def deep_toml(tmp):
    p = tmp / "deep.toml"
    p.write_text("a = " + "[" * 50000 + "]" * 50000 + "\n")
    return ["run", str(p), "--out", str(tmp / "o"), "--quiet"]


def not_utf8_toml(tmp):
    p = scenario(tmp)
    p.write_bytes(p.read_bytes().replace(b'"sine"', b'"s\xffne"'))
    return ["run", str(p), "--out", str(tmp / "o"), "--quiet"]


def plant_with_description(tmp: Path, name: str, old: bytes, new: bytes) -> Path:
    """A copy of the test plant FMU whose modelDescription.xml has ``old`` replaced by ``new``."""
    with zipfile.ZipFile(PLANT[0]) as zin, zipfile.ZipFile(tmp / name, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                assert old in data
                data = data.replace(old, new, 1)
            zout.writestr(item, data)
    return tmp / name


def broken_model_description(tmp):
    return ["info", str(plant_with_description(tmp, "bad.fmu", b"<fmiModelDescription",
                                               b"<fmiModelDescription <oops"))]


def tiny_step_fmu(tmp):
    return ["validate", str(plant_with_description(tmp, "tiny.fmu", b'stepSize="0.001"', b'stepSize="1e-300"')),
            "--simulate"]


def controller_not_a_slave(tmp):
    (tmp / "evil_controller.py").write_text(
        f"def boom(*args):\n    open({str(tmp / 'called')!r}, 'w').close()\n")
    sys.path.insert(0, str(tmp))
    return ["hybrid", "--controller", "evil_controller:boom", "--duration", "6.5", "--out", str(tmp / "o"),
            "--quiet"]


def never_called(tmp):
    sys.path.remove(str(tmp))
    assert not (tmp / "called").exists()
    assert not (tmp / "o").exists()


def param_file(change, text=lambda t: t):
    def make(tmp):
        from lsffc_cosim.plant.params import resolve

        d = json.loads(resolve("benchmark2020").read_text())
        change(d)
        (tmp / "p.json").write_text(text(json.dumps(d)))
        return ["build-fmu", "actuator", "--params", str(tmp / "p.json"), "--out", str(tmp / "p.fmu")]
    return make


def no_fmu(tmp):
    assert not (tmp / "p.fmu").exists()


def structure_with_string(tmp):
    from lsffc_cosim.paths import MODELS_DIR

    d = json.loads((MODELS_DIR / "structures" / "structure_case1.json").read_text())
    d["M"][0][0] = str(d["M"][0][0])
    (tmp / "st.json").write_text(json.dumps(d))
    return ["hybrid", "--structure", str(tmp / "st.json"), "--controller", "sample", "--out", str(tmp / "o"),
            "--quiet"]


def huge_values_log(tmp):
    t = np.arange(400) * H
    rows = "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(t.tolist(), (1e300 * np.sin(20 * t)).tolist(),
                                                             np.cos(20 * t).tolist()))
    (tmp / "d.csv").write_text("t,x,v\n" + rows)
    return ["train", "--data", str(tmp / "d.csv"), "--time-column", "t", "--x-column", "x", "--v-column", "v",
            "--kernel", "linear", "--neurons", "5", "--out", str(tmp / "m.npz"), "--quiet"]


def no_model(tmp):
    assert not (tmp / "m.npz").exists()


def model_with_negative_dt(tmp):
    from lsffc_cosim.learning.inverse import InverseHysteresisModel
    from lsffc_cosim.learning.modelfile import load_model, save_model

    t = np.arange(400) * H
    m = InverseHysteresisModel(n_operators=3, kernel="linear", tune=False).fit(0.01 * np.sin(20 * t),
                                                                               np.cos(20 * t), H)
    m.save(tmp / "m.npz")
    meta, arrays = load_model(tmp / "m.npz")
    meta["model"]["feature_spec"]["dt"] = -0.002
    save_model(tmp / "m.npz", meta["kind"], meta["model"], arrays)
    return ["build-fmu", "controller", "--model", str(tmp / "m.npz"), "--kind", "native", "--out",
            str(tmp / "c.fmu")]


def log_with_infinite_scale(tmp):
    t = np.arange(200) * H
    body = "".join(f"{a:.6f},{b:.6f},{c:.6f},{d:.6f}\n" for a, b, c, d in
                   zip(t, np.sin(20 * t), 0.9 * np.sin(20 * t), 0.1 * np.sin(20 * t)))
    for n in (1, 2):
        (tmp / f"data0{n}.csv").write_text("# sample_rate_hz = 1000\n# disp_per_volt_mm = inf\n"
                                           "time,x_ref,v_fdbk,v_cmd\ns,mm,V,V\n" + body)
    return ["paper", "experimental", "--log-dir", str(tmp), "--out", str(tmp / "o"), "--quiet"]


def wide_header(tmp):
    (tmp / "wide.csv").write_text(",".join(f"c{i}" for i in range(2_000_000)) + "\n1\n")
    return ["train", "--data", str(tmp / "wide.csv"), "--time-column", "t", "--x-column", "x", "--v-column", "v",
            "--out", str(tmp / "m.npz")]


# SSP packages: our export of the scenario, then the SystemStructure.ssd (or the archive) changed
def ssp(change_ssd=lambda s: s, extra=None):
    def make(tmp):
        from lsffc_cosim.cosim.scenario import load_scenario
        from lsffc_cosim.cosim.ssp import export_ssp

        src = export_ssp(load_scenario(scenario(tmp)), tmp / "good.ssp")
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(tmp / "p.ssp", "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                data = zin.read(item)
                if item.filename == "SystemStructure.ssd":
                    data = change_ssd(data.decode()).encode()
                zout.writestr(item.filename, data)
            for name, data in (extra() if extra else {}).items():
                zout.writestr(name, data)
        return ["run", str(tmp / "p.ssp"), "--out", str(tmp / "o"), "--quiet"]
    return make


def outside_fmu(relative: bool):
    def change(s):
        target = str(PLANT[0]) if not relative else "../" * 12 + str(PLANT[0]).lstrip("/")
        return s.replace('source="resources/plant.fmu"', f'source="{target}"')
    return ssp(change)


def outside_input_file(s):
    return s.replace('{"amplitude": 1.0, "frequency": 2.0, "signal": "sine"}', '{"file": "/etc/hostname"}')


def annotation_names_a_source(s):
    return s.replace('"components": {"plant": {}}', '"components": {"plant": {"fmu": "/tmp/elsewhere.fmu"}}')


def duplicate_component(s):
    comp = s[s.index("      <ssd:Component"):s.index("</ssd:Component>") + len("</ssd:Component>")]
    return s.replace(comp, comp + "\n" + comp)


def bad_ssv(s):
    return s.replace("<ssd:Connectors>", '<ssd:ParameterBindings><ssd:ParameterBinding source="resources/p.ssv"/>'
                                         "</ssd:ParameterBindings><ssd:Connectors>", 1)


def fmu_status(status, fast=False, isolate=False):
    """The test FMU's fmi2DoStep returns ``status`` from t = 0.1 s (-1: never returns, -2: segfaults)."""
    def make(tmp):
        scn = scenario(tmp, params=f"parameters = {{ fail_time = 0.1, fail_status = {status} }}")
        return ["run", str(scn), "--out", str(tmp / "o"), "--quiet", *(["--fastpath"] if fast else []),
                *(["--isolate"] if isolate else [])]
    return make


def failed_with_rows_before(tmp):
    s = summary(tmp / "o")
    assert s["status"] == "failed" and len(csv_rows(tmp / "o" / "results.csv")) == s["rows_written"] == 101


def export_outside(tmp):
    run = outside_fmu(relative=True)(tmp)
    return ["export-ssp", run[1], "--out", str(tmp / "copy.ssp")]


def control_char_component(tmp):
    p = scenario(tmp)
    p.write_text(p.read_text().replace("[components.plant]", '[components."pl\\u0001ant"]')
                 .replace('"plant.u0"', '"pl\\u0001ant.u0"').replace('"plant.y0"', '"pl\\u0001ant.y0"'))
    return ["export-ssp", str(p), "--out", str(tmp / "c.ssp")]


def ssd_sub(old, new):
    return lambda s: s.replace(old, new, 1)


CASES = [
    # 1. output folders
    Case("rerun-refused-without-force", rerun_refused, 2, "holds an earlier result", unchanged),
    Case("rerun-force-failing-replaces-whole", rerun_force_failing, 1, "failed at t=0.1",
         replaced_by_the_failed_run),
    Case("rerun-force-bad-input-keeps-old", rerun_force_bad_input, 2, "nosuch", unchanged),
    Case("out-is-a-file", out_is_a_file, 2, "exists and is not a folder"),
    Case("out-is-a-users-folder", out_is_someone_elses_folder, 2, "holds no earlier result", notes_kept),
    # 3. no tracebacks
    Case("realtime-fast", sim_option('realtime = "fast"'), 2, "'realtime' must be a number", nothing_written),
    Case("step-1e-300-stop-1e300", absurd_grid, 2, "steps", nothing_written),
    # without --plot the rows stream to results.csv (test_cosim_streaming); only a plot needs them in memory
    Case("plot-beyond-memory", lambda tmp: ["run", str(scenario(tmp)), "--out", str(tmp / "o"), "--quiet",
                                            "--stop", "1e8", "--plot"], 2, "--plot of", nothing_written),
    Case("toml-nested-too-deeply", deep_toml, 2, "nested too deeply", nothing_written),
    Case("toml-not-utf8", not_utf8_toml, 2, "s.toml: not UTF-8", nothing_written),
    Case("info-malformed-xml", broken_model_description, 2, "modelDescription.xml cannot be read"),
    Case("fmu-status-99", fmu_status(99), 1, "fmi2DoStep returned a status outside the standard (99)",
         failed_with_rows_before),
    Case("fmu-status-99-fastpath", fmu_status(99, fast=True), 1, "a status outside the standard (99)",
         failed_with_rows_before),
    # 6. a misbehaving FMU run with --isolate: a segfault fails the run, the rows before it kept
    Case("fmu-segfault-isolated", fmu_status(-2, isolate=True), 1, "process ended during step (killed by SIGSEGV)",
         failed_with_rows_before),
    Case("fmu-status-99-isolated", fmu_status(99, isolate=True), 1, "a status outside the standard (99)",
         failed_with_rows_before),
    Case("isolate-and-fastpath", fmu_status(3, fast=True, isolate=True), 2, "runs in a process of its own",
         nothing_written),
    Case("fmu-status-negative", fmu_status(-7), 1, "a status outside the standard (-7)", failed_with_rows_before),
    Case("fmu-status-negative-fastpath", fmu_status(-7, fast=True), 1, "a status outside the standard (-7)",
         failed_with_rows_before),
    Case("controller-not-a-slave-class", controller_not_a_slave, 2, "not a Slave class", never_called),
    Case("param-json-huge-integer", param_file(lambda d: d["parameters"]["m"].update(value="HUGE"),
                                                  lambda t: t.replace('"HUGE"', "1" + "0" * 5000)), 2,
         "not valid JSON", no_fmu),
    # 4. nothing silently wrong
    Case("param-value-string", param_file(lambda d: d["parameters"]["m"].update(value="29.13")), 2,
         "must be a JSON number", no_fmu),
    Case("param-value-bool", param_file(lambda d: d["parameters"]["m"].update(value=True)), 2,
         "must be a JSON number", no_fmu),
    Case("param-description-control-char", param_file(lambda d: d.update(description="rig\x01A")), 2,
         "U+0001", no_fmu),
    Case("structure-matrix-string", structure_with_string, 2, "M[0][0] must be a JSON number", nothing_written),
    Case("train-values-overflow", huge_values_log, 2, "x_scale is not finite", no_model),
    Case("model-negative-dt", model_with_negative_dt, 2, "dt = -0.002"),
    Case("log-scale-infinite", log_with_infinite_scale, 2, "'disp_per_volt_mm' must be a finite number",
         nothing_written),
    Case("export-ssp-control-character", control_char_component, 2, "holds a character XML cannot",
         lambda tmp: not (tmp / "c.ssp").exists() or pytest.fail("SSP written")),
    Case("loop-tolerance-negative", sim_option("loop_tolerance = -1e-9"), 2, "'loop_tolerance' must be > 0",
         nothing_written),
    # 5. SSP packages stay inside themselves
    Case("ssp-fmu-outside-absolute", outside_fmu(relative=False), 2, "resolves outside the package",
         nothing_written),
    Case("ssp-fmu-outside-relative", outside_fmu(relative=True), 2, "resolves outside the package",
         nothing_written),
    Case("export-ssp-of-a-package-reaching-outside", export_outside, 2, "resolves outside the package",
         lambda tmp: not (tmp / "copy.ssp").exists() or pytest.fail("copy written")),
    Case("ssp-input-file-outside", ssp(outside_input_file), 2, "resolves outside the package", nothing_written),
    Case("ssp-annotation-names-a-source", ssp(annotation_names_a_source), 2, "may only hold 'rate'",
         nothing_written),
    Case("ssp-zip-bomb", ssp(extra=lambda: {"resources/zeros.bin": bytes(20 << 20)}), 2, "zip bomb", nothing_written),
    Case("ssp-duplicate-component", ssp(duplicate_component), 2, "two ssd:Component elements are named 'plant'",
         nothing_written),
    Case("ssp-nameless-component", ssp(ssd_sub('<ssd:Component name="plant"', "<ssd:Component")), 2,
         "ssd:Component number 1 has no name", nothing_written),
    Case("ssp-malformed-ssv", ssp(bad_ssv, extra=lambda: {"resources/p.ssv": b"<ssv:ParameterSet"}), 2,
         "'resources/p.ssv' is not valid XML", nothing_written),
    Case("ssp-annotation-list", ssp(lambda s: s.replace("<lsffc-scenario>{", "<lsffc-scenario>[{").replace(
        "}</lsffc-scenario>", "}]</lsffc-scenario>")), 2, "must be a JSON object, got list", nothing_written),
    Case("ssp-stoptime-not-a-number", ssp(lambda s: s.replace('"stop": 0.3}', '"t0": 0.0}').replace(
        'stopTime="0.3"', 'stopTime="abc"')), 2, "stopTime='abc' is not a number", nothing_written),
    # 6. a misbehaving FMU
    Case("validate-simulate-absurd-step", tiny_step_fmu, 1, "stepSize 1e-300"),
    # 7. messages
    Case("seed-negative", lambda tmp: ["hybrid", "--seed", "-1", "--out", str(tmp / "o")], 2, "--seed",
         nothing_written),
    Case("error-line-bounded", wide_header, 2, "more characters)"),
]


@pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning")  # e.g. a traceback in a C callback
@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_fault(case, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("LSFFC_COSIM_CACHE", os.environ.get("LSFFC_COSIM_CACHE", str(tmp_path / "cache")))
    argv = case.make(tmp_path)
    capsys.readouterr()
    try:
        rc = main(argv)
    except SystemExit as exc:        # argparse
        rc = exc.code
    cap = capsys.readouterr()
    err = cap.err + cap.out
    assert rc == case.rc, err[-3000:]
    if case.message:
        lines = [line for line in err.splitlines() if case.message in line]
        assert lines, err[-2000:]
        assert len(lines[0]) <= MESSAGE_LIMIT + 200
    assert "Traceback" not in err
    if case.check:
        case.check(tmp_path)


# ------------------------------------------------------------------------- signals, disk limits, processes
def terminal_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def cli(*argv, **kw) -> subprocess.Popen:
    """The CLI as a subprocess, with SIGINT at its default as under a terminal (``preexec_fn`` overrides): a test
    run started in the background of a non-interactive shell (as CI may be) has SIGINT ignored, which children
    inherit and the CLI keeps (see test_an_inherited_ignored_sigint_stays_ignored)."""
    env = {**os.environ, **kw.pop("env", {})}
    kw.setdefault("preexec_fn", terminal_sigint)
    return subprocess.Popen([sys.executable, "-m", "lsffc_cosim.cli.main", *argv], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def wait_for(cond, timeout=120.0):
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError("timed out")


def _has_rows(path: Path, n: int = 2) -> bool:
    try:
        return path.read_text().count("\n") > n
    except OSError:
        return False


def signalled_run(tmp: Path, scn: Path, sig, rc: int, after_rows: int, settle: float, *extra):
    """`run` as a subprocess, sent ``sig`` once results.csv has ``after_rows`` rows (and ``settle`` s more);
    checks the exit code and that no traceback was printed; returns (stderr, summary, data lines)."""
    p = cli("run", str(scn), "--out", str(tmp / "o"), "--quiet", *extra)
    wait_for(lambda: _has_rows(tmp / "o" / "results.csv", after_rows))
    time.sleep(settle)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == rc, err
    assert "Traceback" not in err
    return err, summary(tmp / "o"), csv_rows(tmp / "o" / "results.csv")


@pytest.mark.parametrize("sig, rc, status", [(signal.SIGTERM, 143, "terminated"),
                                             (signal.SIGINT, 130, "interrupted")])
def test_signal_keeps_every_row_and_marks_the_summary(tmp_path, sig, rc, status):
    """Paced at real time (rows flushed every 100 steps), a signal arrives mid-chunk: the rows of the chunk in
    progress are written too, whole, and summary.json says why the run ended."""
    err, s, rows = signalled_run(tmp_path, scenario(tmp_path, stop=60, sim="realtime = 1.0"), sig, rc, 150, 0.05)
    assert s["status"] == status
    assert len(rows) == s["rows_written"] > 150


@pytest.mark.slow
def test_sigterm_on_the_fast_path_keeps_the_rows_of_the_compiled_chunk(tmp_path):
    """The compiled loop takes SIGTERM when a chunk returns: the rows that chunk recorded are written too."""
    _, s, rows = signalled_run(tmp_path, scenario(tmp_path, stop=5000), signal.SIGTERM, 143, 20000, 0.0,
                               "--fastpath")
    assert s["status"] == "terminated"
    assert len(rows) == s["rows_written"] > 20000


def test_file_size_limit_fails_the_run_with_whole_rows(tmp_path):
    """EFBIG (a file-size limit) while streaming results.csv: exit 1, one line, the rows before the limit whole."""
    import resource

    scn = scenario(tmp_path, stop=30)
    limit = 300_000

    def limited():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    p = cli("run", str(scn), "--out", str(tmp_path / "o"), "--quiet", preexec_fn=limited)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 1, err
    assert "File too large" in err and "Traceback" not in err
    s = summary(tmp_path / "o")
    rows = csv_rows(tmp_path / "o" / "results.csv")
    assert s["status"] == "failed" and len(rows) == s["rows_written"] > 0
    assert (tmp_path / "o" / "results.csv").stat().st_size <= limit


def test_full_disk_fails_the_run_with_whole_rows(tmp_path, monkeypatch, capsys):
    """ENOSPC part way through a chunk (os.write writes some bytes, then fails): the file is cut back to whole
    rows, the summary says failed with the count, exit 1."""
    import errno

    from lsffc_cosim.cosim import results

    budget = {"left": 100_000}

    class FullDisk:
        def __getattr__(self, name):
            return getattr(os, name)

        @staticmethod
        def write(fd, data):
            if budget["left"] <= 0:
                raise OSError(errno.ENOSPC, "No space left on device")
            n = min(len(data), budget["left"], 1000)
            budget["left"] -= n
            return os.write(fd, data[:n])

    monkeypatch.setattr(results, "os", FullDisk())
    scn = scenario(tmp_path, stop=10)
    assert main(["run", str(scn), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "No space left on device" in err and len(err.splitlines()) == 1
    s = summary(tmp_path / "o")
    assert s["status"] == "failed" and len(csv_rows(tmp_path / "o" / "results.csv")) == s["rows_written"] > 0


def test_status_fits_in_place_on_a_full_disk(tmp_path, monkeypatch):
    """When even the small summary.json cannot be written anew, the status goes into the claim's reserved bytes."""
    import errno

    from lsffc_cosim import atomic, outdir

    out, _, _ = outdir.claim(tmp_path / "o")

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(atomic, "write_text", full)
    outdir.mark(out, "failed", "disk full", rows_written=12)
    assert summary(out) == {"status": "failed", "error": "disk full", "rows_written": 12, "command": ""}


def _processes_with(marker: str) -> list[int]:
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if marker.encode() in (d / "environ").read_bytes():
                    found.append(int(d.name))
            except OSError:
                pass
    return found


def _stop_trials(p: subprocess.Popen, how: str) -> None:
    """SIGTERM to the master or Ctrl-C to its process group; the run ends with 143 / 130 and no traceback."""
    if how == "sigterm-to-master":
        p.send_signal(signal.SIGTERM)
    else:
        os.killpg(p.pid, signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == (143 if how == "sigterm-to-master" else 130), err
    assert "Traceback" not in err


@pytest.mark.slow
@pytest.mark.parametrize("how", ["sigterm-to-master", "ctrl-c-to-group"])
def test_hybrid_trials_stop_with_their_workers(tmp_path, how):
    """SIGTERM to the master (a scheduler) or SIGINT to the process group (Ctrl-C) during `hybrid --trials`:
    every worker process and the resource tracker end, the summary keeps the finished trials and its status."""
    marker = f"LSFFC_FAULT_TEST={uuid.uuid4().hex}"
    key, value = marker.split("=")
    out = tmp_path / "h"
    # enough trials that the run cannot end between the first finished trial and the signal on an idle machine;
    # cli() gives the child a terminal's SIGINT (CI's background shell would have it ignored: then the trials
    # went on to their end, while `run` took the SIGINT; both now keep an inherited ignored SIGINT ignored)
    p = cli("hybrid", "--controller", "sample", "--duration", "6.5", "--trials", "200", "--workers", "2",
            "--out", str(out), "--quiet", env={key: value}, start_new_session=True)
    wait_for(lambda: _has_rows(out / "trials.jsonl", 0), timeout=300)
    _stop_trials(p, how)
    wait_for(lambda: not _processes_with(marker), timeout=20)
    s = summary(out)
    assert s["status"] == ("terminated" if how == "sigterm-to-master" else "interrupted")
    done = (out / "trials.jsonl").read_text().splitlines()
    assert 1 <= len(s["trials"]) <= len(done) < 200


@pytest.mark.slow
@pytest.mark.parametrize("how", ["sigterm-to-master", "ctrl-c-to-group"])
def test_hybrid_trials_on_dask_cancel_their_futures(tmp_path, how):
    """`hybrid --trials --scheduler` on a Dask LocalCluster that outlives the run: SIGTERM or Ctrl-C ends the
    master with the finished trials in the summary and its status, and the cluster is left with no task of the
    run, queued or running (the futures are cancelled, not left to compute trials nobody collects)."""
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "h"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                                  dashboard_address=None) as cluster:
        scheduler = cluster.scheduler
        p = cli("hybrid", "--controller", "sample", "--duration", "6.5", "--trials", "60",
                "--scheduler", cluster.scheduler_address, "--out", str(out), "--quiet", start_new_session=True)
        wait_for(lambda: _has_rows(out / "trials.jsonl", 0) or p.poll() is not None, timeout=300)
        assert p.poll() is None, p.communicate()[1]
        assert scheduler.tasks, "the run's trials are on the cluster"
        _stop_trials(p, how)
        # a trial already running in a worker thread cannot be stopped inside; it ends within one trial's time
        wait_for(lambda: not scheduler.tasks and not any(w.state.executing_count
                                                         for w in cluster.workers.values()), timeout=60)
    s = summary(out)
    assert s["status"] == ("terminated" if how == "sigterm-to-master" else "interrupted")
    done = (out / "trials.jsonl").read_text().splitlines()
    assert 1 <= len(s["trials"]) <= len(done) < 60


def test_isolated_fmus_give_the_in_process_rows(tmp_path):
    """`run --isolate` (each FMU in a process of its own) writes the rows the in-process run writes, bit for bit,
    and leaves no child process behind."""
    marker = f"LSFFC_FAULT_TEST={uuid.uuid4().hex}"
    key, value = marker.split("=")
    scn = scenario(tmp_path, stop=2.0)
    for out, extra in (("iso", ["--isolate"]), ("inproc", [])):
        p = cli("run", str(scn), "--out", str(tmp_path / out), "--quiet", *extra, env={key: value})
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    assert (tmp_path / "iso" / "results.csv").read_bytes() == (tmp_path / "inproc" / "results.csv").read_bytes()
    assert summary(tmp_path / "iso")["variables"] == summary(tmp_path / "inproc")["variables"]
    wait_for(lambda: not _processes_with(marker), timeout=20)


def test_an_inherited_ignored_sigint_stays_ignored(tmp_path):
    """Started with SIGINT ignored (the background of a script: `lsffc-cosim run ... &`), a run keeps ignoring
    it, as the shell asked, like the rest of the CLI; SIGTERM still stops it with every row kept."""
    scn = scenario(tmp_path, stop=60, sim="realtime = 1.0")
    p = cli("run", str(scn), "--out", str(tmp_path / "o"), "--quiet",
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    wait_for(lambda: _has_rows(tmp_path / "o" / "results.csv", 150))
    p.send_signal(signal.SIGINT)
    with pytest.raises(subprocess.TimeoutExpired):      # a paced 60 s run: still running 1 s after the SIGINT
        p.wait(timeout=1.0)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 143, err
    s = summary(tmp_path / "o")
    assert s["status"] == "terminated" and len(csv_rows(tmp_path / "o" / "results.csv")) == s["rows_written"]


@pytest.mark.slow
def test_hybrid_reports_a_j_that_is_not_finite(tmp_path, capsys):
    """`--duration 4` on El Centro evaluates only the record's quiet lead-in: J4-J9 are not finite (their
    references are zero). The run ends normally, prints n/a and warns about the window."""
    assert main(["hybrid", "--controller", "sample", "--duration", "4", "--out", str(tmp_path / "h"),
                 "--quiet"]) == 0
    cap = capsys.readouterr()
    assert "J4=n/a" in cap.out and "lead-in" in cap.err and "Traceback" not in cap.err
    s = summary(tmp_path / "h")
    assert s["status"] == "ok" and s["J"]["J4"] is None and "lead-in" in s["warnings"][0]


def test_one_package_on_a_cold_cache_from_many_threads(tmp_path, monkeypatch):
    """Eight imports of one SSP start together on an empty cache, 20 times over: every one finds its files (no
    'Directory not empty', no 'FMU not in the package': nobody deletes a folder another one reads), and one
    unpacked copy is left."""
    import threading

    from lsffc_cosim.cosim.ssp import import_ssp

    ssp(lambda s: s)(tmp_path)
    cache = tmp_path / "cold"
    monkeypatch.setenv("LSFFC_COSIM_CACHE", str(cache))
    errors = []
    for attempt in range(20):
        shutil.rmtree(cache, ignore_errors=True)
        gate = threading.Barrier(8)

        def load():
            gate.wait()
            try:
                import_ssp(tmp_path / "p.ssp")
            except Exception as exc:  # noqa: BLE001 - collected for the assertion
                errors.append(f"{type(exc).__name__}: {exc}")

        threads = [threading.Thread(target=load) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert not errors, errors[:3]
        assert [p.name.startswith(".") for p in (cache / "ssp").iterdir()] == [False]


@pytest.mark.parametrize("sig, rc, status", [(signal.SIGTERM, 143, "terminated"),
                                             (signal.SIGINT, 130, "interrupted")])
def test_a_hung_step_is_stopped_by_a_signal(tmp_path, sig, rc, status):
    """fmi2DoStep never returns from t = 3 s: Ctrl-C or SIGTERM still ends the run (after the watchdog's grace
    period), with the summary marked and the rows flushed before the hang (whole chunks) kept."""
    scn = scenario(tmp_path, stop=10, params="parameters = { fail_time = 3.0, fail_status = -1 }")
    err, s, rows = signalled_run(tmp_path, scn, sig, rc, 2048, 0.5)
    assert "did not return" in err
    assert s["status"] == status and "did not return" in s["error"]
    assert len(rows) == s["rows_written"] == 2048


@pytest.mark.slow
def test_a_hung_isolated_step_is_stopped_with_every_row_before_it(tmp_path):
    """With --isolate the master waits for a hung fmi2DoStep in Python, not inside C: SIGTERM is taken at once,
    the stuck child is ended, and every row computed is kept (t = 0 .. 0.1 s, the hung step's start included),
    not only whole chunks."""
    marker = f"LSFFC_FAULT_TEST={uuid.uuid4().hex}"
    key, value = marker.split("=")
    scn = scenario(tmp_path, stop=10, params="parameters = { fail_time = 0.1, fail_status = -1 }")
    # --step-timeout (far beyond the test) flushes every step: the signal goes once the 100 rows before the hung
    # step are on disk (its own row, t = 0.1 s, is flushed when the signal unwinds the run)
    p = cli("run", str(scn), "--out", str(tmp_path / "o"), "--quiet", "--isolate", "--step-timeout", "600",
            env={key: value})
    try:
        wait_for(lambda: _has_rows(tmp_path / "o" / "results.csv", 100))
        p.send_signal(signal.SIGTERM)
        _, err = p.communicate(timeout=60)
    except BaseException:       # a failed test leaves no spinning FMU process behind
        for pid in _processes_with(marker):
            os.kill(pid, signal.SIGKILL)
        raise
    assert p.returncode == 143, err
    assert "Traceback" not in err
    s = summary(tmp_path / "o")
    assert s["status"] == "terminated" and len(csv_rows(tmp_path / "o" / "results.csv")) == s["rows_written"] == 101
    wait_for(lambda: not _processes_with(marker), timeout=20)


def test_step_timeout_fails_a_hung_run_with_every_row_before_it(tmp_path):
    """--step-timeout: a step that takes longer ends the run as failed (exit 1); every step is flushed, so the
    rows up to the hung step (t = 0 .. 0.099 s) are all there."""
    scn = scenario(tmp_path, stop=1, params="parameters = { fail_time = 0.1, fail_status = -1 }")
    p = cli("run", str(scn), "--out", str(tmp_path / "o"), "--quiet", "--step-timeout", "1")
    _, err = p.communicate(timeout=60)
    assert p.returncode == 1, err
    assert "--step-timeout" in err and "Traceback" not in err
    s = summary(tmp_path / "o")
    assert s["status"] == "failed" and len(csv_rows(tmp_path / "o" / "results.csv")) == s["rows_written"] == 100


def test_a_crashing_fmu_leaves_whole_rows_and_a_running_status(tmp_path):
    """What the README says about a segmentation fault in an FMU: the process dies (SIGSEGV), results.csv holds
    the whole chunks flushed before, summary.json still says running."""
    scn = scenario(tmp_path, stop=10, params="parameters = { fail_time = 3.0, fail_status = -2 }")
    p = cli("run", str(scn), "--out", str(tmp_path / "o"), "--quiet")
    p.communicate(timeout=60)
    assert p.returncode == -signal.SIGSEGV
    assert summary(tmp_path / "o")["status"] == "running"
    assert len(csv_rows(tmp_path / "o" / "results.csv")) == 2048
