"""`lsffc-cosim paper experimental`: paper section 4.3 on the virtual P-controlled rig or on a lab's own logs.

Registered by `lsffc_cosim.cli.paper` (``register(study_subparsers)``); all the work is in
`lsffc_cosim.paper.experimental.run_experimental_study`.
"""
from __future__ import annotations

from ..progress import log
from ..paper.experimental_protocols import SELECTIONS
from .options import add_output_arguments, seed

DESCRIPTION = """\
Paper section 4.3 end to end. Without --log-dir, the Table 5 protocols (Data #1-20) run on the virtual rig: the
hifij actuator FMU with the Quiri P controller (gain 4.0 on +-10 V <-> +-150 mm), 16-bit converters, LVDT noise,
hum and drift, logged at 1000 Hz into OUT/logs/dataNN.csv. With --log-dir, the files dataNN.csv there (NN = the
Table 5 data number) are read instead; each must follow the rig log format (header with column names and
units: time [s|ms], x_ref [mm|m] or v_ref [V|mV], v_fdbk [V|mV] or x_fdbk [mm|m], v_cmd [V|mV] or the metadata
'# p_gain = 4'; scales as '# disp_per_volt_mm = 15'; optional '# sample_rate_hz', '# frequency_hz',
'# amplitude_mm'; see lsffc_cosim/paper/logs.py). A bad file stops the run with the file, line and column.
Then: band-pass 0.1-10 Hz (zero phase), LS-SVM Models 1-8 of Table 6 predicting the command voltage from the
feedback voltage, Table 7, kernel and neuron sensitivity with timings, and (rig only) feed-forward on the rig.
--plant/--variant put another actuator in the rig (its stroke x_max maps onto +-10 V and Table 5's amplitudes
scale with it). Each of Models 1-4 is also fitted with the linear-lags5 and Fig. 4 input layers and the best one
chosen on its training records only (--selection); on the rig every model runs as feed-forward with and without
the P loop.
Writes table7.md, table7.csv, fig15-25 PNGs and summary.json into --out. About 2-3 minutes (--quick: ~30 s)."""


def register(study_subparsers) -> None:
    p = study_subparsers.add_parser(
        "experimental", help="section 4.3: virtual P-controlled rig or lab logs -> Table 7, Figs. 15-24",
        description=DESCRIPTION)
    add_output_arguments(p)
    p.add_argument("--log-dir", default=None,
                   help="folder with lab logs dataNN.csv (default: generate them on the virtual rig)")
    p.add_argument("--quick", action="store_true", help="reduced configuration: shorter records, lighter RBF tuning")
    p.add_argument("--seed", type=seed, default=0, help="seed of the rig's noise and of the tuning (default 0)")
    p.add_argument("--quiet", action="store_true", help="no progress messages on stderr")
    p.add_argument("--selection", choices=tuple(SELECTIONS), default=None,
                   help="rule picking each model's best variant on its training records: record-cv (default: fit "
                        "on one training record, predict the other, both ways) or blocked-cv (the variant's own "
                        "10-fold blocked CV cost)")
    from .plant_options import add_plant_options

    add_plant_options(p, None, None, "the virtual rig's actuator", "hifij", "nonlinear")
    p.set_defaults(func=_run)


def _run(args) -> int:
    from ..paper.experimental import run_experimental_study

    s = run_experimental_study(args.out, log_dir=args.log_dir, quick=args.quick, progress=not args.quiet,
                               seed=args.seed, plant=args.plant, variant=args.variant, selection=args.selection)
    quiet = args.quiet
    for r in s["rows"]:
        if r["in_table7"]:
            paper = "-" if r["paper_max_steady_ne_pct"] is None else f"{r['paper_max_steady_ne_pct']:.2f}"
            ff = r.get("ff_max_steady_ne_pct")
            log(f"model {r['model']} Data #{r['test']:>2}: LS-SVM {r['lssvm_max_steady_ne_pct']:6.3f} %  "
                f"(paper {paper} %)" + ("" if ff is None else f"  feed-forward on rig {ff:6.3f} %"), not quiet)
    tg = s["targets"]
    worst = tg["models_1_4_max_steady_ne_pct"]
    print(f"max steady NE, Models 1-4: {'-' if worst is None else f'{worst:.3f}'} % "
          f"(target <= {tg['target_pct']:g} %: {'met' if tg['met'] else 'not met'})")
    print(f"{args.out}/table7.md  (summary: {args.out}/summary.json, {s['elapsed_s']:.1f} s)")
    return 0
