"""The master streams its time axis: time points, input samples and rows are produced chunk by chunk, so a run
that records to disk needs the same memory whatever its stop time (issue 15, part 3: `run --stop 1e6` once
allocated 7.45 GiB before the first step, later was refused). Runs here are long and cut short by a progress
callback that interrupts them (as Ctrl-C would), and their peak Python/numpy memory is measured (tracemalloc)."""
from __future__ import annotations

import json
import shutil
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from lsffc_cosim.cli.main import main
from lsffc_cosim.cosim import inputs as inputs_module
from lsffc_cosim.cosim.fmu_slave import FMUSlave
from lsffc_cosim.cosim.master import Master
from lsffc_cosim.cosim.results import CSVWriter
from lsffc_cosim.cosim.signals import make_signal

MiB = 2 ** 20
H = 1e-3


@pytest.fixture(scope="module")
def plant_fmu(tmp_path_factory) -> Path:
    from lsffc_cosim.cosim.testfmu import build_dlti_fmu

    d = tmp_path_factory.mktemp("fmu")
    return Path(shutil.copy(build_dlti_fmu([[0.9]], [[0.1]], [[1.0]], [[0.0]], name="plant"), d / "plant.fmu"))


class CutShort:
    """Progress that interrupts the run once ``t`` s of it are done (at the end of a flushed chunk)."""

    def __init__(self, t: float):
        self.t = t

    def update(self, t_done: float) -> None:
        if t_done >= self.t:
            raise KeyboardInterrupt


def cut_short_run(fmu: Path, stop: float, csv: Path, fast: bool, keep: bool) -> tuple[int, int]:
    """(peak traced bytes, rows written) of a run to ``stop`` interrupted after 40 s of simulated time."""
    m = Master({"plant": FMUSlave(fmu, "plant")}, [], step=H, fastpath=fast)
    u = make_signal("chirp", amplitude=1.0, f0=0.1, f1=20.0, duration=50.0)
    tracemalloc.start()
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            m.run(stop, inputs={"plant.u0": u}, record=["plant.y0", "plant.u0"], writer=CSVWriter(csv),
                  progress=CutShort(40.0), keep=keep)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak, info.value.rows_written


@pytest.mark.slow
@pytest.mark.parametrize("fast", [False, True], ids=["python-loop", "fast-path"])
def test_memory_does_not_grow_with_the_stop_time(tmp_path, plant_fmu, fast):
    """A run to 1e6 s (1e9 steps) and one to 100 s, both stopped after 40 s, need the same memory (a few MiB:
    one block of input samples, one chunk of rows), and write the same rows, bit for bit, as a run that keeps
    its results in memory."""
    short, rows_short = cut_short_run(plant_fmu, 100.0, tmp_path / "short.csv", fast, keep=True)
    long_, rows_long = cut_short_run(plant_fmu, 1e6, tmp_path / "long.csv", fast, keep=False)
    assert rows_long == rows_short >= 40_000
    assert (tmp_path / "long.csv").read_bytes() == (tmp_path / "short.csv").read_bytes()
    # the kept run holds 100 s of rows (2.4 MB) on top; the streamed one holds none, whatever its stop time
    assert long_ < 16 * MiB, f"peak {long_ / MiB:.1f} MiB"
    assert long_ <= short + MiB


def test_blocks_give_the_bits_of_the_whole_grid(plant_fmu):
    """Input samples computed block by block across block boundaries equal the whole grid's, bit for bit."""
    m = Master({"plant": FMUSlave(plant_fmu, "plant")}, [], step=H)
    n = 3 * inputs_module.BLOCK + 17
    u = make_signal("chirp", amplitude=1.0, f0=0.1, f1=20.0, duration=150.0)
    ext = m._external({"plant.u0": u}, n)
    ext.check()
    whole = u(m.t0 + H * np.arange(n + 1)).tolist()
    got = []
    for k0 in range(0, n + 1, 5000):        # chunks that straddle the blocks
        got += ext.samples(k0, min(n + 1, k0 + 5000))[0]
    assert got == whole


def test_a_bad_sample_after_the_first_block_fails_the_run_with_the_rows_before(tmp_path, plant_fmu):
    """The first block is checked before the run (bad input); a non-finite sample later ends the run there as
    failed, naming the input and the time, with every row before it written."""
    from lsffc_cosim.errors import InputError, RunError

    m = Master({"plant": FMUSlave(plant_fmu, "plant")}, [], step=H)
    with pytest.raises(InputError, match=r"inputs: plant.u0: non-finite value at t=0.5 s"):
        m.run(100.0, inputs={"plant.u0": lambda t: np.where(t < 0.4995, 1.0, np.nan)})
    t_bad = (inputs_module.BLOCK + 10) * H
    m = Master({"plant": FMUSlave(plant_fmu, "plant")}, [], step=H)
    with pytest.raises(RunError, match=rf"inputs: plant.u0: non-finite value at t={t_bad:.9g} s") as info:
        m.run(100.0, inputs={"plant.u0": lambda t: np.where(t < t_bad - H / 2, 1.0, np.inf)},
              writer=CSVWriter(tmp_path / "r.csv"), keep=False)
    assert info.value.rows_written == inputs_module.BLOCK


def test_run_stop_1e6_streams_to_disk(tmp_path, plant_fmu, monkeypatch):
    """`lsffc-cosim run --stop 1e6` starts at once and streams (no refusal, no whole-run allocation); cut short,
    its folder holds the rows so far and says `interrupted`. Only --plot needs the rows in memory: a --plot beyond
    the memory available is refused."""
    from lsffc_cosim.cosim import runner

    class Bar:
        def __init__(self, *a, **k):
            pass

        update = CutShort(20.0).update

        def close(self, *a):
            pass

    shutil.copy(plant_fmu, tmp_path / "plant.fmu")
    scn = tmp_path / "s.toml"
    scn.write_text('[simulation]\nstep = 0.001\nstop = 1.0\n[components.plant]\nfmu = "plant.fmu"\n'
                   '[inputs."plant.u0"]\nsignal = "sine"\namplitude = 1.0\nfrequency = 2.0\n')
    monkeypatch.setattr(runner, "Progress", Bar)
    tracemalloc.start()
    try:
        rc = main(["run", str(scn), "--stop", "1e6", "--out", str(tmp_path / "o")])
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert rc == 130
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    lines = (tmp_path / "o" / "results.csv").read_text().splitlines()
    assert s["status"] == "interrupted" and s["stop"] == 1e6 and len(lines) - 1 == s["rows_written"] >= 20_000
    assert peak < 16 * MiB, f"peak {peak / MiB:.1f} MiB"
    assert main(["run", str(scn), "--stop", "1e8", "--plot", "--out", str(tmp_path / "p")]) == 2
    assert not (tmp_path / "p").exists()
