"""Measured run times the help texts and README quote (one source; tests/test_cli_timings.py keeps README equal).

Measured 2026-12-17 on the 2-core development machine while other jobs ran (load average about 11; `paper
numerical` and `demo` after the study's batch runs and worker processes at load average about 5.5), so they are
upper bounds; on an idle machine expect about half. The numerical study on the hysteretic sets (`--plant
lab25kn-paper|hifij-hysteretic --variant hysteretic`) took 138 s / 118 s at load 5.5 (108 / 114 CPU seconds).
"""

#: command -> wall-clock time, as printed in help and README
RUN_TIMES = {
    "install": "about 4 min",
    "paper numerical": "about 90 s (--quick: about 30 s)",
    "demo": "about 2 min (--quick: about 45 s)",
    "train": "about 6 s (--tune: about 15 s)",        # on examples/data09.csv (2001 samples, rbf, 100 operators)
}
