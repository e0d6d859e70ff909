"""`lsffc-cosim paper STUDY`: the paper's reproductions.

``numerical`` (section 4.2): Table 1 protocols through the sharghi2020 actuator FMU, a tuned PIDF and LS-SVM
Models 1-3 (Table 2) as feed-forward controllers, all through the co-simulation master; writes ``table3.md``,
``table3.csv``, ``fig8_model1.png``, ``fig9_model2.png``, ``fig10_model3.png``, ``fig_untrained_chirp.png``,
``summary.json`` and ``timeseries.npz`` (every recorded signal) into ``--out``. ``experimental`` (section 4.3):
see ``lsffc_cosim/cli/paper_experimental.py``.
"""
from __future__ import annotations

import importlib

from ..progress import log
from .options import add_output_arguments, count
from .timings import RUN_TIMES


def register(subparsers) -> None:
    p = subparsers.add_parser("paper", help="reproduce the paper's studies (numerical, experimental)",
                              description=__doc__)
    studies = p.add_subparsers(dest="study", metavar="STUDY")
    n = studies.add_parser(
        "numerical", help="section 4.2: PIDF vs LS-SVM feed-forward on the actuator FMU (Table 3, Figs. 8-10)",
        description="Paper section 4.2 end to end: Table 1 voltages -> actuator FMU (open loop; default the "
                    "sharghi2020 set, --plant/--variant for any other, its voltages scaled to its working range) -> "
                    "reference displacements; PIDF tuned by ITAE on the training references; LS-SVM Models 1-3 "
                    "(Table 2; paper configuration and variants) as feed-forward controllers; normalized error "
                    "(Eq. 7) over the steady state. Records at 1 kHz; "
                    f"{RUN_TIMES['paper numerical']} on 2 shared cores.")
    add_output_arguments(n)
    n.add_argument("--quick", action="store_true",
                   help="reduced configuration: shorter records, 20 stop operators, no CSA tuning")
    n.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    from .plant_options import add_plant_options

    add_plant_options(n, "sharghi2020", "linear")
    n.add_argument("--voltage-scale", default=None, metavar="auto|F",
                   help="factor on every protocol voltage: a number, or auto (shrink them where the largest open-loop "
                        "displacement of the set's linear model exceeds 70 %% of its working range, min(stroke, "
                        "A p_s / k)); default 1 for sharghi2020 (Table 1 as published), auto for any other set")
    n.add_argument("--jobs", type=count, default=None, metavar="N",
                   help="worker processes for the fits and runs (default: min(2, CPU count)); the results do not "
                        "depend on it")
    n.add_argument("--selection", choices=("voltage-cv", "displacement-cv", "tail-holdout"), default=None,
                   help="how the best variants (open loop, + P loop, closed loop) are chosen on training data: "
                        "voltage-cv, the lowest out-of-sample error of each variant's own hyper-parameter search; "
                        "displacement-cv, the lowest max steady NE of its feed-forward run through the plant on a "
                        "held-out training record (2-fold by record, linear-kernel candidates; the default); "
                        "tail-holdout, fitted on the first 75 %% of both training records, its feed-forward run "
                        "through the plant over each whole record and scored on the last 25 %% only")
    n.set_defaults(func=_numerical)
    try:
        exp = importlib.import_module(f"{__package__}.paper_experimental")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__package__}.paper_experimental":
            raise
    else:
        exp.register(studies)
    p.set_defaults(func=lambda args: _no_study(p, args))


def _no_study(parser, args) -> int:
    parser.print_help()
    return 2


def _numerical(args) -> int:
    from ..paper.numerical import run_numerical_study

    summary = run_numerical_study(args.out, quick=args.quick, progress=not args.quiet, plant=args.plant,
                                  variant=args.variant, voltage_scale=args.voltage_scale, jobs=args.jobs,
                                  selection=args.selection)
    for r in summary["rows"]:
        log(f"model {r['model']} Data #{r['test']}: PIDF {r['pid_max_steady_ne_pct']:.3f} %  "
            f"LS-SVM {r['lssvm_max_steady_ne_pct']:.3f} %", not args.quiet)
    print(f"{args.out}/table3.md  (summary: {args.out}/summary.json, {summary['elapsed_s']:.1f} s)")
    return 0
