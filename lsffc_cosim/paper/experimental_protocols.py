"""Protocols and tables of the experimental study (paper §4.3): Table 5 protocols, Table 6 models, Table 7 values.

Table 5 (Data #1-20: sinusoids 0.5 Hz at 10-150 mm, 1 Hz at 10-100 mm, 2 and 3 Hz at 10-40 mm) as
``PROTOCOLS``; record lengths (ours; the paper gives none): 8 cycles at 0.5 Hz, 10 at 1 Hz, 20 at 2 Hz, 30 at
3 Hz (16, 10, 10, 10 s), fewer with ``quick``. Table 6 (training data, neurons, kernel, tests of Models 1-8) as
``MODELS``; the paper's Table 7 values as ``PAPER_TABLE7`` / ``PAPER_MEANS``. Also what the study fits and runs
besides the paper's configuration: the LS-SVM input-layer ``VARIANTS`` and the rig's feed-forward runs
``FF_RUNS``. The pipeline is `lsffc_cosim.paper.experimental`, its tables and figures
`lsffc_cosim.paper.experimental_report`.

Table 6 of the paper lists Data #14 as 80 mm and Data #20 as 80 mm, which contradicts Table 5 (Data #14 = 100 mm
at 1 Hz; Data #20 = 40 mm at 3 Hz, the only amplitudes run at 3 Hz); we follow the data numbers (Table 5).
"""
from __future__ import annotations

from dataclasses import dataclass
#: Table 5: data number -> (frequency Hz, amplitude mm)
PROTOCOLS: dict[int, tuple[float, float]] = {}
for _i, _a in enumerate([10, 20, 40, 60, 80, 100, 120, 150]):
    PROTOCOLS[1 + _i] = (0.5, float(_a))
for _i, _a in enumerate([10, 20, 40, 60, 80, 100]):
    PROTOCOLS[9 + _i] = (1.0, float(_a))
for _i, _a in enumerate([10, 20, 40]):
    PROTOCOLS[15 + _i] = (2.0, float(_a))
    PROTOCOLS[18 + _i] = (3.0, float(_a))

CYCLES = {0.5: 8, 1.0: 10, 2.0: 20, 3.0: 30}
CYCLES_QUICK = {0.5: 4, 1.0: 5, 2.0: 6, 3.0: 9}
SKIP_CYCLES = 1.0        #: start-up cycles dropped before filtering
STEADY_SKIP_CYCLES = 2.0  #: further cycles left out of the steady state (metrics.steady_state_mask)
FF_SKIP = SKIP_CYCLES + STEADY_SKIP_CYCLES  #: feed-forward records start at t = 0: same steady state
NOMINAL_MAX_SPEED = 0.5   #: m/s, HIFI-J (paper §4.3)
TARGET_PCT = 3.0          #: max steady NE (%) the study aims at on every test set of Models 1-4


@dataclass(frozen=True)
class Table6Model:
    """A row of Table 6: the data that train the model, its neurons (stop operators) and kernel, its tests."""

    number: int
    train: tuple[int, ...]
    n_neurons: int
    kernel: str
    tests: tuple[int, ...]
    in_table7: bool


MODELS: dict[int, Table6Model] = {
    1: Table6Model(1, (3, 8), 100, "linear", (4, 5, 6, 7, 8), True),
    2: Table6Model(2, (9, 14), 100, "linear", (9, 10, 11, 12, 13, 14), True),
    3: Table6Model(3, (15, 17), 100, "linear", (15, 16, 17), True),
    4: Table6Model(4, (18, 20), 100, "linear", (18, 19, 20), True),
    5: Table6Model(5, (9, 14), 10, "linear", (9, 10, 11, 12, 13, 14), False),
    6: Table6Model(6, (9, 14), 50, "linear", (9, 10, 11, 12, 13, 14), False),
    7: Table6Model(7, (9, 14), 150, "linear", (9, 10, 11, 12, 13, 14), False),
    8: Table6Model(8, (9, 14), 100, "rbf", (9, 10, 11, 12, 13, 14), False),
}

# Table 7 of the paper: (model, data) -> max steady normalized error (%); per-model means
PAPER_TABLE7 = {(1, 4): 9.6, (1, 5): 4.54, (1, 6): 2.45, (1, 7): 4.26, (1, 8): 0.37,
                (2, 9): 3.29, (2, 10): 8.59, (2, 11): 5.26, (2, 12): 5.07, (2, 13): 11.29, (2, 14): 0.42,
                (3, 15): 1.86, (3, 16): 12.85, (3, 17): 1.04,
                (4, 18): 6.1, (4, 19): 3.27, (4, 20): 0.81}
PAPER_MEANS = {1: 4.24, 2: 5.65, 3: 5.25, 4: 3.4}


def record_duration(frequency_hz: float, quick: bool = False) -> float:
    """Length (s) of the record of a Table 5 protocol at ``frequency_hz``: whole cycles (`CYCLES`)."""
    cycles = (CYCLES_QUICK if quick else CYCLES)[frequency_hz]
    return cycles / frequency_hz


#: LS-SVM variants fitted for Models 1-4 besides their Table 6 configuration (InverseHysteresisModel overrides):
#: the linear feed-forward of the numerical study and the paper's Fig. 4 input layer (stop operators of the
#: feedback voltage *and* of its rate). Each model reports every variant and the best one, chosen on training data
#: only by one of `SELECTIONS` (`experimental.select_variant`).
VARIANTS: dict[str, dict] = {
    "table6": {},
    "linear-lags5": {"n_operators": 0, "lags": 5},
    "fig4": {"stop_inputs": ("x", "xdot")},
    "fig4-lags5": {"stop_inputs": ("x", "xdot"), "lags": 5},
}
PAPER_VARIANT = "table6"

#: feed-forward runs on the rig per Table 7 row: (row-key prefix, variant, P loop on). ``ff_`` (the Table 6
#: model, P loop bypassed) keeps its historical keys; "best" is resolved per model.
FF_RUNS = (("ff", PAPER_VARIANT, False), ("ff_p", PAPER_VARIANT, True),
           ("ff_linear_lags5", "linear-lags5", False), ("ff_linear_lags5_p", "linear-lags5", True),
           ("ff_best", "best", False), ("ff_best_p", "best", True))


#: rules that choose each of Models 1-4's best variant on its training records only (``--selection``).
#: ``record-cv``: the test sets are other records (other amplitudes) of the model's frequency, so each variant is
#: fitted on one of the two training records and predicts the other's command, both ways; the blocked CV of
#: ``blocked-cv`` keeps both training amplitudes in every fold and cannot see a variant that fits the two
#: amplitudes but not the ones between them.
SELECTIONS: dict[str, str] = {
    "record-cv": "per model: each variant fitted on one of the model's two training records predicts the other's "
                 "command, both ways; the lowest geometric mean of the two max steady NE (Eq. 7); never a test set",
    "blocked-cv": "per model: the lowest 10-fold blocked CV cost (V^2) of the variant's own hyper-parameter search "
                  "on the model's training records, never a test set",
}
SELECTION_DEFAULT = "record-cv"
