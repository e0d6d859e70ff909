"""Measured run times the help texts and README quote (one source; tests/test_cli_timings.py keeps README equal).

Measured 2026-12-17 on the 2-core development machine while other jobs ran (load average about 11; `paper
numerical` and `demo` after the study's batch runs and worker processes at load average about 5.5), so they are
upper bounds; on an idle machine expect about half. The numerical study on the hysteretic sets (`--plant
lab25kn-paper|hifij-hysteretic --variant hysteretic`) took 138 s / 118 s at load 5.5 (108 / 114 CPU seconds).
The default selection rule ``displacement-cv`` (held-out training records through the plant) adds its folds:
`paper numerical` 57 s at load 2 (its folds 28 CPU s), lab25kn-paper hysteretic 98 s at load 2 (32 CPU s), 231 s
at load 7 (92 CPU s); the figure below scales the earlier 90 s by that share. With the valve-play candidate on
the hysteretic sets and every variant + P loop: lab25kn-paper 190 s at load 7.8 (172 CPU s), hifij-hysteretic
143 s at load 5-8 (170 CPU s), sharghi2020 84 s at load 4-7 (128 CPU s).
"""

#: command -> wall-clock time, as printed in help and README
RUN_TIMES = {
    "install": "about 4 min",
    "paper numerical": "about 2 min (--quick: about 40 s)",
    "demo": "about 2 min (--quick: about 45 s)",
    "train": "about 6 s (--tune: about 15 s)",        # on examples/data09.csv (2001 samples, rbf, 100 operators)
}
