"""Throughput of the experimental study's pieces: the virtual rig through the master (P loop and feed-forward),
log write/read, filtering, and LS-SVM fits of Table 6's sizes. Prints a Markdown table.

    .venv/bin/python benchmarks/bench_paper_experimental_rig.py
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

from lsffc_cosim.paper import filtering
from lsffc_cosim.paper.experimental import make_model
from lsffc_cosim.paper.experimental_protocols import MODELS
from lsffc_cosim.paper.logs import read_log, write_log
from lsffc_cosim.paper.rig import rig_fmu, run_rig
from lsffc_cosim.threads import single_thread


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main() -> None:
    fmu = rig_fmu()
    rows = []
    # every thread pool at one thread, as the study runs (threads.single_thread)
    with single_thread(user_api=None, rescan=True), tempfile.TemporaryDirectory() as tmp:
        runs = {}
        for a in (10.0, 60.0, 100.0):
            runs[a], s = timed(lambda a=a: run_rig(a, 1.0, 10.0, seed=int(a), fmu=fmu))
            rows.append((f"rig P loop, 1 Hz {a:g} mm, 10 s at 1 kHz", s, f"{10000 / s:,.0f} steps/s"))
        path = Path(tmp) / "data14.csv"
        _, s = timed(lambda: write_log(path, runs[100.0].log))
        rows.append(("write log (10001 rows)", s, f"{path.stat().st_size / 1e6:.2f} MB"))
        log, s = timed(lambda: read_log(path))
        rows.append(("read + validate log (10001 rows)", s, f"{len(log) / s:,.0f} rows/s"))
        _, s = timed(lambda: filtering.bandpass(log.v_fdbk, 1000.0, cycle_samples=1000.0))
        rows.append(("band-pass 0.1-10 Hz, 10 s record", s, ""))
        x = [filtering.bandpass(runs[a].log.v_fdbk[1000:10000], 1000.0, cycle_samples=1000) for a in (10.0, 100.0)]
        v = [filtering.bandpass(runs[a].log.v_cmd[1000:10000], 1000.0, cycle_samples=1000) for a in (10.0, 100.0)]
        for m in (5, 6, 2, 7, 8):
            model = make_model(MODELS[m])
            _, s = timed(lambda: model.fit(x, v, 1e-3))
            rows.append((f"fit Model {m} ({MODELS[m].kernel}, {MODELS[m].n_neurons} neurons, 18000 rows, tuned)", s,
                         model.solver_))
        model = make_model(MODELS[2]).fit(x, v, 1e-3)
        _, s = timed(lambda: run_rig(60.0, 1.0, 10.0, seed=1, fmu=fmu, feedforward=model))
        rows.append(("rig feed-forward (Model 2 slave in the loop), 10 s", s, f"{10000 / s:,.0f} steps/s"))
    print("| step | time (s) | note |")
    print("|---|---|---|")
    for name, s, note in rows:
        print(f"| {name} | {s:.3f} | {note} |")


if __name__ == "__main__":
    main()
